//! The keyframe map: keyframes that share landmarks, in storage the caller owns.
//!
//! A landmark is a world point; each keyframe that sees it holds one observation of it (the
//! pixel, depth and level where the keyframe saw it). Keyframes are kept in a ring of fixed
//! capacity, and their observations in a second ring, in keyframe order and, within a
//! keyframe, in the order of the keyframe's points, so that observation `i` of a keyframe is
//! its point `i`. Landmarks live in a slot array; a slot is freed when its last observation
//! goes.
//!
//! When the keyframe ring is full, or the observation ring cannot take the new keyframe's
//! observations, the oldest keyframe is retired first: its observations go, and the
//! landmarks left unseen are freed. A landmark that finds no free slot is refused. Both are
//! counted in [`MapStats`]; nothing panics and nothing allocates.
//!
//! The covisibility relation (how many landmarks two keyframes share) is counted when asked
//! ([`KeyframeMap::covisible`]), from the landmarks' observations: the map keeps no matrix of
//! `KF^2` counters.
//!
//! - [`records`]: [`KeyframeRecord`], [`Landmark`], [`MapObservation`].
//! - [`persist`]: saving a map into a [`crate::map::file`] container and loading it back
//!   ([`persist::save`], [`persist::load`]).

pub mod persist;
pub mod records;

use fixed::types::U0F8;

use crate::features::brief::Descriptor;
use crate::geometry::se3::Pose;
use crate::Error;

pub use records::{
    CredibilityHistory, KeyframeRecord, Landmark, MapObservation, CREDIBILITY_RECORDS, NO_LANDMARK,
};

/// A keyframe point as it enters the map.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NewObservation {
    /// The landmark it was associated with, or `None` for a new landmark.
    pub landmark: Option<u32>,
    /// Its world position (a new landmark starts there).
    pub world: [f32; 3],
    /// Level-0 pixel.
    pub pixel: [f32; 2],
    /// Measured depth, metres (0: none).
    pub depth_m: f32,
    /// Pyramid level.
    pub level: u8,
    /// Its descriptor.
    pub descriptor: Descriptor,
    /// Its dynamic probability, 0 to 1.
    pub dynamic_probability: U0F8,
}

/// What the map did, counted since it was made or cleared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MapStats {
    /// Keyframes inserted.
    pub keyframes_inserted: u32,
    /// Keyframes retired to make room.
    pub keyframes_retired: u32,
    /// Landmarks made.
    pub landmarks_created: u32,
    /// Landmarks freed (left unseen by a retirement, detached or fused).
    pub landmarks_freed: u32,
    /// Landmarks refused for want of a free slot.
    pub landmarks_refused: u32,
    /// Observations of an existing landmark (associations) inserted.
    pub associations: u32,
    /// Observations detached from their landmark (outliers).
    pub detached: u32,
    /// Landmarks fused into another (loop closure).
    pub fused: u32,
    /// Landmarks refused by the commit rule.
    pub rejected: u32,
}

/// What one insertion did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct InsertReport {
    /// The new keyframe's id.
    pub id: u32,
    /// Observations of existing landmarks.
    pub associated: u16,
    /// New landmarks.
    pub created: u16,
    /// Points left without a landmark (no free slot).
    pub refused: u16,
    /// Keyframes retired to make room.
    pub retired: u16,
}

/// The keyframe map over caller storage: `keyframes.len()` keyframes, `landmarks.len()`
/// landmarks and `observations.len()` observations at most.
#[derive(Debug)]
pub struct KeyframeMap<'s> {
    keyframes: &'s mut [KeyframeRecord],
    landmarks: &'s mut [Landmark],
    observations: &'s mut [MapObservation],
    /// Id of the oldest keyframe held.
    oldest: u32,
    /// Id the next keyframe gets; `next_id - oldest` keyframes are held.
    next_id: u32,
    /// Absolute index of the oldest observation held.
    obs_tail: u64,
    /// Absolute index the next observation gets.
    obs_head: u64,
    /// Where the search for a free landmark slot starts.
    free_cursor: usize,
    /// Landmarks alive.
    alive: usize,
    /// The last stamp of a search.
    mark: u32,
    stats: MapStats,
}

