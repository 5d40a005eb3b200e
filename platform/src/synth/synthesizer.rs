//! A scene ready to render ([`Synthesizer`]): its world, camera, motion and seed, and the
//! finished images of one frame ([`FrameImages`]).

use std::path::Path;

use nalgebra::Isometry3;

use crate::dataset::camera::Camera;
use crate::error::{Result, Warning};
use crate::synth::depth;
use crate::synth::noise::{self, gaussian, hash, stream_key};
use crate::synth::render::{render, Sample, World};
use crate::synth::scene::Scene;
use crate::synth::trajectory::Motion;

/// The noise stream of the colour noise.
const STREAM_RGB: u64 = 1;

/// One finished frame: 8-bit RGB, raw 16-bit depth and the mask of moving objects.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameImages {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// RGB, 3 bytes a pixel, row-major.
    pub rgb: Vec<u8>,
    /// Raw depth (`metres * factor`), 0 for none.
    pub depth: Vec<u16>,
    /// 255 where a moving object is seen, else 0.
    pub mask: Vec<u8>,
}

/// The pinhole camera of a film and lens at an image size: `fx = width * focal / film_w`,
/// `fy = height * focal / film_h`, principal point at the image centre; a warning when the
/// image's aspect ratio is not the film's (the pixels are then not square).
pub fn intrinsics(
    width: u32,
    height: u32,
    focal_mm: f64,
    film_mm: [f64; 2],
    depth_factor: f64,
) -> (Camera, Option<String>) {
    let fx = width as f64 * focal_mm / film_mm[0];
    let fy = height as f64 * focal_mm / film_mm[1];
    let mut camera = Camera::pinhole(
        width,
        height,
        fx,
        fy,
        width as f64 / 2.0 - 0.5,
        height as f64 / 2.0 - 0.5,
    );
    camera.depth_factor = depth_factor;
    let image = width as f64 / height as f64;
    let film = film_mm[0] / film_mm[1];
    let warning = ((image / film - 1.0).abs() > 1e-3).then(|| {
        format!(
            "the image's aspect ratio {width}:{height} ({image:.4}) differs from the film's \
             {}x{} mm ({film:.4}): pixels are not square (fx {fx:.2}, fy {fy:.2}); change \
             film_mm or the image size if that is not wanted",
            film_mm[0], film_mm[1]
        )
    });
    (camera, warning)
}

/// A scene ready to render: world, camera, motion and seed.
#[derive(Debug, Clone)]
pub struct Synthesizer {
    /// The scene.
    pub scene: Scene,
    /// The compiled world.
    pub world: World,
    /// The camera (intrinsics and depth factor).
    pub camera: Camera,
    /// The camera motion.
    pub motion: Motion,
    /// The seed of every random choice.
    pub seed: u64,
    /// Problems met while setting up (aspect ratio, objects outside the room, ...).
    pub warnings: Vec<Warning>,
}

impl Synthesizer {
    /// Sets up a scene; `width` and `height` override the scene's image size, `textures` is the
    /// `--textures` folder.
    pub fn new(
        scene: Scene,
        width: Option<u32>,
        height: Option<u32>,
        seed: u64,
        textures: Option<&Path>,
    ) -> Result<Self> {
        let c = &scene.file.camera;
        let (w, h) = (width.unwrap_or(c.width), height.unwrap_or(c.height));
        let max = crate::synth::MAX_SIDE;
        if w == 0 || h == 0 || w > max || h > max {
            return Err(crate::Error::data(format!(
                "image size {w}x{h} (--width, --height or the scene's [camera]): expected 1 to \
                 {max} pixels a side, the largest image slam run tracks"
            )));
        }
        let (camera, aspect) = intrinsics(w, h, c.focal_mm, c.film_mm, scene.file.depth.factor);
        let mut warnings = scene.warnings.clone();
        if let Some(m) = aspect {
            warnings.push(Warning::file(&scene.source, m));
        }
        let (world, w2) = World::build(&scene, seed, textures)?;
        warnings.extend(w2);
        let motion = Motion::new(&scene.trajectory(), world.room, seed);
        Ok(Synthesizer {
            scene,
            world,
            camera,
            motion,
            seed,
            warnings,
        })
    }

