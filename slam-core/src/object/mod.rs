//! Object tracking with corners, after the Nantong University study (Lyu et al., Computer
//! Engineering and Applications): a detector's box, Shi-Tomasi corners in it, LK with
//! re-purification, the box moved by the corners' similarity transform, re-detection when the
//! object is lost, and the object's 6-DoF pose from its corners.
//!
//! - [`detector`]: boxes ([`ObjectBox`]), the [`Detector`] trait, a [`BoxList`] of one box per
//!   frame from an external detector;
//! - [`redetect`]: the library's own appearance re-detector ([`TemplateRedetector`]), with no
//!   learned model;
//! - [`corners`]: Shi-Tomasi corners in a box, capped and spread;
//! - [`repurify`]: the `N x N` re-purification of a flow prediction;
//! - [`similarity`]: the box's motion, a similarity transform by RANSAC;
//! - [`tracker`]: the [`ObjectTracker`] over [`ObjectResources`] the caller owns, several
//!   objects each in its own fixed slot;
//! - [`pose`]: the object's pose relative to the camera by PnP, from depth or a box model;
//! - [`config`]: the parameters, each with its default ([`ObjectConfig`]);
//! - [`embedded`]: the firmware-sized tracker (one object of 50 corners at 320x240).

// `!(x > eps)` is deliberate throughout: unlike `x <= eps` it is also true when `x` is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod config;
pub mod corners;
pub mod detector;
pub mod embedded;
pub mod pose;
pub mod redetect;
pub mod repurify;
pub mod similarity;
pub mod tracker;

pub use config::ObjectConfig;
pub use detector::{BoxList, Detector, NoDetector, ObjectBox};
pub use redetect::TemplateRedetector;
pub use tracker::{
    object_pixel_bytes, object_pixel_bytes_in_place, ObjectOutput, ObjectResources, ObjectState,
    ObjectTracker, TrackedCorner,
};
