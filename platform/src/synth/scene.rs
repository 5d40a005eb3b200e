//! Scene files: a small TOML description of a room, its furniture, posters, moving objects, the
//! camera (film and lens), the depth sensor and the camera's motion.
//!
//! The presets (`room-static`, `room-dynamic`, `corridor-fast`) are such files, built into the
//! binary; `slam synth --preset NAME --print-scene > my.toml` writes one out for editing and
//! `slam synth --scene my.toml` reads it back. Every section and field is optional except
//! `[room]`; unknown fields are errors, so that a typo does not go unnoticed.
//!
//! Coordinates are metres in a world frame whose z axis points up; the room is the box
//! `[0, size.x] x [0, size.y] x [0, size.z]`. Angles are degrees.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::error::{Error, Result, Warning};

/// The built-in presets: name, one-line description, TOML text.
pub const PRESETS: [(&str, &str, &str); 3] = [
    (
        "room-static",
        "furnished 6 x 5 m room, smooth hand-held motion, nothing moves",
        include_str!("../../presets/room-static.toml"),
    ),
    (
        "room-dynamic",
        "the furnished room with people walking across and two ceiling fans, TUM-VI-like loop",
        include_str!("../../presets/room-dynamic.toml"),
    ),
    (
        "corridor-fast",
        "a long corridor walked quickly with fast rotations",
        include_str!("../../presets/corridor-fast.toml"),
    ),
];

/// The TOML text of a preset.
pub fn preset_text(name: &str) -> Option<&'static str> {
    PRESETS
        .iter()
        .find(|(n, _, _)| n.eq_ignore_ascii_case(name))
        .map(|(_, _, t)| *t)
}

/// The names of the presets, comma separated, for messages.
pub fn preset_names() -> String {
    PRESETS.map(|(n, _, _)| n).join(", ")
}

/// A whole scene file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Name of the scene, written into the lists' comments.
    #[serde(default)]
    pub name: Option<String>,
    /// Free text for people.
    #[serde(default)]
    pub description: Option<String>,
    /// Film, lens and image size.
    #[serde(default)]
    pub camera: CameraSpec,
    /// The depth sensor model.
    #[serde(default)]
    pub depth: DepthSpec,
    /// Image noise, motion blur and exposure.
    #[serde(default)]
    pub image: ImageSpec,
    /// The light.
    #[serde(default)]
    pub light: LightSpec,
    /// The room's size and surfaces.
    pub room: Spanned<RoomSpec>,
    /// Materials by name (added to, or replacing, the built-in ones).
    #[serde(default)]
    pub materials: BTreeMap<String, Spanned<MaterialSpec>>,
    /// Furniture: static boxes.
    #[serde(default)]
    pub boxes: Vec<Spanned<BoxSpec>>,
    /// Posters on the walls.
    #[serde(default)]
    pub posters: Vec<Spanned<PosterSpec>>,
    /// Box-shaped people walking back and forth (dynamic).
    #[serde(default)]
    pub people: Vec<Spanned<PersonSpec>>,
    /// Ceiling fans (dynamic blades).
    #[serde(default)]
    pub fans: Vec<Spanned<FanSpec>>,
    /// The camera's motion (hand-held around the room's centre when left out).
    #[serde(default)]
    pub trajectory: Option<Spanned<TrajectorySpec>>,
}

/// Film, lens and image size: `fx = width * focal_mm / film_mm[0]`, `fy = height * focal_mm /
/// film_mm[1]`, principal point at the image centre.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSpec {
    /// Image width, pixels (`--width` overrides).
    pub width: u32,
    /// Image height, pixels (`--height` overrides).
    pub height: u32,
    /// Focal length, millimetres.
    pub focal_mm: f64,
    /// Film (sensor) width and height, millimetres.
    pub film_mm: [f64; 2],
    /// Frames per second (the timestamps' rate).
    pub rate_hz: f64,
}

impl Default for CameraSpec {
    fn default() -> Self {
        // A Kinect-like 4:3 camera: fx = fy = 525 at 640x480 (ROS's default intrinsics).
        CameraSpec {
            width: 640,
            height: 480,
            focal_mm: 2.953125,
            film_mm: [3.6, 2.7],
            rate_hz: 30.0,
        }
    }
}

