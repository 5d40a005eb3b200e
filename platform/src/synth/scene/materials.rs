//! Materials: how a surface's texture is made ([`MaterialSpec`]) and the built-in ones that every
//! scene can name.

use std::collections::BTreeMap;

use serde::Deserialize;

/// How a material's texture is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MaterialKind {
    /// One colour with faint, smooth variation (a weakly textured surface).
    Plain,
    /// A checkerboard of `color` and `color2`, `cells` squares per tile side.
    Checker,
    /// Tiles of random colours between `color` and `color2`, with grout lines.
    Mosaic,
    /// Random rectangles of vivid colours on a `color` background (a poster).
    Rects,
    /// Wooden planks with grain, `cells` planks per tile.
    Wood,
    /// Bricks of `color` jittered, in mortar of `color2`, `cells` rows per tile.
    Bricks,
    /// An image file (PNG or JPEG), `file` relative to `--textures DIR` or the scene file.
    Image,
}

/// A material: a texture and how it is laid onto surfaces.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaterialSpec {
    /// How the texture is made.
    pub kind: MaterialKind,
    /// Main colour, 8-bit RGB.
    pub color: [u8; 3],
    /// Second colour, 8-bit RGB.
    pub color2: [u8; 3],
    /// Pattern cells along a tile side (checker squares, mosaic tiles, planks, brick rows).
    pub cells: u32,
    /// Number of rectangles (`rects`).
    pub count: u32,
    /// Strength of the variation, 0..1 (`plain`, `wood`, `bricks`).
    pub contrast: f32,
    /// Side of one texture tile on the surface, metres (the texture repeats).
    pub tile_m: f32,
    /// Stretch the texture once over each face instead of tiling it (posters).
    pub fit: bool,
    /// The image file of `kind = "image"`.
    pub file: Option<String>,
}

impl Default for MaterialSpec {
    fn default() -> Self {
        MaterialSpec {
            kind: MaterialKind::Plain,
            color: [200, 200, 200],
            color2: [60, 60, 60],
            cells: 8,
            count: 40,
            contrast: 0.1,
            tile_m: 1.0,
            fit: false,
            file: None,
        }
    }
}

/// The built-in materials, available to every scene under these names.
pub fn builtin_materials() -> BTreeMap<String, MaterialSpec> {
    let m = |kind, color, color2, cells, contrast, tile_m, fit| MaterialSpec {
        kind,
        color,
        color2,
        cells,
        contrast,
        tile_m,
        fit,
        ..MaterialSpec::default()
    };
    use MaterialKind::*;
    [
        (
            "plaster",
            m(Plain, [214, 208, 196], [0; 3], 8, 0.06, 2.0, false),
        ),
        (
            "plaster-blue",
            m(Plain, [150, 170, 196], [0; 3], 8, 0.06, 2.0, false),
        ),
        (
            "ceiling",
            m(Plain, [236, 236, 230], [0; 3], 8, 0.03, 2.0, false),
        ),
        (
            "wood",
            m(Wood, [156, 104, 60], [96, 60, 32], 6, 0.35, 1.2, false),
        ),
        (
            "wood-dark",
            m(Wood, [110, 70, 40], [60, 36, 20], 4, 0.35, 0.8, false),
        ),
        (
            "checker",
            m(Checker, [235, 235, 235], [30, 30, 30], 8, 0.0, 0.8, false),
        ),
        (
            "mosaic",
            m(Mosaic, [40, 90, 160], [230, 200, 90], 10, 0.0, 1.0, false),
        ),
        (
            "bricks",
            m(Bricks, [160, 72, 50], [200, 196, 186], 12, 0.25, 1.6, false),
        ),
        (
            "carpet",
            m(Mosaic, [90, 40, 40], [170, 120, 70], 16, 0.0, 0.6, false),
        ),
        (
            "cloth",
            m(Checker, [40, 60, 120], [200, 60, 50], 6, 0.0, 0.3, false),
        ),
        (
            "cloth-green",
            m(Mosaic, [30, 110, 60], [220, 220, 80], 6, 0.0, 0.4, false),
        ),
        (
            "skin",
            m(Plain, [220, 170, 140], [0; 3], 8, 0.08, 0.5, false),
        ),
        (
            "metal",
            m(Plain, [150, 150, 156], [0; 3], 8, 0.05, 0.5, false),
        ),
        (
            "fan",
            m(Checker, [240, 240, 240], [70, 50, 40], 2, 0.0, 0.3, false),
        ),
        (
            "poster",
            m(Rects, [240, 236, 220], [0; 3], 8, 0.0, 1.0, true),
        ),
        (
            "poster-mosaic",
            m(Mosaic, [200, 30, 40], [30, 40, 200], 7, 0.0, 1.0, true),
        ),
        (
            "poster-checker",
            m(Checker, [250, 250, 250], [10, 10, 10], 6, 0.0, 1.0, true),
        ),
    ]
    .into_iter()
    .map(|(n, s)| (n.to_string(), s))
    .collect()
}
