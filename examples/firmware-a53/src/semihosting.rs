//! Arm semihosting on AArch64 (`hlt #0xf000`, operation in `w0`, parameter in `x1`), which
//! QEMU implements with `-semihosting-config enable=on`: [`write`] prints to QEMU's standard
//! output (`SYS_WRITE` to the console `:tt` opened for writing with `SYS_OPEN`; QEMU 7.2 sends
//! `SYS_WRITE0` to its standard error instead, which is the fallback when the open fails),
//! [`exit`] (`SYS_EXIT`) ends QEMU with a status, and [`hprintln!`] formats a line into a
//! buffer and prints it.

use core::arch::asm;
use core::fmt::{self, Write};
use core::sync::atomic::{AtomicU64, Ordering};

/// `SYS_OPEN`: open a file; parameters `{name, mode, name length}`, returns a handle or -1.
const SYS_OPEN: u64 = 0x01;
/// `SYS_OPEN` mode 4: `"w"`.
const MODE_WRITE: usize = 4;
/// `SYS_WRITE0`: print a NUL-terminated string.
const SYS_WRITE0: u64 = 0x04;
/// `SYS_WRITE`: write to a handle; parameters `{handle, buffer, length}`, returns bytes unwritten.
const SYS_WRITE: u64 = 0x05;
/// `SYS_EXIT`: end the program; on AArch64 the parameter is a block `{reason, subcode}`.
const SYS_EXIT: u64 = 0x18;
/// `ADP_Stopped_ApplicationExit`: the reason of a normal exit, with the status as subcode.
const ADP_STOPPED_APPLICATION_EXIT: u64 = 0x20026;

/// One semihosting call: `op` with parameter `param` (an address), returning `x0`.
fn call(op: u64, param: usize) -> u64 {
    let ret: u64;
    // SAFETY: the semihosting trap reads the parameter block `param` points to (a live
    // buffer of the caller's) and writes only x0.
    unsafe {
        asm!("hlt #0xf000", inout("x0") op => ret, in("x1") param, options(nostack));
    }
    ret
}

/// The console's handle: [`UNOPENED`] before the first [`write`], then what opening `:tt` returned.
static STDOUT: AtomicU64 = AtomicU64::new(UNOPENED);
/// [`STDOUT`] before the first open.
const UNOPENED: u64 = u64::MAX - 1;
/// [`STDOUT`] when the open failed.
const FAILED: u64 = u64::MAX;

/// The console handle, opened on first use; `None` when semihosting cannot open it.
fn stdout() -> Option<u64> {
    let mut h = STDOUT.load(Ordering::Relaxed);
    if h == UNOPENED {
        let name = b":tt\0";
        let block = [name.as_ptr() as usize, MODE_WRITE, name.len() - 1];
        h = call(SYS_OPEN, block.as_ptr() as usize);
        STDOUT.store(h, Ordering::Relaxed);
    }
    (h != FAILED).then_some(h)
}

/// Prints `s` (a NUL-terminated copy goes to `SYS_WRITE0` if the console cannot be opened;
/// `s` must then end with a NUL byte, or nothing is printed).
pub fn write(s: &[u8]) {
    match stdout() {
        Some(h) => {
            let text = s.strip_suffix(&[0]).unwrap_or(s);
            let block = [h as usize, text.as_ptr() as usize, text.len()];
            call(SYS_WRITE, block.as_ptr() as usize);
        }
        None if s.last() == Some(&0) => {
            call(SYS_WRITE0, s.as_ptr() as usize);
        }
        None => {}
    }
}

/// Exits QEMU with `status` (0 success).
pub fn exit(status: u32) -> ! {
    let block = [ADP_STOPPED_APPLICATION_EXIT, u64::from(status)];
    call(SYS_EXIT, block.as_ptr() as usize);
    // Only reached when semihosting is off: nothing else can end the program.
    loop {
        core::hint::spin_loop();
    }
}

/// Bytes of a printed chunk, NUL excluded.
const CHUNK: usize = 511;

/// A line buffer that prints whenever it fills and on [`LineWriter::flush`].
pub struct LineWriter {
    buf: [u8; CHUNK + 1],
    len: usize,
}

impl LineWriter {
    /// An empty buffer.
    pub const fn new() -> Self {
        Self {
            buf: [0; CHUNK + 1],
            len: 0,
        }
    }

    /// Prints what is buffered.
    pub fn flush(&mut self) {
        if self.len > 0 {
            self.buf[self.len] = 0;
            write(&self.buf[..=self.len]);
            self.len = 0;
        }
    }
}

impl Default for LineWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl Write for LineWriter {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        for &b in s.as_bytes() {
            // A NUL would end the string early; the firmware prints none.
            let b = if b == 0 { b'?' } else { b };
            if self.len == CHUNK {
                self.flush();
            }
            self.buf[self.len] = b;
            self.len += 1;
        }
        Ok(())
    }
}

/// Prints `args` and a newline.
pub fn print_line(args: fmt::Arguments<'_>) {
    let mut w = LineWriter::new();
    // Writing to the buffer cannot fail; a Display impl that fails ends the line early.
    let _ = w.write_fmt(args);
    let _ = w.write_str("\n");
    w.flush();
}

/// `println!` over semihosting.
#[macro_export]
macro_rules! hprintln {
    ($($arg:tt)*) => {
        $crate::semihosting::print_line(format_args!($($arg)*))
    };
}