/// The ring slot of `abs` in a ring of `len` (`len` > 0).
fn ring_slot(abs: u64, len: usize) -> usize {
    // The remainder is below `len`, a usize.
    usize::try_from(abs % (len as u64)).unwrap_or(0)
}

impl<'s> KeyframeMap<'s> {
    /// An empty map over the given storage (each non-empty; at most `u32::MAX - 1`
    /// landmarks and `u16::MAX` observations per keyframe are addressed).
    pub fn new(
        keyframes: &'s mut [KeyframeRecord],
        landmarks: &'s mut [Landmark],
        observations: &'s mut [MapObservation],
    ) -> Result<Self, Error> {
        if keyframes.is_empty()
            || landmarks.is_empty()
            || observations.is_empty()
            || u32::try_from(landmarks.len()).map_or(true, |n| n == u32::MAX)
            || u32::try_from(keyframes.len()).is_err()
        {
            return Err(Error::BadParameter(
                "keyframe map storage: at least one keyframe, landmark and observation, fewer than 2^32 - 1 landmarks",
            ));
        }
        let mut map = Self {
            keyframes,
            landmarks,
            observations,
            oldest: 0,
            next_id: 0,
            obs_tail: 0,
            obs_head: 0,
            free_cursor: 0,
            alive: 0,
            mark: 0,
            stats: MapStats::default(),
        };
        map.clear();
        Ok(map)
    }

    /// Drops every keyframe and landmark.
    pub fn clear(&mut self) {
        for l in self.landmarks.iter_mut() {
            *l = Landmark::EMPTY;
        }
        self.oldest = 0;
        self.next_id = 0;
        self.obs_tail = 0;
        self.obs_head = 0;
        self.free_cursor = 0;
        self.alive = 0;
        self.mark = 0;
        self.stats = MapStats::default();
    }

    /// Keyframes held.
    pub fn len(&self) -> usize {
        usize::try_from(self.next_id.wrapping_sub(self.oldest)).unwrap_or(0)
    }

    /// True before the first keyframe.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Most keyframes held at once.
    pub fn keyframe_capacity(&self) -> usize {
        self.keyframes.len()
    }

    /// Landmark slots.
    pub fn landmark_capacity(&self) -> usize {
        self.landmarks.len()
    }

    /// Observations held at once at most.
    pub fn observation_capacity(&self) -> usize {
        self.observations.len()
    }

    /// Landmarks alive.
    pub fn landmark_count(&self) -> usize {
        self.alive
    }

    /// Observations held.
    pub fn observation_count(&self) -> usize {
        usize::try_from(self.obs_head - self.obs_tail).unwrap_or(usize::MAX)
    }

    /// What the map did so far.
    pub fn stats(&self) -> MapStats {
        self.stats
    }

    /// The id of the oldest keyframe held, when one is.
    pub fn oldest_id(&self) -> Option<u32> {
        (!self.is_empty()).then_some(self.oldest)
    }

    /// The id of the newest keyframe, when one is held.
    pub fn newest_id(&self) -> Option<u32> {
        (!self.is_empty()).then(|| self.next_id.wrapping_sub(1))
    }

    /// True when keyframe `id` is held.
    pub fn contains(&self, id: u32) -> bool {
        id.wrapping_sub(self.oldest) < self.next_id.wrapping_sub(self.oldest)
    }

    fn keyframe_slot(&self, id: u32) -> Option<usize> {
        self.contains(id)
            .then(|| ring_slot(u64::from(id), self.keyframes.len()))
    }

    /// Keyframe `id`, when held.
    pub fn keyframe(&self, id: u32) -> Option<&KeyframeRecord> {
        self.keyframes.get(self.keyframe_slot(id)?)
    }

    /// The newest keyframe.
    pub fn newest(&self) -> Option<&KeyframeRecord> {
        self.keyframe(self.newest_id()?)
    }

    /// The keyframes held, oldest first.
    pub fn keyframes(&self) -> impl Iterator<Item = &KeyframeRecord> {
        let (oldest, n) = (self.oldest, self.next_id.wrapping_sub(self.oldest));
        (0..n).filter_map(move |i| self.keyframe(oldest.wrapping_add(i)))
    }