/// A Kinect-like depth sensor.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthSpec {
    /// Nearest measured depth, metres (nearer is a hole).
    pub min_m: f32,
    /// Range limit, metres (farther is a hole).
    pub max_m: f32,
    /// Constant part of the noise's standard deviation, metres.
    pub noise_m: f32,
    /// Part of the standard deviation that grows with depth squared: sigma = noise_m + noise_z2 * z^2.
    pub noise_z2: f32,
    /// Quantisation step of the disparity 1/z, 1/m (0 turns it off; the Kinect's is about 0.0029).
    pub disparity_step: f32,
    /// A pixel whose depth exceeds a neighbour's by more than this fraction lies on a depth edge.
    pub edge_threshold: f32,
    /// Probability that a pixel on the far side of a depth edge is a hole.
    pub edge_hole_probability: f32,
    /// Depth PNG units per metre (TUM: 5000).
    pub factor: f64,
}

impl Default for DepthSpec {
    fn default() -> Self {
        DepthSpec {
            min_m: 0.4,
            max_m: 5.0,
            noise_m: 0.0005,
            noise_z2: 0.0019,
            disparity_step: 0.0029,
            edge_threshold: 0.04,
            edge_hole_probability: 0.8,
            factor: 5000.0,
        }
    }
}

/// Image effects.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImageSpec {
    /// Standard deviation of the Gaussian pixel noise, 8-bit levels (0 turns it off).
    pub noise: f32,
    /// Average several renderings over the exposure time.
    pub motion_blur: bool,
    /// Renderings averaged when `motion_blur` is on.
    pub blur_samples: u32,
    /// Exposure time, seconds (the span the blur samples cover).
    pub exposure_s: f64,
    /// Relative amplitude of slow exposure (gain) changes, 0 for none (0.2 = +-20 %).
    pub exposure_variation: f32,
    /// Period of the exposure changes, seconds.
    pub exposure_period_s: f64,
}

impl Default for ImageSpec {
    fn default() -> Self {
        ImageSpec {
            noise: 2.0,
            motion_blur: false,
            blur_samples: 3,
            exposure_s: 0.02,
            exposure_variation: 0.0,
            exposure_period_s: 6.0,
        }
    }
}

/// A point light with an ambient term: shade = ambient + diffuse * max(0, cos(angle to light)).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LightSpec {
    /// Position of the light, metres; `None` puts it 0.5 m under the centre of the ceiling.
    pub position: Option<[f32; 3]>,
    /// Ambient light, 0..1.
    pub ambient: f32,
    /// Diffuse light, 0..1.
    pub diffuse: f32,
}

impl Default for LightSpec {
    fn default() -> Self {
        LightSpec {
            position: None,
            ambient: 0.45,
            diffuse: 0.6,
        }
    }
}

/// The room: an axis-aligned box seen from inside.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoomSpec {
    /// Size along x, y, z (z is the height), metres.
    pub size: [f32; 3],
    /// Material of the four walls, or of each wall in the order west (x = 0), east (x = size.x),
    /// south (y = 0), north (y = size.y).
    #[serde(default = "default_walls")]
    pub walls: Walls,
    /// Material of the floor.
    #[serde(default = "default_floor")]
    pub floor: String,
    /// Material of the ceiling.
    #[serde(default = "default_ceiling")]
    pub ceiling: String,
}

fn default_walls() -> Walls {
    Walls::All("plaster".into())
}
fn default_floor() -> String {
    "wood".into()
}
fn default_ceiling() -> String {
    "ceiling".into()
}

/// One material for all walls, or one per wall (west, east, south, north).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum Walls {
    /// All four walls.
    All(String),
    /// West, east, south, north.
    Each([String; 4]),
}

impl Walls {
    /// West, east, south, north.
    pub fn each(&self) -> [String; 4] {
        match self {
            Walls::All(m) => [m.clone(), m.clone(), m.clone(), m.clone()],
            Walls::Each(m) => m.clone(),
        }
    }
}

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