    /// Timestamp of frame `i`: `i / rate`, rounded to the microsecond (the 6 decimals the lists
    /// are written with), so that the pose rendered is the pose written.
    pub fn stamp(&self, i: usize) -> f64 {
        (i as f64 / self.scene.file.camera.rate_hz * 1e6).round() / 1e6
    }

    /// Camera-to-world pose of frame `i` (the ground truth).
    pub fn pose(&self, i: usize) -> Isometry3<f64> {
        self.motion.pose(self.stamp(i))
    }

    /// Warnings about the trajectory: poses outside the room among the first `frames`.
    pub fn trajectory_warnings(&self, frames: usize) -> Vec<Warning> {
        let room = self.world.room;
        let outside = (0..frames)
            .filter(|&i| {
                let p = self.pose(i).translation.vector;
                (0..3).any(|k| p[k] < 0.05 || p[k] > room[k] as f64 - 0.05)
            })
            .count();
        if outside > 0 {
            vec![Warning::file(
                &self.scene.source,
                format!("the camera is outside the room (or within 5 cm of a wall) in {outside} of {frames} frames"),
            )]
        } else {
            Vec::new()
        }
    }

    /// Renders frame `i`; `scratch` holds buffers reused between calls.
    pub fn frame(&self, i: usize, scratch: &mut Scratch) -> FrameImages {
        let spec = &self.scene.file;
        let t = self.stamp(i);
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let n = w * h;
        let img = &spec.image;
        scratch.acc.clear();
        scratch.acc.resize(n * 3, 0.0);
        let samples = if img.motion_blur {
            img.blur_samples.max(1) as usize
        } else {
            1
        };
        let mut centre_done = false;
        for k in 0..samples {
            let dt = ((k as f64 + 0.5) / samples as f64 - 0.5) * img.exposure_s;
            let dt = if samples == 1 { 0.0 } else { dt };
            let ts = t + dt;
            let solids = self.world.solids_at(ts);
            render(
                &self.world,
                &solids,
                &self.camera,
                &self.motion.pose(ts),
                &mut scratch.sample,
            );
            if samples == 1 {
                std::mem::swap(&mut scratch.acc, &mut scratch.sample.rgb);
            } else {
                for (a, v) in scratch.acc.iter_mut().zip(&scratch.sample.rgb) {
                    *a += v;
                }
            }
            if dt == 0.0 {
                // The sample is rendered afresh each time, so its buffers can simply change places.
                std::mem::swap(&mut scratch.centre, &mut scratch.sample);
                centre_done = true;
            }
        }
        if !centre_done {
            let solids = self.world.solids_at(t);
            render(
                &self.world,
                &solids,
                &self.camera,
                &self.motion.pose(t),
                &mut scratch.centre,
            );
        }
        let gain = 1.0
            + img.exposure_variation
                * (std::f64::consts::TAU * t / img.exposure_period_s
                    + noise::uniform(noise::mix(self.seed ^ 0xE1)) as f64 * std::f64::consts::TAU)
                    .sin() as f32;
        let scale = gain / samples as f32;
        let key = stream_key(self.seed, i as u64, STREAM_RGB);
        let sigma = img.noise;
        let rgb: Vec<u8> = scratch
            .acc
            .iter()
            .enumerate()
            .map(|(j, &v)| {
                let noise = if sigma > 0.0 {
                    sigma * gaussian(hash(key, j as u64))
                } else {
                    0.0
                };
                // `as u8` saturates: below 0 gives 0, above 255 gives 255.
                (v * scale + noise + 0.5) as u8
            })
            .collect();
        let depth = depth::depth_image(&spec.depth, &scratch.centre.z, w, h, self.seed, i as u64);
        let mask = scratch.centre.dynamic.iter().map(|&d| d * 255).collect();
        FrameImages {
            width: w,
            height: h,
            rgb,
            depth,
            mask,
        }
    }
}

/// Buffers reused from frame to frame by [`Synthesizer::frame`].
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    sample: Sample,
    centre: Sample,
    acc: Vec<f32>,
}
