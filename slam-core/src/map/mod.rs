//! Maps a robot can plan in: the occupancy [`octree`] (free, occupied and unknown space in a
//! node pool the caller owns, readable by OctoMap), and the [`file`](mod@file) container that
//! saved maps are written in (a versioned, CRC-checked binary file of tagged sections, over
//! byte slices).

pub mod file;
pub mod keyframe_map;
pub mod octree;

pub use octree::{
    octree_storage_bytes, update_set_storage_bytes, Key, Leaf, Occupancy, Octree, OctreeStats,
    RayCast, ScanReport, UpdateSet,
};