/// A static box (furniture).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Centre, metres.
    pub center: [f32; 3],
    /// Full size along its own x, y, z, metres.
    pub size: [f32; 3],
    /// Rotation: angles about x, y, z, degrees, applied x first (R = Rz Ry Rx).
    #[serde(default)]
    pub rotation_deg: [f32; 3],
    /// Material of the sides.
    pub material: String,
    /// Material of the top face, when different.
    #[serde(default)]
    pub top: Option<String>,
}

/// A wall of the room.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Wall {
    /// x = 0.
    West,
    /// x = size.x.
    East,
    /// y = 0.
    South,
    /// y = size.y.
    North,
}

/// A poster (a thin box) on a wall.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PosterSpec {
    /// The wall it hangs on.
    pub wall: Wall,
    /// Position of its centre along the wall (x for south/north, y for west/east), metres.
    pub along_m: f32,
    /// Height of its centre, metres.
    pub height_m: f32,
    /// Width and height, metres.
    pub size: [f32; 2],
    /// Material (a `fit` material shows the whole texture once).
    #[serde(default = "default_poster")]
    pub material: String,
}

fn default_poster() -> String {
    "poster".into()
}

/// A box-shaped person walking back and forth between two points.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PersonSpec {
    /// One end of the walk (x, y), metres.
    pub from: [f32; 2],
    /// The other end (x, y), metres.
    pub to: [f32; 2],
    /// Walking speed, m/s.
    #[serde(default = "default_speed")]
    pub speed_mps: f32,
    /// Time offset along the walk, seconds.
    #[serde(default)]
    pub phase_s: f32,
    /// Body height, metres.
    #[serde(default = "default_height")]
    pub height_m: f32,
    /// Material of the clothes.
    #[serde(default = "default_cloth")]
    pub material: String,
}

fn default_speed() -> f32 {
    1.0
}
fn default_height() -> f32 {
    1.75
}
fn default_cloth() -> String {
    "cloth".into()
}

/// A ceiling fan: a rod from the ceiling, a hub and rotating blades.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FanSpec {
    /// Centre of the hub, metres.
    pub center: [f32; 3],
    /// Number of blades.
    #[serde(default = "default_blades")]
    pub blades: u32,
    /// Blade length from the axis, metres.
    #[serde(default = "default_radius")]
    pub radius_m: f32,
    /// Blade width, metres.
    #[serde(default = "default_blade_width")]
    pub blade_width_m: f32,
    /// Revolutions per minute (negative turns the other way).
    #[serde(default = "default_rpm")]
    pub rpm: f32,
    /// Blade pitch, degrees.
    #[serde(default = "default_blade_pitch")]
    pub pitch_deg: f32,
    /// Material of the blades.
    #[serde(default = "default_fan")]
    pub material: String,
}

fn default_blades() -> u32 {
    4
}
fn default_radius() -> f32 {
    0.6
}
fn default_blade_width() -> f32 {
    0.14
}
fn default_rpm() -> f32 {
    60.0
}
fn default_blade_pitch() -> f32 {
    12.0
}
fn default_fan() -> String {
    "fan".into()
}

/// Kinds of camera motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrajectoryKind {
    /// Smooth hand-held motion around `center`: sums of sinusoids on all six axes.
    Handheld,
    /// The same with large, fast rotations.
    FastRotation,
    /// A TUM-VI-room-like loop: an ellipse around `center`, looking ahead and outwards, with
    /// hand-held sway.
    Loop,
}

