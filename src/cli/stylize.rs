//! `moodcast stylize IN --emotion NAME --out OUT`: the offline transfer of a whole clip
//! (see `style::positional::transfer`).

use super::input::ReadArgs;
use crate::config::Config;
use crate::formats::{FileKind, write_clip};
use crate::skeleton::Clip;
use crate::style::analysis::classes::BodyClass;
use crate::style::model::StyleModel;
use crate::style::positional::transfer::{BodyScale, TransferMode, TransferOptions, stylize_clip};
use crate::style::v2;
use crate::style::v2::transfer::{DEFAULT_PAIRS_K, V2Body, V2Options};
use anyhow::Context;
use std::path::PathBuf;

/// The long help: what the transfer does and which styles ship.
const LONG_HELP: &str = "\
Engine v2 (the default mode): each joint's rotation, relative to its parent and with the heading \
removed from the pelvis, is split into a mean posture and the deviations from it. The style's \
training actions are compared with the input (spectra and posture of their neutral clips) and \
the --pairs-k nearest are used: their log amplitude gains, read at frequencies scaled by each \
clip's stride rate, change the deviations' spectra (phase kept), their posture changes turn the \
mean posture, their cadence and speed ratios change the tempo and the travel (--keep-timing \
keeps the input's), and the feet stay planted where the input's were. The action is kept: \
each wrist stays within 0.25 m of the input's, relative to its shoulder (a style makes a wave \
sharper or bigger, never an arm raised that the input keeps down). Forward kinematics uses \
the input's own bones, heading and path. --mode positions is the positional transfer that was \
the default before (amplitude differences of joint positions in the body-local frame), --mode \
thesis is Deb 2017's Algorithm 1 exactly, --mode ratio multiplies positional amplitudes.
Reads .bvh (with a joint map onto Kinect v2), .csv (Kinect v2) and .mcr; writes .mcr or .csv in \
the input's own skeleton and joint names, or .bvh (moodcast's CMU-named rig in centimetres, \
rotations retargeted from the stylized positions; Blender imports it at scale 0.01).

Shipped styles (learned from the Bandai Namco Research Motiondataset; CC BY-NC 4.0, credit \
Bandai Namco Research Inc., non-commercial use only): active, angry, childish, chimpira, \
feminine, giant, happy, masculinity, musical, not-confident, old, proud, sad, tired. Fear and \
other styles can be learned from your own clips with `moodcast learn`.

Example:
  moodcast stylize fixtures/bandai-namco/dataset-1_walk-left_normal_001.bvh --emotion angry --intensity 1.2 --out walk-angry.mcr
  moodcast stylize fixtures/bandai-namco/dataset-1_walk-left_normal_001.bvh --emotion sad --keep-timing --pairs-k 3 --out walk-sad.bvh
  moodcast stylize fixtures/bandai-namco/dataset-1_walk-left_normal_001.bvh --emotion happy --mode positions --out walk-happy-positions.mcr
  moodcast stylize fixtures/kinect-v2/Ges01_wavehand.csv --emotion sad --out wave-sad.bvh";

/// Add an emotion (or any learned style) to a recorded clip.
#[derive(Debug, clap::Args)]
#[command(after_long_help = LONG_HELP)]
pub struct Args {
    /// The clip: .bvh, .csv (Kinect v2) or .mcr.
    pub input: PathBuf,
    /// A shipped style name (angry, happy, sad, ...) or a model .json (default: the
    /// config's style.emotion).
    #[arg(long, short = 'e', value_name = "NAME|FILE")]
    pub emotion: Option<String>,
    /// Intensity α: 0 = unchanged, 1 = as learned, up to 2 = exaggerated (default: the
    /// config's style.intensity).
    #[arg(long, short = 'i', value_name = "ALPHA")]
    pub intensity: Option<f64>,
    /// v2 (joint rotations, pairs like the input; the default), positions (the former
    /// default: clamped positional amplitudes), thesis (Deb 2017 as published) or ratio
    /// (multiplicative on positions) (default: the config's style.mode).
    #[arg(long, value_name = "MODE")]
    pub mode: Option<TransferMode>,
    /// v2: how many of the style's training actions most like the input to use.
    #[arg(long, value_name = "K", default_value_t = DEFAULT_PAIRS_K)]
    pub pairs_k: usize,
    /// v2: keep the input's timing and travel (no tempo change; the output has the
    /// input's frames).
    #[arg(long)]
    pub keep_timing: bool,
    /// positions, thesis, ratio: use the style's pairs of this body-part class
    /// (upper-body, lower-body, whole-body) instead of the class detected on the input.
    #[arg(long, value_name = "CLASS")]
    pub class: Option<BodyClass>,
    /// positions, ratio: do not scale the style by the performer's body size (engine v2
    /// changes rotations, which need no scaling, and always scales its pelvis-height change).
    #[arg(long)]
    pub no_body_scale: bool,
    /// Output file: .mcr (recording), .csv (wide export) or .bvh (retargeted rig).
    #[arg(long, short = 'o', value_name = "OUT")]
    pub out: PathBuf,
    /// Also render the input and the output side by side: an animated .gif or a .png
    /// contact sheet of key frames.
    #[arg(long, value_name = "FILE.gif|FILE.png")]
    pub preview: Option<PathBuf>,
    #[command(flatten)]
    pub read: ReadArgs,
    /// Replace an existing --out or --preview file (the input is never replaced).
    #[arg(long)]
    pub force: bool,
    /// The most memory stylize may take, MiB: a clip that would need more (about 12
    /// times a Kinect CSV's size, 9 times a recording's, 7 times a BVH's, or 88, 70 or
    /// 64 bytes per number it holds) is refused before it is parsed, with the figure.
    #[arg(long, value_name = "MIB", default_value_t = 1024,
          value_parser = clap::value_parser!(u64).range(64..=1 << 20))]
    pub max_memory_mb: u64,
}

