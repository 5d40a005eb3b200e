//! The object tracker: corners in a box, followed by Lucas-Kanade, re-purified, and the box
//! moved by the corners' similarity transform; re-detection when the object is lost.
//!
//! Each frame, for every object being tracked:
//!
//! 1. its corners are tracked from the previous frame by pyramidal LK with the
//!    forward-backward check ([`crate::flow::lk::track_points`]), starting from the last
//!    frame's motion applied to them (constant velocity);
//! 2. each tracked corner is re-purified ([`super::repurify`]): the pixel of highest
//!    Shi-Tomasi response in the `N x N` window around flow's prediction;
//! 3. a similarity transform is fitted to the (previous, new) positions by RANSAC
//!    ([`super::similarity`]) and moves the box: its centre by the transform, its sides by
//!    the scale; the angle is accumulated;
//! 4. the object is lost when too few corners were tracked or are inliers
//!    ([`ObjectConfig::min_corners`]), when the inliers' RMS error is above
//!    [`ObjectConfig::max_residual_px`], when the scale jumps by more than
//!    [`ObjectConfig::max_scale_step`], or when the box leaves the image;
//! 5. outliers are dropped, and when fewer than [`ObjectConfig::replenish_below`] of the
//!    corners are left (and the frame was not mostly outliers) new corners are found in the
//!    box with its margin ([`super::corners`]).
//!
//! A lost object asks the [`Detector`] for a box every frame; when corners are found in it,
//! tracking resumes ([`ObjectState::Redetected`] for that frame) and the re-detection is
//! counted.
//!
//! Every buffer is in an [`ObjectResources`] the caller owns: `M` object slots of `N` corners
//! each, shared scratch and the pixels of two pyramids. As the RGB-D tracker's, the pyramids
//! either copy each frame into their level 0 ([`Copied`], the default) or use the frame itself
//! as level 0 ([`InPlace`]: [`ObjectTracker::process`] then borrows the frame for the
//! tracker's lifetime, and the pixel storage holds no frame).

use core::mem::swap;

use fixed::types::I16F16;

use crate::features::grid::CandidateBuffer;
use crate::flow::lk::{track_points, TrackStatus, TrackedPoint};
use crate::geometry::Point2;
use crate::image::{Copied, FrameAccess, ImageView, InPlace, Pyramid};
use crate::object::config::ObjectConfig;
use crate::object::corners::{detect_corners, CornerScratch};
use crate::object::detector::{Detector, ObjectBox, MIN_BOX_SIDE_PX};
use crate::object::repurify::{repurify, Refine, RepurifyConfig};
use crate::object::similarity::{ransac_similarity, Similarity, SimilarityFit};
use crate::Error;

/// Capacity of the candidate buffer of corner detection.
pub const OBJECT_CANDIDATES: usize = 1024;

/// Bytes of pixel storage an object tracker for `width x height` frames needs when it copies
/// them ([`Copied`]): two pyramids. 0 for a size or pyramid it rejects.
pub const fn object_pixel_bytes(
    width: usize,
    height: usize,
    pyramid: &crate::config::PyramidConfig,
) -> usize {
    2 * Pyramid::<'static, Copied>::storage_bytes(width, height, pyramid)
}

/// Bytes of pixel storage an object tracker for `width x height` frames needs when it reads
/// them in place ([`InPlace`]): two pyramids without level 0 (the frames themselves). 0 for a
/// size or pyramid it rejects.
pub const fn object_pixel_bytes_in_place(
    width: usize,
    height: usize,
    pyramid: &crate::config::PyramidConfig,
) -> usize {
    2 * Pyramid::<'static, InPlace>::storage_bytes(width, height, pyramid)
}

/// Where an object is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ObjectState {
    /// Not started.
    Idle,
    /// Tracked this frame.
    Tracking,
    /// Found again by the detector this frame, after a loss.
    Redetected,
    /// Lost: no box this frame; the detector is asked every frame.
    Lost,
}

/// A corner of an object: an identifier, unique within the object (numbered from 0 in the
/// order the corners were found), and its position in the current frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TrackedCorner {
    /// Identifier.
    pub id: u32,
    /// Position, level-0 pixels.
    pub position: Point2,
    /// A junction of the image structure, re-purified by [`Refine::GradientLines`] (and lost
    /// when it is no longer one); otherwise re-purified by the response's maximum.
    pub junction: bool,
}

/// One object's state, in fixed storage of `N` corners.
#[derive(Debug)]
pub struct ObjectSlot<const N: usize> {
    state: ObjectState,
    bbox: ObjectBox,
    angle: f32,
    motion: Similarity,
    corners: heapless::Vec<TrackedCorner, N>,
    fit: Option<SimilarityFit>,
    tracked: usize,
    next_id: u32,
    redetections: u32,
}

impl<const N: usize> ObjectSlot<N> {
    /// An idle slot.
    pub const fn new() -> Self {
        Self::with_motion(Similarity::IDENTITY)
    }

    /// A slot of all zero bytes (an idle one's motion is the identity, 1.0), so that resources
    /// in a `static` go to `.bss`: [`ObjectTracker::new`] makes every slot idle.
    const fn unset() -> Self {
        Self::with_motion(Similarity {
            a: 0.0,
            b: 0.0,
            tx: 0.0,
            ty: 0.0,
        })
    }