/// The camera's motion. Fields left out take the defaults of `kind`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySpec {
    /// The kind of motion.
    #[serde(default = "default_kind")]
    pub kind: TrajectoryKind,
    /// Centre of the motion, metres; `None`: the room's centre at 1.4 m.
    #[serde(default)]
    pub center: Option<[f32; 3]>,
    /// Mean heading (yaw about z, 0 = looking along +x), degrees.
    #[serde(default)]
    pub yaw_deg: Option<f32>,
    /// Mean pitch (positive looks up), degrees.
    #[serde(default)]
    pub pitch_deg: Option<f32>,
    /// Amplitude of the position sway along x, y, z, metres.
    #[serde(default)]
    pub position_amplitude_m: Option<[f32; 3]>,
    /// Amplitude of the yaw, pitch and roll sway, degrees.
    #[serde(default)]
    pub rotation_amplitude_deg: Option<[f32; 3]>,
    /// Base frequency of the position sway, Hz (harmonics at about 2.1x and 3.7x).
    #[serde(default)]
    pub frequency_hz: Option<f32>,
    /// Base frequency of the rotation sway, Hz.
    #[serde(default)]
    pub rotation_frequency_hz: Option<f32>,
    /// Loop: half-axes of the ellipse along x and y, metres.
    #[serde(default)]
    pub loop_radius_m: Option<[f32; 2]>,
    /// Loop: time for one round, seconds.
    #[serde(default)]
    pub loop_period_s: Option<f32>,
    /// Loop: viewing direction relative to the direction of travel (negative looks outwards
    /// for the anticlockwise loop), degrees.
    #[serde(default)]
    pub look_offset_deg: Option<f32>,
}

fn default_kind() -> TrajectoryKind {
    TrajectoryKind::Handheld
}

impl Default for TrajectorySpec {
    fn default() -> Self {
        TrajectorySpec {
            kind: TrajectoryKind::Handheld,
            center: None,
            yaw_deg: None,
            pitch_deg: None,
            position_amplitude_m: None,
            rotation_amplitude_deg: None,
            frequency_hz: None,
            rotation_frequency_hz: None,
            loop_radius_m: None,
            loop_period_s: None,
            look_offset_deg: None,
        }
    }
}

/// A parsed and checked scene, with the file it came from (for messages and relative paths).
#[derive(Debug, Clone)]
pub struct Scene {
    /// The parsed file.
    pub file: SceneFile,
    /// Where it came from: a path, or `preset:NAME`.
    pub source: PathBuf,
    /// The TOML text (written into the output folder as `scene.toml`).
    pub text: String,
    /// All materials: built-in ones overridden by the file's.
    pub materials: BTreeMap<String, MaterialSpec>,
    /// Problems that do not stop the work.
    pub warnings: Vec<Warning>,
}

/// One-based line of byte offset `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    text.as_bytes()[..at.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The text of one-based line `line`.
fn line_text(text: &str, line: usize) -> &str {
    text.split('\n').nth(line.saturating_sub(1)).unwrap_or("")
}

impl Scene {
    /// A built-in preset.
    pub fn preset(name: &str) -> Result<Self> {
        let text = preset_text(name).ok_or_else(|| {
            Error::data(format!(
                "unknown preset `{name}`: expected one of {}",
                preset_names()
            ))
        })?;
        Scene::parse(Path::new(&format!("preset:{name}")), text)
    }

