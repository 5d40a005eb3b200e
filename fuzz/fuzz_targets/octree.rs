//! The occupancy octree on caller-owned storage: a configuration and pool size, then a
//! sequence of operations decoded from the input (rays, scans of points and of depth images,
//! single-cell updates, expansion, pruning, max-likelihood, queries, collision checks, leaf
//! walks and the two serialisations read back into a second tree).
//!
//! Checked after the operations: the pool never reports more bytes used than it has, a cell
//! accepted by an update is known, pruning and max-likelihood change no cell's state, and a
//! tree read back from its stream has every sampled cell's state and writes the same stream.
#![no_main]

use libfuzzer_sys::fuzz_target;
use slam_core::config::OctreeConfig;
use slam_core::map::octree::{ByteSink, SliceSink};
use slam_core::map::{update_set_storage_bytes, Key, Occupancy, Octree, UpdateSet};
use slam_core::{DepthView, PinholeCamera, Pose};
use slam_fuzz::Bytes;

const RESOLUTIONS: [f32; 8] = [0.05, 0.1, 0.01, 0.5, 1.0, 0.001, 10.0, 0.25];
const RANGES: [f32; 4] = [8.0, 2.0, 20.0, 0.5];
/// Operations an input runs at most.
const MAX_OPS: usize = 64;
/// Whole-tree walks (ops 10 and 11) an input runs at most; later ones are queries (op 7).
const MAX_WALKS: usize = 2;

struct VecSink(Vec<u8>);

impl ByteSink for VecSink {
    fn put(&mut self, bytes: &[u8]) -> Result<(), slam_core::Error> {
        self.0.extend_from_slice(bytes);
        Ok(())
    }
}

fn config(b: &mut Bytes<'_>) -> OctreeConfig {
    let mut c = OctreeConfig::default();
    let tag = b.u8();
    c.resolution_m = if tag & 0x80 != 0 {
        b.f32_bits()
    } else {
        RESOLUTIONS[usize::from(tag) % RESOLUTIONS.len()]
    };
    c.max_range_m = if tag & 0x40 != 0 {
        b.f32_bits()
    } else {
        RANGES[usize::from(tag >> 3) % RANGES.len()]
    };
    if tag & 0x20 != 0 {
        // Probabilities on a 1/256 grid, valid or not.
        let p = |b: &mut Bytes<'_>| f32::from(b.u8()) / 256.0;
        c.prob_hit = p(b);
        c.prob_miss = p(b);
        c.clamp_min = p(b);
        c.clamp_max = p(b);
        c.occupancy_threshold = p(b);
    }
    c
}

fn key(b: &mut Bytes<'_>) -> Key {
    // Near the centre of the key space (where a small map's cells are) most of the time.
    let tag = b.u8();
    if tag & 3 == 3 {
        Key([b.u16(), b.u16(), b.u16()])
    } else {
        Key([0, 1, 2].map(|_| {
            32768u16
                .wrapping_add(u16::from(b.u8()) << 2)
                .wrapping_sub(512)
        }))
    }
}

/// The states of the sampled cells.
fn states(tree: &Octree<'_>, keys: &[Key]) -> Vec<Occupancy> {
    keys.iter().map(|&k| tree.state_of_key(k)).collect()
}

fn check_stats(tree: &Octree<'_>) {
    let s = tree.stats();
    assert!(s.pool_bytes_used <= s.pool_bytes_capacity, "{s:?}");
    assert!(s.leaves <= s.nodes, "{s:?}");
    assert_eq!(s.refused_updates, tree.refused_updates());
    assert_eq!(s.nodes == 0, tree.is_empty(), "{s:?}");
}

