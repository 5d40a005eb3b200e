//! Stage 2 of an ordinary frame, the flow: pyramidal Lucas-Kanade moves every point from
//! where it was in the previous frame to where it is in this one, starting at its prediction,
//! with the forward-backward check of [`crate::flow::track_points`].

use crate::config::LkConfig;
use crate::flow::track_points;
use crate::image::{FrameAccess, Pyramid};
use crate::tracking::correspondence::CorrespondenceSet;
use crate::Error;

/// Tracks the set's points from `previous` into `current` and keeps those the flow tracked,
/// each at its new pixel. Returns how many are left; fails only on pyramids of different sizes
/// or an out-of-range `lk`.
pub fn track_flow<F: FrameAccess, const N: usize>(
    previous: &Pyramid<'_, F>,
    current: &Pyramid<'_, F>,
    lk: &LkConfig,
    set: &mut CorrespondenceSet<N>,
) -> Result<usize, Error> {
    let (from, guesses, out) = set.flow_io();
    track_points(previous, current, lk, from, Some(guesses), out)?;
    set.accept_flow();
    Ok(set.retain_passed())
}
