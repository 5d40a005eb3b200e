//! Rays and whole scans.
//!
//! A ray from the sensor origin to a measured point marks every cell it passes through free
//! and the point's cell occupied. A ray longer than `max_range_m` is cut there and only
//! clears space (OctoMap's `computeUpdate`: the cut end's own cell is not marked).
//!
//! A scan is first gathered into an [`UpdateSet`], a hash set of keys in caller storage that
//! remembers for each cell whether a ray ended in it: every cell of the scan is updated once,
//! and a cell that is the end of some ray is updated as occupied even when other rays pass
//! through it (OctoMap's "prefer occupied cells over free ones"). Free cells are applied
//! first, then occupied ones. When the set is 3/4 full it is applied and emptied, and
//! gathering goes on, so a small set bounds memory at the price of updating a cell again
//! in the next batch; [`ScanReport::batches`] says how often that happened.

use super::key::Fixed3;
use super::{dda::RayKeys, Key, Octree};
use crate::config::OCTREE_DEPTH;
use crate::geometry::camera::PinholeCamera;
use crate::geometry::se3::Pose;
use crate::image::DepthView;
use crate::Error;

/// Bytes of caller storage for an [`UpdateSet`] of `entries` cells (rounded up to a power of
/// two; 8 bytes an entry) and its filter (an eighth of that, 256 to 16,384 entries of 8
/// bytes). A 640x480 depth image of a room touches over 100,000 cells at 5 cm; `slam map`'s
/// `2^19` entries hold it in one batch.
pub const fn update_set_storage_bytes(entries: usize) -> usize {
    let t = entries.next_power_of_two();
    let t = if t < MIN_ENTRIES { MIN_ENTRIES } else { t };
    (t + filter_entries(t)) * 8
}

/// Entries of the recent-cell filter in front of a table of `table` entries: rays of
/// neighbouring pixels pass through nearly the same cells, and a cell found in the filter
/// with the same flag needs no look-up in the big table. An eighth of the table, at least
/// 256 and at most 16,384 (128 KiB, within a desktop L2).
const fn filter_entries(table: usize) -> usize {
    let f = table / 8;
    if f < 256 {
        256
    } else if f > 16_384 {
        16_384
    } else {
        f
    }
}

const FREE: u64 = 1 << 48;
const OCCUPIED: u64 = 1 << 49;
const KEY_MASK: u64 = (1 << 48) - 1;
/// Fewest entries of a set.
const MIN_ENTRIES: usize = 16;

/// The cells of a scan and whether a ray ended in each: open addressing with linear probing
/// over caller storage, 8 bytes an entry (48-bit key, 2 flag bits), behind a direct-mapped
/// filter of the cells seen last (the start of the storage).
#[derive(Debug)]
pub struct UpdateSet<'s> {
    filter: &'s mut [u8],
    filter_bits: u32,
    table: &'s mut [u8],
    /// Entries, a power of two.
    entries: usize,
    len: usize,
}

impl<'s> UpdateSet<'s> {
    /// A set over `storage`: the largest power-of-two table that fits with its filter
    /// ([`update_set_storage_bytes`]; at least 16 entries, so 2,176 bytes in all).
    pub fn new(storage: &'s mut [u8]) -> Result<Self, Error> {
        let needed = update_set_storage_bytes(MIN_ENTRIES);
        if storage.len() < needed {
            return Err(Error::BufferTooSmall {
                needed,
                given: storage.len(),
            });
        }
        // The largest power-of-two table whose filter fits too.
        let mut entries = MIN_ENTRIES;
        while update_set_storage_bytes(entries * 2) <= storage.len() {
            entries *= 2;
        }
        let (filter, storage) = storage.split_at_mut(filter_entries(entries) * 8);
        let mut s = Self {
            filter_bits: filter_entries(entries).trailing_zeros(),
            filter,
            table: storage,
            entries,
            len: 0,
        };
        s.clear();
        Ok(s)
    }

    /// Entries the set holds before it is applied (3/4 of its slots).
    pub fn limit(&self) -> usize {
        self.entries / 4 * 3
    }

    /// Cells in the set.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the set holds no cell.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Empties the set.
    pub fn clear(&mut self) {
        if let Some(t) = self.table.get_mut(..self.entries * 8) {
            t.fill(0);
        }
        self.filter.fill(0);
        self.len = 0;
    }

