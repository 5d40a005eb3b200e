//! Saving a [`KeyframeMap`] into a [`crate::map::file`] container ([`save`], sized by
//! [`saved_bytes`]) and loading it back ([`load`]).
//!
//! [`load`] checks the whole file before it changes the map: the container's checks (magic,
//! version, length, CRC-32, section table), then every record of every section. Only when all
//! of it holds is the map cleared and written, so a file that fails leaves the map exactly as
//! it was. Loaded keyframes keep their ids; the landmarks go to slots `0..n` in file order, so
//! a landmark's slot is its index in `LMRK`, and saving a loaded map gives the same bytes.
//! The map's [`super::MapStats`] start from zero after a load.
//!
//! # Sections
//!
//! Five sections, in this order; every field is little endian, an `f32` as its IEEE 754 bits.
//! Other sections are ignored on load.
//!
//! `MHDR`, one record of 16 bytes:
//!
//! | bytes | content |
//! |---|---|
//! | 0-3 | keyframes `K` (the `KFRM` records), `u32` |
//! | 4-7 | landmarks `L` (the `LMRK` records), `u32` |
//! | 8-11 | observations `N` (the `OBSV` records), `u32` |
//! | 12-15 | the id the map's next keyframe gets, `u32`; the keyframes hold the ids just below it |
//!
//! `KFRM`, `K` records of 58 bytes, oldest keyframe first:
//!
//! | bytes | content |
//! |---|---|
//! | 0-3 | id, `u32`: one more than the record before (the map's ring is addressed by id), the last one `next id - 1` |
//! | 4-7 | tracker frame, `u32` |
//! | 8-43 | rotation of `world_from_camera`, 9 `f32`, row-major; finite and orthonormal within `1e-3` (determinant `+1`) |
//! | 44-55 | translation of `world_from_camera`, 3 `f32`, finite |
//! | 56-57 | observations, `u16`; they sum to `N` |
//!
//! `LMRK`, `L` records of 74 bytes, one per alive landmark that is not
//! [`Landmark::rejected`], in slot order:
//!
//! | bytes | content |
//! |---|---|
//! | 0-11 | world position, 3 `f32`, finite |
//! | 12-43 | descriptor, 8 `u32` |
//! | 44 | level, `u8`, below [`LEVELS`] |
//! | 45-46 | observations, `u16`, at least 1: exactly the `OBSV` records that refer to it |
//! | 47-50 | reference keyframe id, `u32` |
//! | 51-54 | last keyframe id, `u32` |
//! | 55 | dynamic probability, `u8` (the bits of a `U0F8`) |
//! | 56-71 | credibility weights, 16 `u8` (`U0F8` bits, in the history's slot order) |
//! | 72 | credibility records held, `u8`, at most 16 |
//! | 73 | slot of the next credibility record, `u8`, below 16 and equal to the records held until 16 are |
//!
//! `OBSV`, `N` records of 18 bytes: each keyframe's observations, keyframes in `KFRM` order
//! and each keyframe's in its point order:
//!
//! | bytes | content |
//! |---|---|
//! | 0-3 | landmark: index of its `LMRK` record, or `u32::MAX` for none (detached, or a rejected landmark); no keyframe refers to one landmark twice |
//! | 4-11 | level-0 pixel, 2 `f32`, finite |
//! | 12-15 | depth, metres, `f32`, finite and not negative (0: none) |
//! | 16 | level, `u8`, below [`LEVELS`] |
//! | 17 | dynamic probability, `u8` (the bits of a `U0F8`) |
//!
//! `COVI`, one record of 10 bytes per pair of keyframes that share saved landmarks, pairs in
//! the order `(K0, K1), (K0, K2), .., (K1, K2), ..` of their `KFRM` records:
//!
//! | bytes | content |
//! |---|---|
//! | 0-3 | id of the older keyframe, `u32` |
//! | 4-7 | id of the newer keyframe, `u32` |
//! | 8-9 | landmarks both observe, `u16` |
//!
//! `COVI` is redundant: [`load`] recounts it from `OBSV` and refuses the file when the two
//! differ ([`MapFileError::BadRecord`]). The counts leave out rejected landmarks (which are not
//! saved), so they equal [`KeyframeMap::covisible`]'s when no landmark is rejected.
//!
//! # Errors and cost
//!
//! A record that breaks a rule above is a [`MapFileError::BadRecord`] naming the section and
//! the record (a record count that differs from `MHDR`'s names `MHDR`; observation counts that
//! do not sum to `N` name the last `KFRM` record); a file holding more keyframes, landmarks or
//! observations than the map's storage is a [`MapFileError::TooBigForMap`].
//!
//! Nothing is allocated; the counts use 1 KiB of stack. Counting the covisible pairs, on save
//! and on load, takes time `K · N · ⌈L / 8192⌉`; checking the landmarks' observation counts
//! on load `N · ⌈L / 256⌉`.

use fixed::types::U0F8;
use nalgebra::{Matrix3, Rotation3, Vector3};

use super::{ring_slot, CredibilityHistory, KeyframeMap, KeyframeRecord, Landmark, MapObservation};
use super::{CREDIBILITY_RECORDS, NO_LANDMARK};
use crate::features::brief::Descriptor;
use crate::geometry::se3::Pose;
use crate::map::file::{file_bytes, MapFileError, MapReader, MapWriter, Section, SectionReader};

/// Tag of the header section.
pub const MHDR: [u8; 4] = *b"MHDR";
/// Tag of the keyframe section.
pub const KFRM: [u8; 4] = *b"KFRM";
/// Tag of the landmark section.
pub const LMRK: [u8; 4] = *b"LMRK";
/// Tag of the observation section.
pub const OBSV: [u8; 4] = *b"OBSV";
/// Tag of the covisibility section.
pub const COVI: [u8; 4] = *b"COVI";

/// Bytes of the `MHDR` record.
pub const MHDR_BYTES: usize = 16;
/// Bytes of a `KFRM` record.
pub const KFRM_BYTES: usize = 58;
/// Bytes of an `LMRK` record.
pub const LMRK_BYTES: usize = 74;
/// Bytes of an `OBSV` record.
pub const OBSV_BYTES: usize = 18;
/// Bytes of a `COVI` record.
pub const COVI_BYTES: usize = 10;

