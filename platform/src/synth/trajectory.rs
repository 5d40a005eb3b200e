//! Camera motion: smooth hand-held sway (sums of sinusoids on all six axes, phases drawn from the
//! seed), a fast-rotation variant and a TUM-VI-room-like loop, optionally closed (the same
//! every lap). Poses are camera-to-world, with
//! the camera looking along its z axis, x to the right and y down, in a world whose z points up.

use std::f64::consts::TAU;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

use crate::synth::noise::Rng;
use crate::synth::scene::{TrajectoryKind, TrajectorySpec};

/// Frequency multipliers of the three harmonics of each axis (incommensurate, so the motion does
/// not repeat soon) and their weights (summing to 1, so the amplitude is the largest excursion).
const HARMONICS: [(f64, f64); 3] = [(1.0, 0.7), (2.13, 0.2), (3.71, 0.1)];

/// A camera motion with every parameter resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// The kind.
    pub kind: TrajectoryKind,
    /// Centre, metres.
    pub center: [f64; 3],
    /// Mean yaw and pitch, radians.
    pub yaw: f64,
    /// Mean pitch, radians.
    pub pitch: f64,
    /// Position sway amplitude, metres.
    pub position_amplitude: [f64; 3],
    /// Yaw, pitch, roll sway amplitude, radians.
    pub rotation_amplitude: [f64; 3],
    /// Base frequency of the position sway, Hz.
    pub frequency: f64,
    /// Base frequency of the rotation sway, Hz.
    pub rotation_frequency: f64,
    /// Loop half-axes, metres.
    pub loop_radius: [f64; 2],
    /// Loop period, seconds.
    pub loop_period: f64,
    /// Loop viewing offset from the direction of travel, radians.
    pub look_offset: f64,
    /// Phases of the harmonics: 6 axes x 3 harmonics, radians.
    pub phases: [[f64; 3]; 6],
    /// A closed loop: every harmonic's frequency is rounded to a whole number (at least 1) of
    /// cycles per `loop_period`, so that the pose repeats exactly every lap.
    pub closed: bool,
}

impl Motion {
    /// Resolves a trajectory section: fields left out take the defaults of its kind; `room` is
    /// the room size (the default centre is its middle at 1.4 m); `seed` draws the phases.
    pub fn new(spec: &TrajectorySpec, room: [f32; 3], seed: u64) -> Self {
        let (pa, ra, f, rf) = match spec.kind {
            TrajectoryKind::Handheld => ([0.3, 0.3, 0.08], [25.0, 8.0, 3.0], 0.08, 0.1),
            TrajectoryKind::FastRotation => ([0.4, 0.4, 0.1], [60.0, 15.0, 8.0], 0.1, 0.5),
            TrajectoryKind::Loop => ([0.08, 0.08, 0.05], [8.0, 5.0, 2.0], 0.3, 0.35),
        };
        let f64s = |a: [f32; 3]| a.map(|x| x as f64);
        let mut rng = Rng::new(seed, "trajectory phases");
        let mut phases = [[0.0; 3]; 6];
        for axis in &mut phases {
            for p in axis.iter_mut() {
                *p = rng.unit() as f64 * TAU;
            }
        }
        Motion {
            kind: spec.kind,
            center: f64s(spec.center.unwrap_or([room[0] / 2.0, room[1] / 2.0, 1.4])),
            yaw: (spec.yaw_deg.unwrap_or(0.0) as f64).to_radians(),
            pitch: (spec.pitch_deg.unwrap_or(-10.0) as f64).to_radians(),
            position_amplitude: f64s(spec.position_amplitude_m.unwrap_or(pa)),
            rotation_amplitude: f64s(spec.rotation_amplitude_deg.unwrap_or(ra))
                .map(f64::to_radians),
            frequency: spec.frequency_hz.unwrap_or(f) as f64,
            rotation_frequency: spec.rotation_frequency_hz.unwrap_or(rf) as f64,
            loop_radius: spec
                .loop_radius_m
                .unwrap_or([room[0] * 0.25, room[1] * 0.25])
                .map(|x| x as f64),
            loop_period: spec.loop_period_s.unwrap_or(20.0) as f64,
            look_offset: (spec.look_offset_deg.unwrap_or(-50.0) as f64).to_radians(),
            phases,
            closed: spec.kind == TrajectoryKind::Loop && spec.closed.unwrap_or(false),
        }
    }