    #[inline]
    fn get(&self, i: usize) -> u64 {
        match self.table.get(i * 8..i * 8 + 8) {
            Some(b) => u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
            None => 0,
        }
    }

    #[inline]
    fn put(&mut self, i: usize, v: u64) {
        if let Some(b) = self.table.get_mut(i * 8..i * 8 + 8) {
            b.copy_from_slice(&v.to_le_bytes());
        }
    }

    /// Adds `key` with `flag`; false when the set is at its limit and the key is new.
    #[inline]
    fn insert(&mut self, key: Key, flag: u64) -> bool {
        let k = key.pack();
        let h = k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        // The filter holds entries already in the table with at least those flags.
        let f = (h >> (64 - self.filter_bits)) as usize * 8;
        let seen = match self.filter.get(f..f + 8) {
            Some(b) => u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
            None => 0,
        };
        if seen & KEY_MASK == k && seen & flag != 0 {
            return true;
        }
        let Some(entry) = self.insert_table(k, h, flag) else {
            return false;
        };
        if let Some(b) = self.filter.get_mut(f..f + 8) {
            b.copy_from_slice(&entry.to_le_bytes());
        }
        true
    }

    /// Adds `k` (hash `h`) with `flag` to the table; its entry, or `None` when the set is at
    /// its limit and the key is new.
    #[inline]
    fn insert_table(&mut self, k: u64, h: u64, flag: u64) -> Option<u64> {
        let mask = self.entries - 1;
        // Fibonacci hashing of the packed key; the top bits pick the slot.
        let shift = 64 - self.entries.trailing_zeros();
        let mut i = (h >> shift) as usize & mask;
        loop {
            let e = self.get(i);
            if e == 0 {
                if self.len >= self.limit() {
                    return None;
                }
                self.put(i, k | flag);
                self.len += 1;
                return Some(k | flag);
            }
            if e & KEY_MASK == k {
                if e & flag == 0 {
                    self.put(i, e | flag);
                }
                return Some(e | flag);
            }
            i = (i + 1) & mask;
        }
    }
}

/// What a scan did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ScanReport {
    /// Points offered.
    pub points: u32,
    /// Rays cast: one per point not skipped, or, discretized, one per distinct end cell.
    pub rays: u32,
    /// Points skipped: not finite or outside the tree.
    pub skipped: u32,
    /// Rays cut at the maximum range (their points are not marked occupied).
    pub cut: u32,
    /// Cells updated as free.
    pub free_updates: u32,
    /// Cells updated as occupied.
    pub occupied_updates: u32,
    /// Cell updates refused because the pool was full.
    pub refused: u32,
    /// Times the update set was applied (1 when the scan fitted in it).
    pub batches: u32,
}

