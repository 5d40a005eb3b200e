//! The `slam synth` subcommand: its arguments and what it does, with a progress bar.

use std::io::Write;
use std::path::PathBuf;

use clap::Args;
use indicatif::ProgressStyle;

use platform::error::{Error, Result};
use platform::synth::scene::{preset_names, preset_text, Scene, PRESETS};
use platform::synth::{write_sequence, SynthOptions, Synthesizer};

use crate::stderr::{print_warnings, progress_bar};
use crate::sweep::CameraArg;

/// Frames rendered when neither `--frames` nor the scene's `frames` says.
const DEFAULT_FRAMES: usize = 300;

/// Arguments of `slam synth`.
#[derive(Debug, Clone, Args)]
pub struct SynthArgs {
    /// Built-in scene: room-static, room-dynamic, corridor-fast, room-walking, room-loop (a
    /// closed loop, for loop closure), or block (object tracking: an OTB folder with the
    /// block's box, 6-DoF pose and vertices per frame).
    #[arg(long, value_name = "NAME", conflicts_with = "scene")]
    pub preset: Option<String>,
    /// Scene file (TOML), e.g. an edited copy of a preset (see --print-scene).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Number of frames (at the scene's rate, 30 Hz in the presets); default: the scene's
    /// `frames` (1800 for room-loop), else 300.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Output folder (TUM RGB-D layout; created when missing; must be empty unless --force).
    #[arg(long, value_name = "DIR", required_unless_present_any = ["print_scene", "list_presets"])]
    pub out: Option<PathBuf>,
    /// Write into a folder that is not empty: first delete what an earlier `slam synth` wrote
    /// there (rgb.txt, depth.txt, mask.txt, groundtruth.txt, camera.txt, scene.toml and the
    /// .png files of rgb/, depth/ and mask/); other files are kept.
    #[arg(long)]
    pub force: bool,
    /// Image width, pixels (default: the scene's).
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height, pixels (default: the scene's).
    #[arg(long)]
    pub height: Option<u32>,
    /// Seed of every random choice (textures, motion phases, noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Folder of PNG/JPEG images pasted onto the posters in turn (and searched for the files of
    /// `image` materials).
    #[arg(long, value_name = "DIR")]
    pub textures: Option<PathBuf>,
    /// Also write a contact sheet of a few frames with their depth to this PNG file.
    #[arg(long, value_name = "FILE.png")]
    pub preview: Option<PathBuf>,
    /// Rendering threads (the output does not depend on it).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// The camera's film and lens: `scene`, the scene's `[camera]`, or `study`, the
    /// synthetic-evaluation study's 23.76 x 13.365 mm film with f = 11.9 mm (fx = width * f /
    /// film width: 256.4 px at 512x288, 128.2 px at 256x144), as `slam sweep --camera study`.
    #[arg(long, value_enum, default_value_t = CameraArg::Scene)]
    pub camera: CameraArg,
    /// Leave out the scene's moving objects (people, fans): the static twin of a dynamic
    /// scene, with the same camera motion, to compare against.
    #[arg(long)]
    pub without_moving: bool,
    /// Print the scene file (of --preset or --scene) and exit, to copy and edit it.
    #[arg(long)]
    pub print_scene: bool,
    /// List the presets and exit.
    #[arg(long)]
    pub list_presets: bool,
}

/// Runs `slam synth`.
pub fn run(args: &SynthArgs) -> Result<()> {
    // Written with `writeln!` and errors ignored: a closed pipe (`| head`) is not a failure.
    let mut stdout = std::io::stdout().lock();
    if args.list_presets {
        for (name, what, _) in PRESETS {
            let _ = writeln!(stdout, "{name:14} {what}");
        }
        let _ = writeln!(
            stdout,
            "{:14} a still camera, a textured block moving in front of it, an occluder passing (an OTB folder for slam track-object)",
            "block"
        );
        return Ok(());
    }
    if args
        .preset
        .as_deref()
        .is_some_and(|p| p.eq_ignore_ascii_case("block"))
    {
        return block(args);
    }
    let mut scene = match (&args.preset, &args.scene) {
        (Some(p), _) => Scene::preset(p)?,
        (None, Some(f)) => Scene::read(f)?,
        (None, None) => {
            return Err(Error::data(format!(
                "slam synth needs --preset NAME ({}) or --scene FILE",
                preset_names()
            )))
        }
    };
    if args.print_scene {
        let text = match &args.preset {
            Some(p) => preset_text(p).unwrap_or_default(),
            None => scene.text.as_str(),
        };
        let _ = write!(stdout, "{text}");
        return Ok(());
    }
    let out = args
        .out
        .clone()
        .ok_or_else(|| Error::data("slam synth needs --out DIR"))?;
    if args.without_moving {
        scene.file.people.clear();
        scene.file.fans.clear();
    }
    let camera = args.camera.camera();
    if let platform::sweep::CameraChoice::Film { focal_mm, film_mm } = camera {
        camera.apply(&mut scene);
        // scene.toml is the scene's text: say there that the camera was replaced.
        scene.text.push_str(&format!(
            "\n# slam synth --camera {}: [camera] focal_mm = {focal_mm}, film_mm = [{}, {}] \
             replaced the values above (camera.txt has the intrinsics rendered)\n",
            "study", film_mm[0], film_mm[1]
        ));
    }
    let synth = Synthesizer::new(
        scene,
        args.width,
        args.height,
        args.seed,
        args.textures.as_deref(),
    )?;
    let frames = args
        .frames
        .or(synth.scene.file.frames)
        .unwrap_or(DEFAULT_FRAMES);
    let options = SynthOptions {
        frames,
        out: out.clone(),
        threads: args.threads.max(1),
        preview: args.preview.clone(),
        force: args.force,
    };
    print_warnings(&synth.warnings, 10);
    print_warnings(&synth.trajectory_warnings(frames), 10);
    let bar = progress_bar(frames as u64);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} frames, {per_sec}, {eta} left")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message("rendering");
    let summary = write_sequence(&synth, &options, &mut |done| bar.set_position(done as u64));
    bar.finish_and_clear();
    let summary = summary?;
    let c = &synth.camera;
    let _ = writeln!(
        stdout,
        "wrote {} frames {}x{} to {} in {:.2} s ({:.1} frames/s)",
        summary.frames,
        c.width,
        c.height,
        out.display(),
        summary.seconds,
        summary.frames as f64 / summary.seconds.max(1e-9)
    );
    let _ = writeln!(stdout,
        "camera fx {:.3} fy {:.3} cx {} cy {}, depth factor {}; depth valid {:.1} %, moving pixels {:.1} %",
        c.fx,
        c.fy,
        c.cx,
        c.cy,
        c.depth_factor,
        100.0 * summary.depth_valid,
        100.0 * summary.dynamic
    );
    if let Some(p) = &args.preview {
        let _ = writeln!(stdout, "preview {}", p.display());
    }
    Ok(())
}

/// `slam synth --preset block`: the object-tracking sequence (see `platform::synth::block`).
fn block(args: &SynthArgs) -> Result<()> {
    let out = args
        .out
        .clone()
        .ok_or_else(|| Error::data("slam synth needs --out DIR"))?;
    if args.width.is_some()
        || args.height.is_some()
        || args.scene.is_some()
        || args.camera != CameraArg::Scene
    {
        return Err(Error::data(
            "slam synth --preset block: the block preset is 640x480 and takes no --width, --height, --camera or --scene",
        ));
    }
    let t = std::time::Instant::now();
    let frames = args.frames.unwrap_or(DEFAULT_FRAMES);
    platform::synth::block::write_block_sequence(&out, frames, args.seed)?;
    let mut stdout = std::io::stdout().lock();
    let _ = writeln!(
        stdout,
        "wrote {} frames 640x480 of the block preset to {} in {:.2} s",
        frames,
        out.display(),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
