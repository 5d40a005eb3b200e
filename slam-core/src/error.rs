//! Error values returned by the core. Nothing in the core panics on input: every failure that
//! depends on data is one of these.

/// An error returned by a core operation. New variants may be added: match with a `_` arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Error {
    /// Width or height is zero, or larger than [`crate::config::MAX_IMAGE_DIM`].
    BadDimensions {
        /// Requested width in pixels.
        width: usize,
        /// Requested height in pixels.
        height: usize,
    },
    /// The row stride is smaller than the width.
    BadStride {
        /// Requested stride in bytes.
        stride: usize,
        /// Width in pixels (the smallest valid stride).
        width: usize,
    },
    /// The pixel buffer is shorter than `stride * (height - 1) + width`.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        given: usize,
    },
    /// Pyramid level count outside `1..=MAX_PYRAMID_LEVELS`.
    BadLevelCount {
        /// Requested number of levels.
        levels: usize,
    },
    /// Pyramid scale outside `[MIN_PYRAMID_SCALE, MAX_PYRAMID_SCALE]`.
    BadScale,
    /// A parameter is outside its documented range; the string names it.
    BadParameter(&'static str),
    /// Two images that must have the same size do not.
    SizeMismatch,
    /// The octree's node pool is full: this many cell updates were refused (the tree stays
    /// valid and holds every update that fitted).
    MapFull {
        /// Cell updates refused.
        refused: u32,
    },
    /// A serialised octree is malformed; the string says how.
    BadMapData(&'static str),
}

impl core::fmt::Display for Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Error::BadDimensions { width, height } => write!(
                f,
                "bad image dimensions {width}x{height}: expected 1..={} on each side",
                crate::config::MAX_IMAGE_DIM
            ),
            Error::BadStride { stride, width } => {
                write!(
                    f,
                    "bad stride {stride}: expected at least the width {width}"
                )
            }
            Error::BufferTooSmall { needed, given } => {
                write!(f, "buffer too small: {given} bytes given, {needed} needed")
            }
            Error::BadLevelCount { levels } => write!(
                f,
                "bad pyramid level count {levels}: expected 1..={}",
                crate::config::MAX_PYRAMID_LEVELS
            ),
            Error::BadScale => write!(f, "bad pyramid scale: expected a value in [0.3, 0.9]"),
            Error::BadParameter(name) => write!(f, "parameter out of range: {name}"),
            Error::SizeMismatch => write!(f, "image sizes differ"),
            Error::MapFull { refused } => {
                write!(f, "octree node pool full: {refused} cell updates refused")
            }
            Error::BadMapData(what) => write!(f, "bad octree data: {what}"),
        }
    }
}

impl core::error::Error for Error {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_are_core_errors_with_messages() {
        fn message(e: &dyn core::error::Error) -> String {
            e.to_string()
        }
        let e = Error::BufferTooSmall {
            needed: 10,
            given: 3,
        };
        assert_eq!(message(&e), "buffer too small: 3 bytes given, 10 needed");
        assert!(core::error::Error::source(&e).is_none());
    }
}
