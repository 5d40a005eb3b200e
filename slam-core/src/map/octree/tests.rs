//! The octree against brute-force references: a map of every finest cell's log-odds
//! updated with the same rules and no tree, analytic rays, and exhaustive collision checks.

use std::collections::{HashMap, HashSet};

use super::dda::RayKeys;
use super::pool::{INNER_BLOCK_BYTES, LEAF_BLOCK_BYTES, NO_BLOCK, UNKNOWN};
use super::walk::Walk;
use super::*;
use crate::config::OctreeConfig;

struct Rng(u64);
impl Rng {
    fn unit(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }
}

/// The reference: each finest cell's log-odds, no tree.
#[derive(Default)]
struct Reference {
    cells: HashMap<Key, i16>,
}

impl Reference {
    fn update(&mut self, t: &Octree<'_>, k: Key, delta: i16) {
        let v = self.cells.entry(k).or_insert(0);
        *v = t.params.apply(*v, delta);
    }

    /// OctoMap's computeUpdate with std sets, then the updates.
    fn scan(&mut self, t: &Octree<'_>, origin: [f32; 3], points: &[[f32; 3]]) {
        let o = t.grid.fixed(origin).unwrap();
        let (mut free, mut occ) = (HashSet::new(), HashSet::new());
        for &p in points {
            let d: f32 = (0..3)
                .map(|i| (p[i] - origin[i]).powi(2))
                .sum::<f32>()
                .sqrt();
            let max = t.config.max_range_m;
            if d <= max {
                let keys: Vec<Key> = RayKeys::new(o, t.grid.fixed(p).unwrap()).collect();
                free.extend(keys[..keys.len() - 1].iter().copied());
                occ.insert(*keys.last().unwrap());
            } else {
                let s = max / d;
                let e = [0, 1, 2].map(|i| origin[i] + (p[i] - origin[i]) * s);
                let keys: Vec<Key> = RayKeys::new(o, t.grid.fixed(e).unwrap()).collect();
                free.extend(keys[..keys.len() - 1].iter().copied());
            }
        }
        for k in free.difference(&occ) {
            self.update(t, *k, t.params.miss);
        }
        for k in &occ {
            self.update(t, *k, t.params.hit);
        }
    }
}

/// Every known finest cell of the tree with its value, by expanding the leaves.
fn cells_of(t: &Octree<'_>) -> HashMap<Key, i16> {
    let mut out = HashMap::new();
    for l in t.leaves(16) {
        let n = l.cells_per_side();
        for dz in 0..n {
            for dy in 0..n {
                for dx in 0..n {
                    let k = Key([
                        l.key.0[0] + dx as u16,
                        l.key.0[1] + dy as u16,
                        l.key.0[2] + dz as u16,
                    ]);
                    out.insert(k, l.log_odds.to_bits());
                }
            }
        }
    }
    out
}

/// Structural invariants: inner values are the max of their known children, no node with
/// children is collapsible, no block leaks (reachable blocks == live blocks).
fn check_invariants(t: &Octree<'_>) {
    let mut w = Walk::new(16);
    let (mut inner, mut leaf) = (0u32, 0u32);
    while let Some(c) = w.next(t) {
        if c.value == UNKNOWN || c.children == NO_BLOCK {
            continue;
        }
        let kind = children_kind(c.depth);
        if kind == pool::Kind::Leaf {
            leaf += 1;
        } else {
            inner += 1;
        }
        let vals = t.pool.values(kind, c.children);
        let known: Vec<i16> = vals.iter().copied().filter(|&v| v != UNKNOWN).collect();
        assert!(!known.is_empty(), "a node with children has no known child");
        assert_eq!(
            c.value,
            *known.iter().max().unwrap(),
            "inner value is not the max"
        );
        let childless =
            kind == pool::Kind::Leaf || (0..8).all(|s| t.pool.child(c.children, s) == NO_BLOCK);
        let equal = known.len() == 8 && known.iter().all(|&v| v == known[0]);
        assert!(!(equal && childless), "a collapsible node was not pruned");
    }
    assert_eq!(t.pool.live_blocks(), (inner, leaf), "blocks leaked");
}