/// Pyramid levels a saved level must lie below.
pub const LEVELS: u8 = 8;

/// Largest entry of `RᵀR - I` and largest `|det R - 1|` a saved rotation may have.
pub const ROTATION_TOLERANCE: f32 = 1e-3;

/// Sections a saved map has.
const SECTIONS: usize = 5;

/// What [`load`] loaded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LoadReport {
    /// Keyframes loaded.
    pub keyframes: usize,
    /// Landmarks loaded.
    pub landmarks: usize,
    /// Observations loaded.
    pub observations: usize,
}

// ---------------------------------------------------------------------------------------------
// Landmark sets, 8192 landmarks at a time.

/// Words of the bit set.
const CHUNK_WORDS: usize = 256;
/// Landmarks the bit set covers at once.
const CHUNK: u32 = 8192;

/// A set of landmark indices `base .. base + CHUNK`.
struct Bits([u32; CHUNK_WORDS]);

impl Bits {
    fn new() -> Self {
        Self([0; CHUNK_WORDS])
    }

    /// Word and bit of offset `d`.
    fn at(d: u32) -> (usize, u32) {
        (usize::try_from(d / 32).unwrap_or(usize::MAX), d % 32)
    }

    /// Adds `d`; true when it was already in.
    fn insert(&mut self, d: u32) -> bool {
        let (w, b) = Self::at(d);
        match self.0.get_mut(w) {
            Some(word) => {
                let was = (*word >> b) & 1 == 1;
                *word |= 1 << b;
                was
            }
            None => false,
        }
    }

    fn contains(&self, d: u32) -> bool {
        let (w, b) = Self::at(d);
        self.0.get(w).is_some_and(|word| (word >> b) & 1 == 1)
    }

    fn remove(&mut self, d: u32) {
        let (w, b) = Self::at(d);
        if let Some(word) = self.0.get_mut(w) {
            *word &= !(1 << b);
        }
    }
}

/// Offset of landmark `l` in the chunk starting at `base`, when it lies there and below
/// `space`.
fn in_chunk(l: u32, base: u32, space: u32) -> Option<u32> {
    if l >= space {
        return None;
    }
    l.checked_sub(base).filter(|&d| d < CHUNK)
}

/// Landmarks (indices below `space`) that both `a()` and `b()` yield, each yielding a landmark
/// at most once. `bits` is empty before and after.
fn shared<A, IA, B, IB>(a: A, b: B, space: u32, bits: &mut Bits) -> u32
where
    A: Fn() -> IA,
    IA: Iterator<Item = u32>,
    B: Fn() -> IB,
    IB: Iterator<Item = u32>,
{
    let mut count = 0u32;
    let mut base = 0u32;
    while base < space {
        let mut any = false;
        for d in a().filter_map(|l| in_chunk(l, base, space)) {
            bits.insert(d);
            any = true;
        }
        if any {
            count = count.saturating_add(
                u32::try_from(
                    b().filter_map(|l| in_chunk(l, base, space))
                        .filter(|&d| bits.contains(d))
                        .count(),
                )
                .unwrap_or(u32::MAX),
            );
            for d in a().filter_map(|l| in_chunk(l, base, space)) {
                bits.remove(d);
            }
        }
        base = base.saturating_add(CHUNK);
    }
    count
}

/// True when `a()` yields a landmark below `space` twice. `bits` is empty before and after.
fn has_duplicate<A, IA>(a: A, space: u32, bits: &mut Bits) -> bool
where
    A: Fn() -> IA,
    IA: Iterator<Item = u32>,
{
    let mut dup = false;
    let mut base = 0u32;
    while base < space && !dup {
        for d in a().filter_map(|l| in_chunk(l, base, space)) {
            dup |= bits.insert(d);
        }
        for d in a().filter_map(|l| in_chunk(l, base, space)) {
            bits.remove(d);
        }
        base = base.saturating_add(CHUNK);
    }
    dup
}

// ---------------------------------------------------------------------------------------------
// Saving.

/// True when landmark `slot` is saved: alive and not rejected.
fn is_saved(map: &KeyframeMap<'_>, slot: u32) -> bool {
    map.landmark(slot).is_some_and(|l| !l.rejected)
}

/// The saved landmarks of keyframe `id`'s observations, by slot.
fn saved_landmarks_of<'m>(map: &'m KeyframeMap<'_>, id: u32) -> impl Iterator<Item = u32> + 'm {
    map.observations_of(id)
        .map(|o| o.landmark)
        .filter(move |&l| is_saved(map, l))
}

/// Calls `f(older id, newer id, shared)` for each pair of keyframes sharing saved landmarks,
/// in the `COVI` order; returns the pairs.
fn for_each_pair<E>(
    map: &KeyframeMap<'_>,
    mut f: impl FnMut(u32, u32, u16) -> Result<(), E>,
) -> Result<u32, E> {
    let space = u32::try_from(map.landmark_capacity()).unwrap_or(u32::MAX);
    let mut bits = Bits::new();
    let mut pairs = 0u32;
    for (i, a) in map.keyframes().enumerate() {
        for b in map.keyframes().skip(i.saturating_add(1)) {
            let c = shared(
                || saved_landmarks_of(map, a.id),
                || saved_landmarks_of(map, b.id),
                space,
                &mut bits,
            );
            if c > 0 {
                f(a.id, b.id, u16::try_from(c).unwrap_or(u16::MAX))?;
                pairs = pairs.saturating_add(1);
            }
        }
    }
    Ok(pairs)
}

/// Blocks of the landmark rank table.
const RANK_BLOCKS: usize = 256;

/// The index of a saved landmark's `LMRK` record from its slot: the saved landmarks before
/// each block of slots, then a scan of the block.
struct Ranks {
    block: usize,
    starts: [u32; RANK_BLOCKS],
}

