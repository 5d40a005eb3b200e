//! `memory-layout.md` must state the sizes the code actually uses: this test recomputes every
//! buffer of the table at 320x240 and 640x480 from the size functions and types, and fails
//! when a documented figure is stale.

use std::mem::size_of;

use slam_core::config::{PyramidConfig, MAX_CANDIDATES};
use slam_core::conformance::smoke::SMOKE_CANDIDATES;
use slam_core::features::extractor::extractor_scratch_bytes;
use slam_core::features::grid::Candidate;
use slam_core::features::{Extractor, Keypoint, KeypointBuffer};
use slam_core::image::pyramid_storage_bytes;

/// (row name in the table, bytes at 320x240, bytes at 640x480)
fn rows() -> Vec<(&'static str, usize, usize)> {
    let p = PyramidConfig::default();
    vec![
        (
            "pyramid storage",
            pyramid_storage_bytes(320, 240, p.levels, p.scale),
            pyramid_storage_bytes(640, 480, p.levels, p.scale),
        ),
        (
            "FAST scratch",
            extractor_scratch_bytes(320),
            extractor_scratch_bytes(640),
        ),
        (
            "extractor (candidate buffer)",
            size_of::<Extractor<SMOKE_CANDIDATES>>(),
            size_of::<Extractor<MAX_CANDIDATES>>(),
        ),
        (
            "keypoint buffer",
            size_of::<KeypointBuffer<500>>(),
            size_of::<KeypointBuffer<500>>(),
        ),
    ]
}

fn fmt(n: usize) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// The path of memory-layout.md and its text.
fn layout_doc() -> (&'static str, String) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../memory-layout.md");
    let doc = std::fs::read_to_string(path).expect("memory-layout.md at the top level");
    (path, doc)
}

/// Asserts that the table row named `name` states both byte counts.
fn assert_row(path: &str, doc: &str, name: &str, a: usize, b: usize) {
    println!("{name}: {} / {}", fmt(a), fmt(b));
    let line = doc
        .lines()
        .find(|l| l.starts_with(&format!("| {name} |")))
        .unwrap_or_else(|| panic!("{path}: no table row starting with `| {name} |`"));
    for v in [a, b] {
        assert!(
            line.contains(&format!("| {} |", fmt(v))),
            "{path}: row `{name}` should state {} bytes: {line}",
            fmt(v)
        );
    }
}

#[test]
fn memory_layout_md_matches_the_code() {
    let (path, doc) = layout_doc();
    assert_eq!(
        size_of::<Keypoint>(),
        12,
        "Keypoint size changed: update memory-layout.md"
    );
    assert_eq!(
        size_of::<Candidate>(),
        16,
        "Candidate size changed: update memory-layout.md"
    );
    let mut total = (0, 0);
    for (name, a, b) in rows() {
        assert_row(path, &doc, name, a, b);
        total = (total.0 + a, total.1 + b);
    }
    let line = doc
        .lines()
        .find(|l| l.starts_with("| **total** |"))
        .unwrap_or_else(|| panic!("{path}: no `| **total** |` row"));
    for v in [total.0, total.1] {
        assert!(
            line.contains(&format!("**{}**", fmt(v))),
            "{path}: total should be {}: {line}",
            fmt(v)
        );
    }
    println!("total: {} / {}", fmt(total.0), fmt(total.1));
}

/// The tracker's resources (keyframes, working buffers, extractor), its pixel storage and the
/// tracker itself.
#[test]
fn memory_layout_md_states_the_tracker_sizes() {
    use slam_core::image::{Copied, InPlace};
    use slam_core::tracking::{tracker_pixel_bytes, MapPoint, Tracker, TrackerResources};
    assert_eq!(
        size_of::<MapPoint>(),
        56,
        "MapPoint size changed: update memory-layout.md"
    );
    let (path, doc) = layout_doc();
    let p = PyramidConfig::default();
    let rows = [
        (
            "tracker pixel storage",
            tracker_pixel_bytes::<Copied>(320, 240, &p),
            tracker_pixel_bytes::<Copied>(640, 480, &p),
        ),
        (
            "tracker pixel storage, frames in place",
            tracker_pixel_bytes::<InPlace>(320, 240, &p),
            tracker_pixel_bytes::<InPlace>(640, 480, &p),
        ),
        (
            "tracker resources",
            size_of::<TrackerResources<200, 2, 1024, [u8; 0]>>(),
            size_of::<TrackerResources<500, 4, 4096, [u8; 0]>>(),
        ),
        (
            "tracker",
            size_of::<Tracker<'static, 200, 2, 1024, InPlace>>(),
            size_of::<Tracker<'static, 500, 4, 4096>>(),
        ),
    ];
    for (name, a, b) in rows {
        println!("{name}: {a} / {b}");
        assert_row(path, &doc, name, a, b);
    }
}

