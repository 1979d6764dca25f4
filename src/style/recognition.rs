//! Recognition, leave one action out (issue "Style engine v2", item 8): does a stylized
//! clip come out nearest to the real clip of the style it was given?
//!
//! For every action that has a pair for every style evaluated, and every such style: a
//! model of the style is learned from the pairs of every *other* action, the action's
//! neutral clip is stylized with it, and the action's real clips (one per style, and the
//! neutral one) are ranked by the distance of their [`features`](crate::style::analysis::features) cues to
//! the output's: `sqrt(Σ_c ((out_c − clip_c) / sd_c)²)`, `sd_c` the standard deviation
//! of cue `c` over those real clips (cues some clip lacks, or that do not vary, are left
//! out). Rank 1 means the output is nearest to the real clip of its own style
//! (recognised); chance is 1 in the number of real clips. The same is reported for the
//! neutral input itself (no change), the baseline every mode should beat.

use crate::formats::{FormatError, read_clip};
use crate::skeleton::JointMapError;
use crate::style::analysis::features::{Cue, FeatureError, Features, compute};
use crate::style::learn::{ClipAnalyses, LearnError, LearnOptions, PairsFile, model_without};
use crate::style::positional::transfer::{TransferMode, TransferOptions};
use crate::style::stylize::{StylizeError, stylize};
use crate::style::v2::transfer::V2Options;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The label of the neutral clip among the real clips, and of the no-change baseline.
pub const NEUTRAL: &str = "neutral";
/// The row of the unchanged input.
pub const NO_CHANGE: &str = "none";

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct RecognitionOptions {
    /// Styles (empty: every style of the pairs file).
    pub styles: Vec<String>,
    /// Modes compared.
    pub modes: Vec<TransferMode>,
    /// How models are learned.
    pub learn: LearnOptions,
    /// How the positional modes stylize (its intensity is every mode's).
    pub transfer: TransferOptions,
    /// How engine v2 stylizes.
    pub v2: V2Options,
    /// The styles the "emotions" rows count (angry, happy, sad).
    pub emotions: Vec<String>,
}

impl Default for RecognitionOptions {
    fn default() -> RecognitionOptions {
        RecognitionOptions {
            styles: Vec::new(),
            modes: vec![
                TransferMode::V2,
                TransferMode::Positions,
                TransferMode::Thesis,
            ],
            learn: LearnOptions::default(),
            transfer: TransferOptions::default(),
            v2: V2Options::default(),
            emotions: vec!["angry".into(), "happy".into(), "sad".into()],
        }
    }
}

