//! Object tracking on OTB/TLP-style sequences (`slam track-object`): the sequence folder
//! ([`sequence`]: `img/` frames and `groundtruth_rect.txt`), box files ([`rects`]: both row
//! formats), the OTB metrics ([`metrics`]: precision at 20 px, success AUC) and the run of the
//! core's [`slam_core::object::ObjectTracker`] over a sequence ([`track`]).

pub mod metrics;
pub mod rects;
pub mod sequence;
pub mod track;

pub use metrics::{otb_metrics, OtbMetrics};
pub use rects::{format_rects, parse_rects, read_rects};
pub use sequence::Sequence;
pub use track::{track_sequence, FramePose, TrackOptions, TrackResult};
