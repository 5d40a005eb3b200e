//! The records of the keyframe map: a keyframe, a landmark and one observation of a landmark
//! by a keyframe, each a fixed-size value kept in storage the caller owns.

use fixed::types::U0F8;

use crate::features::brief::Descriptor;
use crate::geometry::se3::Pose;

/// Marks an observation whose landmark was detached (an outlier the bundle adjustment
/// excluded), or a free landmark slot's reference keyframe.
pub const NO_LANDMARK: u32 = u32::MAX;

/// Credibility records a landmark keeps for the commit rule (the AGH study's Eq. 8 takes the
/// mean over the last `T` frames, `T` from 12 to 18): the last 16.
pub const CREDIBILITY_RECORDS: usize = 16;

/// A keyframe of the map: its pose and where its observations are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyframeRecord {
    /// The keyframe's id in the map: 0 for the first, then one more for each keyframe.
    pub id: u32,
    /// Sequence number of the tracker frame it was made from.
    pub frame: u32,
    /// Pose of the keyframe camera in the world (camera to world).
    pub world_from_camera: Pose,
    /// Absolute index of its first observation in the observation ring.
    pub(crate) first_observation: u64,
    /// Its observations, one per keyframe point, in the keyframe's point order.
    pub observations: u16,
}

impl KeyframeRecord {
    /// A record holding nothing (storage before use).
    pub const EMPTY: Self = Self {
        id: 0,
        frame: 0,
        world_from_camera: Pose::IDENTITY,
        first_observation: 0,
        observations: 0,
    };

    /// Storage before use with all zero bytes (its rotation too, which is no rotation), so
    /// that a `static` array of records is `.bss`, not `.data` like one of
    /// [`KeyframeRecord::EMPTY`]. The map reads a record only after it has written it.
    pub const ZEROED: Self = Self {
        id: 0,
        frame: 0,
        world_from_camera: Pose::new(
            nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
                0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            )),
            nalgebra::Vector3::new(0.0, 0.0, 0.0),
        ),
        first_observation: 0,
        observations: 0,
    };
}

/// The last [`CREDIBILITY_RECORDS`] credibility weights of a landmark's observations, one per
/// bundle adjustment that saw it, as `U0F8` (0 to 255/256).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CredibilityHistory {
    weights: [U0F8; CREDIBILITY_RECORDS],
    /// Records held (at most [`CREDIBILITY_RECORDS`]).
    len: u8,
    /// Slot of the next record.
    next: u8,
}

impl CredibilityHistory {
    /// No records.
    pub const EMPTY: Self = Self {
        weights: [U0F8::ZERO; CREDIBILITY_RECORDS],
        len: 0,
        next: 0,
    };

    /// Records a weight (clamped to `0..=255/256`), replacing the oldest when full.
    pub fn record(&mut self, weight: f32) {
        let w = if weight.is_finite() {
            U0F8::saturating_from_num(weight.max(0.0))
        } else {
            U0F8::ZERO
        };
        if let Some(slot) = self.weights.get_mut(usize::from(self.next)) {
            *slot = w;
        }
        self.next = if usize::from(self.next) + 1 >= CREDIBILITY_RECORDS {
            0
        } else {
            self.next + 1
        };
        if usize::from(self.len) < CREDIBILITY_RECORDS {
            self.len += 1;
        }
    }

    /// Records held.
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }

    /// The raw state, to save: the weights' bits (slot order), the records held and the slot
    /// of the next record.
    pub(crate) fn raw(&self) -> ([u8; CREDIBILITY_RECORDS], u8, u8) {
        (self.weights.map(|w| w.to_bits()), self.len, self.next)
    }

    /// The history of a raw state [`CredibilityHistory::raw`] gave; `None` unless `len` is
    /// at most [`CREDIBILITY_RECORDS`], `next` is a slot, and `next == len` while not full
    /// (the only states [`CredibilityHistory::record`] reaches).
    pub(crate) fn from_raw(weights: [u8; CREDIBILITY_RECORDS], len: u8, next: u8) -> Option<Self> {
        let (l, n) = (usize::from(len), usize::from(next));
        let valid = l <= CREDIBILITY_RECORDS
            && n < CREDIBILITY_RECORDS
            && (l == CREDIBILITY_RECORDS || n == l);
        valid.then(|| Self {
            weights: weights.map(U0F8::from_bits),
            len,
            next,
        })
    }

    /// True before the first record.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Mean of the records held (0 with none). The full weight 1 is stored as 255/256, so a
    /// landmark weighted 1 throughout has a mean of 0.996.
    pub fn mean(&self) -> f32 {
        let n = self.len();
        if n == 0 {
            return 0.0;
        }
        let sum: u32 = self
            .weights
            .iter()
            .take(n)
            .map(|w| u32::from(w.to_bits()))
            .sum();
        sum as f32 / (256.0 * n as f32)
    }
}

