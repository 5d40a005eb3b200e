//! The dynamic-point rejection measured against a mask of moving objects: which of the points
//! it removed lie on a moving object (precision) and which of the points on moving objects it
//! removed (recall), per frame and over a run.
//!
//! A point is on a moving object when the mask is non-zero at the pixel nearest to where the
//! flow put it in this frame (the synthetic renderer's `mask/`, 255 where a moving object is
//! seen). The points counted are those that reached the rejection (after orientation
//! culling); "removed" counts every stage of the rejection (prior, voting, epipolar filter),
//! and the voting's and the epipolar filter's shares are kept apart.

use std::path::{Path, PathBuf};

use slam_core::tracking::{Fate, PointFate};

use crate::dataset::list::read_file_list;
use crate::error::Result;

/// How each kind of point fared on one frame or summed over frames.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RejectionTally {
    /// Frames counted.
    pub frames: usize,
    /// Points that reached the rejection.
    pub points: usize,
    /// Of them, on a moving object.
    pub on_mask: usize,
    /// Points removed by any stage.
    pub removed: usize,
    /// Of them, on a moving object.
    pub removed_on_mask: usize,
    /// Points removed by the prior or the voting.
    pub voted: usize,
    /// Of them, on a moving object.
    pub voted_on_mask: usize,
    /// Points removed by the epipolar filter.
    pub epipolar: usize,
    /// Of them, on a moving object.
    pub epipolar_on_mask: usize,
}

impl RejectionTally {
    /// The tally of one frame's `record` against its `mask` (`width` pixels a row).
    pub fn from_record(record: &[PointFate], mask: &[u8], width: usize) -> Self {
        let on = |f: &PointFate| on_mask(f, mask, width);
        let mut t = RejectionTally {
            frames: 1,
            ..Self::default()
        };
        for f in record {
            let m = on(f);
            t.points += 1;
            t.on_mask += usize::from(m);
            if f.fate.removed() {
                t.removed += 1;
                t.removed_on_mask += usize::from(m);
            }
            match f.fate {
                Fate::Prior | Fate::Voting => {
                    t.voted += 1;
                    t.voted_on_mask += usize::from(m);
                }
                Fate::Epipolar => {
                    t.epipolar += 1;
                    t.epipolar_on_mask += usize::from(m);
                }
                Fate::Kept => {}
            }
        }
        t
    }

    /// Adds `other`'s counts.
    pub fn add(&mut self, other: &Self) {
        self.frames += other.frames;
        self.points += other.points;
        self.on_mask += other.on_mask;
        self.removed += other.removed;
        self.removed_on_mask += other.removed_on_mask;
        self.voted += other.voted;
        self.voted_on_mask += other.voted_on_mask;
        self.epipolar += other.epipolar;
        self.epipolar_on_mask += other.epipolar_on_mask;
    }

    /// Share of the removed points that were on a moving object (`None` when none was removed).
    pub fn precision(&self) -> Option<f64> {
        ratio(self.removed_on_mask, self.removed)
    }

    /// Share of the points on moving objects that were removed (`None` when there were none).
    pub fn recall(&self) -> Option<f64> {
        ratio(self.removed_on_mask, self.on_mask)
    }

    /// Precision of the prior and the voting alone.
    pub fn voting_precision(&self) -> Option<f64> {
        ratio(self.voted_on_mask, self.voted)
    }

    /// Recall of the prior and the voting alone.
    pub fn voting_recall(&self) -> Option<f64> {
        ratio(self.voted_on_mask, self.on_mask)
    }
}

/// Whether `point` lies on `mask` (`width` pixels a row; non-zero = moving) at its nearest
/// pixel.
pub fn on_mask(point: &PointFate, mask: &[u8], width: usize) -> bool {
    let [x, y] = point.pixel.to_f32();
    let (x, y) = (x.round(), y.round());
    x >= 0.0
        && y >= 0.0
        && (x as usize) < width
        && mask
            .get(y as usize * width + x as usize)
            .is_some_and(|&m| m > 0)
}

fn ratio(a: usize, b: usize) -> Option<f64> {
    (b > 0).then(|| a as f64 / b as f64)
}