fn random_scan(rng: &mut Rng, n: usize) -> ([f32; 3], Vec<[f32; 3]>) {
    let origin = [
        rng.range(-0.3, 0.3),
        rng.range(-0.3, 0.3),
        rng.range(-0.2, 0.2),
    ];
    let mut pts: Vec<[f32; 3]> = (0..n)
        .map(|_| {
            // Points on two walls and a floor.
            match (rng.unit() * 3.0) as u32 {
                0 => [1.5, rng.range(-1.0, 1.0), rng.range(-0.5, 0.5)],
                1 => [rng.range(-1.0, 1.5), -1.2, rng.range(-0.5, 0.5)],
                _ => [rng.range(-1.0, 1.5), rng.range(-1.0, 1.0), -0.6],
            }
        })
        .collect();
    // Some beyond the range.
    for _ in 0..n / 20 {
        pts.push([9.0, rng.range(-4.0, 4.0), 0.0]);
    }
    (origin, pts)
}

fn tree(buf: &mut [u8], resolution: f32) -> Octree<'_> {
    let cfg = OctreeConfig {
        resolution_m: resolution,
        max_range_m: 3.0,
        ..OctreeConfig::default()
    };
    Octree::new(buf, &cfg).unwrap()
}

#[test]
fn scans_match_the_brute_force_voxel_map() {
    let mut buf = vec![0u8; 8 << 20];
    let mut t = tree(&mut buf, 0.1);
    let mut set_buf = vec![0u8; update_set_storage_bytes(1 << 14)];
    let mut set = UpdateSet::new(&mut set_buf).unwrap();
    let mut reference = Reference::default();
    let mut rng = Rng(7);
    for _ in 0..12 {
        let (o, pts) = random_scan(&mut rng, 600);
        let r = t.insert_points(o, pts.iter().copied(), &mut set).unwrap();
        assert_eq!(r.batches, 1);
        assert!(r.cut > 0 && r.occupied_updates > 0 && r.free_updates > r.occupied_updates);
        reference.scan(&t, o, &pts);
        check_invariants(&t);
    }
    let got = cells_of(&t);
    assert_eq!(got.len(), reference.cells.len());
    for (k, v) in &reference.cells {
        assert_eq!(got.get(k), Some(v), "cell {k:?}");
        assert_eq!(t.state_of_key(*k), t.params.state(*v));
    }
    // Pruning did its job: far fewer leaves than cells.
    let s = t.stats();
    assert!(
        s.leaves < got.len(),
        "{} leaves for {} cells",
        s.leaves,
        got.len()
    );
    assert!(t.leaves(16).filter(|l| l.depth < 16).count() > 10);
    // Cells next to the known ones are unknown.
    let k = Key([32768 + 40, 32768, 32768]);
    assert!(!reference.cells.contains_key(&k));
    assert_eq!(t.state_of_key(k), Occupancy::Unknown);
}

#[test]
fn discretized_scans_are_scans_of_the_distinct_cell_centres() {
    // Points clustered a few per cell: the discretized insertion must give exactly the map
    // the brute-force reference makes from one ray to the centre of each distinct end cell.
    let mut buf = vec![0u8; 8 << 20];
    let mut t = tree(&mut buf, 0.1);
    let mut set_buf = vec![0u8; update_set_storage_bytes(1 << 14)];
    let mut set = UpdateSet::new(&mut set_buf).unwrap();
    let mut ends_buf = vec![0u8; update_set_storage_bytes(1 << 12)];
    let mut ends = UpdateSet::new(&mut ends_buf).unwrap();
    let mut reference = Reference::default();
    let mut rng = Rng(11);
    for _ in 0..8 {
        let (o, seeds) = random_scan(&mut rng, 300);
        let mut pts = Vec::new();
        for p in seeds {
            for _ in 0..4 {
                pts.push(p.map(|c| c + rng.range(-0.02, 0.02)));
            }
        }
        let mut cells: Vec<Key> = pts.iter().filter_map(|&p| t.grid.key(p)).collect();
        cells.sort_by_key(|k| k.pack());
        cells.dedup();
        let centres: Vec<[f32; 3]> = cells
            .iter()
            .map(|&k| t.grid.centre(k, crate::config::OCTREE_DEPTH))
            .collect();
        let r = t
            .insert_points_discretized(o, pts.iter().copied(), &mut ends, &mut set)
            .unwrap();
        assert_eq!(r.points as usize, pts.len());
        assert_eq!(r.rays as usize, cells.len(), "one ray per distinct cell");
        assert!(cells.len() < pts.len() * 3 / 4, "{} cells", cells.len());
        reference.scan(&t, o, &centres);
        check_invariants(&t);
    }
    let got = cells_of(&t);
    assert_eq!(got.len(), reference.cells.len());
    for (k, v) in &reference.cells {
        assert_eq!(got.get(k), Some(v), "cell {k:?}");
    }
}

