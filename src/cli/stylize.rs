//! `moodcast stylize IN --emotion NAME --out OUT`: the offline transfer of a whole clip
//! (see `style::transfer`).

use super::input::ReadArgs;
use crate::config::Config;
use crate::formats::{FileKind, write_clip};
use crate::style::classes::BodyClass;
use crate::style::model::StyleModel;
use crate::style::transfer::{BodyScale, TransferMode, TransferOptions, stylize_clip};
use anyhow::Context;
use std::path::PathBuf;

/// The long help: what the transfer does and which styles ship.
const LONG_HELP: &str = "\
Every joint's body-local motion is changed in the frequency domain by the style's amplitude \
differences (learned from pairs of real clips), the pelvis height included; the walking path and \
heading are kept, and bone lengths are restored from the input. The input's body-part class \
(upper-body, lower-body, whole-body) picks the style's matching pairs (--class overrides). \
Reads .bvh (with a joint map onto Kinect v2), .csv (Kinect v2) and .mcr; writes .mcr or .csv in \
the input's own skeleton and joint names, or .bvh (moodcast's CMU-named rig in centimetres, \
rotations retargeted from the stylized positions; Blender imports it at scale 0.01).

Shipped styles (learned from the Bandai Namco Research Motiondataset; CC BY-NC 4.0, credit \
Bandai Namco Research Inc., non-commercial use only): active, angry, childish, chimpira, \
feminine, giant, happy, masculinity, musical, not-confident, old, proud, sad, tired. Fear and \
other styles can be learned from your own clips with `moodcast learn`.

Example:
  moodcast stylize walk.bvh --emotion angry --intensity 1.2 --out walk-angry.mcr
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
    /// default (clamped, signed posture offset, body-size scaled), thesis (Deb 2017 as
    /// published) or ratio (multiplicative) (default: the config's style.mode).
    #[arg(long, value_name = "MODE")]
    pub mode: Option<TransferMode>,
    /// Use the style's pairs of this body-part class (upper-body, lower-body,
    /// whole-body) instead of the class detected on the input.
    #[arg(long, value_name = "CLASS")]
    pub class: Option<BodyClass>,
    /// Do not scale the style by the performer's body size.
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
    if let Some(p) = &args.preview {
        crate::render::ImageKind::of(p)?;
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
        anyhow::bail!("--intensity {intensity}: expected a number in 0..=2");
    }
    let clip = args.read.read(&args.input)?;
    if emotion == "neutral" {
        eprintln!("emotion 'neutral': writing the input unchanged");
        write_clip(&args.out, &clip)?;
        return Ok(());
    }
    let model = StyleModel::resolve(&emotion).context("--emotion")?;
    let options = TransferOptions {
        mode,
        intensity,
        class: args.class,
        body_scale: body_scale(args.no_body_scale),
        ..TransferOptions::default()
    };
    let (out, report) = stylize_clip(&clip, &model, &options)?;
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    write_clip(&args.out, &out)?;
    if let Some(p) = &args.preview {
        let r = crate::render::write_input_output_preview(&clip, &out, p, None)?;
        eprintln!(
            "preview: {} ({}x{}, {} frames at {:.1} fps)",
            r.path, r.width, r.height, r.frames, r.fps
        );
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
    println!(
        "{} -> {} ({}, intensity {intensity}, mode {mode})",
        args.input.display(),
        args.out.display(),
        model.name
    );
    Ok(())
}
