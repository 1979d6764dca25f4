//! The leave-one-action-out evaluation of the style transfer (issue 3, "What must hold").
//!
//! For each style (angry, happy, sad by default) and each pair of its pairs file (a styled
//! clip and the neutral clip of the same action): a model is learned from the style's
//! pairs of every *other* action (the held-out action's pairs are all left out, so the
//! model has never seen it), the neutral clip is stylized with it in each mode, and the
//! kinematic cues of [`crate::style::analysis::features`] are compared on three clips: the neutral input
//! `in`, the stylized output `out`, and the action's real styled clip `styled`. A cue
//! moved *toward* the real style when `|out − styled| < |in − styled|`; it is *unchanged*
//! when the transfer left it where it was (`|out − in|` below a thousandth of the cue's
//! resolution: walking speed, since the root trajectory passes through), else *away*. Its
//! *progress* is `1 − |out − styled| / |in − styled|` (1 = reached the styled value, 0 =
//! did not move closer, negative = moved away; unbounded below, hence also the median).
//!
//! A cue is left out of a case when a clip lacks it, or when the neutral and styled clips
//! differ on it by less than its resolution ([`cue_resolution`]: 5 mm, 1 cm/s, 1°,
//! 2°/s): then the real style gives no direction to move in, and progress would divide
//! by almost nothing.

use crate::formats::{FormatError, read_clip};
use crate::skeleton::{Clip, JointMapError};
use crate::style::analysis::features::{Cue, FeatureError, Features, compute};
use crate::style::learn::{
    ClipAnalyses, LearnError, LearnOptions, PairEntry, PairsFile, model_from_pairs,
};
use crate::style::positional::transfer::{TransferMode, TransferOptions};
use crate::style::stylize::{StylizeError, stylize};
use crate::style::v2::transfer::V2Options;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// What to evaluate.
#[derive(Debug, Clone, PartialEq)]
pub struct EvaluateOptions {
    /// The styles, each evaluated on its pairs in the pairs file.
    pub styles: Vec<String>,
    /// The modes compared (the neutral clip is stylized once per mode).
    pub modes: Vec<TransferMode>,
    /// Only hold out these actions (empty: every action of the style). A reduced run for
    /// quick checks; models are still learned from all the other actions.
    pub actions: Vec<String>,
    /// How models are learned.
    pub learn: LearnOptions,
    /// How clips are stylized (the mode is set per run from [`EvaluateOptions::modes`]).
    pub transfer: TransferOptions,
    /// How engine v2 stylizes (its intensity is `transfer.intensity`).
    pub v2: V2Options,
}

impl Default for EvaluateOptions {
    fn default() -> EvaluateOptions {
        EvaluateOptions {
            styles: vec!["angry".into(), "happy".into(), "sad".into()],
            modes: vec![
                TransferMode::Thesis,
                TransferMode::Positions,
                TransferMode::V2,
            ],
            actions: Vec::new(),
            learn: LearnOptions::default(),
            transfer: TransferOptions::default(),
            v2: V2Options::default(),
        }
    }
}

