//! `moodcast inspect FILE`: what a motion file holds.

use super::input::ReadArgs;
use crate::config::Config;
use crate::formats::read_clip;
use crate::skeleton::{Clip, TrackingState};
use crate::style::analysis::classes::ClassThresholds;
use crate::style::analysis::period::find_period;
use crate::style::analysis::tracks::LocalTracks;
use crate::style::model::StyleModel;
use crate::style::v2;
use crate::style::v2::pairs::Candidate;
use crate::style::v2::transfer::{DEFAULT_PAIRS_K, V2Options};
use anyhow::Context;
use serde::Serialize;
use std::path::PathBuf;

/// Show what a motion file holds.
///
/// Skeleton and joints, the map onto Kinect v2, rate, frames, duration, bodies, gaps
/// (dropped frames), tracking quality, the action's period and body-part class. With
/// --emotion, which of the style's training actions engine v2 finds most like the clip
/// (the ones `stylize` would use), nearest first, with their distances.
///
/// Examples:
///   moodcast inspect fixtures/kinect-v2/Ges01_wavehand.csv
///   moodcast inspect fixtures/bandai-namco/dataset-1_walk-left_normal_001.bvh --emotion sad
#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// A .bvh, Kinect v2 .csv, wide export .csv or .mcr file.
    pub file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Also say which of this style's training actions engine v2 would use for the clip
    /// (a shipped style name or a model .json).
    #[arg(long, short = 'e', value_name = "NAME|FILE")]
    pub emotion: Option<String>,
    /// With --emotion: how many nearest actions engine v2 uses.
    #[arg(long, value_name = "K", default_value_t = DEFAULT_PAIRS_K)]
    pub pairs_k: usize,
    #[command(flatten)]
    pub read: ReadArgs,
}

/// What `inspect` reports.
#[derive(Debug, Serialize)]
pub struct Inspection {
    pub file: String,
    pub skeleton: String,
    pub joints: Vec<String>,
    /// Joints that stand for a Kinect v2 joint, as `name=KinectName`.
    pub kinect_map: Vec<String>,
    pub rate_hz: f64,
    pub frames: usize,
    pub duration_s: f64,
    pub bodies: Vec<u32>,
    /// (frame index after the gap, gap seconds).
    pub gaps: Vec<(usize, f64)>,
    /// Fractions of joint samples per tracking state.
    pub tracked_fraction: f64,
    pub inferred_fraction: f64,
    pub not_tracked_fraction: f64,
    pub non_finite_samples: usize,
    /// Samples `stylize`, `learn` and `stream` hold as impossible (beyond 100 m, faster
    /// than 50 m/s), with the first.
    pub outliers: crate::skeleton::outliers::HeldOutliers,
    /// The action's period (thesis §4.7), or why there is none.
    pub period: Option<PeriodReport>,
    pub period_note: Option<String>,
    /// Body-part class (thesis Table 4.1) of the first body's motion.
    pub class: Option<String>,
    /// Share of the motion energy in the legs (the class is read off it).
    pub lower_body_fraction: Option<f64>,
    /// Arm and leg joints the class leaves out: tracked in fewer than half the first
    /// body's frames (only inferred, as a seated performer's legs).
    pub class_left_out: Vec<String>,
    /// With --emotion: engine v2's choice for the first body.
    pub pairs: Option<PairsReport>,
    pub warnings: Vec<String>,
}

/// Which training actions engine v2 finds like the clip.
#[derive(Debug, Serialize)]
pub struct PairsReport {
    pub style: String,
    /// The actions it uses.
    pub chosen: Vec<String>,
    /// Every candidate, nearest first.
    pub ranking: Vec<Candidate>,
    /// What the transfer would do (tempo, travel, contacts), in words.
    pub summary: String,
}

