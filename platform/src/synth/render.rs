//! The ray caster: a room seen from inside (an axis-aligned box) and oriented boxes (furniture,
//! posters, people, fan blades), intersected analytically (ray-plane for the room, slab test for
//! the boxes), textured and shaded by one point light.
//!
//! Rays are cast through pixel centres with the unnormalised camera direction
//! `((u - cx) / fx, (v - cy) / fy, 1)`, so the ray parameter of a hit is its depth along the
//! optical axis, which is what a depth camera measures.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Isometry3, Rotation3};

use crate::dataset::camera::Camera;
use crate::error::{Error, Result, Warning};
use crate::synth::scene::{PersonSpec, Scene, Wall};
use crate::synth::texture::{image_files, load_image, Texture};

/// A 3-vector of `f32`.
pub type V3 = [f32; 3];

#[inline]
fn dot(a: V3, b: V3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// A 3x3 matrix, row-major.
type M3 = [[f32; 3]; 3];

#[inline]
fn mul(m: &M3, v: V3) -> V3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

fn transpose(m: &M3) -> M3 {
    [0, 1, 2].map(|r| [0, 1, 2].map(|c| m[c][r]))
}

fn matmul(a: &M3, b: &M3) -> M3 {
    [0, 1, 2].map(|r| [0, 1, 2].map(|c| a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c]))
}

fn m3(r: &Rotation3<f64>) -> M3 {
    let m = r.matrix();
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)] as f32))
}

/// The rotation `Rz(z) Ry(y) Rx(x)` of angles in radians.
fn euler(x: f64, y: f64, z: f64) -> M3 {
    m3(&Rotation3::from_euler_angles(x, y, z))
}

/// An oriented box.
#[derive(Debug, Clone, PartialEq)]
pub struct Solid {
    /// Centre in the world, metres.
    pub center: V3,
    /// Half the size along its own axes, metres.
    pub half: V3,
    /// Box-to-world rotation (row-major; its columns are the box's axes in the world).
    pub rot: [[f32; 3]; 3],
    /// Texture of each face: -x, +x, -y, +y, -z, +z (box axes).
    pub faces: [u16; 6],
    /// Moves (drawn into the mask).
    pub dynamic: bool,
}

impl Solid {
    fn new(center: V3, size: V3, rot: M3, faces: [u16; 6], dynamic: bool) -> Self {
        Solid {
            center,
            half: size.map(|s| s * 0.5),
            rot,
            faces,
            dynamic,
        }
    }

    /// The eight corners in the world.
    pub fn corners(&self) -> [V3; 8] {
        let mut out = [[0.0; 3]; 8];
        for (i, c) in out.iter_mut().enumerate() {
            let l = [0, 1, 2].map(|k| {
                if i >> k & 1 == 1 {
                    self.half[k]
                } else {
                    -self.half[k]
                }
            });
            let w = mul(&self.rot, l);
            *c = [0, 1, 2].map(|k| self.center[k] + w[k]);
        }
        out
    }
}

/// A person's walk, resolved.
#[derive(Debug, Clone)]
struct Walker {
    spec: PersonSpec,
    body: u16,
    skin: u16,
}

/// A fan, resolved.
#[derive(Debug, Clone)]
struct Fan {
    center: V3,
    blades: u32,
    radius: f32,
    width: f32,
    omega: f64,
    pitch: f64,
    material: u16,
}

/// Everything the ray caster needs: textures, the room, the static boxes and the moving objects.
#[derive(Debug, Clone)]
pub struct World {
    /// Room size along x, y, z, metres.
    pub room: V3,
    /// Texture of each room surface: west, east, south, north, floor, ceiling.
    pub room_faces: [u16; 6],
    /// All textures.
    pub textures: Vec<Texture>,
    /// The static boxes: furniture and posters.
    pub statics: Vec<Solid>,
    walkers: Vec<Walker>,
    fans: Vec<Fan>,
    /// Light position, metres.
    pub light: V3,
    /// Ambient term.
    pub ambient: f32,
    /// Diffuse term.
    pub diffuse: f32,
}