/// Why the evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvaluateError {
    #[error("the pairs file has no pairs for style '{style}'; its styles are: {available}")]
    NoStyle { style: String, available: String },
    #[error(
        "style '{style}': every pair is of action '{action}'; leaving it out leaves nothing to learn from (leave-one-action-out needs pairs of at least two actions)"
    )]
    OneAction { style: String, action: String },
    #[error(
        "style '{style}': none of the held-out actions asked for ({asked}) has a pair; its actions are: {available}"
    )]
    NoActions {
        style: String,
        asked: String,
        available: String,
    },
    #[error("no modes to compare; expected at least one of v2, positions, thesis, ratio")]
    NoModes,
    #[error("style '{style}', held-out action '{action}': {error}")]
    Case {
        style: String,
        action: String,
        error: Box<EvaluateError>,
    },
    #[error(transparent)]
    Learn(#[from] LearnError),
    #[error(transparent)]
    Transfer(#[from] StylizeError),
    #[error(transparent)]
    Features(#[from] FeatureError),
    #[error(transparent)]
    Format(#[from] FormatError),
    #[error(transparent)]
    JointMap(#[from] JointMapError),
}

/// The smallest neutral-to-styled difference of `cue` that gives a direction: 5 mm,
/// 1 cm/s, 1°, 2°/s.
pub fn cue_resolution(cue: Cue) -> f64 {
    match cue.unit() {
        "m" => 0.005,
        "m/s" => 0.01,
        "deg" => 1.0,
        "deg/s" => 2.0,
        _ => 0.0,
    }
}

/// One cue of one case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CueOutcome {
    pub cue: Cue,
    /// The neutral input's value.
    pub input: f64,
    /// The real styled clip's value.
    pub styled: f64,
    /// The stylized output's value.
    pub output: f64,
    /// `|out − styled| < |in − styled|`.
    pub toward: bool,
    /// The output equals the input on this cue (within a thousandth of its resolution).
    pub unchanged: bool,
    /// `1 − |out − styled| / |in − styled|`.
    pub progress: f64,
}

/// One held-out clip stylized in one mode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case {
    pub style: String,
    pub mode: String,
    /// The held-out action.
    pub action: String,
    /// The neutral clip (as named in the pairs file).
    pub neutral: String,
    /// The real styled clip.
    pub styled: String,
    /// The actions the model was learned from.
    pub learned_from: Vec<String>,
    /// What the transfer used: the body-part class of the positional modes, the chosen
    /// actions of engine v2.
    pub class: String,
    /// The cues compared.
    pub cues: Vec<CueOutcome>,
    /// Cues left out (a clip lacks them, or neutral and styled agree within resolution).
    pub skipped: Vec<Cue>,
}

/// One row of the table: a style in a mode, over its cases.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The style, or `all`.
    pub style: String,
    pub mode: String,
    /// Held-out clips.
    pub cases: usize,
    /// Cues compared, over all cases.
    pub cues: usize,
    /// Cues that moved toward the real style.
    pub toward: usize,
    /// Cues that moved, but not toward it.
    pub away: usize,
    /// Cues the transfer did not change.
    pub unchanged: usize,
    /// Mean of the progress of every compared cue.
    pub mean_progress: f64,
    /// Median of the same.
    pub median_progress: f64,
}

impl Summary {
    fn of(style: &str, mode: &str, cases: &[&Case]) -> Summary {
        let mut progress: Vec<f64> = cases
            .iter()
            .flat_map(|c| c.cues.iter().map(|o| o.progress))
            .collect();
        let outcomes = || cases.iter().flat_map(|c| &c.cues);
        let toward = outcomes().filter(|o| o.toward).count();
        let unchanged = outcomes().filter(|o| o.unchanged).count();
        progress.sort_by(f64::total_cmp);
        let n = progress.len();
        let median = match n {
            0 => f64::NAN,
            _ if n % 2 == 1 => progress[n / 2],
            _ => 0.5 * (progress[n / 2 - 1] + progress[n / 2]),
        };
        Summary {
            style: style.to_string(),
            mode: mode.to_string(),
            cases: cases.len(),
            cues: n,
            toward,
            away: n - toward - unchanged,
            unchanged,
            mean_progress: if n > 0 {
                progress.iter().sum::<f64>() / n as f64
            } else {
                f64::NAN
            },
            median_progress: median,
        }
    }

    /// Of the cues the transfer moved, the fraction that moved toward the real style
    /// (0..1).
    pub fn toward_fraction(&self) -> f64 {
        let moved = self.toward + self.away;
        if moved == 0 {
            0.0
        } else {
            self.toward as f64 / moved as f64
        }
    }
}

/// The whole evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// Every case, by style, then held-out action, then mode.
    pub cases: Vec<Case>,
    /// Per style and mode, then `all` per mode.
    pub summary: Vec<Summary>,
}

impl Evaluation {
    /// The summary row of `style` (or `all`) in `mode`.
    pub fn row(&self, style: &str, mode: TransferMode) -> Option<&Summary> {
        self.summary
            .iter()
            .find(|s| s.style == style && s.mode == mode.name())
    }

    /// The table: per style and mode, cues moved toward / away / unchanged, the share of
    /// moved cues that moved toward, and the mean and median progress over all cues.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<14} {:<8} {:>5} {:>5} {:>7} {:>5} {:>9} {:>8} {:>9} {:>9}\n",
            "style",
            "mode",
            "cases",
            "cues",
            "toward",
            "away",
            "unchanged",
            "toward%",
            "mean prog",
            "median"
        );
        for r in &self.summary {
            s.push_str(&format!(
                "{:<14} {:<8} {:>5} {:>5} {:>7} {:>5} {:>9} {:>7.1}% {:>9.3} {:>9.3}\n",
                r.style,
                r.mode,
                r.cases,
                r.cues,
                r.toward,
                r.away,
                r.unchanged,
                100.0 * r.toward_fraction(),
                r.mean_progress,
                r.median_progress
            ));
        }
        s
    }

    /// Per cue and mode over all cases: (cue, mode, toward, compared, mean progress).
    pub fn per_cue(&self) -> Vec<(Cue, String, usize, usize, f64)> {
        let mut seen: Vec<&str> = Vec::new();
        for c in &self.cases {
            if !seen.contains(&c.mode.as_str()) {
                seen.push(&c.mode);
            }
        }
        let mut out = Vec::new();
        for cue in Cue::ALL {
            for mode in &seen {
                let outcomes: Vec<&CueOutcome> = self
                    .cases
                    .iter()
                    .filter(|c| c.mode == *mode)
                    .flat_map(|c| c.cues.iter().filter(|o| o.cue == cue))
                    .collect();
                if outcomes.is_empty() {
                    continue;
                }
                let toward = outcomes.iter().filter(|o| o.toward).count();
                let mean = outcomes.iter().map(|o| o.progress).sum::<f64>() / outcomes.len() as f64;
                out.push((cue, mode.to_string(), toward, outcomes.len(), mean));
            }
        }
        out
    }

    /// [`Evaluation::per_cue`] as a table.
    pub fn cue_table(&self) -> String {
        let mut s = format!(
            "{:<26} {:<8} {:>7} {:>9}\n",
            "cue", "mode", "toward", "mean prog"
        );
        for (cue, mode, toward, n, mean) in self.per_cue() {
            s.push_str(&format!(
                "{:<26} {:<8} {:>3}/{:<3} {:>9.3}\n",
                cue.name(),
                mode,
                toward,
                n,
                mean
            ));
        }
        s
    }
}