impl Ranks {
    fn new(map: &KeyframeMap<'_>) -> Self {
        let block = map.landmark_capacity().div_ceil(RANK_BLOCKS).max(1);
        let mut counts = [0u32; RANK_BLOCKS];
        for (slot, _) in map.landmarks().filter(|(_, l)| !l.rejected) {
            let b = usize::try_from(slot).unwrap_or(usize::MAX) / block;
            if let Some(c) = counts.get_mut(b) {
                *c = c.saturating_add(1);
            }
        }
        let mut starts = [0u32; RANK_BLOCKS];
        let mut acc = 0u32;
        for (s, c) in starts.iter_mut().zip(counts) {
            *s = acc;
            acc = acc.saturating_add(c);
        }
        Self { block, starts }
    }

    /// The `OBSV` landmark field of an observation of slot `slot`.
    fn rank(&self, map: &KeyframeMap<'_>, slot: u32) -> u32 {
        if !is_saved(map, slot) {
            return NO_LANDMARK;
        }
        let Ok(s) = usize::try_from(slot) else {
            return NO_LANDMARK;
        };
        let b = s / self.block;
        let start = self.starts.get(b).copied().unwrap_or(0);
        let before = (b * self.block..s)
            .filter(|&i| u32::try_from(i).is_ok_and(|i| is_saved(map, i)))
            .count();
        start.saturating_add(u32::try_from(before).unwrap_or(u32::MAX))
    }
}

/// Landmarks [`save`] writes.
fn saved_landmark_count(map: &KeyframeMap<'_>) -> usize {
    map.landmarks().filter(|(_, l)| !l.rejected).count()
}

/// Bytes of a saved map of these counts (`usize::MAX` when the format cannot hold it).
fn total_bytes(keyframes: usize, landmarks: usize, observations: usize, pairs: usize) -> usize {
    file_bytes(&[
        MHDR_BYTES,
        keyframes.saturating_mul(KFRM_BYTES),
        landmarks.saturating_mul(LMRK_BYTES),
        observations.saturating_mul(OBSV_BYTES),
        pairs.saturating_mul(COVI_BYTES),
    ])
    .unwrap_or(usize::MAX)
}

/// Covisible pairs [`save`] writes.
fn pair_count(map: &KeyframeMap<'_>) -> usize {
    let n = for_each_pair(map, |_, _, _| Ok::<(), MapFileError>(())).unwrap_or(0);
    usize::try_from(n).unwrap_or(usize::MAX)
}

/// Bytes of the file [`save`] writes for `map` (`usize::MAX` when the format cannot hold it).
pub fn saved_bytes(map: &KeyframeMap<'_>) -> usize {
    total_bytes(
        map.len(),
        saved_landmark_count(map),
        map.observation_count(),
        pair_count(map),
    )
}

/// A count as a `u32` field.
fn count32(n: usize) -> Result<u32, MapFileError> {
    u32::try_from(n).map_err(|_| MapFileError::TooLarge)
}

/// Writes `map` into `buf` (module docs) and returns the file's length: the file is
/// `buf[..n]`. Fails with [`MapFileError::BufferTooSmall`] when `buf` is shorter than
/// [`saved_bytes`], before writing anything.
pub fn save(map: &KeyframeMap<'_>, buf: &mut [u8]) -> Result<usize, MapFileError> {
    let (k, l, n) = (
        map.len(),
        saved_landmark_count(map),
        map.observation_count(),
    );
    let needed = total_bytes(k, l, n, pair_count(map));
    if needed == usize::MAX {
        return Err(MapFileError::TooLarge);
    }
    if needed > buf.len() {
        return Err(MapFileError::BufferTooSmall {
            needed,
            given: buf.len(),
        });
    }
    let mut w = MapWriter::new(buf, SECTIONS)?;

    w.begin_section(MHDR)?;
    w.put_u32(count32(k)?)?;
    w.put_u32(count32(l)?)?;
    w.put_u32(count32(n)?)?;
    w.put_u32(map.next_id())?;
    w.end_section(1)?;

    w.begin_section(KFRM)?;
    for kf in map.keyframes() {
        w.put_u32(kf.id)?;
        w.put_u32(kf.frame)?;
        for v in kf.world_from_camera.rotation.matrix().transpose().iter() {
            w.put_f32(*v)?;
        }
        for v in kf.world_from_camera.translation.iter() {
            w.put_f32(*v)?;
        }
        w.put_u16(kf.observations)?;
    }
    w.end_section(count32(k)?)?;

    w.begin_section(LMRK)?;
    for (_, lm) in map.landmarks().filter(|(_, l)| !l.rejected) {
        for v in lm.world {
            w.put_f32(v)?;
        }
        for d in lm.descriptor.0 {
            w.put_u32(d)?;
        }
        w.put_u8(lm.level)?;
        w.put_u16(lm.observations)?;
        w.put_u32(lm.reference_keyframe)?;
        w.put_u32(lm.last_keyframe)?;
        w.put_u8(lm.dynamic_probability.to_bits())?;
        let (weights, len, next) = lm.credibility.raw();
        w.put_bytes(&weights)?;
        w.put_u8(len)?;
        w.put_u8(next)?;
    }
    w.end_section(count32(l)?)?;

    w.begin_section(OBSV)?;
    let ranks = Ranks::new(map);
    for kf in map.keyframes() {
        for o in map.observations_of(kf.id) {
            w.put_u32(ranks.rank(map, o.landmark))?;
            w.put_f32(o.pixel[0])?;
            w.put_f32(o.pixel[1])?;
            w.put_f32(o.depth_m)?;
            w.put_u8(o.level)?;
            w.put_u8(o.dynamic_probability.to_bits())?;
        }
    }
    w.end_section(count32(n)?)?;

    w.begin_section(COVI)?;
    let pairs = for_each_pair(map, |a, b, c| {
        w.put_u32(a)?;
        w.put_u32(b)?;
        w.put_u16(c)
    })?;
    w.end_section(pairs)?;
    w.finish()
}

// ---------------------------------------------------------------------------------------------
// Loading.

/// The `MHDR` record.
#[derive(Debug, Clone, Copy)]
struct Header {
    keyframes: u32,
    landmarks: u32,
    observations: u32,
    next_id: u32,
}

/// The sections of a checked file.
#[derive(Debug, Clone, Copy)]
struct Checked<'a> {
    header: Header,
    kfrm: Section<'a>,
    lmrk: Section<'a>,
    obsv: Section<'a>,
}