/// Why recognition could not run.
#[derive(Debug, thiserror::Error)]
pub enum RecognitionError {
    #[error(
        "no action has a pair for every style evaluated ({styles}); recognition needs actions recorded in every style"
    )]
    NoActions { styles: String },
    #[error("action '{action}', style '{style}', mode {mode}: {error}")]
    Case {
        action: String,
        style: String,
        mode: String,
        error: Box<RecognitionError>,
    },
    #[error(transparent)]
    Learn(#[from] LearnError),
    #[error(transparent)]
    Stylize(#[from] StylizeError),
    #[error(transparent)]
    Features(#[from] FeatureError),
    #[error(transparent)]
    Format(#[from] FormatError),
    #[error(transparent)]
    JointMap(#[from] JointMapError),
}

/// One stylized clip, ranked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecognitionCase {
    pub action: String,
    /// The style it was given.
    pub style: String,
    /// The mode, or [`NO_CHANGE`].
    pub mode: String,
    /// The rank of the style's own real clip (1 = nearest).
    pub rank: usize,
    /// The label of the nearest real clip.
    pub nearest: String,
    /// What the transfer used (class or chosen actions).
    pub used: String,
}

/// Accuracy and mean rank of one mode over a set of styles.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecognitionRow {
    pub mode: String,
    /// "all", "emotions" (or, in the new-performer protocol, one style's name).
    pub styles: String,
    pub cases: usize,
    pub recognised: usize,
    pub mean_rank: f64,
}

/// The whole run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Recognition {
    /// The actions used.
    pub actions: Vec<String>,
    /// The styles, in order (the confusion matrix' rows).
    pub styles: Vec<String>,
    /// The real clips' labels: the styles, then [`NEUTRAL`] (its columns).
    pub labels: Vec<String>,
    pub cases: Vec<RecognitionCase>,
    /// Per mode (the no-change row first), all styles then the emotions.
    pub rows: Vec<RecognitionRow>,
    /// Per mode: `confusion[mode][style][label]` counts of nearest clips.
    pub confusion: BTreeMap<String, Vec<Vec<usize>>>,
}

/// The distance of `out`'s cues to `clip`'s, each over its `sd`.
pub(crate) fn cue_distance(out: &Features, clip: &Features, cues: &[(Cue, f64)]) -> f64 {
    cues.iter()
        .filter_map(|&(cue, sd)| Some(((out.get(cue)? - clip.get(cue)?) / sd).powi(2)))
        .sum::<f64>()
        .sqrt()
}

/// The cues every real clip has and that vary over them, with their standard deviation.
pub(crate) fn usable_cues(real: &[Features]) -> Vec<(Cue, f64)> {
    Cue::ALL
        .iter()
        .filter_map(|&cue| {
            let v: Option<Vec<f64>> = real.iter().map(|f| f.get(cue)).collect();
            let v = v?;
            let n = v.len() as f64;
            let m = v.iter().sum::<f64>() / n;
            let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt();
            (sd > 1e-9).then_some((cue, sd))
        })
        .collect()
}

/// The rank of `target` (1 = nearest) and the nearest label.
pub(crate) fn rank_of(
    out: &Features,
    real: &[Features],
    labels: &[String],
    target: usize,
    cues: &[(Cue, f64)],
) -> (usize, String) {
    let d: Vec<f64> = real.iter().map(|r| cue_distance(out, r, cues)).collect();
    let rank = 1 + d.iter().filter(|&&x| x < d[target]).count();
    let nearest = (0..d.len())
        .min_by(|&a, &b| d[a].total_cmp(&d[b]))
        .unwrap_or(target);
    (rank, labels[nearest].clone())
}

/// Runs recognition on `pairs` (clip names relative to `data_dir`); `progress(done,
/// total)` is called after every stylized clip.
pub fn recognize(
    pairs: &PairsFile,
    data_dir: &Path,
    options: &RecognitionOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Recognition, RecognitionError> {
    let styles = if options.styles.is_empty() {
        pairs.styles()
    } else {
        options.styles.clone()
    };
    let entry = |style: &str, action: &str| pairs.entry(style, action);
    let actions = pairs.actions_in_every(&styles);
    if actions.is_empty() {
        return Err(RecognitionError::NoActions {
            styles: styles.join(", "),
        });
    }
    let mut labels = styles.clone();
    labels.push(NEUTRAL.into());
    let read = pairs.read_options()?;
    let mut analyses = ClipAnalyses::new(data_dir, pairs.joint_map.as_deref(), &options.learn)?;
    let mode_names: Vec<String> = std::iter::once(NO_CHANGE.to_string())
        .chain(options.modes.iter().map(|m| m.name().to_string()))
        .collect();
    let mut confusion: BTreeMap<String, Vec<Vec<usize>>> = mode_names
        .iter()
        .map(|m| (m.clone(), vec![vec![0; labels.len()]; styles.len()]))
        .collect();
    let total = actions.len() * styles.len() * options.modes.len();
    let mut done = 0;
    let mut cases = Vec::new();
    for action in &actions {
        // The action's real clips: one per style, then the neutral one.
        let mut names: Vec<&str> = styles
            .iter()
            .filter_map(|s| entry(s, action).map(|e| e.styled.as_str()))
            .collect();
        let neutral_name = entry(&styles[0], action)
            .map(|e| e.neutral.as_str())
            .unwrap_or("");
        names.push(neutral_name);
        let (input, _) = read_clip(&data_dir.join(neutral_name), &read)?;
        let mut real = Vec::with_capacity(names.len());
        for n in &names {
            let (clip, _) = read_clip(&data_dir.join(n), &read)?;
            real.push(compute(&clip)?);
        }
        let cues = usable_cues(&real);
        let neutral_features = real[real.len() - 1].clone();
        for (si, style) in styles.iter().enumerate() {
            let mut push = |mode: &str, out: &Features, used: String| {
                let (rank, nearest) = rank_of(out, &real, &labels, si, &cues);
                if let Some(m) = confusion.get_mut(mode)
                    && let Some(li) = labels.iter().position(|l| *l == nearest)
                {
                    m[si][li] += 1;
                }
                cases.push(RecognitionCase {
                    action: action.clone(),
                    style: style.clone(),
                    mode: mode.to_string(),
                    rank,
                    nearest,
                    used,
                });
            };
            push(NO_CHANGE, &neutral_features, String::new());
            let model = model_without(
                &mut analyses,
                pairs,
                style,
                std::slice::from_ref(action),
                "leave-one-action-out",
                &options.learn,
            )?;
            for &mode in &options.modes {
                let wrap = |error: RecognitionError| RecognitionError::Case {
                    action: action.clone(),
                    style: style.clone(),
                    mode: mode.name().to_string(),
                    error: Box::new(error),
                };
                let out = stylize(&input, &model, mode, &options.transfer, &options.v2)
                    .map_err(|e| wrap(e.into()))?;
                let features = compute(&out.clip).map_err(|e| wrap(e.into()))?;
                push(mode.name(), &features, out.used);
                done += 1;
                progress(done, total);
            }
        }
    }
    let rows = mode_names
        .iter()
        .flat_map(|mode| {
            let of = |filter: &dyn Fn(&RecognitionCase) -> bool, name: &str| {
                let c: Vec<&RecognitionCase> = cases
                    .iter()
                    .filter(|c| &c.mode == mode && filter(c))
                    .collect();
                RecognitionRow {
                    mode: mode.clone(),
                    styles: name.to_string(),
                    cases: c.len(),
                    recognised: c.iter().filter(|c| c.rank == 1).count(),
                    mean_rank: c.iter().map(|c| c.rank as f64).sum::<f64>() / c.len().max(1) as f64,
                }
            };
            [
                of(&|_| true, "all"),
                of(&|c| options.emotions.contains(&c.style), "emotions"),
            ]
        })
        .collect();
    Ok(Recognition {
        actions,
        styles,
        labels,
        cases,
        rows,
        confusion,
    })
}

impl Recognition {
    /// The row of `mode` over `styles` ("all" or "emotions").
    pub fn row(&self, mode: &str, styles: &str) -> Option<&RecognitionRow> {
        self.rows
            .iter()
            .find(|r| r.mode == mode && r.styles == styles)
    }

    /// The table: per mode, recognised / cases and mean rank, for all styles and for the
    /// emotions.
    pub fn table(&self) -> String {
        let chance = self.labels.len();
        let mut s = format!(
            "recognition, leave one action out: {} actions x {} styles, {} real clips each (chance 1 in {chance}, mean rank {:.2})\n",
            self.actions.len(),
            self.styles.len(),
            self.labels.len(),
            (chance as f64 + 1.0) / 2.0
        );
        s.push_str(&format!(
            "{:<10} {:>12} {:>10} {:>16} {:>10}\n",
            "mode", "all styles", "mean rank", "angry/happy/sad", "mean rank"
        ));
        let mut modes: Vec<&str> = Vec::new();
        for r in &self.rows {
            if !modes.contains(&r.mode.as_str()) {
                modes.push(&r.mode);
            }
        }
        for m in modes {
            let (Some(a), Some(e)) = (self.row(m, "all"), self.row(m, "emotions")) else {
                continue;
            };
            s.push_str(&format!(
                "{:<10} {:>12} {:>10.2} {:>16} {:>10.2}\n",
                m,
                format!("{}/{}", a.recognised, a.cases),
                a.mean_rank,
                format!("{}/{}", e.recognised, e.cases),
                e.mean_rank
            ));
        }
        s
    }

    /// The confusion matrix of `mode` as text: a row per style given, a column per real
    /// clip that came out nearest.
    pub fn confusion_table(&self, mode: &str) -> Option<String> {
        let m = self.confusion.get(mode)?;
        let short = |l: &str| l.chars().take(5).collect::<String>();
        let mut s = format!(
            "confusion, mode {mode} (rows: style given; columns: nearest real clip)\n{:<14}",
            ""
        );
        for l in &self.labels {
            s.push_str(&format!("{:>6}", short(l)));
        }
        s.push('\n');
        for (si, style) in self.styles.iter().enumerate() {
            s.push_str(&format!("{style:<14}"));
            for v in &m[si] {
                s.push_str(&format!("{v:>6}"));
            }
            s.push('\n');
        }
        Some(s)
    }
}