/// Thickness of posters, metres.
const POSTER_THICKNESS: f32 = 0.01;

impl World {
    /// Builds the world of a scene: textures from the seed (and `--textures DIR`: its images are
    /// pasted onto the posters in turn, and `image` materials are looked up there first).
    pub fn build(
        scene: &Scene,
        seed: u64,
        textures_dir: Option<&Path>,
    ) -> Result<(Self, Vec<Warning>)> {
        let f = &scene.file;
        let mut warnings = Vec::new();
        let base = scene.base_dir();
        let mut dirs: Vec<&Path> = Vec::new();
        if let Some(d) = textures_dir {
            dirs.push(d);
        }
        if let Some(b) = base.as_deref() {
            dirs.push(b);
        }
        let mut textures: Vec<Texture> = Vec::new();
        let mut index: BTreeMap<String, u16> = BTreeMap::new();
        let mut tex = |name: &str, textures: &mut Vec<Texture>| -> Result<u16> {
            if let Some(&i) = index.get(name) {
                return Ok(i);
            }
            let spec = scene.materials.get(name).ok_or_else(|| {
                Error::invalid(&scene.source, format!("unknown material `{name}`"))
            })?;
            let t = Texture::build(spec, name, seed, &dirs)?;
            let i = u16::try_from(textures.len())
                .map_err(|_| Error::invalid(&scene.source, "too many materials"))?;
            textures.push(t);
            index.insert(name.to_string(), i);
            Ok(i)
        };
        let room_spec = f.room.get_ref();
        let room = room_spec.size;
        let walls = room_spec.walls.each();
        let room_faces = [
            tex(&walls[0], &mut textures)?,
            tex(&walls[1], &mut textures)?,
            tex(&walls[2], &mut textures)?,
            tex(&walls[3], &mut textures)?,
            tex(&room_spec.floor, &mut textures)?,
            tex(&room_spec.ceiling, &mut textures)?,
        ];
        let mut statics = Vec::new();
        for b in &f.boxes {
            let s = b.get_ref();
            let side = tex(&s.material, &mut textures)?;
            let top = match &s.top {
                Some(m) => tex(m, &mut textures)?,
                None => side,
            };
            let [rx, ry, rz] = s.rotation_deg.map(|a| (a as f64).to_radians());
            statics.push(Solid::new(
                s.center,
                s.size,
                euler(rx, ry, rz),
                [side, side, side, side, side, top],
                false,
            ));
        }
        let images = match textures_dir {
            Some(d) => image_files(d)?,
            None => Vec::new(),
        };
        let mut image_tex = Vec::new();
        for p in &images {
            let mut t = load_image(p)?;
            t.fit = true;
            image_tex.push(u16::try_from(textures.len()).unwrap_or(u16::MAX));
            textures.push(t);
        }
        for (i, p) in f.posters.iter().enumerate() {
            let s = p.get_ref();
            let m = match image_tex.get(i % image_tex.len().max(1)) {
                Some(&t) if !image_tex.is_empty() => t,
                _ => tex(&s.material, &mut textures)?,
            };
            let th = POSTER_THICKNESS;
            let off = th / 2.0 + 0.002;
            let (center, size) = match s.wall {
                Wall::West => ([off, s.along_m, s.height_m], [th, s.size[0], s.size[1]]),
                Wall::East => (
                    [room[0] - off, s.along_m, s.height_m],
                    [th, s.size[0], s.size[1]],
                ),
                Wall::South => ([s.along_m, off, s.height_m], [s.size[0], th, s.size[1]]),
                Wall::North => (
                    [s.along_m, room[1] - off, s.height_m],
                    [s.size[0], th, s.size[1]],
                ),
            };
            statics.push(Solid::new(
                center,
                size,
                euler(0.0, 0.0, 0.0),
                [m; 6],
                false,
            ));
        }
        let mut walkers = Vec::new();
        for p in &f.people {
            let s = p.get_ref();
            walkers.push(Walker {
                spec: s.clone(),
                body: tex(&s.material, &mut textures)?,
                skin: tex("skin", &mut textures)?,
            });
        }
        let mut fans = Vec::new();
        for fan in &f.fans {
            let s = fan.get_ref();
            let metal = tex("metal", &mut textures)?;
            let ceiling = room[2];
            if s.center[2] < ceiling {
                let rod = ceiling - s.center[2];
                statics.push(Solid::new(
                    [s.center[0], s.center[1], s.center[2] + rod / 2.0],
                    [0.04, 0.04, rod],
                    euler(0.0, 0.0, 0.0),
                    [metal; 6],
                    false,
                ));
            }
            statics.push(Solid::new(
                s.center,
                [0.18, 0.18, 0.1],
                euler(0.0, 0.0, 0.0),
                [metal; 6],
                false,
            ));
            fans.push(Fan {
                center: s.center,
                blades: s.blades,
                radius: s.radius_m,
                width: s.blade_width_m,
                omega: s.rpm as f64 * std::f64::consts::TAU / 60.0,
                pitch: (s.pitch_deg as f64).to_radians(),
                material: tex(&s.material, &mut textures)?,
            });
        }
        for (i, s) in statics.iter().enumerate() {
            let outside = s
                .corners()
                .iter()
                .any(|c| (0..3).any(|k| c[k] < -1e-3 || c[k] > room[k] + 1e-3));
            if outside {
                warnings.push(Warning::file(
                    &scene.source,
                    format!(
                        "object {} (centre {:?}) pokes out of the room",
                        i + 1,
                        s.center
                    ),
                ));
            }
        }
        let l = &f.light;
        Ok((
            World {
                room,
                room_faces,
                textures,
                statics,
                walkers,
                fans,
                light: l
                    .position
                    .unwrap_or([room[0] / 2.0, room[1] / 2.0, room[2] - 0.5]),
                ambient: l.ambient,
                diffuse: l.diffuse,
            },
            warnings,
        ))
    }