    /// Frequency of harmonic multiplier `m` of base frequency `f`, Hz: `f * m`, or for a
    /// closed loop the nearest whole number of cycles per lap (at least one).
    fn harmonic_frequency(&self, f: f64, m: f64) -> f64 {
        if self.closed {
            (f * m * self.loop_period).round().max(1.0) / self.loop_period
        } else {
            f * m
        }
    }

    /// Sum of the harmonics of axis `k` (0..6) at time `t`, for amplitude 1 and base frequency `f`.
    fn sway(&self, k: usize, f: f64, t: f64) -> f64 {
        HARMONICS
            .iter()
            .zip(&self.phases[k])
            .map(|(&(m, w), &phi)| w * (TAU * self.harmonic_frequency(f, m) * t + phi).sin())
            .sum()
    }

    /// The camera-to-world pose at time `t` (seconds from the start).
    pub fn pose(&self, t: f64) -> Isometry3<f64> {
        let mut p = [0.0; 3];
        for (k, pk) in p.iter_mut().enumerate() {
            *pk = self.center[k] + self.position_amplitude[k] * self.sway(k, self.frequency, t);
        }
        let mut yaw =
            self.yaw + self.rotation_amplitude[0] * self.sway(3, self.rotation_frequency, t);
        let pitch =
            self.pitch + self.rotation_amplitude[1] * self.sway(4, self.rotation_frequency, t);
        let roll = self.rotation_amplitude[2] * self.sway(5, self.rotation_frequency, t);
        if self.kind == TrajectoryKind::Loop {
            let th = TAU * t / self.loop_period;
            let [rx, ry] = self.loop_radius;
            p[0] += rx * th.cos();
            p[1] += ry * th.sin();
            // Heading along the direction of travel (anticlockwise), then the viewing offset.
            let heading = (ry * th.cos()).atan2(-rx * th.sin());
            yaw += heading + self.look_offset - self.yaw;
        }
        look(p, yaw, pitch, roll)
    }
}

/// The camera-to-world pose of a camera at `p` with the given yaw (about world z, 0 looking
/// along +x), pitch (positive looks up) and roll (about the viewing direction), radians.
pub fn look(p: [f64; 3], yaw: f64, pitch: f64, roll: f64) -> Isometry3<f64> {
    // Camera axes in the world at zero angles: x (right) = -y, y (down) = -z, z (ahead) = +x.
    let base = Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, 0.0, 1.0, //
        -1.0, 0.0, 0.0, //
        0.0, -1.0, 0.0,
    ));
    let r = Rotation3::from_euler_angles(roll, -pitch, yaw) * base;
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Vector3};

    #[test]
    fn look_points_the_optical_axis() {
        let c = look([1.0, 2.0, 3.0], 0.0, 0.0, 0.0);
        let ahead = c.rotation * Vector3::z();
        assert!((ahead - Vector3::x()).norm() < 1e-12);
        let down = c.rotation * Vector3::y();
        assert!((down + Vector3::z()).norm() < 1e-12);
        let c = look([0.0; 3], std::f64::consts::FRAC_PI_2, 0.3, 0.0);
        let ahead = c.rotation * Vector3::z();
        assert!((ahead - Vector3::new(0.0, 0.3f64.cos(), 0.3f64.sin())).norm() < 1e-12);
        assert_eq!(c * Point3::origin(), Point3::origin());
    }

    #[test]
    fn motion_is_smooth_and_seeded() {
        let spec = TrajectorySpec::default();
        let a = Motion::new(&spec, [6.0, 5.0, 2.7], 1);
        let b = Motion::new(&spec, [6.0, 5.0, 2.7], 2);
        assert_eq!(
            a.pose(1.0),
            Motion::new(&spec, [6.0, 5.0, 2.7], 1).pose(1.0)
        );
        assert_ne!(a.pose(1.0), b.pose(1.0));
        let d =
            (a.pose(1.0).translation.vector - a.pose(1.0 + 1.0 / 30.0).translation.vector).norm();
        assert!(d < 0.05, "{d}");
    }
}