    const fn with_motion(motion: Similarity) -> Self {
        Self {
            state: ObjectState::Idle,
            bbox: ObjectBox::new(0.0, 0.0, 0.0, 0.0),
            angle: 0.0,
            motion,
            corners: heapless::Vec::new(),
            fit: None,
            tracked: 0,
            next_id: 0,
            redetections: 0,
        }
    }

    /// Corners it holds.
    pub fn corner_count(&self) -> usize {
        self.corners.len()
    }

    fn lose(&mut self) {
        self.state = ObjectState::Lost;
        self.corners.clear();
        self.fit = None;
        self.motion = Similarity::IDENTITY;
    }
}

impl<const N: usize> Default for ObjectSlot<N> {
    fn default() -> Self {
        Self::new()
    }
}

/// Scratch of one object's frame, shared by the objects.
#[derive(Debug)]
pub(crate) struct ObjectScratch<const N: usize> {
    prev: [Point2; N],
    guess: [Point2; N],
    next: [Point2; N],
    tracked: [TrackedPoint; N],
    inliers: [bool; N],
}

const ORIGIN: Point2 = Point2::new(I16F16::ZERO, I16F16::ZERO);

impl<const N: usize> ObjectScratch<N> {
    /// All zero bytes (so that resources in a `static` go to `.bss`): every entry is written
    /// before it is read.
    const fn new() -> Self {
        Self {
            prev: [ORIGIN; N],
            guess: [ORIGIN; N],
            next: [ORIGIN; N],
            tracked: [TrackedPoint {
                position: ORIGIN,
                status: TrackStatus::Tracked,
            }; N],
            inliers: [false; N],
        }
    }
}

/// Every buffer of an object tracker: `M` objects of up to `N` corners, the shared scratch,
/// and `S`, the pixels of its two pyramids ([`object_pixel_bytes`]). With `S = [u8; B]` it is
/// made by the `const fn` [`ObjectResources::new`], so that it can be a `static`.
#[derive(Debug)]
pub struct ObjectResources<const N: usize, const M: usize, S> {
    slots: [ObjectSlot<N>; M],
    scratch: ObjectScratch<N>,
    candidates: CandidateBuffer<OBJECT_CANDIDATES>,
    corner_scratch: CornerScratch,
    pixels: S,
}

impl<const N: usize, const M: usize, const B: usize> ObjectResources<N, M, [u8; B]> {
    /// Resources with `B` bytes of pixel storage inline.
    pub const fn new() -> Self {
        Self::with_pixels([0; B])
    }
}

impl<const N: usize, const M: usize, const B: usize> Default for ObjectResources<N, M, [u8; B]> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const M: usize, S: AsMut<[u8]>> ObjectResources<N, M, S> {
    /// Resources whose pixel storage is `pixels` (at least [`object_pixel_bytes`]).
    pub const fn with_pixels(pixels: S) -> Self {
        Self {
            slots: [const { ObjectSlot::unset() }; M],
            scratch: ObjectScratch::new(),
            candidates: CandidateBuffer::new(),
            corner_scratch: CornerScratch::new(),
            pixels,
        }
    }
}

/// What the tracker says about one object after a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ObjectOutput {
    /// Its state.
    pub state: ObjectState,
    /// Its box, when tracked or re-detected this frame (never a made-up one when lost).
    pub bbox: Option<ObjectBox>,
    /// In-plane rotation since it was started, radians.
    pub angle_rad: f32,
    /// Corners it holds now.
    pub corners: usize,
    /// Corners tracked into this frame by flow.
    pub tracked: usize,
    /// Inliers of this frame's similarity, and their RMS error (pixels).
    pub fit: Option<SimilarityFit>,
    /// Re-detections so far.
    pub redetections: u32,
}

/// The object tracker (see the module documentation): `M` objects of up to `N` corners,
/// over buffers borrowed from an [`ObjectResources`]; `F`: how frames are held, [`Copied`]
/// (the default) into its pyramids or borrowed [`InPlace`].
#[derive(Debug)]
pub struct ObjectTracker<'r, const N: usize, const M: usize, F: FrameAccess = Copied> {
    prev: Pyramid<'r, F>,
    cur: Pyramid<'r, F>,
    slots: &'r mut [ObjectSlot<N>; M],
    scratch: &'r mut ObjectScratch<N>,
    candidates: &'r mut CandidateBuffer<OBJECT_CANDIDATES>,
    corner_scratch: &'r mut CornerScratch,
    config: ObjectConfig,
    frame: u32,
    frames_seen: u32,
    /// The current pyramid holds a frame (not after a missing frame).
    have_frame: bool,
}

impl<'r, const N: usize, const M: usize> ObjectTracker<'r, N, M, Copied> {
    /// Takes the next frame, copying it into the current pyramid (the frame may change as soon
    /// as this returns): tracks every object into it, and asks `detector` for the lost ones.
    /// Fails with [`Error::SizeMismatch`], changing nothing, on a frame of another size than
    /// the configuration's.
    pub fn process<D: Detector>(
        &mut self,
        frame: &ImageView<'_>,
        detector: &mut D,
    ) -> Result<(), Error> {
        self.process_with((frame.width(), frame.height()), detector, |p| {
            p.rebuild(frame)
        })
    }
}