/// Peak memory of `stylize` per byte of input, by format (measured on the release build,
/// engine v2, the heaviest mode: 11.2 for a Kinect CSV, 8.4 for a recording, 6.5 for a
/// BVH; rounded up), and what it takes besides.
fn memory_factor(kind: FileKind) -> f64 {
    match kind {
        FileKind::KinectCsv => 12.0,
        FileKind::Recording => 9.0,
        FileKind::Bvh => 7.0,
    }
}
const BASE_MEMORY_BYTES: f64 = 16.0 * 1048576.0;

/// Peak memory of `stylize` per number in the input, bytes, by format: what it takes
/// goes with the values, so a file of short numbers needs more per byte than
/// [`memory_factor`] says (measured on the release build, engine v2, on the wave
/// repeated with one decimal place: a 60 MiB CSV 1,349 MB for 16.2 million numbers, a
/// 102 MiB recording 1,347 MB for 20.7 million, a 54 MiB BVH 372 MB for 6.2 million;
/// rounded up).
fn memory_per_number(kind: FileKind) -> f64 {
    match kind {
        FileKind::KinectCsv => 88.0,
        FileKind::Recording => 70.0,
        FileKind::Bvh => 64.0,
    }
}

/// Inputs below this are not scanned for their numbers (they fit in any case).
const SCAN_FROM_BYTES: u64 = 4 << 20;

/// Refuses, before parsing it, a clip `stylize` could not transfer within `max_mb`:
/// first by its size, then (for a file over [`SCAN_FROM_BYTES`]) by the numbers it
/// holds, counted in one pass that keeps 64 KiB.
fn check_memory(input: &std::path::Path, max_mb: u64) -> anyhow::Result<()> {
    let (Ok(kind), Ok(meta)) = (FileKind::of(input), std::fs::metadata(input)) else {
        return Ok(());
    };
    if meta.len() > crate::file_limits::max_input_bytes() {
        // The reader refuses it, naming --max-input-mb.
        return Ok(());
    }
    let limit = (max_mb << 20) as f64;
    let factor = memory_factor(kind);
    let need = meta.len() as f64 * factor + BASE_MEMORY_BYTES;
    if need > limit {
        anyhow::bail!(
            "{}: stylizing it would need about {} ({factor} times its {}), more than --max-memory-mb {max_mb}; split it into shorter clips, or raise --max-memory-mb if the machine has the memory",
            input.display(),
            crate::file_limits::size_text(need as u64),
            crate::file_limits::size_text(meta.len())
        );
    }
    if meta.len() < SCAN_FROM_BYTES || !meta.is_file() {
        return Ok(());
    }
    let Some(numbers) = crate::file_limits::count_numbers(input) else {
        return Ok(());
    };
    let per = memory_per_number(kind);
    let need = numbers as f64 * per + BASE_MEMORY_BYTES;
    if need > limit {
        anyhow::bail!(
            "{}: stylizing it would need about {} ({numbers} numbers in its {}, about {per} bytes each), more than --max-memory-mb {max_mb}; split it into shorter clips, or raise --max-memory-mb if the machine has the memory",
            input.display(),
            crate::file_limits::size_text(need as u64),
            crate::file_limits::size_text(meta.len())
        );
    }
    Ok(())
}

/// The body-size scaling `--no-body-scale` asks for.
pub(crate) fn body_scale(no_body_scale: bool) -> BodyScale {
    if no_body_scale {
        BodyScale::Off
    } else {
        BodyScale::Auto
    }
}

