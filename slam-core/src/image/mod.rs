//! The image layer: checked grayscale and depth views over caller storage, the frame that
//! pairs them, and the fixed-point image pyramid.

pub mod depth;
pub mod frame;
pub mod pyramid;
pub mod view;

pub use depth::DepthView;
pub use frame::Frame;
pub use pyramid::{
    level_size, pyramid_storage_bytes, pyramid_storage_bytes_in_place, Copied, FrameAccess,
    InPlace, Pyramid,
};
pub use view::{ImageView, ImageViewMut};