impl<'r, const N: usize, const M: usize> ObjectTracker<'r, N, M, InPlace> {
    /// Takes the next frame read in place: it becomes level 0 of the current pyramid without
    /// a copy, so it must stay unchanged while the tracker holds it as the previous frame
    /// (until the frame after this one is processed); borrowing it for `'r` makes the
    /// compiler check that. Tracks every object into it, and asks `detector` for the lost
    /// ones. Fails with [`Error::SizeMismatch`], changing nothing, on a frame of another size
    /// than the configuration's.
    pub fn process<D: Detector>(
        &mut self,
        frame: ImageView<'r>,
        detector: &mut D,
    ) -> Result<(), Error> {
        self.process_with((frame.width(), frame.height()), detector, |p| {
            p.rebuild(frame)
        })
    }
}

impl<'r, const N: usize, const M: usize, F: FrameAccess> ObjectTracker<'r, N, M, F> {
    /// A tracker over `resources` (whose pixel storage must hold [`object_pixel_bytes`], or
    /// [`object_pixel_bytes_in_place`] for [`InPlace`]). Fails when `config` is out of range
    /// or the storage is too small.
    pub fn new<S: AsMut<[u8]>>(
        resources: &'r mut ObjectResources<N, M, S>,
        config: ObjectConfig,
    ) -> Result<Self, Error> {
        config.validate()?;
        let (w, h) = (config.width, config.height);
        let one = Pyramid::<'r, F>::storage_bytes(w, h, &config.pyramid);
        if one == 0 {
            return Err(Error::BadDimensions {
                width: w,
                height: h,
            });
        }
        let ObjectResources {
            slots,
            scratch,
            candidates,
            corner_scratch,
            pixels,
        } = resources;
        let storage = pixels.as_mut();
        if storage.len() < 2 * one {
            return Err(Error::BufferTooSmall {
                needed: 2 * one,
                given: storage.len(),
            });
        }
        let (a, rest) = storage.split_at_mut(one);
        let b = rest.get_mut(..one).ok_or(Error::SizeMismatch)?;
        for s in slots.iter_mut() {
            *s = ObjectSlot::new();
        }
        Ok(Self {
            prev: Pyramid::new(w, h, &config.pyramid, a)?,
            cur: Pyramid::new(w, h, &config.pyramid, b)?,
            slots,
            scratch,
            candidates,
            corner_scratch,
            config,
            frame: 0,
            frames_seen: 0,
            have_frame: false,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ObjectConfig {
        &self.config
    }

    /// Index of the current frame (0 for the first; missing frames count).
    pub fn frame(&self) -> u32 {
        self.frame
    }

    /// The current frame's pyramid.
    pub fn pyramid(&self) -> &Pyramid<'r, F> {
        &self.cur
    }

    /// Starts (or restarts) object `object` on `bbox` in the current frame: corners are
    /// searched in the box with its margin, and `detector` learns the box.
    ///
    /// Fails, leaving the object as it was, when there is no frame yet, `object >= M`, the
    /// box is empty, smaller than 4x4 pixels, not finite or wholly outside the image (a box
    /// partly outside is clipped to the image), or when fewer than
    /// [`ObjectConfig::min_corners`] corners are found in it.
    pub fn start<D: Detector>(
        &mut self,
        object: usize,
        bbox: ObjectBox,
        detector: &mut D,
    ) -> Result<(), Error> {
        if !self.have_frame {
            return Err(Error::BadParameter("object start: no frame yet"));
        }
        if object >= M {
            return Err(Error::BadParameter("object start: object index >= M"));
        }
        let bbox = self.checked_box(bbox)?;
        let slot = self
            .slots
            .get_mut(object)
            .ok_or(Error::BadParameter("object index"))?;
        let mut fresh = heapless::Vec::<TrackedCorner, N>::new();
        let mut next_id = 0;
        let found = find_corners(
            &self.cur,
            &self.config,
            &bbox,
            &[],
            self.candidates,
            self.corner_scratch,
            &mut fresh,
            &mut next_id,
        )?;
        if found < self.config.min_corners {
            return Err(Error::BadParameter(
                "object box: fewer corners in it than min_corners",
            ));
        }
        *slot = ObjectSlot::new();
        slot.corners = fresh;
        slot.next_id = next_id;
        slot.bbox = bbox;
        slot.state = ObjectState::Tracking;
        slot.tracked = found;
        detector.learn(self.frame, &self.cur, object, &bbox);
        Ok(())
    }

    /// Checks a box and clips it to the image.
    fn checked_box(&self, bbox: ObjectBox) -> Result<ObjectBox, Error> {
        bbox.validate()?;
        let clipped = bbox
            .clipped(self.config.width, self.config.height)
            .ok_or(Error::BadParameter("object box: wholly outside the image"))?;
        if clipped.width < MIN_BOX_SIDE_PX || clipped.height < MIN_BOX_SIDE_PX {
            return Err(Error::BadParameter(
                "object box: less than 4x4 pixels of it inside the image",
            ));
        }
        Ok(clipped)
    }

    /// Stops tracking object `object` (it becomes idle). Out-of-range indices are ignored.
    pub fn stop(&mut self, object: usize) {
        if let Some(s) = self.slots.get_mut(object) {
            *s = ObjectSlot::new();
        }
    }

    /// `process` of a frame of `size`, which `rebuild` puts into the current pyramid.
    fn process_with<D: Detector>(
        &mut self,
        size: (usize, usize),
        detector: &mut D,
        rebuild: impl FnOnce(&mut Pyramid<'r, F>) -> Result<(), Error>,
    ) -> Result<(), Error> {
        if size != (self.config.width, self.config.height) {
            return Err(Error::SizeMismatch);
        }
        swap(&mut self.prev, &mut self.cur);
        if let Err(e) = rebuild(&mut self.cur) {
            swap(&mut self.prev, &mut self.cur);
            return Err(e);
        }
        let had_previous = self.have_frame;
        self.advance();
        self.have_frame = true;
        for object in 0..M {
            let Some(slot) = self.slots.get_mut(object) else {
                break;
            };
            match slot.state {
                ObjectState::Idle => {}
                ObjectState::Tracking | ObjectState::Redetected if had_previous => {
                    track_object(
                        slot,
                        &self.prev,
                        &self.cur,
                        &self.config,
                        self.scratch,
                        self.candidates,
                        self.corner_scratch,
                    );
                }
                ObjectState::Tracking | ObjectState::Redetected | ObjectState::Lost => {
                    slot.lose();
                    let last = slot.bbox;
                    if let Some(b) = detector.detect(self.frame, &self.cur, object, Some(&last)) {
                        self.restart(object, b);
                    }
                }
            }
        }
        Ok(())
    }

    /// Records a frame that is missing (a gap in a recording): every tracked object is lost
    /// (flow cannot bridge an unknown gap), and the next frame asks the detector.
    pub fn skip_frame(&mut self) {
        self.advance();
        self.have_frame = false;
        for s in self.slots.iter_mut() {
            if s.state != ObjectState::Idle {
                s.lose();
            }
        }
    }

    fn advance(&mut self) {
        if self.frames_seen > 0 {
            self.frame = self.frame.saturating_add(1);
        }
        self.frames_seen = self.frames_seen.saturating_add(1);
    }

    /// A re-detection: corners in the detector's box, or the object stays lost.
    fn restart(&mut self, object: usize, bbox: ObjectBox) {
        let Ok(bbox) = self.checked_box(bbox) else {
            return;
        };
        let Some(slot) = self.slots.get_mut(object) else {
            return;
        };
        slot.corners.clear();
        let Ok(found) = find_corners(
            &self.cur,
            &self.config,
            &bbox,
            &[],
            self.candidates,
            self.corner_scratch,
            &mut slot.corners,
            &mut slot.next_id,
        ) else {
            return;
        };
        if found < self.config.min_corners {
            slot.corners.clear();
            return;
        }
        slot.bbox = bbox;
        slot.state = ObjectState::Redetected;
        slot.tracked = found;
        slot.redetections = slot.redetections.saturating_add(1);
    }

    /// What the tracker says about object `object`, or `None` for an index `>= M`.
    pub fn output(&self, object: usize) -> Option<ObjectOutput> {
        let s = self.slots.get(object)?;
        let shown = matches!(s.state, ObjectState::Tracking | ObjectState::Redetected);
        Some(ObjectOutput {
            state: s.state,
            bbox: shown.then_some(s.bbox),
            angle_rad: s.angle,
            corners: s.corners.len(),
            tracked: s.tracked,
            fit: s.fit,
            redetections: s.redetections,
        })
    }

    /// The corners of object `object` in the current frame (empty for an index `>= M`).
    pub fn corners(&self, object: usize) -> &[TrackedCorner] {
        self.slots.get(object).map_or(&[], |s| s.corners.as_slice())
    }
}

/// Finds corners in `bbox` (with the margin) and appends them to `corners` with fresh ids.
#[allow(clippy::too_many_arguments)]
fn find_corners<F: FrameAccess, const N: usize>(
    pyr: &Pyramid<'_, F>,
    config: &ObjectConfig,
    bbox: &ObjectBox,
    existing: &[Point2],
    candidates: &mut CandidateBuffer<OBJECT_CANDIDATES>,
    corner_scratch: &mut CornerScratch,
    corners: &mut heapless::Vec<TrackedCorner, N>,
    next_id: &mut u32,
) -> Result<usize, Error> {
    let Some(region) = bbox
        .expanded(config.margin_px)
        .pixels_inside(config.width, config.height)
    else {
        return Ok(0);
    };
    let room = config
        .corners
        .max_corners
        .min(N)
        .saturating_sub(corners.len());
    if room == 0 {
        return Ok(0);
    }
    let repurify_cfg = config.repurify.unwrap_or_default();
    let mut found = heapless::Vec::<Point2, N>::new();
    let mut junctions = heapless::Vec::<bool, N>::new();
    detect_corners(
        pyr,
        region,
        &config.corners,
        &repurify_cfg,
        room,
        existing,
        candidates,
        corner_scratch,
        &mut found,
        &mut junctions,
    )?;
    let mut added = 0;
    for (p, junction) in found.into_iter().zip(junctions) {
        if corners
            .push(TrackedCorner {
                id: *next_id,
                position: p,
                junction,
            })
            .is_err()
        {
            break;
        }
        *next_id = next_id.wrapping_add(1);
        added += 1;
    }
    Ok(added)
}

/// The re-purification of a corner: the junction refinement for a junction, the response's
/// parabola for a corner that is none.
fn corner_refine(r: &RepurifyConfig, junction: bool) -> RepurifyConfig {
    match (r.refine, junction) {
        (Refine::GradientLines, false) => RepurifyConfig {
            refine: Refine::Parabola,
            ..*r
        },
        _ => *r,
    }
}

/// One frame of one tracked object (see the module documentation).
fn track_object<F: FrameAccess, const N: usize>(
    slot: &mut ObjectSlot<N>,
    prev: &Pyramid<'_, F>,
    cur: &Pyramid<'_, F>,
    config: &ObjectConfig,
    scratch: &mut ObjectScratch<N>,
    candidates: &mut CandidateBuffer<OBJECT_CANDIDATES>,
    corner_scratch: &mut CornerScratch,
) {
    let n = slot.corners.len();
    for ((c, p), g) in slot
        .corners
        .iter()
        .zip(scratch.prev.iter_mut())
        .zip(scratch.guess.iter_mut())
    {
        *p = c.position;
        let [x, y] = slot.motion.apply(c.position.to_f32());
        *g = Point2::from_f32(x, y);
    }
    let (Some(prev_pts), Some(guess), Some(out)) = (
        scratch.prev.get(..n),
        scratch.guess.get(..n),
        scratch.tracked.get_mut(..n),
    ) else {
        slot.lose();
        return;
    };
    if track_points(prev, cur, &config.lk, prev_pts, Some(guess), out).is_err() {
        slot.lose();
        return;
    }
    let Some(base) = cur.level(0) else {
        slot.lose();
        return;
    };
    // Keep the tracked corners, re-purified, compacted to the front.
    let mut kept = 0;
    for i in 0..n {
        let (Some(t), Some(c)) = (
            scratch.tracked.get(i).copied(),
            slot.corners.get(i).copied(),
        ) else {
            break;
        };
        if t.status != TrackStatus::Tracked {
            continue;
        }
        let pos = match &config.repurify {
            Some(r) => match repurify(&base, t.position, &corner_refine(r, c.junction)) {
                Some(s) => s.position,
                None => continue,
            },
            None => t.position,
        };
        let (Some(p), Some(q), Some(dst)) = (
            scratch.prev.get(i).copied(),
            scratch.next.get_mut(kept),
            slot.corners.get_mut(kept),
        ) else {
            break;
        };
        *q = pos;
        *dst = TrackedCorner {
            id: c.id,
            position: pos,
            junction: c.junction,
        };
        if let Some(pk) = scratch.prev.get_mut(kept) {
            *pk = p;
        }
        kept += 1;
    }
    slot.corners.truncate(kept);
    slot.tracked = kept;
    if kept < config.min_corners {
        slot.lose();
        return;
    }
    let (Some(src), Some(dst), Some(marks)) = (
        scratch.prev.get(..kept),
        scratch.next.get(..kept),
        scratch.inliers.get_mut(..kept),
    ) else {
        slot.lose();
        return;
    };
    let fit = match ransac_similarity(src, dst, &config.ransac, marks) {
        Ok(Some(f)) => f,
        _ => {
            slot.lose();
            return;
        }
    };
    let s = fit.model.scale();
    let step = config.max_scale_step;
    if fit.inliers < config.min_corners
        || !(fit.rms_px <= config.max_residual_px)
        || !(s <= step && s * step >= 1.0)
    {
        slot.lose();
        return;
    }
    // Move the box.
    let [cx, cy] = slot.bbox.centre();
    let [nx, ny] = fit.model.apply([cx, cy]);
    let moved = ObjectBox::from_centre(nx, ny, slot.bbox.width * s, slot.bbox.height * s);
    let (w, h) = (config.width, config.height);
    if moved.validate().is_err() || moved.pixels_inside(w, h).is_none() {
        slot.lose();
        return;
    }
    slot.bbox = moved;
    slot.angle += fit.model.angle();
    slot.motion = fit.model;
    slot.fit = Some(fit);
    // Drop the outliers.
    let mut j = 0;
    for i in 0..kept {
        let (Some(&m), Some(c)) = (marks.get(i), slot.corners.get(i).copied()) else {
            break;
        };
        if m {
            if let Some(d) = slot.corners.get_mut(j) {
                *d = c;
            }
            j += 1;
        }
    }
    slot.corners.truncate(j);
    slot.state = ObjectState::Tracking;
    // Replenish.
    let cap = config.corners.max_corners.min(N);
    let ratio = fit.inliers as f32 / kept.max(1) as f32;
    if (j as f32) < config.replenish_below * cap as f32
        && ratio >= config.replenish_min_inlier_ratio
    {
        let mut existing = [ORIGIN; N];
        for (e, c) in existing.iter_mut().zip(slot.corners.iter()) {
            *e = c.position;
        }
        let existing = existing.get(..j).unwrap_or(&[]);
        let _ = find_corners(
            cur,
            config,
            &moved,
            existing,
            candidates,
            corner_scratch,
            &mut slot.corners,
            &mut slot.next_id,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::detector::{BoxList, NoDetector};

    const W: usize = 320;
    const H: usize = 240;

    /// A square textured object in the image plane: centre, angle (rad), side (px).
    #[derive(Clone, Copy)]
    struct Planar {
        cx: f32,
        cy: f32,
        angle: f32,
        side: f32,
        seed: u32,
    }

    impl Planar {
        /// Object coordinates (units of the side at scale 1, in [-0.5, 0.5]) of a pixel.
        fn object_of(&self, x: f32, y: f32) -> (f32, f32) {
            let (dx, dy) = (x - self.cx, y - self.cy);
            let (s, c) = self.angle.sin_cos();
            (
                (c * dx + s * dy) / self.side,
                (-s * dx + c * dy) / self.side,
            )
        }

        fn image_of(&self, u: f32, v: f32) -> (f32, f32) {
            let (s, c) = self.angle.sin_cos();
            let (x, y) = (u * self.side, v * self.side);
            (self.cx + c * x - s * y, self.cy + s * x + c * y)
        }

        /// Texture: 8 x 8 cells of pseudo-random grey levels, hard edges.
        fn texture(&self, u: f32, v: f32) -> Option<f32> {
            if u.abs() >= 0.5 || v.abs() >= 0.5 {
                return None;
            }
            let (i, j) = (((u + 0.5) * 8.0) as u32, ((v + 0.5) * 8.0) as u32);
            let mut h = (i * 73_856_093) ^ (j * 19_349_663) ^ self.seed.wrapping_mul(83_492_791);
            h ^= h >> 13;
            h = h.wrapping_mul(0x5bd1_e995);
            h ^= h >> 15;
            Some(30.0 + (h % 200) as f32)
        }
    }

    /// Renders the objects (later ones in front) over a flat background, 4x4 supersampled.
    fn render(objects: &[Planar]) -> Vec<u8> {
        let mut img = vec![0u8; W * H];
        for y in 0..H {
            for x in 0..W {
                let mut acc = 0.0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let px = x as f32 - 0.375 + 0.25 * sx as f32;
                        let py = y as f32 - 0.375 + 0.25 * sy as f32;
                        let mut v = 110.0;
                        for o in objects {
                            let (u, w) = o.object_of(px, py);
                            if let Some(t) = o.texture(u, w) {
                                v = t;
                            }
                        }
                        acc += v;
                    }
                }
                img[y * W + x] = (acc / 16.0).round() as u8;
            }
        }
        img
    }

    fn at(k: usize) -> Planar {
        let k = k as f32;
        Planar {
            cx: 120.0 + 1.7 * k,
            cy: 110.0 + 0.6 * k,
            angle: 0.008 * k,
            side: 96.0 * (1.0 + 0.003 * k),
            seed: 1,
        }
    }

    fn true_box(o: &Planar) -> ObjectBox {
        ObjectBox::from_centre(o.cx, o.cy, o.side, o.side)
    }

    type Resources = ObjectResources<64, 2, Vec<u8>>;

    fn resources() -> Box<Resources> {
        let bytes = object_pixel_bytes(W, H, &crate::config::PyramidConfig::default());
        Box::new(ObjectResources::with_pixels(vec![0u8; bytes]))
    }

    #[test]
    fn follows_a_moving_rotating_scaling_object() {
        for repurify_on in [true, false] {
            let mut res = resources();
            let mut cfg = ObjectConfig::new(W, H);
            if !repurify_on {
                cfg.repurify = None;
            }
            let mut t = ObjectTracker::<_, _, Copied>::new(&mut *res, cfg).unwrap();
            let mut det = NoDetector;
            let first = render(&[at(0)]);
            t.process(&ImageView::packed(&first, W, H).unwrap(), &mut det)
                .unwrap();
            t.start(0, true_box(&at(0)), &mut det).unwrap();
            // Object coordinates of the first frame's corners.
            let seeds: Vec<(u32, (f32, f32))> = t
                .corners(0)
                .iter()
                .map(|c| {
                    let [x, y] = c.position.to_f32();
                    (c.id, at(0).object_of(x, y))
                })
                .collect();
            assert!(seeds.len() >= 30, "{} corners", seeds.len());
            let (mut within, mut total) = (0, 0);
            for k in 1..40 {
                let img = render(&[at(k)]);
                t.process(&ImageView::packed(&img, W, H).unwrap(), &mut det)
                    .unwrap();
                let out = t.output(0).unwrap();
                assert_eq!(out.state, ObjectState::Tracking, "frame {k}");
                let b = out.bbox.unwrap();
                let truth = true_box(&at(k));
                let [bx, by] = b.centre();
                let [tx, ty] = truth.centre();
                assert!(
                    (bx - tx).abs() < 1.5 && (by - ty).abs() < 1.5,
                    "frame {k}: centre ({bx}, {by}) vs ({tx}, {ty})"
                );
                assert!(
                    (b.width / truth.width - 1.0).abs() < 0.03,
                    "frame {k}: {b:?}"
                );
                assert!((out.angle_rad - at(k).angle).abs() < 0.02, "frame {k}");
                for c in t.corners(0) {
                    if let Some((_, (u, v))) = seeds.iter().find(|(id, _)| *id == c.id) {
                        let (x, y) = at(k).image_of(*u, *v);
                        total += 1;
                        within +=
                            usize::from(c.position.distance_sq(&Point2::from_f32(x, y)) <= 1.0);
                    }
                }
            }
            let share = within as f32 / total as f32;
            if repurify_on {
                assert!(
                    share >= 0.97,
                    "re-purified: {within} of {total} within 1 px"
                );
            }
            assert!(total > 500, "{total} corner matches");
        }
    }

    #[test]
    fn loss_then_redetection_from_a_box_list() {
        let mut res = resources();
        let mut t = ObjectTracker::<_, _, Copied>::new(&mut *res, ObjectConfig::new(W, H)).unwrap();
        // Frames 0-9 visible, 10-14 gone, then back 40 px further right.
        let pose = |k: usize| {
            let mut o = at(k);
            if k >= 15 {
                o.cx += 40.0;
            }
            o
        };
        let mut boxes = vec![None; 30];
        for (k, b) in boxes.iter_mut().enumerate().skip(15) {
            *b = Some(true_box(&pose(k)));
        }
        let mut det = BoxList::new(&boxes, 1).unwrap();
        for k in 0..30 {
            let img = if (10..15).contains(&k) {
                vec![110u8; W * H]
            } else {
                render(&[pose(k)])
            };
            t.process(&ImageView::packed(&img, W, H).unwrap(), &mut det)
                .unwrap();
            if k == 0 {
                t.start(0, true_box(&pose(0)), &mut det).unwrap();
            }
            let out = t.output(0).unwrap();
            match k {
                0..=9 => assert_eq!(out.state, ObjectState::Tracking, "frame {k}"),
                10..=14 => {
                    assert_eq!(out.state, ObjectState::Lost, "frame {k}");
                    assert_eq!(out.bbox, None);
                }
                15 => assert_eq!(out.state, ObjectState::Redetected),
                _ => {
                    assert_eq!(out.state, ObjectState::Tracking, "frame {k}");
                    let [bx, _] = out.bbox.unwrap().centre();
                    assert!((bx - pose(k).cx).abs() < 2.0, "frame {k}: {bx}");
                }
            }
        }
        assert_eq!(t.output(0).unwrap().redetections, 1);
    }

    /// The RAM of one object of 50 corners at 320x240 (the firmware budget's case): the two
    /// pyramids and every buffer, all in the resources struct, within 300 KB.
    #[test]
    fn resources_of_one_object_at_320x240() {
        const PYR: crate::config::PyramidConfig = crate::config::PyramidConfig {
            levels: crate::config::DEFAULT_PYRAMID_LEVELS,
            scale: crate::config::DEFAULT_PYRAMID_SCALE,
        };
        const B: usize = object_pixel_bytes(320, 240, &PYR);
        // Two pyramids of 76800 + 27648 + 9890 + 3588 pixels and a 640-byte row each.
        assert_eq!(B, 2 * (76_800 + 27_648 + 9_890 + 3_588 + 640));
        let bytes = core::mem::size_of::<ObjectResources<50, 1, [u8; B]>>();
        eprintln!("ObjectResources<50, 1> at 320x240: {bytes} bytes ({B} of pixels)");
        assert!(bytes < 300_000, "{bytes} bytes");
    }

    #[test]
    fn two_objects_each_in_its_slot() {
        let mut res = resources();
        let mut t = ObjectTracker::<_, _, Copied>::new(&mut *res, ObjectConfig::new(W, H)).unwrap();
        let a = |k: usize| Planar {
            cx: 80.0 + 1.0 * k as f32,
            cy: 70.0,
            angle: 0.0,
            side: 70.0,
            seed: 3,
        };
        let b = |k: usize| Planar {
            cx: 240.0 - 1.2 * k as f32,
            cy: 170.0 + 0.5 * k as f32,
            angle: -0.01 * k as f32,
            side: 64.0,
            seed: 9,
        };
        let mut det = NoDetector;
        for k in 0..20 {
            let img = render(&[a(k), b(k)]);
            t.process(&ImageView::packed(&img, W, H).unwrap(), &mut det)
                .unwrap();
            if k == 0 {
                t.start(0, true_box(&a(0)), &mut det).unwrap();
                t.start(1, true_box(&b(0)), &mut det).unwrap();
            }
        }
        for (i, truth) in [(0, a(19)), (1, b(19))] {
            let out = t.output(i).unwrap();
            assert_eq!(out.state, ObjectState::Tracking);
            let [x, y] = out.bbox.unwrap().centre();
            assert!(
                (x - truth.cx).abs() < 1.5 && (y - truth.cy).abs() < 1.5,
                "{i}: {x} {y}"
            );
        }
        assert!(t.output(2).is_none());
    }

    #[test]
    fn bad_boxes_and_frames_give_errors_or_a_defined_state() {
        let mut res = resources();
        let mut t = ObjectTracker::<_, _, Copied>::new(&mut *res, ObjectConfig::new(W, H)).unwrap();
        let mut det = NoDetector;
        let good = true_box(&at(0));
        assert!(t.start(0, good, &mut det).is_err(), "no frame yet");
        let img = render(&[at(0)]);
        t.process(&ImageView::packed(&img, W, H).unwrap(), &mut det)
            .unwrap();
        for bad in [
            ObjectBox::new(50.0, 50.0, 0.0, 0.0),
            ObjectBox::new(50.0, 50.0, 2.0, 2.0),
            ObjectBox::new(400.0, 300.0, 50.0, 50.0),
            ObjectBox::new(-80.0, 10.0, 50.0, 50.0),
            ObjectBox::new(318.0, 10.0, 50.0, 50.0),
            ObjectBox::new(f32::NAN, 10.0, 50.0, 50.0),
            // Flat background only: no corners.
            ObjectBox::new(240.0, 200.0, 30.0, 30.0),
        ] {
            assert!(t.start(0, bad, &mut det).is_err(), "{bad:?}");
            assert_eq!(t.output(0).unwrap().state, ObjectState::Idle);
        }
        assert!(t.start(5, good, &mut det).is_err());
        // Partly outside: clipped, and tracked.
        let partly = ObjectBox::new(good.x - 30.0, good.y, good.width + 30.0, good.height);
        t.start(0, partly, &mut det).unwrap();
        let b = t.output(0).unwrap().bbox.unwrap();
        assert!(b.x >= 0.0 && b.x + b.width <= W as f32);
        t.start(0, good, &mut det).unwrap();
        // A frame of another size changes nothing.
        let small = vec![0u8; 100 * 80];
        let before = t.output(0).unwrap();
        assert_eq!(
            t.process(&ImageView::packed(&small, 100, 80).unwrap(), &mut det),
            Err(Error::SizeMismatch)
        );
        assert_eq!(t.output(0).unwrap(), before);
        assert_eq!(t.frame(), 0);
        // A missing frame: the object is lost, and the frame counted.
        t.skip_frame();
        assert_eq!(t.frame(), 1);
        assert_eq!(t.output(0).unwrap().state, ObjectState::Lost);
        let img2 = render(&[at(2)]);
        t.process(&ImageView::packed(&img2, W, H).unwrap(), &mut det)
            .unwrap();
        assert_eq!(t.output(0).unwrap().state, ObjectState::Lost);
        assert_eq!(t.frame(), 2);
        // Storage too small, and a bad configuration.
        let mut tiny: ObjectResources<8, 1, Vec<u8>> = ObjectResources::with_pixels(vec![0; 10]);
        assert!(matches!(
            ObjectTracker::<_, _, Copied>::new(&mut tiny, ObjectConfig::new(W, H)),
            Err(Error::BufferTooSmall { .. })
        ));
        let mut cfg = ObjectConfig::new(W, H);
        cfg.min_corners = 1;
        let mut res2 = resources();
        assert!(ObjectTracker::<_, _, Copied>::new(&mut *res2, cfg).is_err());
    }

    #[test]
    fn reading_frames_in_place_tracks_as_copying_them() {
        let frames: Vec<Vec<u8>> = (0..12).map(|k| render(&[at(3 * k)])).collect();
        let pyr = crate::config::PyramidConfig::default();
        let in_place = object_pixel_bytes_in_place(W, H, &pyr);
        assert_eq!(in_place + 2 * W * H, object_pixel_bytes(W, H, &pyr));
        let mut copying_res = resources();
        let mut borrowing_res: Box<Resources> =
            Box::new(ObjectResources::with_pixels(vec![0u8; in_place]));
        let cfg = ObjectConfig::new(W, H);
        let mut copying = ObjectTracker::<_, _, Copied>::new(&mut *copying_res, cfg).unwrap();
        let mut borrowing = ObjectTracker::<_, _, InPlace>::new(&mut *borrowing_res, cfg).unwrap();
        let (mut det_a, mut det_b) = (NoDetector, NoDetector);
        for (k, img) in frames.iter().enumerate() {
            let view = ImageView::packed(img, W, H).unwrap();
            copying.process(&view, &mut det_a).unwrap();
            borrowing.process(view, &mut det_b).unwrap();
            if k == 0 {
                copying.start(0, true_box(&at(0)), &mut det_a).unwrap();
                borrowing.start(0, true_box(&at(0)), &mut det_b).unwrap();
            }
            assert_eq!(copying.output(0), borrowing.output(0), "frame {k}");
            assert_eq!(copying.corners(0), borrowing.corners(0), "frame {k}");
        }
        assert_eq!(
            copying.output(0).unwrap().state,
            ObjectState::Tracking,
            "the object is tracked to the end"
        );
        // The in-place tracker needs only its smaller storage.
        let mut small: Box<Resources> =
            Box::new(ObjectResources::with_pixels(vec![0u8; in_place - 1]));
        assert!(matches!(
            ObjectTracker::<_, _, InPlace>::new(&mut *small, cfg),
            Err(Error::BufferTooSmall { .. })
        ));
    }
}