impl Octree<'_> {
    /// Marks the cells from `origin` to `end` free and `end`'s cell occupied, each once,
    /// without de-duplication against other rays (OctoMap's `insertRay`). A ray longer than
    /// the maximum range is cut and only clears. Returns the updates refused.
    pub fn insert_ray(&mut self, origin: [f32; 3], end: [f32; 3]) -> Result<(), Error> {
        let o = self
            .grid
            .fixed(origin)
            .ok_or(Error::BadParameter("ray origin outside the map"))?;
        let Some((e, hit)) = self.ray_end(origin, o, end) else {
            return Ok(());
        };
        let (hit_d, miss_d) = (self.params.hit, self.params.miss);
        let mut refused = 0u32;
        let mut keys = RayKeys::new(o, e);
        while let Some(k) = keys.next() {
            if keys.len() == 0 {
                if hit && !self.update_key(k, hit_d) {
                    refused += 1;
                }
                break;
            }
            if !self.update_key(k, miss_d) {
                refused += 1;
            }
        }
        if refused > 0 {
            return Err(Error::MapFull { refused });
        }
        Ok(())
    }

    /// The fixed end of a ray and whether it is a hit (not cut); `None` when the point is
    /// outside the tree or not finite.
    fn ray_end(&self, origin: [f32; 3], o: Fixed3, end: [f32; 3]) -> Option<(Fixed3, bool)> {
        let e = self.grid.fixed(end)?;
        let d = [0, 1, 2].map(|i| end[i] - origin[i]);
        let len2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let max = self.config.max_range_m;
        if len2 <= max * max {
            return Some((e, true));
        }
        let s = max / nalgebra::ComplexField::sqrt(len2);
        let cut = [0, 1, 2].map(|i| origin[i] + d[i] * s);
        // The cut end is inside the tree when the origin is (the range is far below its
        // size), but check anyway.
        let c = self.grid.fixed(cut).unwrap_or(o);
        Some((c, false))
    }

    /// Inserts a scan: rays from `origin` to each of `points` (world frame, metres),
    /// gathered in `set` and applied with endpoint de-duplication (module docs).
    ///
    /// Returns [`Error::MapFull`] with the number of refused cell updates when the pool
    /// filled (everything that fitted is applied and the tree is valid), or
    /// [`Error::BadParameter`] when the origin is outside the tree.
    pub fn insert_points(
        &mut self,
        origin: [f32; 3],
        points: impl IntoIterator<Item = [f32; 3]>,
        set: &mut UpdateSet<'_>,
    ) -> Result<ScanReport, Error> {
        let o = self.scan_origin(origin)?;
        let mut report = ScanReport::default();
        set.clear();
        for p in points {
            report.points += 1;
            if !self.cast(origin, o, p, set, &mut report) {
                report.skipped += 1;
            }
        }
        self.finish(set, report)
    }

    /// Inserts a scan as [`Octree::insert_points`] does, after reducing the points to the
    /// distinct cells they fall in: one ray per cell, to the cell's centre (OctoMap's
    /// `insertPointCloud` with `discretize = true`). A dense depth image puts many points in
    /// each far cell, so this casts far fewer rays; the map differs only where the rays to
    /// a cell's centre and to its points pass through different cells. `ends` gathers the
    /// distinct end cells (when full, the rays to those gathered so far are cast and it is
    /// emptied); `set` is the update set of [`Octree::insert_points`].
    ///
    /// Errors as [`Octree::insert_points`].
    pub fn insert_points_discretized(
        &mut self,
        origin: [f32; 3],
        points: impl IntoIterator<Item = [f32; 3]>,
        ends: &mut UpdateSet<'_>,
        set: &mut UpdateSet<'_>,
    ) -> Result<ScanReport, Error> {
        let o = self.scan_origin(origin)?;
        let mut report = ScanReport::default();
        set.clear();
        ends.clear();
        for p in points {
            report.points += 1;
            let Some(k) = self.grid.key(p) else {
                report.skipped += 1;
                continue;
            };
            if !ends.insert(k, OCCUPIED) {
                self.cast_to_cells(origin, o, ends, set, &mut report);
                ends.insert(k, OCCUPIED);
            }
        }
        self.cast_to_cells(origin, o, ends, set, &mut report);
        self.finish(set, report)
    }

    /// Casts a ray from `origin` (`o` in fixed point) to the centre of every cell of `ends`
    /// into `set`, then empties `ends`.
    fn cast_to_cells(
        &mut self,
        origin: [f32; 3],
        o: Fixed3,
        ends: &mut UpdateSet<'_>,
        set: &mut UpdateSet<'_>,
        report: &mut ScanReport,
    ) {
        for i in 0..ends.entries {
            let e = ends.get(i);
            if e == 0 {
                continue;
            }
            let centre = self.grid.centre(Key::unpack(e & KEY_MASK), OCTREE_DEPTH);
            // A cell's centre is inside the tree when the cell is, so this always casts.
            self.cast(origin, o, centre, set, report);
        }
        ends.clear();
    }

    /// Gathers the ray from `origin` (`o` in fixed point) to `p` into `set`, applying the set
    /// when it fills: its cells free, the end cell occupied unless the ray is cut at the
    /// maximum range. False when `p` is outside the tree or not finite (nothing cast).
    #[inline]
    fn cast(
        &mut self,
        origin: [f32; 3],
        o: Fixed3,
        p: [f32; 3],
        set: &mut UpdateSet<'_>,
        report: &mut ScanReport,
    ) -> bool {
        let Some((e, hit)) = self.ray_end(origin, o, p) else {
            return false;
        };
        report.rays += 1;
        if !hit {
            report.cut += 1;
        }
        // The walk ends in the end point's cell (`dda` module docs).
        let mut keys = RayKeys::new(o, e);
        while let Some(k) = keys.next() {
            let end = keys.len() == 0;
            if end && !hit {
                break;
            }
            let flag = if end { OCCUPIED } else { FREE };
            if !set.insert(k, flag) {
                self.apply(set, report);
                set.insert(k, flag);
            }
        }
        true
    }

    /// Inserts a depth image seen from `world_from_camera`, one pixel in `pixel_step` along
    /// each axis (1 = every pixel), as [`Octree::insert_points`] does.
    pub fn insert_depth(
        &mut self,
        depth: &DepthView<'_>,
        camera: &PinholeCamera,
        world_from_camera: &Pose,
        pixel_step: usize,
        set: &mut UpdateSet<'_>,
    ) -> Result<ScanReport, Error> {
        if pixel_step == 0 {
            return Err(Error::BadParameter("pixel_step must be at least 1"));
        }
        let t = world_from_camera.translation;
        let points = depth_points(depth, camera, world_from_camera, pixel_step);
        self.insert_points([t.x, t.y, t.z], points, set)
    }

    /// [`Octree::insert_depth`] through [`Octree::insert_points_discretized`]: one ray per
    /// distinct end cell.
    pub fn insert_depth_discretized(
        &mut self,
        depth: &DepthView<'_>,
        camera: &PinholeCamera,
        world_from_camera: &Pose,
        pixel_step: usize,
        ends: &mut UpdateSet<'_>,
        set: &mut UpdateSet<'_>,
    ) -> Result<ScanReport, Error> {
        if pixel_step == 0 {
            return Err(Error::BadParameter("pixel_step must be at least 1"));
        }
        let t = world_from_camera.translation;
        let points = depth_points(depth, camera, world_from_camera, pixel_step);
        self.insert_points_discretized([t.x, t.y, t.z], points, ends, set)
    }

    /// A scan's origin in fixed point, or an error when it is outside the tree.
    fn scan_origin(&self, origin: [f32; 3]) -> Result<Fixed3, Error> {
        self.grid
            .fixed(origin)
            .ok_or(Error::BadParameter("scan origin outside the map"))
    }

    /// Applies what is left in `set` and ends the scan: its report, or [`Error::MapFull`]
    /// when updates were refused.
    fn finish(
        &mut self,
        set: &mut UpdateSet<'_>,
        mut report: ScanReport,
    ) -> Result<ScanReport, Error> {
        self.apply(set, &mut report);
        if report.refused > 0 {
            return Err(Error::MapFull {
                refused: report.refused,
            });
        }
        Ok(report)
    }

    /// Applies the set (free cells, then occupied ones) and empties it.
    fn apply(&mut self, set: &mut UpdateSet<'_>, report: &mut ScanReport) {
        report.batches += 1;
        let (hit, miss) = (self.params.hit, self.params.miss);
        for pass in [FREE, OCCUPIED] {
            for i in 0..set.entries {
                let e = set.get(i);
                if e == 0 {
                    continue;
                }
                let occupied = e & OCCUPIED != 0;
                if (pass == OCCUPIED) != occupied {
                    continue;
                }
                let key = Key::unpack(e & KEY_MASK);
                let ok = self.update_key(key, if occupied { hit } else { miss });
                match (ok, occupied) {
                    (false, _) => report.refused += 1,
                    (true, true) => report.occupied_updates += 1,
                    (true, false) => report.free_updates += 1,
                }
            }
        }
        set.clear();
    }
}

/// The world points of a depth image, one pixel in `pixel_step` along each axis.
fn depth_points<'a>(
    depth: &'a DepthView<'_>,
    camera: &'a PinholeCamera,
    world_from_camera: &'a Pose,
    pixel_step: usize,
) -> impl Iterator<Item = [f32; 3]> + 'a {
    let (w, h) = (depth.width(), depth.height());
    (0..h).step_by(pixel_step).flat_map(move |y| {
        (0..w).step_by(pixel_step).filter_map(move |x| {
            let z = depth.metres(x, y)?;
            // Pixel indices are below MAX_IMAGE_DIM, exact in f32.
            let pc = camera.unproject([x as f32, y as f32], z);
            Some(world_from_camera.transform_array(pc))
        })
    })
}
