//! What the dynamic-point rejection did with each point of the last frame, kept for whoever
//! evaluates it (precision and recall against a mask of moving objects) and for the stages
//! after it (which keyframe points moved, which image cells a new keyframe avoids).

use fixed::types::U0F8;

use crate::geometry::Point2;

/// Which stage of the dynamic-point rejection removed a point, if any.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Fate {
    /// It passed every stage.
    Kept,
    /// The external prior marked it as moving.
    Prior,
    /// The triangle voting removed it.
    Voting,
    /// It lay too far from its epipolar line.
    Epipolar,
}

impl Fate {
    /// Whether a stage removed the point.
    pub const fn removed(self) -> bool {
        !matches!(self, Fate::Kept)
    }

    /// Whether the point was found moving (by the prior or the voting; the epipolar filter
    /// also removes plain mismatches).
    pub const fn moving(self) -> bool {
        matches!(self, Fate::Prior | Fate::Voting)
    }
}

/// One point as the dynamic-point rejection left it.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PointFate {
    /// Index of the point in its keyframe.
    pub landmark: u16,
    /// Where the flow put it this frame, level-0 pixels.
    pub pixel: Point2,
    /// Its dynamic score (255 bits = surely moving).
    pub score: U0F8,
    /// What happened to it.
    pub fate: Fate,
}