    /// True when the world has moving objects.
    pub fn has_dynamic(&self) -> bool {
        !self.walkers.is_empty() || !self.fans.is_empty()
    }

    /// All boxes at time `t`: the static ones, then the people and fan blades where they are then.
    pub fn solids_at(&self, t: f64) -> Vec<Solid> {
        let mut out = self.statics.clone();
        for w in &self.walkers {
            person(&w.spec, w.body, w.skin, t, &mut out);
        }
        for f in &self.fans {
            for k in 0..f.blades {
                let th = f.omega * t + k as f64 * std::f64::consts::TAU / f.blades as f64;
                let inner = 0.08f32;
                let len = (f.radius - inner).max(0.01);
                let r = euler(f.pitch, 0.0, th);
                let off = mul(&r, [inner + len / 2.0, 0.0, 0.0]);
                out.push(Solid::new(
                    [0, 1, 2].map(|i| f.center[i] + off[i]),
                    [len, f.width, 0.012],
                    r,
                    [f.material; 6],
                    true,
                ));
            }
        }
        out
    }
}

/// The boxes of a walking person at time `t`: legs and arms swinging, torso, head.
fn person(s: &PersonSpec, body: u16, skin: u16, t: f64, out: &mut Vec<Solid>) {
    let (a, b) = (s.from, s.to);
    let d = [b[0] - a[0], b[1] - a[1]];
    let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
    let (pos, yaw) = if len < 1e-3 || s.speed_mps == 0.0 {
        (a, 0.0)
    } else {
        let u = [d[0] / len, d[1] / len];
        let walked =
            ((t + s.phase_s as f64) * s.speed_mps as f64).rem_euclid(2.0 * len as f64) as f32;
        let (along, dir) = if walked < len {
            (walked, 1.0)
        } else {
            (2.0 * len - walked, -1.0)
        };
        (
            [a[0] + u[0] * along, a[1] + u[1] * along],
            ((u[1] * dir) as f64).atan2((u[0] * dir) as f64),
        )
    };
    let h = s.height_m;
    let stride = 0.7f64;
    let swing = if s.speed_mps > 0.0 {
        0.45 * (std::f64::consts::TAU * s.speed_mps as f64 / (2.0 * stride)
            * (t + s.phase_s as f64))
            .sin()
    } else {
        0.0
    };
    let rz = euler(0.0, 0.0, yaw);
    let at = |local: V3| {
        let w = mul(&rz, local);
        [pos[0] + w[0], pos[1] + w[1], w[2]]
    };
    let limb = |hip: V3, length: f32, width: f32, angle: f64, mat: u16, out: &mut Vec<Solid>| {
        let r = matmul(&rz, &euler(0.0, angle, 0.0));
        let down = mul(&r, [0.0, 0.0, -length / 2.0]);
        let c = at(hip);
        out.push(Solid::new(
            [c[0] + down[0], c[1] + down[1], c[2] + down[2]],
            [width, width, length],
            r,
            [mat; 6],
            true,
        ));
    };
    let leg = 0.48 * h;
    limb([0.0, 0.1, leg], leg, 0.15, swing, body, out);
    limb([0.0, -0.1, leg], leg, 0.15, -swing, body, out);
    let shoulder = 0.82 * h;
    limb([0.0, 0.27, shoulder], 0.36 * h, 0.1, -swing, body, out);
    limb([0.0, -0.27, shoulder], 0.36 * h, 0.1, swing, body, out);
    let torso = (shoulder + 0.03) - leg;
    out.push(Solid::new(
        at([0.0, 0.0, leg + torso / 2.0]),
        [0.26, 0.44, torso],
        rz,
        [body; 6],
        true,
    ));
    let head = h - shoulder - 0.05;
    out.push(Solid::new(
        at([0.0, 0.0, h - head / 2.0]),
        [0.22, 0.19, head],
        rz,
        [skin; 6],
        true,
    ));
}