pub fn run(args: Args, config: &Config) -> anyhow::Result<()> {
    // Checks the output's and the preview's extensions before any work.
    FileKind::of(&args.out)?;
    super::check_out("--out", &args.out, &[&args.input], args.force)?;
    if let Some(p) = &args.preview {
        crate::render::ImageKind::of(p)?;
        super::check_out("--preview", p, &[&args.input, &args.out], args.force)?;
    }
    let emotion = args
        .emotion
        .clone()
        .unwrap_or_else(|| config.style.emotion.clone());
    let intensity = args.intensity.unwrap_or(config.style.intensity);
    let mode = match args.mode {
        Some(m) => m,
        None => config
            .style
            .mode
            .parse()
            .map_err(|e: String| anyhow::anyhow!("style.mode: {e}"))?,
    };
    if !(intensity.is_finite() && (0.0..=2.0).contains(&intensity)) {
        anyhow::bail!(
            "--intensity {}: expected a number in 0..=2",
            crate::settings::number_text(intensity)
        );
    }
    check_memory(&args.input, args.max_memory_mb)?;
    let mut clip = args.read.read(&args.input)?;
    if emotion == "neutral" {
        eprintln!("emotion 'neutral': writing the input unchanged");
        let written = write_clip(&args.out, &clip)?;
        eprintln!(
            "wrote {written} frames to {}{}",
            args.out.display(),
            resampled_note(clip.frames.len(), written)
        );
        return Ok(());
    }
    super::input::hold_outliers(&mut clip);
    let model = StyleModel::resolve(&emotion).context("--emotion")?;
    let out = if mode == TransferMode::V2 {
        stylize_v2(&args, &clip, &model, intensity)?
    } else {
        stylize_positions(&args, &clip, &model, mode, intensity)?
    };
    let written = write_clip(&args.out, &out)?;
    eprintln!(
        "wrote {written} frames to {}{}",
        args.out.display(),
        resampled_note(out.frames.len(), written)
    );
    if let Some(p) = &args.preview {
        let r = crate::render::write_input_output_preview(&clip, &out, p, None)?;
        eprintln!(
            "preview: {} ({}x{}, {} frames at {:.1} fps)",
            r.path, r.width, r.height, r.frames, r.fps
        );
    }
    println!(
        "{} -> {} ({}, intensity {intensity}, mode {mode})",
        args.input.display(),
        args.out.display(),
        model.name
    );
    Ok(())
}

/// What to add to a "wrote N frames" line when a file format's frame grid (BVH) made
/// `written` frames of a clip's `frames`: nothing when they agree.
pub(crate) fn resampled_note(frames: usize, written: usize) -> String {
    if frames == written {
        String::new()
    } else {
        format!(
            " (the clip's {frames} frames resampled onto the file's fixed frame rate: gaps filled)"
        )
    }
}

/// Engine v2, with what it chose and changed on stderr.
fn stylize_v2(
    args: &Args,
    clip: &Clip,
    model: &StyleModel,
    intensity: f64,
) -> anyhow::Result<Clip> {
    let options = V2Options {
        intensity,
        pairs_k: args.pairs_k,
        keep_timing: args.keep_timing,
        ..V2Options::default()
    };
    let (out, bodies, warnings) = v2::transfer::stylize_clip(clip, model, &options)?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    for b in &bodies {
        eprintln!("body {}: {}", b.body_id, describe_v2_body(b));
    }
    Ok(out)
}

/// One line on what engine v2 did to a body (shared with `inspect`).
pub(crate) fn describe_v2_body(b: &V2Body) -> String {
    let chosen = b.chosen_actions().join(", ");
    let cadence = b
        .cadence_hz
        .map(|c| format!("{c:.2} Hz"))
        .unwrap_or_else(|| "none".into());
    format!(
        "like {chosen} (of {} candidate actions); stride {cadence}; tempo x{:.3}, travel x{:.3}, {} -> {} frames; {} segments posture, {} channels dynamics; {} foot contacts held",
        b.ranking.len(),
        b.tempo,
        b.travel_scale,
        b.frames,
        b.output_frames,
        b.posture_segments,
        b.dynamic_channels,
        b.contacts
    )
}

/// The positional modes (positions, thesis, ratio).
fn stylize_positions(
    args: &Args,
    clip: &Clip,
    model: &StyleModel,
    mode: TransferMode,
    intensity: f64,
) -> anyhow::Result<Clip> {
    let options = TransferOptions {
        mode,
        intensity,
        class: args.class,
        body_scale: body_scale(args.no_body_scale),
        ..TransferOptions::default()
    };
    let (out, report) = stylize_clip(clip, model, &options)?;
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    for b in &report.bodies {
        let detected = b
            .detected
            .map(|c| format!("{} (lower-body fraction {:.2})", c.class, c.lower_fraction))
            .unwrap_or_else(|| "unknown".into());
        eprintln!(
            "body {}: {} frames, {:.2} Hz; class {detected}, used {} pairs; body-size ratio {:.3}; {} channels styled",
            b.body_id, b.frames, b.rate_hz, b.class, b.scale, b.styled_channels
        );
    }
    Ok(out)
}
