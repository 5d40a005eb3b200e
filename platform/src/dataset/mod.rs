//! Datasets on disk: TUM RGB-D, KITTI odometry and 7-Scenes folders, opened through one
//! [`Dataset`] type whose frames are decoded lazily, one at a time, by [`FrameIter`].
//!
//! [`Dataset::open`] detects the layout of a folder ([`detect`]). The camera comes from the
//! folder's `camera.txt` when present ([`camera::CAMERA_FILE_NAME`]), else from the layout's own
//! calibration, else from a preset. A camera given to [`Dataset::open_with`] (`--camera`) wins
//! over all of them: the folder's camera files are then not needed, nor required to parse.

pub mod associate;
pub mod camera;
pub mod detect;
pub mod info;
pub mod kitti;
pub mod list;
pub mod sevenscenes;
pub mod tum;

use std::fmt;
use std::path::{Path, PathBuf};

use crate::error::{shown, Error, Result, Warning};
use crate::image::{load_depth, load_gray, DepthImage, GrayImage};
use crate::trajectory::Trajectory;
use camera::Camera;

pub use detect::{detect_layout, Layout};

/// The files of one frame, as listed by the dataset (nothing decoded yet).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRef {
    /// Timestamp of the image, in seconds.
    pub stamp: f64,
    /// The image file (colour or gray).
    pub image: PathBuf,
    /// The depth image associated with it, if any.
    pub depth: Option<PathBuf>,
    /// The list file and one-based line that give the image (`rgb.txt`, KITTI's `times.txt`),
    /// for messages; `None` where the layout has no list (7-Scenes).
    pub listed: Option<(PathBuf, usize)>,
    /// The list file and line that give the depth image (`depth.txt`).
    pub depth_listed: Option<(PathBuf, usize)>,
}

/// One decoded frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Position of the frame in the dataset, from 0.
    pub index: usize,
    /// Timestamp in seconds.
    pub stamp: f64,
    /// The image as 8-bit gray.
    pub gray: GrayImage,
    /// The depth in metres, when the dataset has one for this frame and it was asked for.
    pub depth: Option<DepthImage>,
}

/// How [`Dataset::open_with`] reads a folder (what `slam info`, `slam run` and `slam map` take as
/// `DIR`, `--dataset DIR` or `--tum DIR`, and `--camera`).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct OpenOptions {
    /// Read the folder as this layout; `None` detects it ([`detect_layout`]).
    pub layout: Option<Layout>,
    /// A camera preset name ([`camera::PRESET_NAMES`]) or the path of a camera file, used
    /// instead of the folder's own camera.
    pub camera: Option<String>,
}

/// A dataset folder: its frames (listed, not decoded), camera and ground truth.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// The layout the folder was read as.
    pub layout: Layout,
    /// The folder.
    pub root: PathBuf,
    /// The camera used for the frames.
    pub camera: Camera,
    /// Where the camera came from, for people (`camera.txt`, `preset fr1`, ...).
    pub camera_source: String,
    /// The frames in time order.
    pub frames: Vec<FrameRef>,
    /// The ground truth (camera-to-world), empty when the folder has none.
    pub ground_truth: Trajectory,
    /// A raw depth value that means "missing" besides 0 (65535 in 7-Scenes).
    pub depth_invalid: Option<u16>,
    /// Problems met while reading the listing.
    pub warnings: Vec<Warning>,
}

impl Dataset {
    /// Opens a folder, detecting its layout.
    pub fn open(dir: &Path) -> Result<Self> {
        Self::open_with(dir, &OpenOptions::default())
    }

    /// Opens a folder as the given layout.
    pub fn open_as(dir: &Path, layout: Layout) -> Result<Self> {
        let options = OpenOptions {
            layout: Some(layout),
            camera: None,
        };
        Self::open_with(dir, &options)
    }

    /// Opens a folder as `options` say: as the given layout (else detected) and with the given
    /// camera (else the folder's own).
    ///
    /// A given camera wins: the folder's `camera.txt` and calibration files are not used for
    /// it, and a `camera.txt` that does not parse is no error. A camera file brings its own
    /// depth factor; a preset (which carries TUM's 5000) keeps the dataset's: that of the
    /// folder's `camera.txt` when it parses, else the layout's (5000 for TUM RGB-D, 1000 for
    /// 7-Scenes), with a warning when a `camera.txt` is there but unreadable.
    pub fn open_with(dir: &Path, options: &OpenOptions) -> Result<Self> {
        let layout = match options.layout {
            Some(layout) => layout,
            None => detect_layout(dir)?,
        };
        let camera = options.camera.as_deref();
        match layout {
            Layout::Tum => tum::open(dir, camera),
            Layout::Kitti => kitti::open(dir, camera),
            Layout::SevenScenes => sevenscenes::open(dir, camera),
        }
    }

