//! Every buffer the tracker uses, in one struct the caller owns (embassy-net's
//! `StackResources` is the model): a `static` on firmware, a `Box` on a host.

use crate::tracking::monocular::PendingPoints;
use heapless::Vec;

use crate::features::extractor::extractor_scratch_bytes;
use crate::features::{Extractor, KeypointBuffer};
use crate::image::{FrameAccess, Pyramid};
use crate::tracking::correspondence::CorrespondenceSet;
use crate::tracking::dynamic::DynamicState;
use crate::tracking::keyframe::Keyframes;
use crate::tracking::relocalise::FrameDescriptor;

/// Bytes of pixel storage a tracker for `config`'s frames needs when it holds frames as `F`
/// says: two pyramids (the current and the previous frame; without level 0 for
/// [`crate::image::InPlace`]) and the FAST scratch. 0 for a frame size or pyramid the tracker
/// rejects.
pub const fn tracker_pixel_bytes<F: FrameAccess>(
    width: usize,
    height: usize,
    pyramid: &crate::config::PyramidConfig,
) -> usize {
    let one = Pyramid::<'static, F>::storage_bytes(width, height, pyramid);
    if one == 0 {
        return 0;
    }
    2 * one + extractor_scratch_bytes(width)
}

/// The tracker's buffers, apart from the pixels: `N` points per keyframe, `K` keyframes kept
/// for relocalisation, `C` extractor candidates.
#[derive(Debug)]
pub(crate) struct TrackerBuffers<const N: usize, const K: usize, const C: usize> {
    pub extractor: Extractor<C>,
    /// The keypoints of the last detection (keyframe or relocalisation).
    pub keypoints: KeypointBuffer<N>,
    pub keyframes: Keyframes<N, K>,
    /// The points being tracked.
    pub correspondences: CorrespondenceSet<N>,
    /// Keyframe creation: which keypoints are usable.
    pub usable: Vec<bool, N>,
    /// Relocalisation: the frame's descriptors.
    pub descriptors: Vec<FrameDescriptor, N>,
    /// Dynamic-point rejection: its scratch and what it did on the last frame.
    pub dynamic: DynamicState<N>,
    /// Monocular: the candidate points not yet triangulated.
    pub pending: PendingPoints<N>,
}

/// Every buffer of a tracker: its fixed-capacity state (`N` points per keyframe, `K`
/// keyframes kept for relocalisation, `C` extractor candidates) and `S`, the pixel storage of
/// its pyramids and detector scratch ([`tracker_pixel_bytes`] bytes for the frame size).
///
/// With `S = [u8; B]` it is made by the `const fn` [`TrackerResources::new`], so that it can
/// be a `static` (zeroed `.bss`, nothing written until used). On a host, give it a `Vec<u8>`
/// ([`TrackerResources::with_pixels`]) and keep it in a `Box`: at `N = 1000` it is about half
/// a megabyte.
#[derive(Debug)]
pub struct TrackerResources<const N: usize, const K: usize, const C: usize, S> {
    pub(crate) buffers: TrackerBuffers<N, K, C>,
    pub(crate) pixels: S,
}

impl<const N: usize, const K: usize, const C: usize, const B: usize>
    TrackerResources<N, K, C, [u8; B]>
{
    /// Resources with `B` bytes of pixel storage inline.
    pub const fn new() -> Self {
        Self::with_pixels([0; B])
    }
}

impl<const N: usize, const K: usize, const C: usize, const B: usize> Default
    for TrackerResources<N, K, C, [u8; B]>
{
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const K: usize, const C: usize, S: AsMut<[u8]>> TrackerResources<N, K, C, S> {
    /// Resources whose pixel storage is `pixels` (at least [`tracker_pixel_bytes`] bytes for
    /// the frames the tracker will take).
    pub const fn with_pixels(pixels: S) -> Self {
        Self {
            buffers: TrackerBuffers {
                extractor: Extractor::new(),
                keypoints: Vec::new(),
                keyframes: Keyframes::new(),
                correspondences: CorrespondenceSet::new(),
                usable: Vec::new(),
                descriptors: Vec::new(),
                dynamic: DynamicState::new(),
                pending: PendingPoints::new(),
            },
            pixels,
        }
    }
}
