#!/usr/bin/env bash
# Renders the embedded recording (our synthetic renderer, on the host: FW_FRAMES frames of
# room-static at 640x480), builds the Cortex-A53 firmware, prints its section sizes, runs it
# under QEMU (virt, cortex-a53, -icount shift=0) and writes what it printed to OUT_FILE. Exits
# non-zero when the build fails, the firmware panics, takes an exception, exits with failure,
# hangs past the timeout, or prints no `summary frames=...` line.
#
# Usage: examples/firmware-a53/run.sh [OUT_FILE]   (relative to the current directory;
#        default: target/firmware-a53.out in this folder)
#
# Environment (all optional):
#   RUSTC              compiler to build with; default /usr/bin/rustc (Debian's rustc-web) when
#                      it exists, else `rustc`. When the target's `core` is not installed in
#                      that compiler's sysroot, core is built from source (-Zbuild-std=core,
#                      RUSTC_BOOTSTRAP=1), which needs the sysroot's rust-src (Debian:
#                      rust-web-src; rustup: `rustup component add rust-src`).
#   FW_TIMEOUT         seconds QEMU may run before it counts as hung (default 150).
#   FW_FEATURES        cargo features of the firmware, e.g. `selftest-panic` (see Cargo.toml).
#   FW_DENY_WARNINGS   1 to build with `-D warnings` (CI does).
#   FW_TARGET_DIR      cargo target directory (default target/ in this folder).
#   FW_RECORDING_DIR   where the recording is rendered (default target/recording in this
#                      folder): FW_FRAMES frames (default 10) of room-static at 640x480.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
bin=firmware-a53
out_file="${1:-$here/target/$bin.out}"
[[ "$out_file" == /* ]] || out_file="$PWD/$out_file" # relative to the caller's directory
cd "$here"

target=aarch64-unknown-none
timeout_s="${FW_TIMEOUT:-150}"
export CARGO_TARGET_DIR="${FW_TARGET_DIR:-$here/target}"
elf="$CARGO_TARGET_DIR/$target/release/$bin"

die() {
    echo "run.sh: error: $*" >&2
    exit 1
}

for tool in cargo ld.lld qemu-system-aarch64 timeout; do
    command -v "$tool" >/dev/null || die "'$tool' not found (Debian: apt-get install lld qemu-system-arm; cargo from rustup)"
done

# The recording, rendered with the host toolchain before RUSTC is set for the firmware.
export FW_RECORDING_DIR="${FW_RECORDING_DIR:-$here/target/recording}"
frames="${FW_FRAMES:-10}"
echo "run.sh: rendering the recording into $FW_RECORDING_DIR"
(cd "$here/../.." && env -u CARGO_TARGET_DIR -u RUSTC cargo run --quiet --release --example firmware_recording -- \
    "$FW_RECORDING_DIR" "$frames" 640x480) || die "rendering the recording failed"

if [[ -z "${RUSTC:-}" ]]; then
    if [[ -x /usr/bin/rustc ]]; then RUSTC=/usr/bin/rustc; else RUSTC=rustc; fi
fi
export RUSTC
echo "run.sh: compiler: $("$RUSTC" --version)"

cargo_args=(build --release --target "$target" --bin "$bin")
libdir="$("$RUSTC" --print target-libdir --target "$target")"
if compgen -G "$libdir/libcore-*.rlib" >/dev/null; then
    echo "run.sh: using the installed $target core library"
else
    src="$("$RUSTC" --print sysroot)/lib/rustlib/src/rust/library/core"
    [[ -d "$src" ]] || die "no $target core in $libdir and no rust-src at $src
  Debian: apt-get install rustc-web rust-web-src; rustup: rustup target add $target"
    echo "run.sh: building core from source (-Zbuild-std=core, sources in $(dirname "$src"))"
    export RUSTC_BOOTSTRAP=1
    cargo_args+=(-Zbuild-std=core)
fi
if [[ -n "${FW_FEATURES:-}" ]]; then
    cargo_args+=(--features "$FW_FEATURES")
fi
if [[ "${FW_DENY_WARNINGS:-0}" == 1 ]]; then
    # Cargo appends config arrays, so this keeps `-Tlink.x` from .cargo/config.toml.
    cargo_args+=(--config "target.$target.rustflags=[\"-D\", \"warnings\"]")
fi

cargo "${cargo_args[@]}"
[[ -f "$elf" ]] || die "cargo finished but $elf does not exist"

section_size() { # $1 = section name; prints its size in bytes (0 when absent)
    local n
    if command -v llvm-size >/dev/null; then
        n="$(llvm-size -A "$elf" | awk -v s="$1" '$1 == s { print $2 }')"
    elif command -v size >/dev/null; then
        n="$(size -A "$elf" | awk -v s="$1" '$1 == s { print $2 }')"
    else
        n="$(readelf -SW "$elf" | sed 's/^ *\[ *[0-9]*\] *//' | awk -v s="$1" '$1 == s { print $5 }')"
        [[ -z "$n" ]] || n=$((16#$n))
    fi
    echo "${n:-0}"
}
echo "run.sh: ELF $elf"
echo "sizes .text=$(section_size .text) .rodata=$(section_size .rodata) .recording=$(section_size .recording) .data=$(section_size .data) .bss=$(section_size .bss) .stack=$(section_size .stack)"

mkdir -p "$(dirname "$out_file")"
qemu=(qemu-system-aarch64 -M virt -cpu cortex-a53 -m 512M -nic none -nographic
    -semihosting-config enable=on,target=native -icount shift=0 -kernel "$elf")
echo "run.sh: ${qemu[*]}"
set +e
timeout --kill-after=5 "$timeout_s" "${qemu[@]}" </dev/null >"$out_file"
rc=$?
set -e
cat "$out_file"
case $rc in
0) ;;
124 | 137) die "QEMU did not exit within ${timeout_s}s (firmware hung?)" ;;
*) die "firmware exited with status $rc" ;;
esac
grep -Eq '^summary frames=[0-9]+ ' "$out_file" ||
    die "no 'summary frames=...' line in the firmware output"
echo "run.sh: firmware output written to $out_file"