/// The masks of moving objects listed in a TUM folder's `mask.txt` (as `slam synth` writes
/// them), by timestamp.
#[derive(Debug, Clone)]
pub struct MaskList {
    entries: Vec<(f64, PathBuf)>,
}

impl MaskList {
    /// The list of `dir/mask.txt`, `None` when there is no such file. A malformed list is an
    /// error naming its file and line.
    pub fn open(dir: &Path) -> Result<Option<Self>> {
        let path = dir.join("mask.txt");
        if !path.is_file() {
            return Ok(None);
        }
        let list = read_file_list(&path)?;
        let mut entries: Vec<(f64, PathBuf)> = list
            .entries
            .iter()
            .filter_map(|e| e.fields.first().map(|f| (e.stamp, dir.join(f))))
            .collect();
        entries.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(Some(Self { entries }))
    }

    /// The mask nearest in time to `stamp`, within `max_difference` seconds.
    pub fn at(&self, stamp: f64, max_difference: f64) -> Option<&Path> {
        let i = self.entries.partition_point(|(s, _)| *s < stamp);
        [i.checked_sub(1), Some(i)]
            .into_iter()
            .flatten()
            .filter_map(|j| self.entries.get(j))
            .filter(|(s, _)| (s - stamp).abs() <= max_difference)
            .min_by(|a, b| (a.0 - stamp).abs().total_cmp(&(b.0 - stamp).abs()))
            .map(|(_, p)| p.as_path())
    }

    /// Number of masks listed.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when the list is empty.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use slam_core::geometry::Point2;

    fn fate(x: f32, y: f32, fate: Fate) -> PointFate {
        PointFate {
            landmark: 0,
            pixel: Point2::from_f32(x, y),
            score: fixed::types::U0F8::ZERO,
            fate,
        }
    }

    #[test]
    fn precision_and_recall_count_points_against_the_mask() {
        // A 4x2 mask, moving on the right half.
        let mask = [0, 0, 255, 255, 0, 0, 255, 255];
        let record = [
            fate(2.2, 0.0, Fate::Voting),   // on, removed
            fate(3.0, 1.0, Fate::Kept),     // on, kept
            fate(0.0, 1.0, Fate::Voting),   // off, removed
            fate(1.0, 0.0, Fate::Kept),     // off, kept
            fate(3.4, 0.6, Fate::Epipolar), // on (3, 1), removed
            fate(9.0, 0.0, Fate::Kept),     // outside: off
        ];
        let t = RejectionTally::from_record(&record, &mask, 4);
        assert_eq!(
            (t.points, t.on_mask, t.removed, t.removed_on_mask),
            (6, 3, 3, 2)
        );
        assert_eq!(
            (t.voted, t.voted_on_mask, t.epipolar, t.epipolar_on_mask),
            (2, 1, 1, 1)
        );
        assert_eq!(t.precision(), Some(2.0 / 3.0));
        assert_eq!(t.recall(), Some(2.0 / 3.0));
        assert_eq!(t.voting_precision(), Some(0.5));
        let mut sum = t;
        sum.add(&t);
        assert_eq!((sum.frames, sum.points, sum.removed_on_mask), (2, 12, 4));
        assert_eq!(RejectionTally::default().precision(), None);
    }

    #[test]
    fn masks_are_found_by_nearest_stamp() {
        let dir = std::env::temp_dir().join(format!("slam-masklist-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("mask.txt"),
            "# masks\n0.000000 mask/0.png\n0.033333 mask/1.png\n0.066667 mask/2.png\n",
        )
        .unwrap();
        let list = MaskList::open(&dir).unwrap().unwrap();
        assert_eq!(list.len(), 3);
        assert_eq!(
            list.at(0.0334, 0.01),
            Some(dir.join("mask/1.png").as_path())
        );
        assert_eq!(list.at(0.06, 0.01), Some(dir.join("mask/2.png").as_path()));
        assert_eq!(list.at(0.5, 0.01), None);
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(MaskList::open(&dir).unwrap().is_none());
    }
}
