//! `moodcast extend IN --duration 30s --out OUT`: loops a cyclic action (a walk, a wave)
//! to any length at whole periods with a cross-faded seam (see `style::analysis::period`).

use super::input::ReadArgs;
use crate::config::Config;
use crate::formats::{FileKind, write_clip};
use crate::style::analysis::period::{ClipLength, ExtendOptions, PeriodOptions, extend};
use std::path::PathBuf;

/// Loop a cyclic action (walk, run) to any length with a cross-faded seam.
///
/// Finds the action's period (the lag at which the whole body-local pose repeats best),
/// cuts the clip at whole periods, cross-fades the seam in the body-local frame so no
/// joint jumps, carries the root trajectory forward (a walk keeps walking) and restores
/// the bone lengths. Writes .mcr or .csv. A clip whose action is not cyclic, or that holds
/// fewer than two cycles, is refused with the reason.
///
/// Example: moodcast extend fixtures/bandai-namco/dataset-1_walk-left_normal_001.bvh --duration 30s --out walk-30s.mcr
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The clip: .bvh, .csv (Kinect v2) or .mcr.
    pub input: PathBuf,
    /// Length of the output: 30s, 250ms, 2m, 1.5min or 900f (frames).
    #[arg(long, short = 'd', value_name = "DURATION")]
    pub duration: ClipLength,
    /// Output file: .mcr (recording) or .csv (wide export).
    #[arg(long, short = 'o', value_name = "OUT")]
    pub out: PathBuf,
    /// Refuse a period whose repeat score (0..1) is below this.
    #[arg(long, value_name = "SCORE", default_value_t = PeriodOptions::default().min_score)]
    pub min_score: f64,
    /// Length of the cross-faded seam, in periods (0..1).
    #[arg(long, value_name = "PERIODS", default_value_t = ExtendOptions::default().crossfade_periods)]
    pub crossfade: f64,
    #[command(flatten)]
    pub read: ReadArgs,
    /// Replace an existing output file (a file the command reads is never replaced).
    #[arg(long)]
    pub force: bool,
}

/// The most joint samples (frames × joints) `extend` writes: about 44 minutes of a
/// 25-joint Kinect body at 30 Hz, well within 256 MB.
pub const MAX_EXTEND_SAMPLES: usize = 2_000_000;

/// Refuses a `--duration` whose output would hold more than [`MAX_EXTEND_SAMPLES`].
fn check_length(length: ClipLength, clip: &crate::skeleton::Clip) -> anyhow::Result<()> {
    use crate::settings::number_text;
    let frames = length.frames(clip.rate_hz);
    let joints = clip.skeleton.len().max(1);
    let max_frames = MAX_EXTEND_SAMPLES / joints;
    if frames > max_frames {
        anyhow::bail!(
            "--duration: {} frames at {} Hz ({} s) of {joints} joints; expected at most {max_frames} frames ({} s of this clip, {MAX_EXTEND_SAMPLES} joint samples)",
            number_text(frames as f64),
            number_text(clip.rate_hz),
            number_text(frames as f64 / clip.rate_hz),
            number_text((max_frames as f64 / clip.rate_hz).floor())
        );
    }
    Ok(())
}

pub fn run(args: Args, _config: &Config) -> anyhow::Result<()> {
    if FileKind::of(&args.out)? == FileKind::Bvh {
        anyhow::bail!(
            "{}: extend writes .mcr (recording) or .csv (wide export); BVH out comes from `moodcast convert`",
            args.out.display()
        );
    }
    if !(args.min_score.is_finite() && (0.0..=1.0).contains(&args.min_score)) {
        anyhow::bail!(
            "--min-score {}: expected a score in 0..=1",
            crate::settings::number_text(args.min_score)
        );
    }
    if !(args.crossfade.is_finite() && args.crossfade > 0.0 && args.crossfade <= 1.0) {
        anyhow::bail!(
            "--crossfade {}: expected a fraction of a period in (0, 1]",
            crate::settings::number_text(args.crossfade)
        );
    }
    super::check_out("--out", &args.out, &[&args.input], args.force)?;
    let mut clip = args.read.read(&args.input)?;
    super::input::hold_outliers(&mut clip);
    if clip.body_ids().len() > 1 {
        tracing::warn!(
            "{}: {} bodies; extend loops the first one only",
            args.input.display(),
            clip.body_ids().len()
        );
    }
    check_length(args.duration, &clip)?;
    let options = ExtendOptions {
        period: PeriodOptions {
            min_score: args.min_score,
            ..PeriodOptions::default()
        },
        crossfade_periods: args.crossfade,
    };
    let ext = extend(&clip, args.duration, &options)?;
    let p = &ext.period;
    println!(
        "period {:.3} s ({:.2} frames at {:.2} Hz, {:.1} cycles in the clip; most periodic joint {}, score {:.2})",
        p.seconds, p.frames, p.rate_hz, p.cycles, p.joint_name, p.score
    );
    println!(
        "loop: frames {}..{} ({} cycle(s)), seam cross-faded over {} frames",
        ext.loop_start,
        ext.loop_start + ext.loop_frames,
        ext.loop_cycles,
        ext.crossfade_frames
    );
    let written = write_clip(&args.out, &ext.clip)?;
    println!(
        "wrote {}: {written} frames, {:.2} s",
        args.out.display(),
        ext.clip.frames.len() as f64 / ext.clip.rate_hz
    );
    Ok(())
}