    /// Moves keyframe `id` to `world_from_camera`; false when it is not held.
    pub fn set_pose(&mut self, id: u32, world_from_camera: Pose) -> bool {
        match self
            .keyframe_slot(id)
            .and_then(|s| self.keyframes.get_mut(s))
        {
            Some(k) => {
                k.world_from_camera = world_from_camera;
                true
            }
            None => false,
        }
    }

    /// The observations of keyframe `id` (its points, in order); empty when not held.
    pub fn observations_of(&self, id: u32) -> impl Iterator<Item = &MapObservation> {
        let (first, n) = match self.keyframe(id) {
            Some(k) => (k.first_observation, u64::from(k.observations)),
            None => (0, 0),
        };
        let len = self.observations.len();
        (first..first + n).filter_map(move |a| self.observations.get(ring_slot(a, len)))
    }

    /// Observation `point` of keyframe `id`, to change (its landmark link is kept by
    /// [`KeyframeMap::detach`] and [`KeyframeMap::fuse`], not here).
    pub fn observation(&self, id: u32, point: usize) -> Option<&MapObservation> {
        let slot = self.observation_slot(id, point)?;
        self.observations.get(slot)
    }

    fn observation_slot(&self, id: u32, point: usize) -> Option<usize> {
        let k = self.keyframe(id)?;
        let point = u64::try_from(point).ok()?;
        (point < u64::from(k.observations))
            .then(|| ring_slot(k.first_observation + point, self.observations.len()))
    }

    /// Sets the dynamic probability of observation `point` of keyframe `id` to at least `p`,
    /// and its landmark's too; false when there is no such observation.
    pub fn raise_dynamic_probability(&mut self, id: u32, point: usize, p: U0F8) -> bool {
        let Some(slot) = self.observation_slot(id, point) else {
            return false;
        };
        let Some(o) = self.observations.get_mut(slot) else {
            return false;
        };
        o.dynamic_probability = o.dynamic_probability.max(p);
        let lm = o.landmark;
        if let Some(l) = self.landmark_mut(lm) {
            l.dynamic_probability = l.dynamic_probability.max(p);
        }
        true
    }

    /// Landmark `slot`, when alive.
    pub fn landmark(&self, slot: u32) -> Option<&Landmark> {
        self.landmarks
            .get(usize::try_from(slot).ok()?)
            .filter(|l| l.is_alive())
    }

    /// Landmark `slot`, when alive, to change.
    pub fn landmark_mut(&mut self, slot: u32) -> Option<&mut Landmark> {
        self.landmarks
            .get_mut(usize::try_from(slot).ok()?)
            .filter(|l| l.is_alive())
    }

    /// The alive landmarks with their slots.
    pub fn landmarks(&self) -> impl Iterator<Item = (u32, &Landmark)> {
        self.landmarks
            .iter()
            .enumerate()
            .filter(|(_, l)| l.is_alive())
            .filter_map(|(i, l)| Some((u32::try_from(i).ok()?, l)))
    }

    /// A new search stamp for the landmarks' scratch marks (all marks are reset when the
    /// stamp wraps).
    pub(crate) fn next_mark(&mut self) -> u32 {
        self.mark = self.mark.wrapping_add(1);
        if self.mark == 0 {
            for l in self.landmarks.iter_mut() {
                l.mark = 0;
            }
            self.mark = 1;
        }
        self.mark
    }

    /// Marks landmark `slot` with `stamp`; returns false when it was already marked with it
    /// or is not alive.
    pub(crate) fn mark_landmark(&mut self, slot: u32, stamp: u32) -> bool {
        match self.landmark_mut(slot) {
            Some(l) if l.mark != stamp => {
                l.mark = stamp;
                true
            }
            _ => false,
        }
    }

    /// Marks every landmark keyframe `id` observes with a new search stamp; returns the stamp
    /// and how many landmarks it marked.
    pub(crate) fn mark_landmarks_of(&mut self, id: u32) -> (u32, usize) {
        let stamp = self.next_mark();
        let n = self.keyframe(id).map_or(0, |k| usize::from(k.observations));
        let mut marked = 0;
        for i in 0..n {
            let lm = self.observation(id, i).map_or(NO_LANDMARK, |o| o.landmark);
            marked += usize::from(self.mark_landmark(lm, stamp));
        }
        (stamp, marked)
    }