/// A `KFRM` record.
struct KeyframeFields {
    id: u32,
    frame: u32,
    pose: Pose,
    observations: u16,
}

fn get_f32s<const N: usize>(r: &mut SectionReader<'_>) -> Result<[f32; N], MapFileError> {
    let mut out = [0.0; N];
    for v in out.iter_mut() {
        *v = r.get_f32()?;
    }
    Ok(out)
}

/// Reads `KFRM` record `i`, checking its pose.
fn read_keyframe(r: &mut SectionReader<'_>, i: u32) -> Result<KeyframeFields, MapFileError> {
    let id = r.get_u32()?;
    let frame = r.get_u32()?;
    let rot: [f32; 9] = get_f32s(r)?;
    let t: [f32; 3] = get_f32s(r)?;
    let observations = r.get_u16()?;
    if !rot.iter().chain(t.iter()).all(|v| v.is_finite()) {
        return Err(r.bad_record(i, "a pose entry is not finite"));
    }
    let [m11, m12, m13, m21, m22, m23, m31, m32, m33] = rot;
    let m = Matrix3::new(m11, m12, m13, m21, m22, m23, m31, m32, m33);
    let off = (m.transpose() * m - Matrix3::identity()).abs().max();
    let det = m.determinant();
    if !(off <= ROTATION_TOLERANCE && (det - 1.0).abs() <= ROTATION_TOLERANCE) {
        return Err(r.bad_record(i, "the rotation is not orthonormal"));
    }
    let [tx, ty, tz] = t;
    Ok(KeyframeFields {
        id,
        frame,
        pose: Pose {
            rotation: Rotation3::from_matrix_unchecked(m),
            translation: Vector3::new(tx, ty, tz),
        },
        observations,
    })
}

/// Reads `LMRK` record `i`, checking it (its observation count is checked against `OBSV`
/// elsewhere).
fn read_landmark(r: &mut SectionReader<'_>, i: u32) -> Result<Landmark, MapFileError> {
    let world: [f32; 3] = get_f32s(r)?;
    let mut descriptor = [0u32; 8];
    for d in descriptor.iter_mut() {
        *d = r.get_u32()?;
    }
    let level = r.get_u8()?;
    let observations = r.get_u16()?;
    let reference_keyframe = r.get_u32()?;
    let last_keyframe = r.get_u32()?;
    let dynamic = r.get_u8()?;
    let mut weights = [0u8; CREDIBILITY_RECORDS];
    weights.copy_from_slice(r.get_bytes(CREDIBILITY_RECORDS)?);
    let len = r.get_u8()?;
    let next = r.get_u8()?;
    if !world.iter().all(|v| v.is_finite()) {
        return Err(r.bad_record(i, "a world coordinate is not finite"));
    }
    if level >= LEVELS {
        return Err(r.bad_record(i, "the level is not below 8"));
    }
    if observations == 0 {
        return Err(r.bad_record(i, "a landmark with no observation"));
    }
    let credibility = CredibilityHistory::from_raw(weights, len, next)
        .ok_or(r.bad_record(i, "the credibility history's length or slot is invalid"))?;
    Ok(Landmark {
        world,
        descriptor: Descriptor(descriptor),
        level,
        observations,
        reference_keyframe,
        last_keyframe,
        credibility,
        dynamic_probability: U0F8::from_bits(dynamic),
        rejected: false,
        mark: 0,
        scratch: 0,
    })
}

/// Reads `OBSV` record `i` of a file of `landmarks` landmarks, checking it.
fn read_observation(
    r: &mut SectionReader<'_>,
    i: u32,
    landmarks: u32,
) -> Result<MapObservation, MapFileError> {
    let landmark = r.get_u32()?;
    let pixel: [f32; 2] = get_f32s(r)?;
    let depth_m = r.get_f32()?;
    let level = r.get_u8()?;
    let dynamic = r.get_u8()?;
    if landmark != NO_LANDMARK && landmark >= landmarks {
        return Err(r.bad_record(i, "the landmark index is out of range"));
    }
    if !pixel.iter().all(|v| v.is_finite()) {
        return Err(r.bad_record(i, "a pixel coordinate is not finite"));
    }
    if !(depth_m.is_finite() && depth_m >= 0.0) {
        return Err(r.bad_record(i, "the depth is negative or not finite"));
    }
    if level >= LEVELS {
        return Err(r.bad_record(i, "the level is not below 8"));
    }
    Ok(MapObservation {
        landmark,
        pixel,
        depth_m,
        level,
        dynamic_probability: U0F8::from_bits(dynamic),
    })
}

/// The little-endian `u32` at `at` (`NO_LANDMARK` outside the bytes).
fn u32_at(bytes: &[u8], at: usize) -> u32 {
    at.checked_add(4)
        .and_then(|end| bytes.get(at..end))
        .and_then(|b| b.try_into().ok())
        .map_or(NO_LANDMARK, u32::from_le_bytes)
}

/// The landmark field of `OBSV` record `i`.
fn obs_landmark(obsv: &[u8], i: usize) -> u32 {
    u32_at(obsv, i.saturating_mul(OBSV_BYTES))
}

/// The observation count of `KFRM` record `i`.
fn kf_observations(kfrm: &[u8], i: usize) -> usize {
    let at = i.saturating_mul(KFRM_BYTES).saturating_add(KFRM_BYTES - 2);
    at.checked_add(2)
        .and_then(|end| kfrm.get(at..end))
        .and_then(|b| b.try_into().ok())
        .map_or(0, |b| usize::from(u16::from_le_bytes(b)))
}

/// The section `tag`, whose record count must be `expected` (else `what`, on `MHDR`).
fn section_of<'a>(
    file: &MapReader<'a>,
    tag: [u8; 4],
    expected: u32,
    what: &'static str,
) -> Result<Section<'a>, MapFileError> {
    let s = file.section(tag)?;
    if s.records != expected {
        return Err(MapFileError::BadRecord {
            tag: MHDR,
            record: 0,
            what,
        });
    }
    Ok(s)
}