#[cfg(test)]
mod room_loop_tests {
    use super::*;
    use crate::synth::scene::{Scene, PRESETS};

    /// The motion of a preset (seed 1) and its frame rate.
    fn preset_motion(name: &str) -> (Motion, f64) {
        let scene = Scene::preset(name).unwrap();
        let room = scene.file.room.get_ref().size;
        let m = Motion::new(&scene.trajectory(), room, 1);
        (m, scene.file.camera.rate_hz)
    }

    /// Largest translation (metres) and rotation (radians) between consecutive frames over
    /// `frames` frames.
    fn max_steps(m: &Motion, rate: f64, frames: usize) -> (f64, f64) {
        let (mut dp, mut dr) = (0.0f64, 0.0f64);
        for i in 1..frames {
            let (a, b) = (m.pose((i - 1) as f64 / rate), m.pose(i as f64 / rate));
            dp = dp.max((b.translation.vector - a.translation.vector).norm());
            dr = dr.max(a.rotation.angle_to(&b.rotation));
        }
        (dp, dr)
    }

    #[test]
    fn room_loop_closes_and_is_gentle() {
        let (m, rate) = preset_motion("room-loop");
        let period = m.loop_period;
        assert!((52.0..=60.0).contains(&period), "lap {period} s");
        let scene = Scene::preset("room-loop").unwrap();
        let frames = scene.file.frames.unwrap();
        assert!(frames >= 1800 && frames as f64 >= period * rate, "{frames}");
        for seed in [1, 2, 7] {
            let m = Motion::new(&scene.trajectory(), scene.file.room.get_ref().size, seed);
            for lap in [1.0, 2.0] {
                let (a, b) = (m.pose(0.0), m.pose(lap * period));
                let dp = (a.translation.vector - b.translation.vector).norm();
                let dr = a.rotation.angle_to(&b.rotation);
                assert!(
                    dp < 1e-3 && dr < 0.01,
                    "seed {seed} lap {lap}: {dp} m {dr} rad"
                );
            }
        }
        let n = (period * rate).round() as usize;
        let length: f64 = (1..=n)
            .map(|i| {
                let t = |k: usize| m.pose(k as f64 * period / n as f64).translation.vector;
                (t(i) - t(i - 1)).norm()
            })
            .sum();
        assert!((10.0..=12.0).contains(&length), "path {length} m");
        // Per frame: 7.1 mm and 0.33 degrees. room-dynamic (the other loop) and corridor-fast
        // move and turn faster; room-static moves slower (5.3 mm) and room-walking turns slower
        // (0.21 degrees), which a 10 m lap in 56 s cannot (6 mm and 0.21 degrees on average).
        let (dp, dr) = max_steps(&m, rate, frames);
        assert!(dp < 0.008 && dr < 0.4f64.to_radians(), "{dp} m {dr} rad");
        for (name, _, _) in PRESETS.iter().filter(|(n, _, _)| *n != "room-loop") {
            let (other, other_rate) = preset_motion(name);
            let (odp, odr) = max_steps(&other, other_rate, 300);
            eprintln!("{name}: {odp:.4} m {:.3} deg per frame", odr.to_degrees());
            if ["room-dynamic", "corridor-fast"].contains(name) {
                assert!(
                    dp < odp && dr < odr,
                    "{name}: {odp} m {odr} rad, room-loop {dp} m {dr} rad"
                );
            }
        }
        eprintln!(
            "room-loop: lap {period} s, {n} frames, path {length:.3} m, {dp:.4} m {:.3} deg per frame",
            dr.to_degrees()
        );
    }
}
