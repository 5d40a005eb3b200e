//! Optimisation over many poses: the pose graph of loop closure ([`pose_graph`]).
pub mod pose_graph;