    /// Replaces the camera, with where it came from for people (depth factor included: depth
    /// images are decoded with the new camera's).
    pub fn with_camera(mut self, camera: Camera, source: impl Into<String>) -> Self {
        self.camera = camera;
        self.camera_source = source.into();
        self
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True when the dataset lists no frame.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The frame timestamps, ascending.
    pub fn stamps(&self) -> Vec<f64> {
        self.frames.iter().map(|f| f.stamp).collect()
    }

    /// Decodes frame `index` (gray image, and depth when `with_depth` and available).
    ///
    /// Every reader (`slam run`, `slam map`, `slam info`) reads frames here, and a frame that
    /// cannot be used is an error, never skipped: a file that is missing or not a PNG/JPEG, a
    /// depth image that is not 16-bit gray, an image of another size than the camera's, a depth
    /// image of another size than its colour image. The error ([`Error::Frame`]) names the
    /// file, the frame, its timestamp and the list line that names the file.
    pub fn load_frame(&self, index: usize, with_depth: bool) -> Result<Frame> {
        let r = self.frames.get(index).ok_or_else(|| {
            Error::data(format!(
                "frame {index} asked for, but {} has {} frames",
                shown(&self.root),
                self.frames.len()
            ))
        })?;
        let in_frame = |listed: &Option<(PathBuf, usize)>, e: Error| Error::Frame {
            index,
            stamp: r.stamp,
            listed: listed.clone(),
            source: Box::new(e),
        };
        let gray = frame_file(&r.image, "image", load_gray).map_err(|e| in_frame(&r.listed, e))?;
        let depth = match (&r.depth, with_depth) {
            (Some(p), true) => Some(
                frame_file(p, "depth image", |p| {
                    load_depth(p, self.camera.depth_factor, self.depth_invalid)
                })
                .map_err(|e| in_frame(&r.depth_listed, e))?,
            ),
            _ => None,
        };
        let size = |w: u32, h: u32| format!("{w}x{h}");
        let (cam, image) = (
            size(self.camera.width, self.camera.height),
            size(gray.width, gray.height),
        );
        if image != cam {
            let mut message = format!(
                "image is {image}, expected {cam} as the camera says (camera from {})",
                self.camera_source
            );
            if let (Some(d), Some(p)) = (&depth, &r.depth) {
                let d = size(d.width, d.height);
                if d == cam {
                    message += &format!(", like its depth image {} ({d})", shown(p));
                } else if d != image {
                    message += &format!("; its depth image {} is {d}", shown(p));
                }
            }
            return Err(in_frame(&r.listed, Error::invalid(&r.image, message)));
        }
        if let (Some(d), Some(p)) = (&depth, &r.depth) {
            let d = size(d.width, d.height);
            if d != image {
                let message = format!(
                    "depth image is {d}, expected {image} like the colour image {}",
                    shown(&r.image)
                );
                return Err(in_frame(&r.depth_listed, Error::invalid(p, message)));
            }
        }
        Ok(Frame {
            index,
            stamp: r.stamp,
            gray,
            depth,
        })
    }

    /// An error unless the camera is usable ([`Camera::problem`]): a camera file is checked as
    /// it is read, but a camera set by [`Dataset::with_camera`] or built in code is not.
    pub fn check_camera(&self) -> Result<()> {
        match self.camera.problem() {
            Some((_, expected)) => Err(Error::data(format!(
                "{}: the camera (from {}) cannot be used: expected {expected}",
                shown(&self.root),
                self.camera_source,
            ))),
            None => Ok(()),
        }
    }

    /// Decodes every frame with its depth, as [`Dataset::load_frame`] does for `slam run` and
    /// `slam map`, and returns the error of the first frame (in frame order) that cannot be
    /// used (`slam info`'s check). The frames are shared among `threads` threads (at least 1);
    /// `progress(done, total)` is called now and then from the calling thread.
    pub fn check_frames(
        &self,
        threads: usize,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<()> {
        use std::sync::atomic::{AtomicUsize, Ordering};
        self.check_camera()?;
        let n = self.frames.len();
        let threads = threads.clamp(1, n.max(1));
        let done = AtomicUsize::new(0);
        // The lowest index that failed so far: workers stop past it.
        let first_bad = AtomicUsize::new(usize::MAX);
        // Worker `k` takes frames k, k + threads, ... in order, up to its first failure, and
        // calls `tick` after each good one.
        let work = |k: usize, tick: &mut dyn FnMut()| -> Option<(usize, Error)> {
            for i in (k..n).step_by(threads) {
                if i > first_bad.load(Ordering::Relaxed) {
                    return None;
                }
                if let Err(e) = self.load_frame(i, true) {
                    first_bad.fetch_min(i, Ordering::Relaxed);
                    return Some((i, e));
                }
                done.fetch_add(1, Ordering::Relaxed);
                tick();
            }
            None
        };
        let mut failures: Vec<(usize, Error)> = std::thread::scope(|scope| {
            let workers: Vec<_> = (1..threads)
                .map(|k| scope.spawn(move || work(k, &mut || {})))
                .collect();
            // The calling thread is worker 0, and reports the progress.
            let mut failures: Vec<(usize, Error)> =
                work(0, &mut || progress(done.load(Ordering::Relaxed), n))
                    .into_iter()
                    .collect();
            for w in workers {
                match w.join() {
                    Ok(failure) => failures.extend(failure),
                    Err(panic) => std::panic::resume_unwind(panic),
                }
            }
            failures
        });
        failures.sort_by_key(|(i, _)| *i);
        match failures.into_iter().next() {
            Some((_, e)) => Err(e),
            None => {
                progress(n, n);
                Ok(())
            }
        }
    }

    /// A lazy iterator over the frames, with depth; each `next` decodes one frame.
    pub fn frames(&self) -> FrameIter<'_> {
        FrameIter {
            dataset: self,
            next: 0,
            with_depth: true,
        }
    }
}

/// Iterates over a dataset's frames, decoding each only when it is asked for.
#[derive(Debug, Clone)]
pub struct FrameIter<'a> {
    dataset: &'a Dataset,
    next: usize,
    with_depth: bool,
}