/// Writes the tree's stream, reads it into a fresh tree and checks what came back.
fn round_trip(tree: &Octree<'_>, keys: &[Key], storage: &mut [u8]) {
    let mut sink = VecSink(Vec::new());
    tree.write_stream(&mut sink)
        .expect("a Vec sink never fails");
    let nodes = tree.serialised_nodes();
    let mut other = Octree::new(storage, tree.config()).expect("the same config");
    match other.read_stream(&sink.0, nodes) {
        Ok(used) => {
            assert_eq!(used, sink.0.len());
            assert_eq!(states(&other, keys), states(tree, keys));
            let mut again = VecSink(Vec::new());
            other
                .write_stream(&mut again)
                .expect("a Vec sink never fails");
            assert_eq!(again.0, sink.0, "the stream changed in a round trip");
            assert_eq!(other.serialised_nodes(), nodes);
        }
        // The read tree has the written tree's nodes, so a pool as large holds them.
        Err(e) => panic!(
            "a written stream does not read: {e:?} ({} bytes)",
            sink.0.len()
        ),
    }
    // The compact form, into a sink as large as the fuzzer says.
    let mut buf = vec![0u8; sink.0.len() + 16];
    let mut s = SliceSink::new(&mut buf);
    if tree.write_compact(&mut s).is_ok() {
        let written = s.written().to_vec();
        match other.read_compact(&written) {
            Ok(used) => {
                assert_eq!(used, written.len());
                assert_eq!(states(&other, keys), states(tree, keys));
            }
            Err(e) => panic!("a written compact map does not read: {e:?}"),
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes::new(data);
    let cfg = config(&mut b);
    // Up to 4 KiB: some 80 blocks, so that walks stay short and the pool fills.
    let pool_bytes = 64 + usize::from(b.u16() & 0x0FFF);
    let mut storage = vec![0u8; pool_bytes];
    let Ok(mut tree) = Octree::new(&mut storage, &cfg) else {
        return;
    };
    let set_entries = 1usize << b.range(0, 10);
    let mut set_storage =
        vec![0u8; update_set_storage_bytes(set_entries) - usize::from(b.u8() & 1)];
    let mut set = UpdateSet::new(&mut set_storage).ok();
    let mut other_storage = vec![0u8; pool_bytes];
    let mut keys: Vec<Key> = Vec::new();

    // Walks of the whole tree (stats, leaves, round trips) cost the most: a few an input.
    let mut walks = 0;
    for _ in 0..MAX_OPS {
        if b.is_empty() {
            break;
        }
        let mut op = b.u8() % 14;
        if matches!(op, 10 | 11) {
            walks += 1;
            if walks > MAX_WALKS {
                op = 7;
            }
        }
        match op {
            0 => {
                let (o, e) = (b.point(), b.point());
                let _ = tree.insert_ray(o, e);
                if let Some(k) = tree.key(e) {
                    keys.push(k);
                }
            }
            1 => {
                let origin = b.point();
                let n = b.range(0, 16);
                let points: Vec<[f32; 3]> = (0..n).map(|_| b.point()).collect();
                if let Some(set) = set.as_mut() {
                    if let Ok(r) = tree.insert_points(origin, points.iter().copied(), set) {
                        assert_eq!(r.points as usize, n);
                        assert!(r.skipped as usize + r.cut as usize <= n);
                        assert_eq!(r.refused, 0);
                    }
                }
            }
            2 => {
                let (w, h) = (b.range(1, 8), b.range(1, 8));
                let raw: Vec<u16> = (0..w * h).map(|_| b.u16()).collect();
                let units = b.u16();
                let invalid = (b.u8() & 1 == 1).then_some(65535);
                let cam = PinholeCamera::new(
                    f32::from(b.u8()) + 1.0,
                    f32::from(b.u8()) + 1.0,
                    f32::from(b.u8() as i8),
                    f32::from(b.u8() as i8),
                );
                let xi = [0; 6].map(|_| f32::from(b.u8() as i8) / 32.0);
                let pose = Pose::exp(&xi);
                let step = b.range(0, 3);
                if let (Ok(depth), Some(set)) =
                    (DepthView::new(&raw, w, h, w, units, invalid), set.as_mut())
                {
                    let _ = tree.insert_depth(&depth, &cam, &pose, step, set);
                }
            }
            3 => {
                let k = key(&mut b);
                let delta = b.u16() as i16;
                if tree.update_key(k, delta) {
                    assert_ne!(tree.state_of_key(k), Occupancy::Unknown, "{k:?}");
                }
                keys.push(k);
            }
            4 => {
                let k = key(&mut b);
                let depth = b.range(0, 17) as u8;
                let before = states(&tree, &keys);
                if tree.expand(k, depth).is_ok() {
                    assert_eq!(states(&tree, &keys), before, "expand changed a state");
                }
            }
            5 => {
                let before = states(&tree, &keys);
                tree.prune();
                assert_eq!(states(&tree, &keys), before, "prune changed a state");
            }
            6 => {
                let before = states(&tree, &keys);
                tree.to_max_likelihood();
                assert_eq!(
                    states(&tree, &keys),
                    before,
                    "max-likelihood changed a state"
                );
            }
            7 => {
                let p = b.point();
                let s = tree.state(p);
                assert_eq!(tree.log_odds(p).is_some(), s != Occupancy::Unknown);
                if let Some(k) = tree.key(p) {
                    assert_eq!(tree.state_of_key(k), s);
                    keys.push(k);
                }
            }
            8 => {
                let (o, d) = (b.point(), b.point());
                let range = b.coord();
                let _ = tree.cast_ray(o, d, range, b.u8() & 1 == 1);
            }
            9 => {
                let (lo, hi) = (b.point(), b.point());
                let unknown = b.u8() & 1 == 1;
                let _ = tree.collides_box(lo, hi, unknown);
                let r = b.coord();
                let _ = tree.collides_sphere(lo, r, unknown);
            }
            10 => {
                check_stats(&tree);
                let depth = b.range(0, 16) as u8;
                for leaf in tree.leaves(depth) {
                    assert!(leaf.depth <= depth);
                    assert_eq!(leaf.key, leaf.key.at_depth(leaf.depth));
                }
            }
            11 => round_trip(&tree, &keys, &mut other_storage),
            12 => {
                let k = key(&mut b);
                let c = tree.centre(k, 16);
                assert_eq!(
                    tree.key(c),
                    Some(k),
                    "the centre of a cell is in another cell"
                );
            }
            _ => {
                if b.u8() & 1 == 1 {
                    tree.clear();
                    assert!(tree.is_empty());
                    keys.clear();
                }
            }
        }
        keys.truncate(64);
    }
    check_stats(&tree);
    round_trip(&tree, &keys, &mut other_storage);
});
