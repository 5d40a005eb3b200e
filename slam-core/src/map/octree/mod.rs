//! An occupancy octree in a node pool the caller owns: OctoMap's model (log-odds per cell,
//! clamping, ray insertion, pruning) in a compact, heap-free layout.
//!
//! - [`pool`]: blocks of 8 siblings, 6 bytes a node above the finest depth and 2 bytes at
//!   it (`memory-layout.md`, "The occupancy octree").
//! - [`key`]: OctoMap's cell keys; [`dda`]: the integer ray walk.
//! - [`update`]: one cell update with OctoMap's expansion and pruning, whole-tree pruning,
//!   expansion, max-likelihood.
//! - [`scan`]: rays and whole scans (points or a depth image) with endpoint de-duplication,
//!   as OctoMap's `computeUpdate`.
//! - [`query`]: point state, ray cast, sphere and box collision checks; [`walk`]: the
//!   traversal and the leaves at a chosen depth.
//! - [`serial`]: 2 bits per child, OctoMap's `.bt` node stream, with or without our header.
//!
//! Nothing allocates and nothing recurses; a full pool refuses updates (counted, reported as
//! [`crate::Error::MapFull`]) and leaves a valid tree.

pub mod dda;
pub mod key;
pub mod logodds;
pub mod pool;
pub mod query;
pub mod scan;
pub mod serial;
pub mod update;
pub mod walk;

use crate::config::{
    OctreeConfig, MAX_OCTREE_RESOLUTION_M, MAX_RAY_CELLS, MIN_OCTREE_RESOLUTION_M, OCTREE_DEPTH,
};
use crate::Error;
use key::Grid;
use logodds::LogOddsParams;
use pool::{Kind, Pool, INNER_BLOCK_BYTES, LEAF_BLOCK_BYTES, NO_BLOCK, UNKNOWN};

pub use key::Key;
pub use logodds::{probability, Occupancy};
pub use query::RayCast;
pub use scan::{update_set_storage_bytes, ScanReport, UpdateSet};
pub use serial::{ByteSink, SliceSink};
pub use walk::{Leaf, Leaves};

/// Bytes of caller storage for `inner_blocks` blocks above the finest depth and
/// `leaf_blocks` blocks at it (48 and 16 bytes). Any buffer works; this sizes one.
pub const fn octree_storage_bytes(inner_blocks: usize, leaf_blocks: usize) -> usize {
    inner_blocks * INNER_BLOCK_BYTES + leaf_blocks * LEAF_BLOCK_BYTES
}

/// A node: the root (held in the tree) or a slot of a block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum NodeRef {
    Root,
    /// Slot `slot` of `block`, at `depth` (1-16).
    Slot {
        depth: u8,
        block: u32,
        slot: u8,
    },
}

impl NodeRef {
    pub(crate) fn depth(&self) -> u8 {
        match *self {
            NodeRef::Root => 0,
            NodeRef::Slot { depth, .. } => depth,
        }
    }
}

/// The kind of block holding the children of a node at `depth`.
#[inline]
pub(crate) fn children_kind(depth: u8) -> Kind {
    if depth + 1 >= OCTREE_DEPTH {
        Kind::Leaf
    } else {
        Kind::Inner
    }
}

/// Sizes and counts of a tree.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct OctreeStats {
    /// Inner blocks in use (48 bytes each).
    pub inner_blocks: u32,
    /// Finest-depth blocks in use (16 bytes each).
    pub leaf_blocks: u32,
    /// Bytes of the pool in use: `48 * inner_blocks + 16 * leaf_blocks`.
    pub pool_bytes_used: usize,
    /// Bytes of the caller's buffer.
    pub pool_bytes_capacity: usize,
    /// Known nodes, the root included (OctoMap's `size()` for the same tree).
    pub nodes: usize,
    /// Known nodes without children (OctoMap's `getNumLeafNodes()`).
    pub leaves: usize,
    /// Cell updates refused since the tree was made because the pool was full.
    pub refused_updates: u64,
}

/// The occupancy octree over caller storage.
#[derive(Debug)]
pub struct Octree<'s> {
    pool: Pool<'s>,
    root_value: i16,
    root_children: u32,
    grid: Grid,
    params: LogOddsParams,
    config: OctreeConfig,
    refused: u64,
}