#[test]
fn a_small_end_set_casts_in_batches() {
    // With room for few end cells, the rays are cast batch by batch: the same cells end up
    // known (some updated twice), and the tree stays valid.
    let mut buf = vec![0u8; 4 << 20];
    let mut t = tree(&mut buf, 0.1);
    let mut set_buf = vec![0u8; update_set_storage_bytes(1 << 14)];
    let mut set = UpdateSet::new(&mut set_buf).unwrap();
    let mut ends_buf = vec![0u8; update_set_storage_bytes(16)];
    let mut ends = UpdateSet::new(&mut ends_buf).unwrap();
    let mut rng = Rng(5);
    let (o, pts) = random_scan(&mut rng, 200);
    let r = t
        .insert_points_discretized(o, pts.iter().copied(), &mut ends, &mut set)
        .unwrap();
    assert!(r.rays as usize >= pts.len() * 9 / 10, "{r:?}");
    let mut reference = Reference::default();
    let centres: Vec<[f32; 3]> = pts
        .iter()
        .filter_map(|&p| t.grid.key(p))
        .map(|k| t.grid.centre(k, crate::config::OCTREE_DEPTH))
        .collect();
    reference.scan(&t, o, &centres);
    let got = cells_of(&t);
    assert_eq!(
        got.keys().collect::<HashSet<_>>(),
        reference.cells.keys().collect::<HashSet<_>>()
    );
    check_invariants(&t);
}

#[test]
fn small_update_sets_flush_in_batches_and_stay_close() {
    // With a tiny set the scan is applied in batches: cells may be updated more than once,
    // but every cell the reference knows is known, and the structure stays valid.
    let mut buf = vec![0u8; 4 << 20];
    let mut t = tree(&mut buf, 0.1);
    let mut set_buf = vec![0u8; update_set_storage_bytes(64)];
    let mut set = UpdateSet::new(&mut set_buf).unwrap();
    let mut rng = Rng(3);
    let (o, pts) = random_scan(&mut rng, 300);
    let r = t.insert_points(o, pts.iter().copied(), &mut set).unwrap();
    assert!(r.batches > 10, "{r:?}");
    let mut reference = Reference::default();
    reference.scan(&t, o, &pts);
    let got = cells_of(&t);
    assert_eq!(got.len(), reference.cells.len());
    check_invariants(&t);
}

#[test]
fn a_full_pool_refuses_updates_and_keeps_a_valid_tree() {
    // Room for a few paths only.
    let mut buf = vec![0u8; 40 * INNER_BLOCK_BYTES + 24 * LEAF_BLOCK_BYTES];
    let mut t = tree(&mut buf, 0.05);
    let mut reference = Reference::default();
    let mut rng = Rng(11);
    let (mut accepted, mut refused) = (0, 0);
    for i in 0..400 {
        let k = Key([
            32768 + (rng.unit() * 24.0) as u16,
            32768 + (rng.unit() * 24.0) as u16,
            32768 + (rng.unit() * 4.0) as u16,
        ]);
        let delta = if i % 3 == 0 {
            t.params.miss
        } else {
            t.params.hit
        };
        if t.update_key(k, delta) {
            reference.update(&t, k, delta);
            accepted += 1;
        } else {
            refused += 1;
        }
        check_invariants(&t);
    }
    assert!(accepted > 40 && refused > 10, "{accepted} {refused}");
    assert_eq!(t.refused_updates(), refused);
    let got = cells_of(&t);
    assert_eq!(got, reference.cells);
    // A scan into the full pool reports the refusals as an error value.
    let mut set_buf = vec![0u8; update_set_storage_bytes(1 << 12)];
    let mut set = UpdateSet::new(&mut set_buf).unwrap();
    let (o, pts) = random_scan(&mut rng, 200);
    match t.insert_points(o, pts, &mut set) {
        Err(Error::MapFull { refused }) => assert!(refused > 0),
        other => panic!("expected MapFull, got {other:?}"),
    }
    check_invariants(&t);
    // Updates to cells already known still apply.
    let (k, _) = reference
        .cells
        .iter()
        .next()
        .map(|(k, v)| (*k, *v))
        .unwrap();
    assert!(t.update_key(k, t.params.hit));
}