    /// Reads a scene file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = crate::error::read_text(path)?;
        Scene::parse(path, &text)
    }

    /// Parses and checks scene text; `path` names it in messages.
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        let file: SceneFile = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(1);
            let message = e.message().trim().replace('\n', " ");
            Error::parse(
                path,
                line,
                format!("a valid scene file ({message})"),
                line_text(text, line),
            )
        })?;
        let mut scene = Scene {
            file,
            source: path.to_path_buf(),
            text: text.to_string(),
            materials: builtin_materials(),
            warnings: Vec::new(),
        };
        scene.check()?;
        Ok(scene)
    }

    /// The trajectory section, or the default one.
    pub fn trajectory(&self) -> TrajectorySpec {
        self.file
            .trajectory
            .as_ref()
            .map(|t| t.get_ref().clone())
            .unwrap_or_default()
    }

    /// The folder relative to which image files of the scene are looked up (none for presets).
    pub fn base_dir(&self) -> Option<PathBuf> {
        if self.source.to_string_lossy().starts_with("preset:") {
            None
        } else {
            Some(
                self.source
                    .parent()
                    .map(Path::to_path_buf)
                    .unwrap_or_default(),
            )
        }
    }

    fn err<T>(&self, span: std::ops::Range<usize>, expected: impl Into<String>) -> Result<T> {
        let line = line_of(&self.text, span.start);
        Err(Error::parse(
            &self.source,
            line,
            expected,
            line_text(&self.text, line),
        ))
    }

    fn check(&mut self) -> Result<()> {
        for (name, spec) in &self.file.materials {
            let s = spec.get_ref();
            if !(s.tile_m > 0.0 && s.tile_m.is_finite()) || s.cells == 0 {
                return self.err(
                    spec.span(),
                    format!("material `{name}` with tile_m > 0 and cells >= 1"),
                );
            }
            if s.kind == MaterialKind::Image && s.file.is_none() {
                return self.err(
                    spec.span(),
                    format!("material `{name}` of kind \"image\" with a `file`"),
                );
            }
        }
        for (name, spec) in &self.file.materials {
            self.materials.insert(name.clone(), spec.get_ref().clone());
        }
        let known = |m: &str| self.materials.contains_key(m);
        let names = || {
            self.materials
                .keys()
                .cloned()
                .collect::<Vec<_>>()
                .join(", ")
        };

        let room = self.file.room.get_ref();
        let rs = self.file.room.span();
        if room.size.iter().any(|&s| !(s > 0.2 && s < 1000.0)) {
            return self.err(rs, "room size [x, y, z] between 0.2 and 1000 m");
        }
        let mut surf = room.walls.each().to_vec();
        surf.push(room.floor.clone());
        surf.push(room.ceiling.clone());
        for m in &surf {
            if !known(m) {
                return self.err(
                    rs,
                    format!(
                        "a known material for the room, not `{m}` (known: {})",
                        names()
                    ),
                );
            }
        }

        let finite3 = |v: &[f32; 3]| v.iter().all(|x| x.is_finite());
        for b in &self.file.boxes {
            let s = b.get_ref();
            if !finite3(&s.center)
                || !finite3(&s.rotation_deg)
                || s.size.iter().any(|&x| !(x > 0.0 && x.is_finite()))
            {
                return self.err(b.span(), "a box with finite center, positive size");
            }
            for m in std::iter::once(&s.material).chain(s.top.iter()) {
                if !known(m) {
                    return self.err(
                        b.span(),
                        format!("a known material, not `{m}` (known: {})", names()),
                    );
                }
            }
        }
        for p in &self.file.posters {
            let s = p.get_ref();
            if s.size.iter().any(|&x| !(x > 0.0 && x.is_finite()))
                || !s.along_m.is_finite()
                || !s.height_m.is_finite()
            {
                return self.err(p.span(), "a poster with positive size and finite position");
            }
            if !known(&s.material) {
                return self.err(
                    p.span(),
                    format!(
                        "a known material, not `{}` (known: {})",
                        s.material,
                        names()
                    ),
                );
            }
        }
        for p in &self.file.people {
            let s = p.get_ref();
            let ok = s.from.iter().chain(s.to.iter()).all(|x| x.is_finite())
                && s.speed_mps.is_finite()
                && s.speed_mps >= 0.0
                && s.phase_s.is_finite()
                && s.height_m > 0.3
                && s.height_m < 3.0;
            if !ok {
                return self.err(
                    p.span(),
                    "a person with finite from/to, speed_mps >= 0 and height_m in 0.3..3",
                );
            }
            if !known(&s.material) {
                return self.err(
                    p.span(),
                    format!(
                        "a known material, not `{}` (known: {})",
                        s.material,
                        names()
                    ),
                );
            }
        }
        for f in &self.file.fans {
            let s = f.get_ref();
            let ok = finite3(&s.center)
                && (1..=16).contains(&s.blades)
                && s.radius_m > 0.0
                && s.blade_width_m > 0.0
                && s.rpm.is_finite()
                && s.pitch_deg.is_finite();
            if !ok {
                return self.err(
                    f.span(),
                    "a fan with 1..16 blades, positive radius_m and blade_width_m, finite rpm",
                );
            }
            if !known(&s.material) {
                return self.err(
                    f.span(),
                    format!(
                        "a known material, not `{}` (known: {})",
                        s.material,
                        names()
                    ),
                );
            }
        }

        let c = &self.file.camera;
        if c.width == 0 || c.height == 0 || c.width > 8192 || c.height > 8192 {
            return Err(Error::invalid(
                &self.source,
                "[camera] width and height must be 1..8192 pixels",
            ));
        }
        let film_ok = c.film_mm.iter().all(|&x| x > 0.0 && x.is_finite());
        if !(c.focal_mm > 0.0 && c.focal_mm.is_finite() && film_ok) {
            return Err(Error::invalid(
                &self.source,
                "[camera] focal_mm and film_mm must be positive",
            ));
        }
        if !(c.rate_hz > 0.0 && c.rate_hz <= 10_000.0) {
            return Err(Error::invalid(
                &self.source,
                "[camera] rate_hz must be in (0, 10000]",
            ));
        }
        let d = &self.file.depth;
        let depth_ok = d.min_m >= 0.0
            && d.max_m > d.min_m
            && d.noise_m >= 0.0
            && d.noise_z2 >= 0.0
            && d.disparity_step >= 0.0
            && d.edge_threshold > 0.0
            && (0.0..=1.0).contains(&d.edge_hole_probability)
            && d.factor > 0.0
            && (d.max_m as f64) * d.factor <= 65535.0;
        if !depth_ok {
            return Err(Error::invalid(
                &self.source,
                "[depth] expects 0 <= min_m < max_m, non-negative noise terms, edge_threshold > 0, \
                 edge_hole_probability in 0..1, factor > 0 and max_m * factor <= 65535",
            ));
        }
        let i = &self.file.image;
        let image_ok = (0.0..100.0).contains(&i.noise)
            && (1..=16).contains(&i.blur_samples)
            && (0.0..1.0).contains(&i.exposure_s)
            && (0.0..1.0).contains(&i.exposure_variation)
            && i.exposure_period_s > 0.0
            && i.exposure_period_s.is_finite();
        if !image_ok {
            return Err(Error::invalid(
                &self.source,
                "[image] expects noise in 0..100, blur_samples in 1..16, exposure_s in 0..1, \
                 exposure_variation in 0..1 and exposure_period_s > 0",
            ));
        }
        let Some(spanned) = &self.file.trajectory else {
            return Ok(());
        };
        let (t, ts) = (spanned.get_ref(), spanned.span());
        let all_finite = t.center.iter().flatten().all(|x| x.is_finite())
            && t.position_amplitude_m
                .iter()
                .flatten()
                .all(|x| x.is_finite())
            && t.rotation_amplitude_deg
                .iter()
                .flatten()
                .all(|x| x.is_finite())
            && t.loop_radius_m.iter().flatten().all(|x| x.is_finite())
            && [
                t.yaw_deg,
                t.pitch_deg,
                t.look_offset_deg,
                t.frequency_hz,
                t.rotation_frequency_hz,
            ]
            .iter()
            .flatten()
            .all(|x| x.is_finite());
        if !all_finite || t.loop_period_s.is_some_and(|p| p <= 0.0 || p.is_nan()) {
            return self.err(ts, "a trajectory with finite values and loop_period_s > 0");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_parse() {
        for (name, _, _) in PRESETS {
            let s = Scene::preset(name).unwrap();
            assert!(s.file.room.get_ref().size[0] > 1.0, "{name}");
        }
        assert!(Scene::preset("nope")
            .unwrap_err()
            .to_string()
            .contains("room-static"));
    }

    #[test]
    fn errors_name_the_line() {
        let p = Path::new("s.toml");
        let e = Scene::parse(p, "[room]\nsize = [4, 4, 2.5]\ncolour = 3\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("s.toml:3: expected a valid scene file"),
            "{e}"
        );
        let e = Scene::parse(p, "[room]\nsize = [4, 4, 2.5]\n\n[[boxes]]\ncenter = [1, 1, 0.5]\nsize = [1, 1, 1]\nmaterial = \"unobtainium\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("s.toml:4: expected a known material"), "{e}");
        let e = Scene::parse(p, "[room]\nsize = [4, -4, 2.5]\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("s.toml:1: expected room size"), "{e}");
    }
}
