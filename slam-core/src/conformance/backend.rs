//! The back end's lines, the same on every build: one per keyframe the back end takes
//! ([`BackendKeyframeReport`]) and one for the map at the end ([`MapReport`]). The back-end
//! firmware (`backend-m7`) prints them over semihosting, its host reference
//! (`examples/backend_firmware_reference.rs`) with `println!`, and the reference parses both
//! back to compare them. Nothing here allocates.
//!
//! ```text
//! backend frame=6 kf=2 points=200 associated=61 created=139 refused=0 retired=0 \
//!   ba=3,0,75,0,0,0,0 solve=5,4,221,0,7,IterationLimit cost=812.5,231.25 adjusted=3 \
//!   pose=t:..;r:.. map=3,457,600 mapsum=0x1234abcd
//! map keyframes=8 inserted=10 retired=2 landmarks=917 created=1190 freed=273 refused=0 \
//!   associations=612 detached=3 rejected=0 observations=1600 mapsum=0x1234abcd
//! ```
//!
//! - `ba`: [`LocalBaReport`](crate::backend::LocalBaReport)'s window, fixed, landmarks,
//!   landmarks left out, observations left out, detached, rejected (`none` in map-only mode);
//! - `solve`: the solver's iterations, accepted steps, observations used, skipped, beyond
//!   Huber and termination (`none` when nothing was solved); `cost`: initial and final cost
//!   (shortest exact `f32` text);
//! - `pose`: the keyframe's pose in the map after the back end, as [`super::FrameReport`]'s;
//! - `map`: keyframes, landmarks and observations held; `mapsum`: [`map_checksum`].

use core::fmt;

use crate::backend::BackendReport;
use crate::conformance::checksum::Fnv1a;
use crate::geometry::se3::{log_so3, Pose};
use crate::map::keyframe_map::KeyframeMap;

/// FNV-1a of the map's state, every `f32` by its bits: each keyframe's id, frame and pose
/// (rotation matrix and translation), then each live landmark's slot, position and
/// observation count, then each keyframe's observations' landmark slots. Equal sums mean
/// the two builds' maps are bit for bit the same.
pub fn map_checksum(map: &KeyframeMap<'_>) -> u32 {
    let mut h = Fnv1a::new();
    for k in map.keyframes() {
        h.write(&k.id.to_le_bytes());
        h.write(&k.frame.to_le_bytes());
        write_pose(&mut h, &k.world_from_camera);
    }
    for (slot, l) in map.landmarks() {
        h.write(&slot.to_le_bytes());
        for v in l.world {
            h.write(&v.to_bits().to_le_bytes());
        }
        h.write(&l.observations.to_le_bytes());
    }
    for k in map.keyframes() {
        for o in map.observations_of(k.id) {
            h.write(&o.landmark.to_le_bytes());
        }
    }
    h.finish()
}

fn write_pose(h: &mut Fnv1a, p: &Pose) {
    for v in p.rotation.matrix().iter() {
        h.write(&v.to_bits().to_le_bytes());
    }
    for v in p.translation.iter() {
        h.write(&v.to_bits().to_le_bytes());
    }
}

fn write_pose_text(f: &mut fmt::Formatter<'_>, p: &Pose) -> fmt::Result {
    let t = p.translation;
    let r = log_so3(&p.rotation);
    write!(
        f,
        "t:{:.7},{:.7},{:.7};r:{:.7},{:.7},{:.7}",
        t.x, t.y, t.z, r.x, r.y, r.z
    )
}

/// What the back end did with the keyframe of one frame, and the map after it, as one line.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BackendKeyframeReport<'a, 'm> {
    /// Frame number in the sequence (from 0) that made the keyframe.
    pub index: usize,
    /// What the back end said.
    pub report: &'a BackendReport,
    /// The map after it.
    pub map: &'a KeyframeMap<'m>,
}

impl fmt::Display for BackendKeyframeReport<'_, '_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = self.report;
        let i = &r.insert;
        write!(
            f,
            "backend frame={} kf={} points={} associated={} created={} refused={} retired={} ba=",
            self.index, i.id, r.points, i.associated, i.created, i.refused, i.retired
        )?;
        let solve = match &r.local_ba {
            Some(b) => {
                write!(
                    f,
                    "{},{},{},{},{},{},{}",
                    b.window,
                    b.fixed,
                    b.landmarks,
                    b.landmarks_left_out,
                    b.observations_left_out,
                    b.detached,
                    b.rejected
                )?;
                b.bundle
            }
            None => {
                f.write_str("none")?;
                None
            }
        };
        match solve {
            Some(s) => write!(
                f,
                " solve={},{},{},{},{},{:?} cost={},{}",
                s.iterations,
                s.accepted_steps,
                s.observations,
                s.observations_skipped,
                s.observations_beyond_huber,
                s.termination,
                s.initial_cost,
                s.final_cost
            )?,
            None => f.write_str(" solve=none cost=none")?,
        }
        write!(f, " adjusted={} pose=", r.keyframes_adjusted)?;
        match self.map.keyframe(i.id) {
            Some(k) => write_pose_text(f, &k.world_from_camera)?,
            None => f.write_str("none")?,
        }
        write!(
            f,
            " map={},{},{} mapsum=0x{:08x}",
            self.map.len(),
            self.map.landmark_count(),
            self.map.observation_count(),
            map_checksum(self.map)
        )
    }
}

/// The map at the end of a run, as one line (its statistics, [`map_checksum`]), followed by
/// nothing: [`MapKeyframeLine`] prints its keyframes.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MapReport<'a, 'm> {
    /// The map.
    pub map: &'a KeyframeMap<'m>,
}

impl fmt::Display for MapReport<'_, '_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = self.map;
        let s = m.stats();
        write!(
            f,
            "map keyframes={} inserted={} retired={} landmarks={} created={} freed={} refused={} associations={} detached={} rejected={} observations={} mapsum=0x{:08x}",
            m.len(),
            s.keyframes_inserted,
            s.keyframes_retired,
            m.landmark_count(),
            s.landmarks_created,
            s.landmarks_freed,
            s.landmarks_refused,
            s.associations,
            s.detached,
            s.rejected,
            m.observation_count(),
            map_checksum(m)
        )
    }
}

/// One keyframe of the map at the end of a run: `mapkf id=.. frame=.. observations=..
/// pose=..`.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MapKeyframeLine<'a> {
    /// The keyframe.
    pub keyframe: &'a crate::map::keyframe_map::KeyframeRecord,
}

impl fmt::Display for MapKeyframeLine<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let k = self.keyframe;
        write!(
            f,
            "mapkf id={} frame={} observations={} pose=",
            k.id, k.frame, k.observations
        )?;
        write_pose_text(f, &k.world_from_camera)
    }
}