/// Fails unless `needed` fit in `capacity`.
fn fits(what: &'static str, needed: u32, capacity: usize) -> Result<(), MapFileError> {
    let needed = usize::try_from(needed).unwrap_or(usize::MAX);
    if needed > capacity {
        return Err(MapFileError::TooBigForMap {
            what,
            needed,
            capacity,
        });
    }
    Ok(())
}

/// Landmarks counted at once by [`check_landmark_counts`].
const COUNT_CHUNK: usize = 256;

/// Checks that each landmark's observation count is the number of observations referring to
/// it, `COUNT_CHUNK` landmarks per pass over `OBSV`.
fn check_landmark_counts(c: &Checked<'_>) -> Result<(), MapFileError> {
    let l = usize::try_from(c.header.landmarks).unwrap_or(usize::MAX);
    let n = usize::try_from(c.header.observations).unwrap_or(usize::MAX);
    let obsv = c.obsv.bytes();
    let lmrk = c.lmrk.bytes();
    let mut base = 0usize;
    while base < l {
        let mut counts = [0u32; COUNT_CHUNK];
        for i in 0..n {
            let lm = obs_landmark(obsv, i);
            if let Some(d) = usize::try_from(lm)
                .ok()
                .and_then(|lm| lm.checked_sub(base))
                .filter(|&d| d < COUNT_CHUNK)
            {
                if let Some(c) = counts.get_mut(d) {
                    *c = c.saturating_add(1);
                }
            }
        }
        for (d, &count) in counts.iter().enumerate() {
            let j = base.saturating_add(d);
            if j >= l {
                break;
            }
            let at = j.saturating_mul(LMRK_BYTES).saturating_add(45);
            let stored = at
                .checked_add(2)
                .and_then(|end| lmrk.get(at..end))
                .and_then(|b| b.try_into().ok())
                .map_or(0, |b| u32::from(u16::from_le_bytes(b)));
            if stored != count {
                return Err(MapFileError::BadRecord {
                    tag: LMRK,
                    record: u32::try_from(j).unwrap_or(u32::MAX),
                    what: "its observation count differs from the observations referring to it",
                });
            }
        }
        base = base.saturating_add(COUNT_CHUNK);
    }
    Ok(())
}

/// Checks every record of `file` for a map of these capacities, changing nothing.
fn check<'a>(
    file: &MapReader<'a>,
    capacity: (usize, usize, usize),
) -> Result<Checked<'a>, MapFileError> {
    let mhdr = file.section(MHDR)?;
    if mhdr.records != 1 {
        return Err(MapFileError::BadRecord {
            tag: MHDR,
            record: 0,
            what: "the header section must hold one record",
        });
    }
    let mut r = mhdr.reader();
    let header = Header {
        keyframes: r.get_u32()?,
        landmarks: r.get_u32()?,
        observations: r.get_u32()?,
        next_id: r.get_u32()?,
    };
    r.finish()?;
    let kfrm = section_of(
        file,
        KFRM,
        header.keyframes,
        "the KFRM record count differs from the keyframe count",
    )?;
    let lmrk = section_of(
        file,
        LMRK,
        header.landmarks,
        "the LMRK record count differs from the landmark count",
    )?;
    let obsv = section_of(
        file,
        OBSV,
        header.observations,
        "the OBSV record count differs from the observation count",
    )?;
    let covi = file.section(COVI)?;
    fits("keyframes", header.keyframes, capacity.0)?;
    fits("landmarks", header.landmarks, capacity.1)?;
    fits("observations", header.observations, capacity.2)?;
    let oldest = header
        .next_id
        .checked_sub(header.keyframes)
        .ok_or(MapFileError::BadRecord {
            tag: MHDR,
            record: 0,
            what: "the next keyframe id is below the keyframe count",
        })?;

    // KFRM: ids oldest .. next_id, poses, observation counts summing to N.
    let mut r = kfrm.reader();
    let mut sum = 0u64;
    for i in 0..header.keyframes {
        let kf = read_keyframe(&mut r, i)?;
        if Some(kf.id) != oldest.checked_add(i) {
            return Err(r.bad_record(
                i,
                "keyframe ids do not rise by one from the oldest to the next id",
            ));
        }
        sum += u64::from(kf.observations);
    }
    r.finish()?;
    if sum != u64::from(header.observations) {
        return Err(MapFileError::BadRecord {
            tag: KFRM,
            record: header.keyframes.saturating_sub(1),
            what: "the observation counts do not sum to the OBSV record count",
        });
    }

    // LMRK and OBSV, record by record.
    let mut r = lmrk.reader();
    for i in 0..header.landmarks {
        read_landmark(&mut r, i)?;
    }
    r.finish()?;
    let mut r = obsv.reader();
    for i in 0..header.observations {
        read_observation(&mut r, i, header.landmarks)?;
    }
    r.finish()?;

    let checked = Checked {
        header,
        kfrm,
        lmrk,
        obsv,
    };
    check_landmark_counts(&checked)?;
    check_covisibility(&checked, covi, oldest)?;
    Ok(checked)
}

/// Checks that no keyframe observes a landmark twice and that `COVI` is the covisibility
/// recounted from `OBSV`.
fn check_covisibility(c: &Checked<'_>, covi: Section<'_>, oldest: u32) -> Result<(), MapFileError> {
    let (kfrm, obsv) = (c.kfrm.bytes(), c.obsv.bytes());
    let k = usize::try_from(c.header.keyframes).unwrap_or(usize::MAX);
    let space = c.header.landmarks;
    let mut bits = Bits::new();
    let lms = |start: usize, n: usize| {
        move || (start..start.saturating_add(n)).map(move |i| obs_landmark(obsv, i))
    };
    let mut start = 0usize;
    for a in 0..k {
        let n = kf_observations(kfrm, a);
        if has_duplicate(lms(start, n), space, &mut bits) {
            return Err(MapFileError::BadRecord {
                tag: KFRM,
                record: u32::try_from(a).unwrap_or(u32::MAX),
                what: "the keyframe observes a landmark twice",
            });
        }
        start = start.saturating_add(n);
    }

    let mut r = covi.reader();
    let mut record = 0u32;
    let mut a_start = 0usize;
    for a in 0..k {
        let na = kf_observations(kfrm, a);
        let mut b_start = a_start.saturating_add(na);
        for b in a.saturating_add(1)..k {
            let nb = kf_observations(kfrm, b);
            let count = shared(lms(a_start, na), lms(b_start, nb), space, &mut bits);
            b_start = b_start.saturating_add(nb);
            if count == 0 {
                continue;
            }
            if record >= covi.records {
                return Err(r.bad_record(record, "a covisible pair is missing"));
            }
            let id = |i: usize| {
                u32::try_from(i)
                    .ok()
                    .and_then(|i| oldest.checked_add(i))
                    .unwrap_or(u32::MAX)
            };
            let expected = (id(a), id(b), u16::try_from(count).unwrap_or(u16::MAX));
            let found = (r.get_u32()?, r.get_u32()?, r.get_u16()?);
            if found != expected {
                return Err(r.bad_record(
                    record,
                    "the pair differs from the covisibility recounted from OBSV",
                ));
            }
            record = record.saturating_add(1);
        }
        a_start = a_start.saturating_add(na);
    }
    if record != covi.records {
        return Err(r.bad_record(record, "a pair that shares no landmark"));
    }
    r.finish()
}

