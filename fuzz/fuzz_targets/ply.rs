//! The PLY reader: a file it accepts is written back byte for byte by the PLY writer.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use platform::export::ply::{parse_ply, ply_bytes};

fuzz_target!(|data: &[u8]| {
    if let Ok(points) = parse_ply(Path::new("cloud.ply"), data) {
        assert_eq!(ply_bytes(&points), data);
    }
});
