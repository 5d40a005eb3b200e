//! Trajectory evaluation as the TUM RGB-D benchmark defines it: absolute trajectory error after
//! Horn/Umeyama alignment ([`ate()`]) and relative pose error over a fixed delta ([`rpe()`]);
//! with relative pose drift per distance travelled, KITTI style ([`rpd()`]), and the increments
//! between consecutive poses with jumps and time gaps flagged ([`increments()`]).

pub mod align;
pub mod ate;
pub mod increments;
pub mod report;
pub mod rpd;
pub mod rpe;
pub mod stats;

pub use align::{umeyama, Alignment};
pub use ate::{ate, AteOptions, AteResult};
pub use increments::{increments, Increment, IncrementOptions, IncrementsResult};
pub use report::{evaluate, EvalOptions, EvalReport};
pub use rpd::{default_distances, rpd, RpdOptions, RpdPair, RpdResult, RpdSegment};
pub use rpe::{rpe, DeltaUnit, RpeConvention, RpeOptions, RpeResult};
pub use stats::Stats;