/// One rendering: colour before noise (0..255 per channel), depth along the optical axis and
/// which pixels show moving objects.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sample {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// RGB, 3 values a pixel, 0..255.
    pub rgb: Vec<f32>,
    /// Depth along the optical axis, metres (the room always closes the view, so every pixel
    /// has one).
    pub z: Vec<f32>,
    /// 1 where the pixel shows a moving object, else 0.
    pub dynamic: Vec<u8>,
}

impl Sample {
    /// A sample of the camera's size.
    pub fn new(width: usize, height: usize) -> Self {
        Sample {
            width,
            height,
            rgb: vec![0.0; width * height * 3],
            z: vec![0.0; width * height],
            dynamic: vec![0; width * height],
        }
    }
}

/// A box as seen from one camera pose.
struct Prepared {
    /// Camera centre in box coordinates.
    o: V3,
    /// Camera-to-box rotation.
    m: M3,
    half: V3,
    /// Pixel range that can show the box, inclusive.
    u0: i32,
    u1: i32,
    v0: i32,
    v1: i32,
    index: usize,
}

/// Nearest depth considered a hit in front of the camera, metres.
const NEAR: f32 = 0.02;

/// Texture coordinates (metres from the face's top-left as seen from outside the face) and the
/// face size, for a point `p` on the face of axis `axis` whose visible normal has sign `s`.
#[inline]
fn face_uv(p: V3, half: V3, axis: usize, s: f32) -> (f32, f32, f32, f32) {
    match axis {
        0 => (
            s * p[1] + half[1],
            half[2] - p[2],
            2.0 * half[1],
            2.0 * half[2],
        ),
        1 => (
            half[0] - s * p[0],
            half[2] - p[2],
            2.0 * half[0],
            2.0 * half[2],
        ),
        _ => (p[0] + half[0], p[1] + half[1], 2.0 * half[0], 2.0 * half[1]),
    }
}