/// Writes the checked file into the map, which it clears first.
fn write(map: &mut KeyframeMap<'_>, c: &Checked<'_>) -> Result<(), MapFileError> {
    map.clear();
    let h = c.header;
    let (keyframes, landmarks, observations) = map.storage_mut();
    let mut r = c.kfrm.reader();
    let mut first = 0u64;
    for i in 0..h.keyframes {
        let kf = read_keyframe(&mut r, i)?;
        let slot = ring_slot(u64::from(kf.id), keyframes.len());
        if let Some(k) = keyframes.get_mut(slot) {
            *k = KeyframeRecord {
                id: kf.id,
                frame: kf.frame,
                world_from_camera: kf.pose,
                first_observation: first,
                observations: kf.observations,
            };
        }
        first += u64::from(kf.observations);
    }
    let mut r = c.lmrk.reader();
    for (i, slot) in (0..h.landmarks).zip(landmarks.iter_mut()) {
        *slot = read_landmark(&mut r, i)?;
    }
    let mut r = c.obsv.reader();
    for (i, slot) in (0..h.observations).zip(observations.iter_mut()) {
        *slot = read_observation(&mut r, i, h.landmarks)?;
    }
    map.set_loaded(
        h.next_id,
        h.keyframes,
        u64::from(h.observations),
        usize::try_from(h.landmarks).unwrap_or(0),
    );
    Ok(())
}

/// Loads the map file `bytes` (module docs) into `map`, replacing what it held.
///
/// The file is checked whole first (the container, then every record); on any error the map
/// is left exactly as it was. Fails with [`MapFileError::TooBigForMap`] when the map's storage
/// cannot hold the file's keyframes, landmarks or observations, and with
/// [`MapFileError::BadRecord`] when a record breaks the format's rules.
pub fn load(map: &mut KeyframeMap<'_>, bytes: &[u8]) -> Result<LoadReport, MapFileError> {
    let file = MapReader::parse(bytes)?;
    let capacity = (
        map.keyframe_capacity(),
        map.landmark_capacity(),
        map.observation_capacity(),
    );
    let checked = check(&file, capacity)?;
    // Every record was checked above, so this cannot fail; if it did, the map would be left
    // cleared rather than half-loaded.
    if let Err(e) = write(map, &checked) {
        map.clear();
        return Err(e);
    }
    let h = checked.header;
    Ok(LoadReport {
        keyframes: usize::try_from(h.keyframes).unwrap_or(usize::MAX),
        landmarks: usize::try_from(h.landmarks).unwrap_or(usize::MAX),
        observations: usize::try_from(h.observations).unwrap_or(usize::MAX),
    })
}

#[cfg(test)]
mod tests {
    use super::super::tests::{storage, Storage};
    use super::super::NewObservation;
    use super::*;
    use crate::map::file::crc32;
    use std::format;
    use std::string::String;
    use std::vec;
    use std::vec::Vec;

    fn point(landmark: Option<u32>, k: usize, i: usize) -> NewObservation {
        let x = (k * 100 + i) as f32;
        NewObservation {
            landmark,
            world: [x * 0.01, -0.5 + i as f32 * 0.1, 2.0 + k as f32 * 0.25],
            pixel: [10.0 + x, 20.5 + i as f32],
            depth_m: if i % 4 == 3 {
                0.0
            } else {
                1.0 + i as f32 * 0.125
            },
            level: (i % 4) as u8,
            descriptor: Descriptor([(k * 1000 + i) as u32; 8]),
            dynamic_probability: U0F8::from_bits((i * 23 % 256) as u8),
        }
    }

    /// Inserts `keyframes` keyframes of 10 points, each seeing 6 landmarks of the one before
    /// (and 2 of the one before that), then detaches one observation and records
    /// credibility weights.
    fn fill(map: &mut KeyframeMap<'_>, keyframes: usize, salt: usize) {
        for k in 0..keyframes {
            let prev: Vec<u32> = map
                .newest_id()
                .map(|id| map.observations_of(id).map(|o| o.landmark).collect())
                .unwrap_or_default();
            let older: Vec<u32> = map
                .newest_id()
                .and_then(|id| id.checked_sub(1))
                .map(|id| map.observations_of(id).map(|o| o.landmark).collect())
                .unwrap_or_default();
            let mut pts = Vec::new();
            for i in 0..10 {
                let lm = if i < 6 {
                    prev.get(i).copied()
                } else if i < 8 {
                    older.get(i + 1).copied()
                } else {
                    None
                };
                pts.push(point(lm.filter(|&l| l != NO_LANDMARK), k + salt, i));
            }
            let f = k as f32;
            let pose = Pose::exp(&[0.1 * f, -0.05 * f, 0.02, 0.3 * f, 0.1, -0.2 + 0.01 * f]);
            map.insert_keyframe((10 * k + salt) as u32, pose, pts.into_iter())
                .unwrap();
        }
        let newest = map.newest_id().unwrap();
        // Depth 0 at point 3: detached to nothing.
        assert!(map.detach(newest, 3, [0.0; 3]));
        let slots: Vec<u32> = map.landmarks().map(|(s, _)| s).take(5).collect();
        for (j, s) in slots.into_iter().enumerate() {
            let l = map.landmark_mut(s).unwrap();
            for r in 0..(j * 5) {
                l.credibility.record(0.1 * r as f32);
            }
        }
    }