/// The occupancy octree's blocks, state and scan set (the "occupancy octree" section).
#[test]
fn memory_layout_md_states_the_octree_sizes() {
    use slam_core::map::octree::pool::{INNER_BLOCK_BYTES, LEAF_BLOCK_BYTES};
    use slam_core::map::{octree_storage_bytes, update_set_storage_bytes, Octree};
    let (path, doc) = layout_doc();
    assert_eq!(octree_storage_bytes(1, 0), INNER_BLOCK_BYTES);
    assert_eq!(octree_storage_bytes(0, 1), LEAF_BLOCK_BYTES);
    let rows = [
        ("octree inner block", INNER_BLOCK_BYTES),
        ("octree leaf block", LEAF_BLOCK_BYTES),
        ("octree state", size_of::<Octree<'static>>()),
        ("scan update set", update_set_storage_bytes(1 << 19)),
    ];
    for (name, v) in rows {
        assert_row(path, &doc, name, v, v);
    }
}

/// The object tracker's pixel storage, resources, re-detector and the tracker itself at 320x240
/// (the "object tracker" section): one object of 50 corners, as `slam_core::object::embedded`.
#[test]
fn memory_layout_md_states_the_object_tracker_sizes() {
    use slam_core::features::grid::CandidateBuffer;
    use slam_core::object::corners::CornerScratch;
    use slam_core::object::embedded::{
        EmbeddedObjectRedetector, EmbeddedObjectResources, EmbeddedObjectTracker,
        OBJECT_EMBEDDED_CORNERS as N, OBJECT_EMBEDDED_PIXEL_BYTES,
    };
    use slam_core::object::tracker::{ObjectSlot, OBJECT_CANDIDATES};
    use slam_core::object::{object_pixel_bytes, object_pixel_bytes_in_place};
    let (path, doc) = layout_doc();
    let p = PyramidConfig::default();
    assert_eq!(
        object_pixel_bytes_in_place(320, 240, &p),
        OBJECT_EMBEDDED_PIXEL_BYTES
    );
    let all = size_of::<EmbeddedObjectResources>();
    let rows = [
        ("object pixel storage", object_pixel_bytes(320, 240, &p)),
        (
            "object pixel storage, frames in place",
            OBJECT_EMBEDDED_PIXEL_BYTES,
        ),
        ("object resources", all),
        (
            "object resources without the pixels",
            all - OBJECT_EMBEDDED_PIXEL_BYTES,
        ),
        ("object slot", size_of::<ObjectSlot<N>>()),
        (
            "object scratch",
            all - OBJECT_EMBEDDED_PIXEL_BYTES
                - size_of::<ObjectSlot<N>>()
                - size_of::<CandidateBuffer<OBJECT_CANDIDATES>>()
                - size_of::<CornerScratch>(),
        ),
        (
            "object candidates",
            size_of::<CandidateBuffer<OBJECT_CANDIDATES>>(),
        ),
        ("object corner scratch", size_of::<CornerScratch>()),
        ("object re-detector", size_of::<EmbeddedObjectRedetector>()),
        (
            "object tracker",
            size_of::<EmbeddedObjectTracker<'static>>(),
        ),
    ];
    for (name, v) in rows {
        assert_row(path, &doc, name, v, v);
    }
}

/// The firmware-sized back end of `slam_core::backend::embedded` (the "back end on the
/// firmware" section): the map's records and slices, the scratch, the resources, and the back
/// end itself, on a 64-bit host; the Cortex-M7 column is the `backend-m7` firmware's `buffers`
/// line.
#[test]
fn memory_layout_md_states_the_firmware_backend_sizes() {
    use slam_core::backend::embedded::{
        EmbeddedBackend, EmbeddedBackendResources, EmbeddedBackendScratch, EMBEDDED_BA_LANDMARKS,
        EMBEDDED_BA_OBSERVATIONS, EMBEDDED_BA_POSES, EMBEDDED_MAP_BYTES, EMBEDDED_MAP_KEYFRAMES,
        EMBEDDED_MAP_LANDMARKS, EMBEDDED_MAP_OBSERVATIONS,
    };
    use slam_core::map::keyframe_map::{KeyframeRecord, Landmark, MapObservation};
    use slam_core::optim::bundle::LocalBundle;
    assert_eq!(
        (
            size_of::<KeyframeRecord>(),
            size_of::<Landmark>(),
            size_of::<MapObservation>()
        ),
        (72, 84, 20),
        "a map record's size changed: update memory-layout.md"
    );
    let (path, doc) = layout_doc();
    let bundle = size_of::<
        LocalBundle<EMBEDDED_BA_POSES, EMBEDDED_BA_LANDMARKS, EMBEDDED_BA_OBSERVATIONS>,
    >();
    let rows = [
        (
            "firmware keyframe ring",
            EMBEDDED_MAP_KEYFRAMES * size_of::<KeyframeRecord>(),
        ),
        (
            "firmware landmark slots",
            EMBEDDED_MAP_LANDMARKS * size_of::<Landmark>(),
        ),
        (
            "firmware observation ring",
            EMBEDDED_MAP_OBSERVATIONS * size_of::<MapObservation>(),
        ),
        ("firmware map", EMBEDDED_MAP_BYTES),
        ("firmware bundle adjustment", bundle),
        (
            "firmware association and window scratch",
            size_of::<EmbeddedBackendScratch>() - bundle,
        ),
        (
            "firmware back-end scratch",
            size_of::<EmbeddedBackendScratch>(),
        ),
        (
            "firmware back-end resources",
            size_of::<EmbeddedBackendResources>(),
        ),
        ("firmware back end", size_of::<EmbeddedBackend<'static>>()),
    ];
    for (name, v) in rows {
        assert_row(path, &doc, name, v, v);
    }
}