/// Engine v2's choice of actions of `model` for the first body of `clip`.
pub fn pairs_report(
    clip: &Clip,
    model: &StyleModel,
    pairs_k: usize,
) -> anyhow::Result<PairsReport> {
    let options = V2Options {
        pairs_k,
        ..V2Options::default()
    };
    let (_, bodies, _) = v2::transfer::stylize_clip(clip, model, &options)?;
    let body = bodies
        .into_iter()
        .next()
        .ok_or_else(|| anyhow::anyhow!("{}: no body to compare", clip.source))?;
    Ok(PairsReport {
        style: model.name.clone(),
        chosen: body
            .chosen_actions()
            .iter()
            .map(|a| a.to_string())
            .collect(),
        summary: super::stylize::describe_v2_body(&body),
        ranking: body.ranking,
    })
}

/// The period part of `inspect`.
#[derive(Debug, Serialize)]
pub struct PeriodReport {
    pub seconds: f64,
    pub frames: f64,
    pub joint: String,
    pub score: f64,
    pub cycles: f64,
}

/// Inspects a clip already read.
pub fn inspect_clip(clip: &Clip, warnings: Vec<String>) -> Inspection {
    let (mut tracked, mut inferred, mut lost, mut bad, mut total) =
        (0usize, 0usize, 0usize, 0usize, 0usize);
    for f in &clip.frames {
        for b in &f.bodies {
            for j in &b.joints {
                total += 1;
                match j.state {
                    TrackingState::Tracked => tracked += 1,
                    TrackingState::Inferred => inferred += 1,
                    TrackingState::NotTracked => lost += 1,
                }
                if !j.position.is_finite() {
                    bad += 1;
                }
            }
        }
    }
    let frac = |n: usize| {
        if total > 0 {
            n as f64 / total as f64
        } else {
            0.0
        }
    };
    let (period, period_note) = match find_period(clip) {
        Ok(p) => (
            Some(PeriodReport {
                seconds: p.seconds,
                frames: p.frames,
                joint: p.joint_name,
                score: p.score,
                cycles: p.cycles,
            }),
            None,
        ),
        Err(e) => (None, Some(e.to_string())),
    };
    let tracks = clip
        .body_ids()
        .first()
        .and_then(|&id| LocalTracks::from_clip(clip, id, None).ok());
    let classification = tracks
        .as_ref()
        .and_then(|t| t.classify(&ClassThresholds::default()));
    let class_left_out = tracks.as_ref().map_or_else(Vec::new, class_left_out);
    let sk = &clip.skeleton;
    Inspection {
        file: clip.source.clone(),
        skeleton: format!("{} ({:?})", sk.name(), sk.kind()),
        joints: sk.joint_names().map(str::to_string).collect(),
        kinect_map: sk
            .joints()
            .iter()
            .filter_map(|j| j.kinect.map(|k| format!("{}={}", j.name, k.name())))
            .collect(),
        rate_hz: clip.rate_hz,
        frames: clip.frames.len(),
        duration_s: clip.duration_s(),
        bodies: clip.body_ids(),
        gaps: clip.gaps(),
        tracked_fraction: frac(tracked),
        inferred_fraction: frac(inferred),
        not_tracked_fraction: frac(lost),
        non_finite_samples: bad,
        outliers: crate::skeleton::outliers::find_outliers(clip),
        period,
        period_note,
        class: classification.as_ref().map(|c| c.class.name().to_string()),
        lower_body_fraction: classification.map(|c| c.lower_fraction),
        class_left_out,
        pairs: None,
        warnings,
    }
}

/// The arm and leg joints of `tracks` that its class leaves out (not tracked enough).
fn class_left_out(tracks: &LocalTracks) -> Vec<String> {
    use crate::style::analysis::classes::{LOWER_JOINTS, UPPER_JOINTS};
    UPPER_JOINTS
        .iter()
        .chain(LOWER_JOINTS.iter())
        .filter(|&&k| {
            tracks
                .skeleton
                .kinect_index(k)
                .is_some_and(|j| !tracks.tracked.get(j).copied().unwrap_or(true))
        })
        .map(|k| k.name().to_string())
        .collect()
}