/// A landmark: a world point seen by one keyframe or more.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Landmark {
    /// Position in the world frame, metres.
    pub world: [f32; 3],
    /// Rotated BRIEF descriptor of its newest observation.
    pub descriptor: Descriptor,
    /// Pyramid level of its newest observation.
    pub level: u8,
    /// Observations of it held in the map (0: the slot is free).
    pub observations: u16,
    /// Id of the keyframe that made it (its reference keyframe).
    pub reference_keyframe: u32,
    /// Id of the newest keyframe that observed it.
    pub last_keyframe: u32,
    /// Its observations' credibility weights (the AGH study's Eq. 8).
    pub credibility: CredibilityHistory,
    /// Largest dynamic probability of its observations (0 to 1).
    pub dynamic_probability: U0F8,
    /// Refused by the commit rule: its mean credibility stayed below the threshold, so it is
    /// neither associated again nor saved.
    pub rejected: bool,
    /// Scratch stamp of the map's searches (not part of the landmark's state).
    pub(crate) mark: u32,
    /// Scratch: its index in the problem being built, valid while `mark` is that search's.
    pub(crate) scratch: u32,
}

impl Landmark {
    /// A free slot.
    pub const EMPTY: Self = Self {
        world: [0.0; 3],
        descriptor: Descriptor([0; 8]),
        level: 0,
        observations: 0,
        reference_keyframe: NO_LANDMARK,
        last_keyframe: 0,
        credibility: CredibilityHistory::EMPTY,
        dynamic_probability: U0F8::ZERO,
        rejected: false,
        mark: 0,
        scratch: 0,
    };

    /// Storage before use with all zero bytes (a free slot, but with reference keyframe 0
    /// where [`Landmark::EMPTY`] has [`NO_LANDMARK`]), so that a `static` array of them is
    /// `.bss`, not `.data`. [`crate::map::keyframe_map::KeyframeMap::new`] makes every slot
    /// [`Landmark::EMPTY`] first.
    pub const ZEROED: Self = Self {
        reference_keyframe: 0,
        ..Self::EMPTY
    };

    /// True when the slot holds a landmark.
    pub fn is_alive(&self) -> bool {
        self.observations > 0
    }
}

/// One observation of a landmark by a keyframe: where the keyframe saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MapObservation {
    /// Slot of the landmark, [`NO_LANDMARK`] when detached.
    pub landmark: u32,
    /// Level-0 pixel.
    pub pixel: [f32; 2],
    /// Measured depth, metres (0: none).
    pub depth_m: f32,
    /// Pyramid level it was detected on.
    pub level: u8,
    /// The dynamic probability of the keyframe point (the rejection's vote score while it
    /// was tracked, or the dynamic prior), 0 to 1.
    pub dynamic_probability: U0F8,
}

impl MapObservation {
    /// An observation of nothing (storage before use).
    pub const EMPTY: Self = Self {
        landmark: NO_LANDMARK,
        pixel: [0.0; 2],
        depth_m: 0.0,
        level: 0,
        dynamic_probability: U0F8::ZERO,
    };

    /// Storage before use with all zero bytes (landmark slot 0 where
    /// [`MapObservation::EMPTY`] has [`NO_LANDMARK`]), so that a `static` array of them is
    /// `.bss`, not `.data`. The map reads an observation only after it has written it.
    pub const ZEROED: Self = Self {
        landmark: 0,
        ..Self::EMPTY
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn credibility_mean_is_over_the_last_records() {
        let mut h = CredibilityHistory::EMPTY;
        assert_eq!(h.mean(), 0.0);
        h.record(0.5);
        h.record(1.0);
        assert_eq!(h.len(), 2);
        assert!((h.mean() - (128.0 + 255.0) / 512.0).abs() < 1e-6);
        // 20 records of 0: only the last 16 count.
        for _ in 0..20 {
            h.record(0.0);
        }
        assert_eq!(h.len(), CREDIBILITY_RECORDS);
        assert_eq!(h.mean(), 0.0);
        h.record(f32::NAN);
        h.record(-3.0);
        assert_eq!(h.mean(), 0.0);
    }
}
