//! The `.bt` reader: the header, then the node stream into a tree of a small caller-owned
//! pool. A file that reads is written and read back to the same bytes.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use platform::export::octomap_bt::{bt_bytes, parse_bt};
use slam_core::config::OctreeConfig;

/// 64 KiB: room for a few thousand nodes, and a full pool is reached too.
const POOL_BYTES: usize = 1 << 16;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("map.bt");
    let Ok(file) = parse_bt(path, data) else {
        return;
    };
    assert!(file.resolution > 0.0 && file.resolution.is_finite());
    let mut storage = vec![0u8; POOL_BYTES];
    let config = OctreeConfig::default();
    let Ok(tree) = file.into_tree(path, &mut storage, &config) else {
        return;
    };
    assert_eq!(tree.serialised_nodes(), file.nodes);
    let written = bt_bytes(&tree);
    let again = parse_bt(path, &written).expect("a written .bt parses");
    assert_eq!(again.nodes, file.nodes);
    assert_eq!(
        again.data, file.data,
        "the node stream changed in a round trip"
    );
    let mut storage2 = vec![0u8; POOL_BYTES];
    let tree2 = again
        .into_tree(path, &mut storage2, &config)
        .expect("a written .bt reads");
    assert_eq!(tree2.stats().nodes, tree.stats().nodes);
});