/// Renders `solids` in `world` from `pose` (camera-to-world) with the pinhole `camera` into
/// `out` (resized to the camera).
#[allow(clippy::needless_range_loop)] // x, y, z of several arrays at once
pub fn render(
    world: &World,
    solids: &[Solid],
    camera: &Camera,
    pose: &Isometry3<f64>,
    out: &mut Sample,
) {
    let (w, h) = (camera.width as usize, camera.height as usize);
    if out.width != w || out.height != h {
        *out = Sample::new(w, h);
    }
    let rc = m3(&pose.rotation.to_rotation_matrix());
    let rct = transpose(&rc);
    let c = [0, 1, 2].map(|k| pose.translation.vector[k] as f32);
    let (fx, fy, cx, cy) = (
        camera.fx as f32,
        camera.fy as f32,
        camera.cx as f32,
        camera.cy as f32,
    );

    let prepared: Vec<Prepared> = solids
        .iter()
        .enumerate()
        .filter_map(|(index, s)| {
            let rt = transpose(&s.rot);
            let o = mul(
                &rt,
                [c[0] - s.center[0], c[1] - s.center[1], c[2] - s.center[2]],
            );
            if (0..3).all(|k| o[k].abs() <= s.half[k]) {
                return None; // the camera is inside this box: it cannot see its faces
            }
            let mut near = false;
            let (mut u0, mut u1, mut v0, mut v1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
            let mut behind = 0;
            for corner in s.corners() {
                let p = mul(&rct, [corner[0] - c[0], corner[1] - c[1], corner[2] - c[2]]);
                if p[2] <= 0.0 {
                    behind += 1;
                }
                if p[2] < NEAR {
                    near = true;
                    continue;
                }
                let (u, v) = (fx * p[0] / p[2] + cx, fy * p[1] / p[2] + cy);
                u0 = u0.min(u);
                u1 = u1.max(u);
                v0 = v0.min(v);
                v1 = v1.max(v);
            }
            if behind == 8 {
                return None;
            }
            let (u0, u1, v0, v1) = if near {
                (0, w as i32 - 1, 0, h as i32 - 1)
            } else {
                (
                    (u0.floor() as i32 - 1).max(0),
                    (u1.ceil() as i32 + 1).min(w as i32 - 1),
                    (v0.floor() as i32 - 1).max(0),
                    (v1.ceil() as i32 + 1).min(h as i32 - 1),
                )
            };
            if u0 > u1 || v0 > v1 {
                return None;
            }
            Some(Prepared {
                o,
                m: matmul(&rt, &rc),
                half: s.half,
                u0,
                u1,
                v0,
                v1,
                index,
            })
        })
        .collect();

    let room = world.room;
    let room_half = room.map(|x| x * 0.5);
    let mut active: Vec<(usize, V3, V3)> = Vec::with_capacity(prepared.len());
    let x0 = -cx / fx;
    for v in 0..h {
        let yn = (v as f32 - cy) / fy;
        active.clear();
        for (i, p) in prepared.iter().enumerate() {
            if p.v0 <= v as i32 && v as i32 <= p.v1 {
                let base = mul(&p.m, [x0, yn, 1.0]);
                let step = [p.m[0][0] / fx, p.m[1][0] / fx, p.m[2][0] / fx];
                active.push((i, base, step));
            }
        }
        let wbase = mul(&rc, [x0, yn, 1.0]);
        let wstep = [rc[0][0] / fx, rc[1][0] / fx, rc[2][0] / fx];
        let row = v * w;
        for u in 0..w {
            let uf = u as f32;
            let dw = [0, 1, 2].map(|k| wbase[k] + uf * wstep[k]);
            // The room, from inside: the nearest of the three exit planes.
            let mut best = f32::INFINITY;
            let mut room_axis = 2;
            for k in 0..3 {
                let bound = if dw[k] > 0.0 { room[k] } else { 0.0 };
                let t = (bound - c[k]) / dw[k];
                if t > 0.0 && t < best {
                    best = t;
                    room_axis = k;
                }
            }
            let mut hit: Option<(usize, V3)> = None;
            for &(i, base, step) in &active {
                let p = &prepared[i];
                if (u as i32) < p.u0 || (u as i32) > p.u1 {
                    continue;
                }
                let d = [
                    base[0] + uf * step[0],
                    base[1] + uf * step[1],
                    base[2] + uf * step[2],
                ];
                let mut tn = f32::NEG_INFINITY;
                let mut tf = f32::INFINITY;
                for k in 0..3 {
                    let inv = 1.0 / d[k];
                    let t1 = (-p.half[k] - p.o[k]) * inv;
                    let t2 = (p.half[k] - p.o[k]) * inv;
                    tn = tn.max(t1.min(t2));
                    tf = tf.min(t1.max(t2));
                }
                if tn > NEAR && tn <= tf && tn < best {
                    best = tn;
                    hit = Some((i, d));
                }
            }
            let idx = row + u;
            out.z[idx] = best;
            let (texel, normal, pw, dynamic) = match hit {
                Some((i, d)) => {
                    let p = &prepared[i];
                    let s = &solids[p.index];
                    let pl = [0, 1, 2].map(|k| p.o[k] + best * d[k]);
                    // The entry face: the axis whose slab was entered last.
                    let mut axis = 0;
                    let mut tmax = f32::NEG_INFINITY;
                    for k in 0..3 {
                        let inv = 1.0 / d[k];
                        let t1 = (-p.half[k] - p.o[k]) * inv;
                        let t2 = (p.half[k] - p.o[k]) * inv;
                        let tk = t1.min(t2);
                        if tk > tmax {
                            tmax = tk;
                            axis = k;
                        }
                    }
                    let sgn = if d[axis] > 0.0 { -1.0 } else { 1.0 };
                    let face = s.faces[axis * 2 + usize::from(sgn > 0.0)];
                    let (fu, fv, fw, fh) = face_uv(pl, s.half, axis, sgn);
                    let tex = &world.textures[face as usize];
                    let n = [
                        s.rot[0][axis] * sgn,
                        s.rot[1][axis] * sgn,
                        s.rot[2][axis] * sgn,
                    ];
                    (
                        tex.sample(fu, fv, fw, fh),
                        n,
                        [0, 1, 2].map(|k| c[k] + best * dw[k]),
                        s.dynamic,
                    )
                }
                None => {
                    let axis = room_axis;
                    let max_side = dw[axis] > 0.0;
                    let sgn = if max_side { -1.0 } else { 1.0 };
                    let face = world.room_faces[axis * 2 + usize::from(max_side)];
                    let pw = [0, 1, 2].map(|k| c[k] + best * dw[k]);
                    let pl = [0, 1, 2].map(|k| pw[k] - room_half[k]);
                    let (fu, fv, fw, fh) = face_uv(pl, room_half, axis, sgn);
                    let tex = &world.textures[face as usize];
                    let mut n = [0.0; 3];
                    n[axis] = sgn;
                    (tex.sample(fu, fv, fw, fh), n, pw, false)
                }
            };
            let l = [0, 1, 2].map(|k| world.light[k] - pw[k]);
            let ll = dot(l, l).sqrt().max(1e-6);
            let shade = world.ambient + world.diffuse * (dot(normal, l) / ll).max(0.0);
            let o = idx * 3;
            out.rgb[o] = texel[0] as f32 * shade;
            out.rgb[o + 1] = texel[1] as f32 * shade;
            out.rgb[o + 2] = texel[2] as f32 * shade;
            out.dynamic[idx] = u8::from(dynamic);
        }
    }
}