/// Compares the cues of one case.
pub fn compare_cues(
    input: &Features,
    styled: &Features,
    output: &Features,
) -> (Vec<CueOutcome>, Vec<Cue>) {
    let mut cues = Vec::new();
    let mut skipped = Vec::new();
    for cue in Cue::ALL {
        match (input.get(cue), styled.get(cue), output.get(cue)) {
            (Some(i), Some(s), Some(o))
                if (i - s).abs() >= cue_resolution(cue) && (i - s).abs() > 0.0 =>
            {
                let gap = (i - s).abs();
                let left = (o - s).abs();
                cues.push(CueOutcome {
                    cue,
                    input: i,
                    styled: s,
                    output: o,
                    toward: left < gap,
                    unchanged: (o - i).abs() < 1e-3 * cue_resolution(cue),
                    progress: 1.0 - left / gap,
                });
            }
            _ => skipped.push(cue),
        }
    }
    (cues, skipped)
}

/// Runs the evaluation on the pairs of `pairs`, whose clip names are relative to
/// `data_dir`.
pub fn evaluate(
    pairs: &PairsFile,
    data_dir: &Path,
    options: &EvaluateOptions,
) -> Result<Evaluation, EvaluateError> {
    if options.modes.is_empty() {
        return Err(EvaluateError::NoModes);
    }
    let mut analyses = ClipAnalyses::new(data_dir, pairs.joint_map.as_deref(), &options.learn)?;
    let read = pairs.read_options()?;
    let mut clips: BTreeMap<String, (Clip, Features)> = BTreeMap::new();
    let mut load = |name: &str| -> Result<(Clip, Features), EvaluateError> {
        if let Some(c) = clips.get(name) {
            return Ok(c.clone());
        }
        let (clip, _) = read_clip(&data_dir.join(name), &read)?;
        let features = compute(&clip)?;
        clips.insert(name.to_string(), (clip.clone(), features.clone()));
        Ok((clip, features))
    };
    let mut cases = Vec::new();
    for style in &options.styles {
        let entries: Vec<&PairEntry> = pairs.pairs.iter().filter(|p| &p.style == style).collect();
        if entries.is_empty() {
            return Err(EvaluateError::NoStyle {
                style: style.clone(),
                available: pairs.styles().join(", "),
            });
        }
        let mut actions: Vec<&str> = entries.iter().map(|e| e.action.as_str()).collect();
        actions.sort();
        actions.dedup();
        if actions.len() < 2 {
            return Err(EvaluateError::OneAction {
                style: style.clone(),
                action: actions.first().map(|s| s.to_string()).unwrap_or_default(),
            });
        }
        let held_out: Vec<&str> = if options.actions.is_empty() {
            actions.clone()
        } else {
            actions
                .iter()
                .copied()
                .filter(|a| options.actions.iter().any(|x| x == a))
                .collect()
        };
        if held_out.is_empty() {
            return Err(EvaluateError::NoActions {
                style: style.clone(),
                asked: options.actions.join(", "),
                available: actions.join(", "),
            });
        }
        for action in held_out {
            let wrap = |error: EvaluateError| EvaluateError::Case {
                style: style.clone(),
                action: action.to_string(),
                error: Box::new(error),
            };
            let training: Vec<&PairEntry> = entries
                .iter()
                .copied()
                .filter(|e| e.action != action)
                .collect();
            let spectra = analyses.pairs(&training).map_err(|e| wrap(e.into()))?;
            let model = model_from_pairs(
                style,
                "leave-one-action-out",
                &spectra,
                &options.learn,
                pairs.provenance(),
            )
            .map_err(|e| wrap(e.into()))?;
            let mut learned_from: Vec<String> = training.iter().map(|e| e.action.clone()).collect();
            learned_from.sort();
            learned_from.dedup();
            for entry in entries.iter().filter(|e| e.action == action) {
                let (input, f_in) = load(&entry.neutral).map_err(wrap)?;
                let (_, f_styled) = load(&entry.styled).map_err(wrap)?;
                for &mode in &options.modes {
                    let out = stylize(&input, &model, mode, &options.transfer, &options.v2)
                        .map_err(|e| wrap(e.into()))?;
                    let f_out = compute(&out.clip).map_err(|e| wrap(e.into()))?;
                    let (cues, skipped) = compare_cues(&f_in, &f_styled, &f_out);
                    cases.push(Case {
                        style: style.clone(),
                        mode: mode.name().to_string(),
                        action: action.to_string(),
                        neutral: entry.neutral.clone(),
                        styled: entry.styled.clone(),
                        learned_from: learned_from.clone(),
                        class: out.used,
                        cues,
                        skipped,
                    });
                }
            }
        }
    }
    let mut summary = Vec::new();
    for style in &options.styles {
        for &mode in &options.modes {
            let of: Vec<&Case> = cases
                .iter()
                .filter(|c| &c.style == style && c.mode == mode.name())
                .collect();
            summary.push(Summary::of(style, mode.name(), &of));
        }
    }
    for &mode in &options.modes {
        let of: Vec<&Case> = cases.iter().filter(|c| c.mode == mode.name()).collect();
        summary.push(Summary::of("all", mode.name(), &of));
    }
    Ok(Evaluation { cases, summary })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn features(walk: f64, head: Option<f64>) -> Features {
        Features {
            source: "x".into(),
            frames: 10,
            duration_s: 1.0,
            walking_speed_m_s: Some(walk),
            elbow_angle_mean_deg: Some(150.0),
            elbow_angle_range_deg: None,
            elbow_extension_velocity_deg_s: None,
            wrist_speed_m_s: None,
            head_inclination_deg: head,
            trunk_inclination_deg: None,
            hand_spread_m: None,
            hand_reach_m: None,
            hand_height_m: None,
            pelvis_bounce_m: None,
        }
    }

    #[test]
    fn toward_away_and_progress_follow_the_definition() {
        // Walking speed 1.0 -> styled 0.5; output 0.75 is half-way.
        let (cues, skipped) = compare_cues(
            &features(1.0, Some(0.0)),
            &features(0.5, Some(20.0)),
            &features(0.75, Some(-5.0)),
        );
        let walk = cues.iter().find(|c| c.cue == Cue::WalkingSpeed).unwrap();
        assert!(walk.toward);
        assert!((walk.progress - 0.5).abs() < 1e-12);
        let head = cues.iter().find(|c| c.cue == Cue::HeadInclination).unwrap();
        assert!(!head.toward);
        assert!((head.progress - (1.0 - 25.0 / 20.0)).abs() < 1e-12);
        // Elbow angle mean is equal in neutral and styled: no direction, skipped, as are
        // the absent cues.
        assert!(skipped.contains(&Cue::ElbowAngleMean));
        assert!(skipped.contains(&Cue::PelvisBounce));
        assert_eq!(cues.len() + skipped.len(), Cue::ALL.len());
        assert!(!walk.unchanged && !head.unchanged);
        // An output equal to the input is unchanged, not toward.
        let (cues, _) = compare_cues(
            &features(1.0, Some(0.0)),
            &features(0.5, Some(20.0)),
            &features(1.0, Some(0.0)),
        );
        assert!(
            cues.iter()
                .all(|c| c.unchanged && !c.toward && c.progress == 0.0)
        );
    }

    #[test]
    fn summaries_count_and_average() {
        let (cues, skipped) = compare_cues(
            &features(1.0, Some(0.0)),
            &features(0.5, Some(20.0)),
            &features(0.75, Some(-5.0)),
        );
        let case = Case {
            style: "sad".into(),
            mode: "default".into(),
            action: "walk".into(),
            neutral: "n".into(),
            styled: "s".into(),
            learned_from: vec![],
            class: "whole-body".into(),
            cues,
            skipped,
        };
        let s = Summary::of("sad", "default", &[&case]);
        assert_eq!((s.cues, s.toward, s.away, s.unchanged), (2, 1, 1, 0));
        assert!((s.mean_progress - (0.5 + (1.0 - 1.25)) / 2.0).abs() < 1e-12);
        assert!((s.median_progress - s.mean_progress).abs() < 1e-12);
        let e = Evaluation {
            cases: vec![case],
            summary: vec![s],
        };
        assert!(e.table().contains("50.0%"), "{}", e.table());
        assert!(e.cue_table().contains("walking speed"), "{}", e.cue_table());
    }
}