impl Inspection {
    /// The text report.
    pub fn text(&self) -> String {
        let mut s = String::new();
        s += &format!("file:      {}\n", self.file);
        s += &format!(
            "skeleton:  {}, {} joints\n",
            self.skeleton,
            self.joints.len()
        );
        s += &format!("joints:    {}\n", self.joints.join(", "));
        s += &format!(
            "kinect v2: {} of 25 joints mapped{}\n",
            self.kinect_map.len(),
            if self.kinect_map.len() < 25 && !self.kinect_map.is_empty() {
                format!(" ({})", self.kinect_map.join(", "))
            } else {
                String::new()
            }
        );
        s += &format!("rate:      {:.3} Hz\n", self.rate_hz);
        s += &format!("frames:    {}\n", self.frames);
        s += &format!("duration:  {:.3} s\n", self.duration_s);
        s += &format!(
            "bodies:    {} (ids {})\n",
            self.bodies.len(),
            self.bodies
                .iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        );
        if self.gaps.is_empty() {
            s += "gaps:      none\n";
        } else {
            let longest = self.gaps.iter().map(|g| g.1).fold(0.0, f64::max);
            s += &format!(
                "gaps:      {} (longest {:.1} ms; first before frame {})\n",
                self.gaps.len(),
                longest * 1e3,
                self.gaps[0].0
            );
        }
        s += &format!(
            "tracking:  {:.1}% tracked, {:.1}% inferred, {:.1}% not tracked, {} non-finite samples\n",
            self.tracked_fraction * 100.0,
            self.inferred_fraction * 100.0,
            self.not_tracked_fraction * 100.0,
            self.non_finite_samples
        );
        s += &format!(
            "outliers:  {}\n",
            self.outliers.describe().map_or_else(
                || "none (no joint beyond 100 m or faster than 50 m/s)".to_string(),
                |d| format!("{d}; stylize, learn, extend and stream hold them")
            )
        );
        match (&self.period, &self.period_note) {
            (Some(p), _) => {
                s += &format!(
                    "period:    {:.3} s ({:.1} frames, {:.1} cycles; most periodic joint {}, repeat score {:.2})\n",
                    p.seconds, p.frames, p.cycles, p.joint, p.score
                )
            }
            (None, Some(why)) => s += &format!("period:    none ({why})\n"),
            (None, None) => {}
        }
        if let (Some(c), Some(f)) = (&self.class, self.lower_body_fraction) {
            s += &format!(
                "class:     {c} ({:.0}% of the motion energy in the legs",
                f * 100.0
            );
            if !self.class_left_out.is_empty() {
                s += &format!(
                    "; left out, tracked in under half the frames: {}",
                    self.class_left_out.join(", ")
                );
            }
            s += ")\n";
        }
        if let Some(p) = &self.pairs {
            let ranking: Vec<String> = p
                .ranking
                .iter()
                .map(|c| format!("{} {:.2}", c.action, c.distance))
                .collect();
            s += &format!(
                "{}:{}like {} (distances: {})\n",
                p.style,
                " ".repeat(10usize.saturating_sub(p.style.len() + 1)),
                p.chosen.join(", "),
                ranking.join(", ")
            );
            s += &format!("           {}\n", p.summary);
        }
        for w in &self.warnings {
            s += &format!("warning:   {w}\n");
        }
        s
    }
}

pub fn run(args: InspectArgs, _config: &Config) -> anyhow::Result<()> {
    let (clip, report) = read_clip(&args.file, &args.read.options()?)?;
    let mut inspection = inspect_clip(&clip, report.warnings);
    if let Some(e) = &args.emotion {
        let model = StyleModel::resolve(e).context("--emotion")?;
        inspection.pairs = Some(pairs_report(&clip, &model, args.pairs_k)?);
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&inspection).context("encoding JSON")?
        );
    } else {
        print!("{}", inspection.text());
    }
    Ok(())
}
