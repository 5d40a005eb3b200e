//! Trajectory evaluation as the TUM RGB-D benchmark defines it: absolute trajectory error after
//! Horn/Umeyama alignment ([`ate()`]) and relative pose error over a fixed delta ([`rpe()`]).

pub mod align;
pub mod ate;
pub mod report;
pub mod rpe;
pub mod stats;

pub use align::{umeyama, Alignment};
pub use ate::{ate, AteOptions, AteResult};
pub use report::{evaluate, EvalOptions, EvalReport};
pub use rpe::{rpe, DeltaUnit, RpeConvention, RpeOptions, RpeResult};
pub use stats::Stats;
