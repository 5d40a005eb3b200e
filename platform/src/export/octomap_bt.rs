//! OctoMap's binary tree files (`.bt`), written and read.
//!
//! The file is OctoMap's `writeBinary` output: the text header
//!
//! ```text
//! # Octomap OcTree binary file
//! # (feel free to add / change comments, but leave the first line as it is!)
//! #
//! id OcTree
//! size N
//! res R
//! data
//! ```
//!
//! then the node stream of `slam_core::map::octree::serial` (2 bytes a node with children,
//! 2 bits a child). `N` counts the nodes, the root included, and OctoMap refuses a file
//! whose stream describes another number. Like OctoMap's `writeBinary`, [`write_bt`] writes
//! the tree as it is; call `Octree::to_max_likelihood` first for OctoMap's smaller pruned
//! files. Reading accepts any comment lines and `id OcTree` (other tree types, such as
//! `ColorOcTree`, use a different stream and are refused).

use std::path::Path;

use slam_core::config::OctreeConfig;
use slam_core::map::octree::ByteSink;
use slam_core::map::Octree;

use crate::error::{Error, Result};

/// OctoMap's first line of a `.bt` file.
pub const BT_FIRST_LINE: &str = "# Octomap OcTree binary file";

struct VecSink(Vec<u8>);

impl ByteSink for VecSink {
    fn put(&mut self, bytes: &[u8]) -> core::result::Result<(), slam_core::Error> {
        self.0.extend_from_slice(bytes);
        Ok(())
    }
}

/// The bytes of the `.bt` file of `tree`.
pub fn bt_bytes(tree: &Octree<'_>) -> Vec<u8> {
    let header = format!(
        "{BT_FIRST_LINE}\n# (feel free to add / change comments, but leave the first line as it is!)\n#\nid OcTree\nsize {}\nres {}\ndata\n",
        tree.serialised_nodes(),
        tree.resolution()
    );
    let mut sink = VecSink(header.into_bytes());
    // The Vec sink never fails.
    let _ = tree.write_stream(&mut sink);
    sink.0
}

/// Writes `tree` to `path` as a `.bt` file, whole or not at all
/// ([`crate::output::write_file`]); returns the bytes written.
pub fn write_bt(tree: &Octree<'_>, path: &Path) -> Result<usize> {
    let bytes = bt_bytes(tree);
    crate::output::write_file(path, &bytes)?;
    Ok(bytes.len())
}

/// A `.bt` file's header and its node stream.
#[derive(Debug, Clone, PartialEq)]
pub struct BtFile {
    /// Resolution, metres.
    pub resolution: f64,
    /// Nodes, the root included.
    pub nodes: usize,
    /// The node stream.
    pub data: Vec<u8>,
}

/// Parses the bytes of a `.bt` file; `path` is used in messages.
pub fn parse_bt(path: &Path, bytes: &[u8]) -> Result<BtFile> {
    let mut pos = 0usize;
    let mut line_no = 0usize;
    let mut next_line = |pos: &mut usize| -> Option<String> {
        let rest = bytes.get(*pos..)?;
        let n = rest.iter().position(|&b| b == b'\n')?;
        *pos += n + 1;
        line_no += 1;
        Some(
            String::from_utf8_lossy(&rest[..n])
                .trim_end_matches('\r')
                .to_string(),
        )
    };
    let first = next_line(&mut pos).unwrap_or_default();
    if !first.starts_with(BT_FIRST_LINE) {
        return Err(Error::invalid(
            path,
            format!("not an OctoMap binary file: the first line is not '{BT_FIRST_LINE}'"),
        ));
    }
    let (mut id, mut size, mut res) = (None, None, None);
    loop {
        let Some(line) = next_line(&mut pos) else {
            return Err(Error::invalid(path, "the header has no 'data' line"));
        };
        let mut words = line.split_whitespace();
        match words.next() {
            Some("data") => break,
            Some("id") => id = words.next().map(str::to_string),
            Some("size") => size = words.next().and_then(|w| w.parse::<usize>().ok()),
            Some("res") => res = words.next().and_then(|w| w.parse::<f64>().ok()),
            _ => {} // comments and unknown keys, as OctoMap skips them
        }
    }
    match id.as_deref() {
        Some("OcTree") => {}
        other => {
            return Err(Error::invalid(
                path,
                format!("tree type {other:?}: only 'OcTree' files can be read"),
            ))
        }
    }
    let nodes = size.ok_or_else(|| Error::invalid(path, "no valid 'size N' line"))?;
    let resolution = res
        .filter(|r| *r > 0.0 && r.is_finite())
        .ok_or_else(|| Error::invalid(path, "no valid 'res R' line"))?;
    Ok(BtFile {
        resolution,
        nodes,
        data: bytes[pos..].to_vec(),
    })
}

/// Reads a `.bt` file's header and stream.
pub fn read_bt_file(path: &Path) -> Result<BtFile> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_bt(path, &bytes)
}

impl BtFile {
    /// Builds the tree in `storage` with `config` (its resolution replaced by the file's).
    pub fn into_tree<'s>(
        &self,
        path: &Path,
        storage: &'s mut [u8],
        config: &OctreeConfig,
    ) -> Result<Octree<'s>> {
        let config = OctreeConfig {
            resolution_m: self.resolution as f32,
            ..*config
        };
        let mut tree =
            Octree::new(storage, &config).map_err(|e| Error::invalid(path, e.to_string()))?;
        let used = tree
            .read_stream(&self.data, self.nodes)
            .map_err(|e| Error::invalid(path, e.to_string()))?;
        if used != self.data.len() {
            return Err(Error::invalid(
                path,
                format!(
                    "{} bytes follow the {} nodes of the header",
                    self.data.len() - used,
                    self.nodes
                ),
            ));
        }
        Ok(tree)
    }
}

/// Reads the `.bt` file at `path` into a tree in `storage`.
pub fn read_bt<'s>(
    path: &Path,
    storage: &'s mut [u8],
    config: &OctreeConfig,
) -> Result<Octree<'s>> {
    read_bt_file(path)?.into_tree(path, storage, config)
}