impl FrameIter<'_> {
    /// Skips the depth images (monocular use).
    pub fn without_depth(mut self) -> Self {
        self.with_depth = false;
        self
    }
}

impl Iterator for FrameIter<'_> {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.next >= self.dataset.frames.len() {
            return None;
        }
        let i = self.next;
        self.next += 1;
        Some(self.dataset.load_frame(i, self.with_depth))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.dataset.frames.len() - self.next;
        (n, Some(n))
    }

    fn nth(&mut self, n: usize) -> Option<Self::Item> {
        self.next = self.next.saturating_add(n);
        self.next()
    }
}

impl ExactSizeIterator for FrameIter<'_> {}

impl fmt::Display for Layout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Layout::Tum => "TUM RGB-D",
            Layout::Kitti => "KITTI odometry",
            Layout::SevenScenes => "7-Scenes",
        })
    }
}

/// Loads one file of a frame with `load`; a missing file says what was expected there.
fn frame_file<T>(path: &Path, what: &str, load: impl FnOnce(&Path) -> Result<T>) -> Result<T> {
    load(path).map_err(|e| match e {
        Error::Io { path, source } if source.kind() == std::io::ErrorKind::NotFound => {
            Error::invalid(
                &path,
                format!("not found, expected the {what} of this frame"),
            )
        }
        e => e,
    })
}

/// The folder's own `camera.txt`, if present.
fn folder_camera(dir: &Path) -> Result<Option<Camera>> {
    let p = dir.join(camera::CAMERA_FILE_NAME);
    if p.is_file() {
        Camera::read(&p).map(Some)
    } else {
        Ok(None)
    }
}

/// The camera of a folder being opened, and where it came from: `given` (`--camera`, a preset
/// name or a camera file) when there is one, else the folder's `camera.txt`, else `own` (the
/// layout's calibration or default, which may add warnings). `depth_factor` is the layout's,
/// for a preset given where no `camera.txt` can be read (see [`Dataset::open_with`]).
pub(crate) fn choose_camera(
    dir: &Path,
    given: Option<&str>,
    depth_factor: f64,
    warnings: &mut Vec<Warning>,
    own: impl FnOnce(&mut Vec<Warning>) -> Result<(Camera, String)>,
) -> Result<(Camera, String)> {
    let Some(spec) = given else {
        return match folder_camera(dir)? {
            Some(c) => Ok((c, camera::CAMERA_FILE_NAME.to_string())),
            None => own(warnings),
        };
    };
    let mut camera = Camera::from_preset_or_file(spec)?;
    if Camera::preset(spec).is_some() {
        // Presets carry TUM's factor; keep the dataset's own depth scale.
        camera.depth_factor = match folder_camera(dir) {
            Ok(Some(c)) => c.depth_factor,
            Ok(None) => depth_factor,
            Err(e) => {
                warnings.push(Warning::file(
                    &dir.join(camera::CAMERA_FILE_NAME),
                    format!(
                        "ignored with --camera {spec}, depth factor {depth_factor} assumed: {e}"
                    ),
                ));
                depth_factor
            }
        };
    }
    Ok((camera, format!("--camera {spec}")))
}
