//! Host reference of the firmware smoke run: prints the same `keypoints=... checksum=...` line
//! that the Cortex-M7 firmware prints, so CI can compare them.

use slam::slam_core::conformance::smoke::{
    run_smoke, SMOKE_CANDIDATES, SMOKE_IMAGE_BYTES, SMOKE_PYRAMID_BYTES, SMOKE_SCRATCH_BYTES,
};
use slam::slam_core::features::{Extractor, KeypointBuffer};

fn main() {
    let mut image = vec![0u8; SMOKE_IMAGE_BYTES];
    let mut pyramid = vec![0u8; SMOKE_PYRAMID_BYTES];
    let mut scratch = vec![0u8; SMOKE_SCRATCH_BYTES];
    let mut extractor = Box::new(Extractor::<SMOKE_CANDIDATES>::new());
    let mut out = KeypointBuffer::new();
    match run_smoke(
        &mut image,
        &mut pyramid,
        &mut extractor,
        &mut scratch,
        &mut out,
    ) {
        Ok(r) => println!("keypoints={} checksum=0x{:08x}", r.keypoints, r.checksum),
        Err(e) => {
            eprintln!("smoke run failed: {e}");
            std::process::exit(1);
        }
    }
}
