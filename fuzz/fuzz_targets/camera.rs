//! The camera file (`camera.txt`, `--camera FILE`): parsed, and a camera that parses is
//! written and read back unchanged.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use platform::dataset::camera::Camera;
use slam_fuzz::text;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("camera.txt");
    if let Ok(cam) = Camera::parse(path, &text(data)) {
        assert!(cam.width >= 1 && cam.height >= 1);
        assert!(cam.fx > 0.0 && cam.fy > 0.0 && cam.depth_factor > 0.0);
        let again = Camera::parse(path, &cam.to_file_string()).expect("a written camera reads");
        assert_eq!(again, cam);
    }
});
