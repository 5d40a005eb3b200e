//! Scene files: a small TOML description of a room, its furniture, posters, moving objects, the
//! camera (film and lens), the depth sensor and the camera's motion.
//!
//! The presets (`room-static`, `room-dynamic`, `corridor-fast`, `room-walking`, `room-loop`) are
//! such files, built into the binary; `slam synth --preset NAME --print-scene > my.toml` writes
//! one out for editing and `slam synth --scene my.toml` reads it back. Every section and field is optional except
//! `[room]`; unknown fields are errors, so that a typo does not go unnoticed.
//!
//! Coordinates are metres in a world frame whose z axis points up; the room is the box
//! `[0, size.x] x [0, size.y] x [0, size.z]`. Angles are degrees.
//!
//! The module is split by concept: `schema` (the serde structs of the TOML file), `materials`
//! (material specs and the built-in materials), `presets` (the built-in scene files) and `load`
//! ([`Scene`]: parsing and checking); everything is re-exported here.

mod load;
mod materials;
mod presets;
mod schema;

pub use load::Scene;
pub use materials::{builtin_materials, MaterialKind, MaterialSpec};
pub use presets::{preset_names, preset_text, PRESETS};
pub use schema::{
    BoxSpec, CameraSpec, DepthSpec, FanSpec, ImageSpec, LightSpec, PersonSpec, PosterSpec,
    RoomSpec, SceneFile, TrajectoryKind, TrajectorySpec, Wall, Walls,
};
