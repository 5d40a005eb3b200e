//! Loading a scene: parsing its TOML (errors name the line) and checking the values and the
//! material names ([`Scene`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result, Warning};
use crate::synth::scene::materials::{builtin_materials, MaterialKind, MaterialSpec};
use crate::synth::scene::presets::{preset_names, preset_text};
use crate::synth::scene::schema::{SceneFile, TrajectoryKind, TrajectorySpec};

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
            let message = crate::error::shorten(&message, crate::error::MAX_PATH_CHARS);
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
        // An error at `span` unless `m` names a material.
        let material = |span: std::ops::Range<usize>, m: &str| -> Result<()> {
            if known(m) {
                Ok(())
            } else {
                self.err(
                    span,
                    format!("a known material, not `{m}` (known: {})", names()),
                )
            }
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
                material(b.span(), m)?;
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
            material(p.span(), &s.material)?;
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
            material(p.span(), &s.material)?;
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
            material(f.span(), &s.material)?;
        }

        let c = &self.file.camera;
        let max = crate::synth::MAX_SIDE;
        if c.width == 0 || c.height == 0 || c.width > max || c.height > max {
            return Err(Error::invalid(
                &self.source,
                format!(
                    "[camera] width {} and height {}: expected 1 to {max} pixels a side (the \
                     largest image slam run tracks)",
                    c.width, c.height
                ),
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
        if self.file.frames == Some(0) {
            return Err(Error::invalid(
                &self.source,
                "frames (the default number of frames) >= 1",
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
        if t.closed == Some(true) && t.kind != TrajectoryKind::Loop {
            return self.err(ts, "closed = true only with kind = \"loop\"");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::scene::PRESETS;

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