    /// Sets landmark `slot`'s scratch index.
    pub(crate) fn set_scratch(&mut self, slot: u32, value: u32) {
        if let Some(l) = self.landmark_mut(slot) {
            l.scratch = value;
        }
    }

    /// Landmark `slot`'s scratch index when it carries `stamp`.
    pub(crate) fn scratch_if_marked(&self, slot: u32, stamp: u32) -> Option<u32> {
        self.landmark(slot)
            .filter(|l| l.mark == stamp)
            .map(|l| l.scratch)
    }

    /// True when landmark `slot` carries `stamp`.
    pub(crate) fn is_marked(&self, slot: u32, stamp: u32) -> bool {
        self.landmark(slot).is_some_and(|l| l.mark == stamp)
    }

    /// Inserts a keyframe made from tracker frame `frame` at `world_from_camera`, with one
    /// observation per point of `points` (in the keyframe's point order), retiring the oldest
    /// keyframes first when the rings are full. A point associated with an alive landmark that
    /// this keyframe does not already observe joins it; any other makes a new landmark at its
    /// world position, or none when no slot is free (counted). Fails only when the points
    /// cannot fit even in an empty map (more than the observation capacity or `u16::MAX`).
    pub fn insert_keyframe(
        &mut self,
        frame: u32,
        world_from_camera: Pose,
        points: impl ExactSizeIterator<Item = NewObservation>,
    ) -> Result<InsertReport, Error> {
        let n = points.len();
        if n > self.observations.len() || u16::try_from(n).is_err() {
            return Err(Error::BadParameter(
                "keyframe map: more points in one keyframe than the observation ring holds",
            ));
        }
        let mut report = InsertReport::default();
        while self.len() >= self.keyframes.len()
            || self.observation_count() + n > self.observations.len()
        {
            if !self.retire_oldest() {
                break;
            }
            report.retired = report.retired.saturating_add(1);
        }
        let id = self.next_id;
        let slot = ring_slot(u64::from(id), self.keyframes.len());
        let first = self.obs_head;
        let obs_len = self.observations.len();
        for p in points {
            let joined = match p.landmark {
                Some(lm) => match self.landmark_mut(lm) {
                    Some(l) if l.last_keyframe != id => {
                        l.observations = l.observations.saturating_add(1);
                        l.last_keyframe = id;
                        l.descriptor = p.descriptor;
                        l.level = p.level;
                        l.dynamic_probability = l.dynamic_probability.max(p.dynamic_probability);
                        Some(lm)
                    }
                    _ => None,
                },
                None => None,
            };
            let landmark = match joined {
                Some(lm) => {
                    report.associated = report.associated.saturating_add(1);
                    self.stats.associations = self.stats.associations.saturating_add(1);
                    lm
                }
                None => match self.allocate_landmark(&p, id) {
                    Some(lm) => {
                        report.created = report.created.saturating_add(1);
                        lm
                    }
                    None => {
                        report.refused = report.refused.saturating_add(1);
                        NO_LANDMARK
                    }
                },
            };
            if let Some(o) = self.observations.get_mut(ring_slot(self.obs_head, obs_len)) {
                *o = MapObservation {
                    landmark,
                    pixel: p.pixel,
                    depth_m: p.depth_m,
                    level: p.level,
                    dynamic_probability: p.dynamic_probability,
                };
            }
            self.obs_head += 1;
        }
        if let Some(k) = self.keyframes.get_mut(slot) {
            *k = KeyframeRecord {
                id,
                frame,
                world_from_camera,
                first_observation: first,
                // n <= u16::MAX, checked above.
                observations: u16::try_from(self.obs_head - first).unwrap_or(u16::MAX),
            };
        }
        self.next_id = self.next_id.wrapping_add(1);
        self.stats.keyframes_inserted = self.stats.keyframes_inserted.saturating_add(1);
        report.id = id;
        Ok(report)
    }

