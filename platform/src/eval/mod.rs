//! Trajectory evaluation as the TUM RGB-D benchmark defines it: absolute trajectory error after
//! Horn/Umeyama alignment ([`ate()`]) and relative pose error over a fixed delta ([`rpe()`]);
//! with relative pose drift per distance travelled over path segments, KITTI style ([`rpd()`]),
//! the AGH study's RPD over consecutive poses, its Eq. 10 ([`rpd_consecutive()`]), and the
//! increments between consecutive poses with jumps, time gaps and the AirSim study's pose jumps
//! flagged ([`increments()`]). Apart from the trajectories, [`latency`] reads the per-frame
//! times of `slam run` (`stats.csv`): the AGH study's frame latency FPL (Eq. 12) and the share
//! of each tracker stage; [`loops`] judges detected loop closures (`slam eval --loops`):
//! precision, and recall over the keyframes whose ground truth revisits an earlier place.

pub mod align;
pub mod ate;
pub mod increments;
pub mod latency;
pub mod loops;
pub mod report;
pub mod rpd;
pub mod rpd_consecutive;
pub mod rpe;
pub mod stats;

pub use align::{umeyama, Alignment};
pub use ate::{ate, AteOptions, AteResult};
pub use increments::{
    increments, pose_jump, Increment, IncrementOptions, IncrementsResult,
    DEFAULT_POSE_JUMP_THRESHOLD,
};
pub use latency::{read_latency, Latency, StageTime};
pub use loops::{loop_closures, LoopClosure, LoopDetection, LoopOptions, LoopResult, Loops};
pub use report::{evaluate, EvalOptions, EvalReport};
pub use rpd::{default_distances, rpd, RpdOptions, RpdPair, RpdResult, RpdSegment};
pub use rpd_consecutive::{
    rpd_consecutive, RpdConsecutiveOptions, RpdConsecutiveResult, DEFAULT_MIN_DISTANCE,
};
pub use rpe::{rpe, DeltaUnit, RpeConvention, RpeOptions, RpeResult};
pub use stats::Stats;