#[test]
fn pruning_merges_equal_children_and_expansion_restores_them() {
    let mut buf = vec![0u8; 1 << 16];
    let mut t = tree(&mut buf, 0.05);
    // The 8 cells of one depth-15 node, all hit once.
    let base = Key([32768, 32768, 32768]);
    for c in 0..8 {
        assert!(t.update_key(base.child_base(15, c), t.params.hit));
    }
    // The whole path collapsed up to the first node with unknown siblings: the leaf block
    // is gone and the depth-15 node is a leaf.
    assert_eq!(t.pool.live_blocks().1, 0);
    assert_eq!(t.search(base), Some((t.params.hit, 15)));
    let before = t.stats();
    t.expand(base, 15).unwrap();
    assert_eq!(t.pool.live_blocks().1, 1);
    for c in 0..8 {
        assert_eq!(t.search(base.child_base(15, c)), Some((t.params.hit, 16)));
    }
    assert_eq!(t.stats().nodes, before.nodes + 8);
    t.prune();
    assert_eq!(t.stats(), before);
    // Updating one child of a pruned node expands it (OctoMap's updateNodeRecurs).
    assert!(t.update_key(base.child_base(15, 5), t.params.miss));
    assert_eq!(
        t.search(base.child_base(15, 5)),
        Some((t.params.hit + t.params.miss, 16))
    );
    assert_eq!(t.search(base.child_base(15, 4)), Some((t.params.hit, 16)));
    check_invariants(&t);
}

#[test]
fn ray_casts_match_an_analytic_wall() {
    let mut buf = vec![0u8; 4 << 20];
    let mut t = tree(&mut buf, 0.05);
    // A wall of occupied cells at x in [1.0, 1.05), free space in front of it.
    let wall_x = t.key([1.01, 0.0, 0.0]).unwrap().0[0];
    for iy in -20i32..20 {
        for iz in -20i32..20 {
            let y = iy as f32 * 0.05 + 0.025;
            let z = iz as f32 * 0.05 + 0.025;
            t.insert_ray([0.025, 0.025, 0.025], [1.025, y, z]).unwrap();
        }
    }
    let mut rng = Rng(5);
    for _ in 0..300 {
        let d = [1.0, rng.range(-0.5, 0.5), rng.range(-0.5, 0.5)];
        let o = [0.025, 0.025, 0.025];
        // Analytic: the ray meets the plane x = 1.0 at t = (1.0 - 0.025) / d.x.
        let tp = (1.0 - o[0]) / d[0];
        let hit = [0, 1, 2].map(|i| o[i] + d[i] * tp);
        let inside = hit[1].abs() < 0.9 && hit[2].abs() < 0.9;
        match t.cast_ray(o, d, 3.0, false) {
            RayCast::Occupied { key, distance_m } => {
                assert!(inside, "hit outside the wall at {hit:?}");
                assert_eq!(key.0[0], wall_x);
                assert_eq!(t.key(hit).unwrap().0[1..], key.0[1..], "{hit:?}");
                let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                assert!(
                    (distance_m - tp * n).abs() < 0.06,
                    "{distance_m} vs {}",
                    tp * n
                );
            }
            other => assert!(
                !inside || hit[1].abs() > 0.85 || hit[2].abs() > 0.85,
                "{other:?} at {hit:?}"
            ),
        }
    }
    // Backwards: the cast leaves the known region at once.
    assert!(matches!(
        t.cast_ray([0.025; 3], [-1.0, 0.0, 0.0], 3.0, false),
        RayCast::Unknown { .. }
    ));
    assert_eq!(
        t.cast_ray([0.025; 3], [-1.0, 0.0, 0.0], 3.0, true),
        RayCast::Clear
    );
    assert_eq!(t.cast_ray([0.025; 3], [0.0; 3], 3.0, true), RayCast::Clear);
    // Point queries on the same map.
    assert_eq!(t.state([1.02, 0.1, 0.1]), Occupancy::Occupied);
    assert_eq!(t.state([0.5, 0.1, 0.1]), Occupancy::Free);
    assert_eq!(t.state([-0.5, 0.1, 0.1]), Occupancy::Unknown);
    assert_eq!(t.state([1e9, 0.0, 0.0]), Occupancy::Unknown);
}