impl<'s> Octree<'s> {
    /// An empty tree (everything unknown) whose nodes live in `storage`.
    ///
    /// Fails on a configuration outside the documented ranges ([`OctreeConfig`]) or a buffer
    /// smaller than one leaf block plus one inner block.
    pub fn new(storage: &'s mut [u8], config: &OctreeConfig) -> Result<Self, Error> {
        let r = config.resolution_m;
        if !(MIN_OCTREE_RESOLUTION_M..=MAX_OCTREE_RESOLUTION_M).contains(&r) {
            return Err(Error::BadParameter(
                "the octree cell side (resolution) must be from 0.001 to 10 m",
            ));
        }
        let cells = config.max_range_m / r;
        if !(config.max_range_m > 0.0 && cells <= MAX_RAY_CELLS as f32) {
            return Err(Error::BadParameter(
                "the octree's maximum ray range must be positive and at most 16384 cells long",
            ));
        }
        // The message above spells MAX_RAY_CELLS out for people.
        const _: () = assert!(MAX_RAY_CELLS == 16384);
        let params = LogOddsParams::new(config)?;
        let needed = octree_storage_bytes(1, 1);
        if storage.len() < needed {
            return Err(Error::BufferTooSmall {
                needed,
                given: storage.len(),
            });
        }
        Ok(Self {
            pool: Pool::new(storage),
            root_value: UNKNOWN,
            root_children: NO_BLOCK,
            grid: Grid::new(r),
            params,
            config: *config,
            refused: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &OctreeConfig {
        &self.config
    }

    /// Cell side, metres.
    pub fn resolution(&self) -> f32 {
        self.grid.resolution
    }

    /// Forgets every node (the tree becomes unknown everywhere).
    pub fn clear(&mut self) {
        self.pool.clear();
        self.root_value = UNKNOWN;
        self.root_children = NO_BLOCK;
    }

    /// True when nothing is known.
    pub fn is_empty(&self) -> bool {
        self.root_value == UNKNOWN
    }

    /// The key of a point, or `None` outside the tree's `2^16` cells a side.
    pub fn key(&self, p: [f32; 3]) -> Option<Key> {
        self.grid.key(p)
    }

    /// The centre of the node at `depth` (0-16) that holds `key`, metres.
    pub fn centre(&self, key: Key, depth: u8) -> [f32; 3] {
        let d = depth.min(OCTREE_DEPTH);
        self.grid.centre(key.at_depth(d), d)
    }

    /// Log-odds bits of the occupancy threshold, hit and miss, and the clamps:
    /// `(threshold, hit, miss, clamp_min, clamp_max)`, as `I4F12` bits.
    pub fn log_odds_parameters(&self) -> (i16, i16, i16, i16, i16) {
        let p = &self.params;
        (p.threshold, p.hit, p.miss, p.clamp_min, p.clamp_max)
    }

    /// Cell updates refused since the tree was made because the pool was full.
    pub fn refused_updates(&self) -> u64 {
        self.refused
    }

    /// Sizes and counts (a walk over the tree).
    pub fn stats(&self) -> OctreeStats {
        let (inner_blocks, leaf_blocks) = self.pool.live_blocks();
        let (mut nodes, mut leaves) = (0usize, 0usize);
        let mut w = walk::Walk::new(OCTREE_DEPTH);
        while let Some(c) = w.next(self) {
            if c.value != UNKNOWN {
                nodes += 1;
                if c.children == NO_BLOCK {
                    leaves += 1;
                }
            }
        }
        OctreeStats {
            inner_blocks,
            leaf_blocks,
            pool_bytes_used: octree_storage_bytes(inner_blocks as usize, leaf_blocks as usize),
            pool_bytes_capacity: self.pool.capacity_bytes(),
            nodes,
            leaves,
            refused_updates: self.refused,
        }
    }

    #[inline]
    pub(crate) fn node_value(&self, n: NodeRef) -> i16 {
        match n {
            NodeRef::Root => self.root_value,
            NodeRef::Slot { depth, block, slot } => {
                let kind = if depth >= OCTREE_DEPTH {
                    Kind::Leaf
                } else {
                    Kind::Inner
                };
                self.pool.value(kind, block, slot)
            }
        }
    }

    #[inline]
    pub(crate) fn set_node_value(&mut self, n: NodeRef, v: i16) {
        match n {
            NodeRef::Root => self.root_value = v,
            NodeRef::Slot { depth, block, slot } => {
                let kind = if depth >= OCTREE_DEPTH {
                    Kind::Leaf
                } else {
                    Kind::Inner
                };
                self.pool.set_value(kind, block, slot, v)
            }
        }
    }

    /// The child block of a node ([`NO_BLOCK`] when it has none, always at the finest depth).
    #[inline]
    pub(crate) fn node_children(&self, n: NodeRef) -> u32 {
        match n {
            NodeRef::Root => self.root_children,
            NodeRef::Slot { depth, block, slot } => {
                if depth >= OCTREE_DEPTH {
                    NO_BLOCK
                } else {
                    self.pool.child(block, slot)
                }
            }
        }
    }

    #[inline]
    pub(crate) fn set_node_children(&mut self, n: NodeRef, children: u32) {
        match n {
            NodeRef::Root => self.root_children = children,
            NodeRef::Slot { depth, block, slot } => {
                if depth < OCTREE_DEPTH {
                    self.pool.set_child(block, slot, children)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
