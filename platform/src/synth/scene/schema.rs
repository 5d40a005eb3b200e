//! The scene file's schema: the serde structs its TOML is read into, with their defaults. Unknown
//! fields are errors (`deny_unknown_fields`), so that a typo does not go unnoticed.

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;

use crate::synth::scene::materials::MaterialSpec;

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
    /// Number of frames `slam synth` renders when `--frames` is not given (300 when left out).
    #[serde(default)]
    pub frames: Option<usize>,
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
    /// Loop: a closed loop, the same every lap: the sway frequencies are rounded to whole
    /// numbers of cycles per lap, so that the camera returns exactly to its start pose after
    /// each `loop_period_s` (default false).
    #[serde(default)]
    pub closed: Option<bool>,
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
            closed: None,
        }
    }
}