#[test]
fn collision_checks_match_exhaustive_search() {
    let mut buf = vec![0u8; 8 << 20];
    let mut t = tree(&mut buf, 0.1);
    let mut set_buf = vec![0u8; update_set_storage_bytes(1 << 14)];
    let mut set = UpdateSet::new(&mut set_buf).unwrap();
    let mut rng = Rng(21);
    for _ in 0..4 {
        let (o, pts) = random_scan(&mut rng, 400);
        t.insert_points(o, pts, &mut set).unwrap();
    }
    let cells = cells_of(&t);
    let res = 0.1f32;
    let cube = |k: &Key| {
        let lo = [0, 1, 2].map(|i| (f32::from(k.0[i]) - 32768.0) * res);
        (lo, lo.map(|v| v + res))
    };
    for i in 0..300 {
        let c = [
            rng.range(-1.5, 2.0),
            rng.range(-1.5, 1.5),
            rng.range(-1.0, 1.0),
        ];
        let r = rng.range(0.0, 0.4);
        let unknown = i % 2 == 0;
        // Exhaustive: every finest cell whose cube meets the sphere.
        let lo = t.key([c[0] - r, c[1] - r, c[2] - r]).unwrap();
        let hi = t.key([c[0] + r, c[1] + r, c[2] + r]).unwrap();
        let mut expect_sphere = false;
        let mut expect_box = false;
        for x in lo.0[0]..=hi.0[0] {
            for y in lo.0[1]..=hi.0[1] {
                for z in lo.0[2]..=hi.0[2] {
                    let k = Key([x, y, z]);
                    let (a, b) = cube(&k);
                    let d2: f32 = (0..3)
                        .map(|j| (c[j].clamp(a[j], b[j]) - c[j]).powi(2))
                        .sum();
                    let bad = match cells.get(&k) {
                        Some(&v) => v >= t.params.threshold,
                        None => unknown,
                    };
                    expect_box |= bad;
                    expect_sphere |= bad && d2 <= r * r;
                }
            }
        }
        assert_eq!(
            t.collides_sphere(c, r, unknown),
            expect_sphere,
            "sphere {c:?} {r}"
        );
        let bmin = [c[0] - r, c[1] - r, c[2] - r];
        let bmax = [c[0] + r, c[1] + r, c[2] + r];
        assert_eq!(
            t.collides_box(bmin, bmax, unknown),
            expect_box,
            "box {c:?} {r}"
        );
    }
}

#[test]
fn leaves_at_a_depth_cover_the_known_cells_once() {
    let mut buf = vec![0u8; 8 << 20];
    let mut t = tree(&mut buf, 0.1);
    let mut set_buf = vec![0u8; update_set_storage_bytes(1 << 14)];
    let mut set = UpdateSet::new(&mut set_buf).unwrap();
    let mut rng = Rng(8);
    for _ in 0..3 {
        let (o, pts) = random_scan(&mut rng, 400);
        t.insert_points(o, pts, &mut set).unwrap();
    }
    let cells = cells_of(&t);
    for depth in [16u8, 14, 12, 9] {
        let mut covered = 0usize;
        let mut seen = HashSet::new();
        for l in t.leaves(depth) {
            assert!(l.depth <= depth);
            assert!(seen.insert((l.key, l.depth)));
            // The leaf's value is the max of the known cells it covers.
            let n = u32::from(l.cells_per_side() as u16).max(l.cells_per_side());
            let mut max = i16::MIN;
            let mut count = 0;
            for (k, v) in &cells {
                if (0..3).all(|i| {
                    let d = u32::from(k.0[i]).wrapping_sub(u32::from(l.key.0[i]));
                    d < n
                }) {
                    max = max.max(*v);
                    count += 1;
                }
            }
            assert!(count > 0);
            assert_eq!(l.log_odds.to_bits(), max, "leaf {l:?}");
            covered += count;
        }
        assert_eq!(covered, cells.len(), "depth {depth}");
    }
}