    /// A free landmark slot for `p`, first seen by keyframe `id`.
    fn allocate_landmark(&mut self, p: &NewObservation, id: u32) -> Option<u32> {
        let len = self.landmarks.len();
        if self.alive >= len {
            self.stats.landmarks_refused = self.stats.landmarks_refused.saturating_add(1);
            return None;
        }
        for step in 0..len {
            let i = (self.free_cursor + step) % len;
            let Some(l) = self.landmarks.get_mut(i) else {
                continue;
            };
            if l.is_alive() {
                continue;
            }
            *l = Landmark {
                world: p.world,
                descriptor: p.descriptor,
                level: p.level,
                observations: 1,
                reference_keyframe: id,
                last_keyframe: id,
                credibility: CredibilityHistory::EMPTY,
                dynamic_probability: p.dynamic_probability,
                rejected: false,
                mark: 0,
                scratch: 0,
            };
            self.free_cursor = (i + 1) % len;
            self.alive += 1;
            self.stats.landmarks_created = self.stats.landmarks_created.saturating_add(1);
            return u32::try_from(i).ok();
        }
        self.stats.landmarks_refused = self.stats.landmarks_refused.saturating_add(1);
        None
    }

    /// Removes one observation from landmark `lm`, freeing it when it was the last.
    fn release_landmark(&mut self, lm: u32) {
        let Some(l) = self.landmark_mut(lm) else {
            return;
        };
        l.observations -= 1;
        if l.observations == 0 {
            *l = Landmark::EMPTY;
            self.alive = self.alive.saturating_sub(1);
            self.stats.landmarks_freed = self.stats.landmarks_freed.saturating_add(1);
        }
    }

    /// Retires the oldest keyframe with its observations, freeing the landmarks it leaves
    /// unseen; false when the map is empty.
    pub fn retire_oldest(&mut self) -> bool {
        let Some(k) = self.keyframe(self.oldest).copied() else {
            return false;
        };
        let len = self.observations.len();
        for a in k.first_observation..k.first_observation + u64::from(k.observations) {
            let lm = self
                .observations
                .get(ring_slot(a, len))
                .map_or(NO_LANDMARK, |o| o.landmark);
            self.release_landmark(lm);
        }
        self.obs_tail = k.first_observation + u64::from(k.observations);
        self.oldest = self.oldest.wrapping_add(1);
        self.stats.keyframes_retired = self.stats.keyframes_retired.saturating_add(1);
        true
    }

    /// Detaches observation `point` of keyframe `id` from its landmark (an outlier): with a
    /// depth it becomes a landmark of its own at `world`, otherwise it observes nothing.
    /// Returns false when there is no such attached observation.
    pub fn detach(&mut self, id: u32, point: usize, world: [f32; 3]) -> bool {
        let Some(slot) = self.observation_slot(id, point) else {
            return false;
        };
        let Some(o) = self.observations.get(slot).copied() else {
            return false;
        };
        let Some(l) = self.landmark(o.landmark).copied() else {
            return false;
        };
        if l.observations <= 1 {
            // Already a landmark of its own.
            return false;
        }
        self.release_landmark(o.landmark);
        self.stats.detached = self.stats.detached.saturating_add(1);
        let own = if o.depth_m > 0.0 {
            let p = NewObservation {
                landmark: None,
                world,
                pixel: o.pixel,
                depth_m: o.depth_m,
                level: o.level,
                descriptor: l.descriptor,
                dynamic_probability: o.dynamic_probability,
            };
            self.allocate_landmark(&p, id).unwrap_or(NO_LANDMARK)
        } else {
            NO_LANDMARK
        };
        if let Some(o) = self.observations.get_mut(slot) {
            o.landmark = own;
        }
        true
    }

    /// Fuses landmark `drop` into `keep` (the same world point found twice): every
    /// observation of `drop` observes `keep`, except where a keyframe already observes
    /// `keep`, whose observation of `drop` is detached. Returns the observations moved.
    pub fn fuse(&mut self, keep: u32, drop: u32) -> usize {
        if keep == drop || self.landmark(keep).is_none() || self.landmark(drop).is_none() {
            return 0;
        }
        let mut moved = 0;
        let ids = (self.oldest, self.next_id.wrapping_sub(self.oldest));
        for i in 0..ids.1 {
            let id = ids.0.wrapping_add(i);
            let Some(k) = self.keyframe(id).copied() else {
                continue;
            };
            let len = self.observations.len();
            let range = k.first_observation..k.first_observation + u64::from(k.observations);
            let sees_keep = range.clone().any(|a| {
                self.observations
                    .get(ring_slot(a, len))
                    .is_some_and(|o| o.landmark == keep)
            });
            for a in range {
                let s = ring_slot(a, len);
                if self.observations.get(s).map(|o| o.landmark) != Some(drop) {
                    continue;
                }
                self.release_landmark(drop);
                let to = if sees_keep { NO_LANDMARK } else { keep };
                if !sees_keep {
                    if let Some(l) = self.landmark_mut(keep) {
                        l.observations = l.observations.saturating_add(1);
                        l.last_keyframe = l.last_keyframe.max(id);
                    }
                    moved += 1;
                }
                if let Some(o) = self.observations.get_mut(s) {
                    o.landmark = to;
                }
            }
        }
        self.stats.fused = self.stats.fused.saturating_add(1);
        moved
    }