    /// Every byte of the map's state, storage included.
    fn fingerprint(map: &KeyframeMap<'_>) -> String {
        format!("{map:?}")
    }

    fn save_vec(map: &KeyframeMap<'_>) -> Vec<u8> {
        let mut buf = vec![0u8; saved_bytes(map)];
        let n = save(map, &mut buf).unwrap();
        assert_eq!(n, buf.len());
        buf
    }

    /// The landmark without its scratch fields.
    fn state(l: &Landmark) -> Landmark {
        Landmark {
            mark: 0,
            scratch: 0,
            ..*l
        }
    }

    fn covis(map: &mut KeyframeMap<'_>, id: u32) -> Vec<(u32, u16)> {
        let mut out: heapless::Vec<(u32, u16), 16> = heapless::Vec::new();
        let n = map.covisible(id, &mut out);
        assert!(n <= 16);
        out.to_vec()
    }

    /// The sample map: a ring of 6 keyframes after 8 insertions (ids 2 to 7).
    fn sample(s: &mut Storage) -> KeyframeMap<'_> {
        let mut map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
        fill(&mut map, 8, 0);
        assert_eq!((map.oldest_id(), map.newest_id()), (Some(2), Some(7)));
        map
    }

    #[test]
    fn a_saved_map_loads_equal_and_saves_the_same_bytes() {
        let mut s = storage(6, 64, 200);
        let mut map = sample(&mut s);
        let file = save_vec(&map);
        let shared: usize = map.landmarks().filter(|(_, l)| l.observations > 1).count();
        assert!(shared > 10, "{shared} shared landmarks");
        std::println!("saved map: {} bytes", file.len());

        let mut t = storage(9, 50, 70);
        let mut loaded = KeyframeMap::new(&mut t.k, &mut t.l, &mut t.o).unwrap();
        let report = load(&mut loaded, &file).unwrap();
        assert_eq!(
            report,
            LoadReport {
                keyframes: 6,
                landmarks: map.landmark_count(),
                observations: 60
            }
        );
        assert_eq!(loaded.len(), map.len());
        assert_eq!(loaded.oldest_id(), map.oldest_id());
        assert_eq!(loaded.newest_id(), map.newest_id());
        assert_eq!(loaded.landmark_count(), map.landmark_count());
        assert_eq!(loaded.observation_count(), map.observation_count());
        for (a, b) in map.keyframes().zip(loaded.keyframes()) {
            assert_eq!(
                (a.id, a.frame, a.world_from_camera, a.observations),
                (b.id, b.frame, b.world_from_camera, b.observations)
            );
        }
        // Landmarks in the same order, each equal.
        let la: Vec<Landmark> = map.landmarks().map(|(_, l)| state(l)).collect();
        let lb: Vec<Landmark> = loaded.landmarks().map(|(_, l)| state(l)).collect();
        assert_eq!(la, lb);
        // Observations equal, and each refers to an equal landmark.
        let mut none = 0;
        for id in map.oldest_id().unwrap()..=map.newest_id().unwrap() {
            let oa: Vec<MapObservation> = map.observations_of(id).copied().collect();
            let ob: Vec<MapObservation> = loaded.observations_of(id).copied().collect();
            assert_eq!(oa.len(), 10);
            assert_eq!(oa.len(), ob.len());
            for (x, y) in oa.iter().zip(&ob) {
                assert_eq!(
                    (x.pixel, x.depth_m, x.level, x.dynamic_probability),
                    (y.pixel, y.depth_m, y.level, y.dynamic_probability)
                );
                match (map.landmark(x.landmark), loaded.landmark(y.landmark)) {
                    (Some(p), Some(q)) => assert_eq!(state(p), state(q)),
                    (None, None) => {
                        assert_eq!((x.landmark, y.landmark), (NO_LANDMARK, NO_LANDMARK));
                        none += 1;
                    }
                    _ => panic!("keyframe {id}: one landmark missing"),
                }
            }
        }
        assert_eq!(none, 1);
        let mut pairs = 0;
        for id in 2..8 {
            let ca = covis(&mut map, id);
            assert!(!ca.is_empty());
            pairs += ca.len();
            assert_eq!(ca, covis(&mut loaded, id), "keyframe {id}");
        }
        assert!(pairs >= 2 * 9, "{pairs}");
        assert_eq!(save_vec(&loaded), file);
        // The loaded map goes on: a keyframe joins its landmarks and gets the next id.
        let lm = loaded.observation(7, 0).unwrap().landmark;
        let r = loaded
            .insert_keyframe(99, Pose::IDENTITY, [point(Some(lm), 9, 0)].into_iter())
            .unwrap();
        assert_eq!((r.id, r.associated), (8, 1));
    }

    #[test]
    fn an_empty_map_round_trips() {
        let mut s = storage(2, 2, 2);
        let map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
        let file = save_vec(&map);
        assert_eq!(file.len(), saved_bytes(&map));
        let mut t = storage(1, 1, 1);
        let mut loaded = KeyframeMap::new(&mut t.k, &mut t.l, &mut t.o).unwrap();
        assert_eq!(load(&mut loaded, &file), Ok(LoadReport::default()));
        assert!(loaded.is_empty());
        let mut small = [0u8; 8];
        assert!(matches!(
            save(&map, &mut small),
            Err(MapFileError::BufferTooSmall { .. })
        ));
    }

    #[test]
    fn rejected_landmarks_are_not_saved() {
        let mut s = storage(6, 64, 200);
        let mut map = sample(&mut s);
        let lm = map.observation(7, 0).unwrap().landmark;
        assert!(map.landmark(lm).unwrap().observations > 1);
        assert!(map.reject(lm));
        let file = save_vec(&map);
        let mut t = storage(6, 64, 200);
        let mut loaded = KeyframeMap::new(&mut t.k, &mut t.l, &mut t.o).unwrap();
        load(&mut loaded, &file).unwrap();
        assert_eq!(loaded.landmark_count(), map.landmark_count() - 1);
        assert_eq!(loaded.observation(7, 0).unwrap().landmark, NO_LANDMARK);
        assert!(loaded.landmarks().all(|(_, l)| !l.rejected));
    }

    /// A different map to load over.
    fn target(s: &mut Storage) -> KeyframeMap<'_> {
        let mut map = KeyframeMap::new(&mut s.k, &mut s.l, &mut s.o).unwrap();
        fill(&mut map, 3, 7);
        map
    }

    #[test]
    fn every_truncation_and_bit_flip_fails_and_changes_nothing() {
        let mut s = storage(6, 64, 200);
        let map = sample(&mut s);
        let file = save_vec(&map);
        let mut t = storage(8, 64, 200);
        let mut into = target(&mut t);
        let before = fingerprint(&into);
        for len in 0..file.len() {
            assert!(load(&mut into, &file[..len]).is_err(), "length {len}");
            assert_eq!(fingerprint(&into), before, "length {len}");
        }
        let mut bad = file.clone();
        for i in 0..file.len() {
            bad[i] ^= 1 << (i % 8);
            assert!(load(&mut into, &bad).is_err(), "byte {i}");
            assert_eq!(fingerprint(&into), before, "byte {i}");
            bad[i] = file[i];
        }
        // The same target takes the intact file.
        assert!(load(&mut into, &file).is_ok());
        assert_ne!(fingerprint(&into), before);
    }

    /// Where section `tag`'s payload starts in `file`.
    fn section_start(file: &[u8], tag: [u8; 4]) -> usize {
        let n = u32::from_le_bytes(file[16..20].try_into().unwrap()) as usize;
        for i in 0..n {
            let e = 20 + 16 * i;
            if file[e..e + 4] == tag {
                return u32::from_le_bytes(file[e + 4..e + 8].try_into().unwrap()) as usize;
            }
        }
        panic!("no section {tag:?}");
    }

    /// `file` with `bytes` written at `at` in section `tag`, its CRC made good again.
    fn edited(file: &[u8], tag: [u8; 4], at: usize, bytes: &[u8]) -> Vec<u8> {
        let mut f = file.to_vec();
        let start = section_start(&f, tag) + at;
        f[start..start + bytes.len()].copy_from_slice(bytes);
        let n = f.len();
        let crc = crc32(&f[..n - 4]);
        f[n - 4..].copy_from_slice(&crc.to_le_bytes());
        assert!(MapReader::parse(&f).is_ok());
        f
    }

    fn bad_record(tag: [u8; 4], record: u32) -> impl Fn(&MapFileError) -> bool {
        move |e| matches!(*e, MapFileError::BadRecord { tag: t, record: r, .. } if t == tag && r == record)
    }

    #[test]
    fn semantic_corruption_with_a_good_crc_is_refused() {
        let mut s = storage(6, 64, 200);
        let map = sample(&mut s);
        let file = save_vec(&map);
        let landmarks = u32::try_from(saved_landmark_count(&map)).unwrap();
        let mut t = storage(8, 64, 200);
        let mut into = target(&mut t);
        let before = fingerprint(&into);
        let nan = f32::NAN.to_bits().to_le_bytes();
        let covi = section_start(&file, COVI);
        let count = u16::from_le_bytes(file[covi + 8..covi + 10].try_into().unwrap());
        let obsv = section_start(&file, OBSV);
        let first_lm = u32::from_le_bytes(file[obsv..obsv + 4].try_into().unwrap());
        assert!(first_lm < landmarks);
        type Expect = Box<dyn Fn(&MapFileError) -> bool>;
        let cases: Vec<(&str, Vec<u8>, Expect)> = vec![
            (
                "landmark index out of range",
                edited(&file, OBSV, 2 * OBSV_BYTES, &landmarks.to_le_bytes()),
                Box::new(bad_record(OBSV, 2)),
            ),
            (
                "NaN pose",
                edited(&file, KFRM, KFRM_BYTES + 8 + 4 * 4, &nan),
                Box::new(bad_record(KFRM, 1)),
            ),
            (
                "rotation scaled",
                edited(&file, KFRM, 8, &1.01f32.to_bits().to_le_bytes()),
                Box::new(bad_record(KFRM, 0)),
            ),
            (
                "wrong COVI count",
                edited(&file, COVI, 8, &(count + 1).to_le_bytes()),
                Box::new(bad_record(COVI, 0)),
            ),
            (
                "level 8",
                edited(&file, OBSV, 5 * OBSV_BYTES + 16, &[8]),
                Box::new(bad_record(OBSV, 5)),
            ),
            (
                "landmark count off by one",
                edited(&file, LMRK, 3 * LMRK_BYTES + 45, &[9, 0]),
                Box::new(bad_record(LMRK, 3)),
            ),
            (
                "keyframe id skipped",
                edited(&file, KFRM, 2 * KFRM_BYTES, &9u32.to_le_bytes()),
                Box::new(bad_record(KFRM, 2)),
            ),
            (
                "observation moved to another landmark",
                edited(&file, OBSV, 0, &((first_lm + 1) % landmarks).to_le_bytes()),
                Box::new(|e: &MapFileError| matches!(e, MapFileError::BadRecord { .. })),
            ),
        ];
        for (name, f, expect) in &cases {
            let Err(e) = load(&mut into, f) else {
                panic!("{name}: loaded");
            };
            assert!(expect(&e), "{name}: {e}");
            assert_eq!(fingerprint(&into), before, "{name}");
        }

        // Storage too small for the file: named, and nothing changed.
        for (k, l, o, what, needed, capacity) in [
            (4, 64, 200, "keyframes", 6, 4),
            (8, 10, 200, "landmarks", saved_landmark_count(&map), 10),
            (8, 64, 59, "observations", 60, 59),
        ] {
            let mut small = storage(k, l, o);
            let mut into = KeyframeMap::new(&mut small.k, &mut small.l, &mut small.o).unwrap();
            fill(&mut into, 2, 3);
            let before = fingerprint(&into);
            assert_eq!(
                load(&mut into, &file),
                Err(MapFileError::TooBigForMap {
                    what,
                    needed,
                    capacity
                })
            );
            assert_eq!(fingerprint(&into), before);
        }
    }
}