#[test]
fn serialisation_round_trips_the_max_likelihood_map() {
    let mut buf = vec![0u8; 8 << 20];
    let mut t = tree(&mut buf, 0.1);
    let mut set_buf = vec![0u8; update_set_storage_bytes(1 << 14)];
    let mut set = UpdateSet::new(&mut set_buf).unwrap();
    let mut rng = Rng(9);
    for _ in 0..3 {
        let (o, pts) = random_scan(&mut rng, 400);
        t.insert_points(o, pts, &mut set).unwrap();
    }
    let cells = cells_of(&t);
    let mut out = vec![0u8; 1 << 20];
    let mut sink = SliceSink::new(&mut out);
    t.write_compact(&mut sink).unwrap();
    let bytes = sink.written().to_vec();
    // 2 bytes per node with children, after the header.
    let with_children = t.stats().nodes - t.stats().leaves;
    assert_eq!(
        bytes.len(),
        serial::COMPACT_HEADER_BYTES + 2 * with_children
    );
    let mut buf2 = vec![0u8; 8 << 20];
    let mut u = tree(&mut buf2, 0.1);
    assert_eq!(u.read_compact(&bytes).unwrap(), bytes.len());
    assert_eq!(u.stats().nodes, t.stats().nodes);
    let (_, _, _, lo, hi) = t.log_odds_parameters();
    let back = cells_of(&u);
    assert_eq!(back.len(), cells.len());
    for (k, v) in &cells {
        let ml = if *v >= t.params.threshold { hi } else { lo };
        assert_eq!(back.get(k), Some(&ml));
    }
    check_invariants_after_read(&u);
    // Max-likelihood then prune gives the same states in fewer nodes.
    t.to_max_likelihood();
    check_invariants(&t);
    assert_eq!(cells_of(&t), back);
    assert!(t.stats().nodes < u.stats().nodes);
    // Damaged data leaves an empty tree and an error.
    assert!(u.read_compact(&bytes[..bytes.len() - 1]).is_err());
    assert!(u.is_empty());
    let mut bad = bytes.clone();
    bad[12] ^= 1;
    assert!(matches!(u.read_compact(&bad), Err(Error::BadMapData(_))));
    bad = bytes.clone();
    bad[0] = b'X';
    assert!(u.read_compact(&bad).is_err());
    // Too small a pool: MapFull, and the tree is empty and usable.
    let mut small = vec![0u8; 64 * INNER_BLOCK_BYTES];
    let mut s = tree(&mut small, 0.1);
    assert!(matches!(s.read_compact(&bytes), Err(Error::MapFull { .. })));
    assert!(s.is_empty());
    assert!(s.update_key(Key([32768; 3]), 100));
    // An empty tree writes only the header.
    s.clear();
    let mut out = vec![0u8; 64];
    let mut sink = SliceSink::new(&mut out);
    s.write_compact(&mut sink).unwrap();
    assert_eq!(sink.written().len(), serial::COMPACT_HEADER_BYTES);
}

/// A tree read from a file may hold collapsible nodes (the writer's choice); everything
/// else of [`check_invariants`] holds.
fn check_invariants_after_read(t: &Octree<'_>) {
    let mut w = Walk::new(16);
    while let Some(c) = w.next(t) {
        if c.value == UNKNOWN || c.children == NO_BLOCK {
            continue;
        }
        let vals = t.pool.values(children_kind(c.depth), c.children);
        let max = vals
            .iter()
            .copied()
            .filter(|&v| v != UNKNOWN)
            .max()
            .unwrap();
        assert_eq!(c.value, max);
    }
}

#[test]
fn update_sets_size_as_documented() {
    for n in [16usize, 100, 1 << 12, 1 << 17] {
        let mut buf = vec![0u8; update_set_storage_bytes(n)];
        let s = UpdateSet::new(&mut buf).unwrap();
        assert_eq!(s.limit(), n.next_power_of_two() / 4 * 3, "{n}");
        assert!(s.is_empty());
    }
    let mut small = vec![0u8; update_set_storage_bytes(16) - 1];
    assert!(matches!(
        UpdateSet::new(&mut small),
        Err(Error::BufferTooSmall { .. })
    ));
}