    /// Counts the rejection of a landmark by the commit rule and marks it.
    pub fn reject(&mut self, slot: u32) -> bool {
        match self.landmark_mut(slot) {
            Some(l) if !l.rejected => {
                l.rejected = true;
                self.stats.rejected = self.stats.rejected.saturating_add(1);
                true
            }
            _ => false,
        }
    }

    /// The id the next keyframe gets (for the saver).
    pub(crate) fn next_id(&self) -> u32 {
        self.next_id
    }

    /// The storage, to overwrite (for the loader, which then calls
    /// [`KeyframeMap::set_loaded`]).
    pub(crate) fn storage_mut(
        &mut self,
    ) -> (
        &mut [KeyframeRecord],
        &mut [Landmark],
        &mut [MapObservation],
    ) {
        (self.keyframes, self.landmarks, self.observations)
    }

    /// Sets the counters after the loader wrote, into cleared storage, the keyframes
    /// `next_id - keyframes .. next_id` (each in its ring slot), `observations` observations
    /// from absolute index 0 and `landmarks` landmarks in slots `0..landmarks`.
    pub(crate) fn set_loaded(
        &mut self,
        next_id: u32,
        keyframes: u32,
        observations: u64,
        landmarks: usize,
    ) {
        self.oldest = next_id.wrapping_sub(keyframes);
        self.next_id = next_id;
        self.obs_tail = 0;
        self.obs_head = observations;
        self.alive = landmarks;
        self.free_cursor = landmarks % self.landmarks.len().max(1);
    }

    /// The keyframes that share landmarks with keyframe `id`, with how many, most shared
    /// first, into `out` (cleared first; the best `out.capacity()` are kept). Returns the
    /// number found (which may exceed the capacity).
    pub fn covisible<const M: usize>(
        &mut self,
        id: u32,
        out: &mut heapless::Vec<(u32, u16), M>,
    ) -> usize {
        out.clear();
        if !self.contains(id) {
            return 0;
        }
        let (stamp, _) = self.mark_landmarks_of(id);
        let mut found = 0;
        let (oldest, count) = (self.oldest, self.next_id.wrapping_sub(self.oldest));
        for i in 0..count {
            let other = oldest.wrapping_add(i);
            if other == id {
                continue;
            }
            let shared = self
                .observations_of(other)
                .filter(|o| self.is_marked(o.landmark, stamp))
                .count();
            if shared == 0 {
                continue;
            }
            found += 1;
            let c = u16::try_from(shared).unwrap_or(u16::MAX);
            // Most shared first, then the newer keyframe.
            insert_ranked(out, (other, c), M, |a, b| {
                a.1 > b.1 || (a.1 == b.1 && a.0 > b.0)
            });
        }
        found
    }
}

/// Inserts `item` into `out`, kept in order with the best first (`better(a, b)`: `a` goes
/// before `b`), keeping at most `limit` items (and at most `M`): the weakest is dropped.
pub(crate) fn insert_ranked<T, const M: usize>(
    out: &mut heapless::Vec<T, M>,
    item: T,
    limit: usize,
    better: impl Fn(&T, &T) -> bool,
) {
    let limit = limit.min(M);
    let pos = out
        .iter()
        .position(|x| better(&item, x))
        .unwrap_or(out.len());
    if pos >= limit {
        return;
    }
    if out.len() >= limit {
        out.pop();
    }
    // Room was made above.
    let _ = out.insert(pos, item);
}

#[cfg(test)]
mod tests;
