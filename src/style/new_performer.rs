//! The new-performer protocol (DESIGN.md, "Judging it without the held-out data"; issue
//! 20, item 1): does a style learned from dataset-1 make the same *change* on a
//! performer it has never seen?
//!
//! - Every style of the pairs file is learned from its dataset-1 pairs without the held-out
//!   actions (walk-left and walk-right).
//! - The real change of a style is the [`features`](crate::style::analysis::features) cues of its styled
//!   walk-left clip minus those of the neutral walk-left clip, the same for walk-right,
//!   the two averaged per cue. The neutral label ([`NEUTRAL`]) has change 0: 15 labels
//!   for the 14 styles of the Bandai Namco pairs.
//! - Each neutral walk of the new performer's folder (the BVH files whose name contains
//!   `walk_normal`, read with the pairs file's joint map) is stylized with every style,
//!   offline (`v2`, `positions`, `thesis`) and streamed frame by frame through the live
//!   stage with pairs chosen live (`live-v2`, `live-positions`); its change is the
//!   output's cues minus the input's.
//! - Each change is ranked against the real changes by `sqrt(Σ_c ((out_c − real_c) /
//!   sd_c)²)`, `sd_c` the standard deviation of cue `c` over the real changes (cues some
//!   clip lacks, or that do not vary, left out). Rank 1 = recognised; chance is 1 in the
//!   number of labels. The [`NO_CHANGE`] row ranks the zero change (the input itself).
//!
//! The result has the shape of a [`Recognition`](crate::style::recognition::Recognition)
//! (`styles`, `labels`, `rows`, `cases`, `confusion[mode][style][label]`), so
//! `moodcast plot confusion` draws its matrices too.

use crate::formats::{FormatError, ReadOptions, read_clip};
use crate::skeleton::{Clip, JointMapError};
use crate::style::analysis::features::{Cue, FeatureError, Features, compute};
use crate::style::learn::{ClipAnalyses, LearnError, LearnOptions, PairsFile, model_without};
use crate::style::model::StyleModel;
use crate::style::positional::transfer::{TransferMode, TransferOptions};
use crate::style::recognition::{NEUTRAL, NO_CHANGE, rank_of, usable_cues};
use crate::style::stream::StreamOptions;
use crate::style::stylize::{StylizeError, stylize_run};
use crate::style::v2::transfer::V2Options;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What a new performer's neutral walks are called: BVH files whose name contains this.
pub const WALK_PATTERN: &str = "walk_normal";

/// The prefix of the live rows' mode names (`live-v2`, `live-positions`).
pub const LIVE_PREFIX: &str = "live-";

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct NewPerformerOptions {
    /// Styles (empty: every style of the pairs file).
    pub styles: Vec<String>,
    /// The dataset-1 actions whose real change is the reference, and that learning
    /// leaves out (walk-left, walk-right).
    pub held_out: Vec<String>,
    /// Offline modes compared.
    pub modes: Vec<TransferMode>,
    /// Modes streamed through the live stage (rows `live-<mode>`).
    pub live_modes: Vec<TransferMode>,
    /// How models are learned.
    pub learn: LearnOptions,
    /// How the positional modes stylize (its intensity is every mode's).
    pub transfer: TransferOptions,
    /// How engine v2 stylizes offline (its `pairs_k` is also the live stage's).
    pub v2: V2Options,
    /// How the live stage runs (its emotion, mode, intensity and pairs_k are set per
    /// case from the above).
    pub stream: StreamOptions,
    /// The styles the "emotions" rows count (angry, happy, sad).
    pub emotions: Vec<String>,
    /// Use only the first this many walks (sorted by file name; `None`: all of them).
    pub max_walks: Option<usize>,
}

impl Default for NewPerformerOptions {
    fn default() -> NewPerformerOptions {
        NewPerformerOptions {
            styles: Vec::new(),
            held_out: vec!["walk-left".into(), "walk-right".into()],
            modes: vec![
                TransferMode::V2,
                TransferMode::Positions,
                TransferMode::Thesis,
            ],
            live_modes: vec![TransferMode::V2, TransferMode::Positions],
            learn: LearnOptions::default(),
            transfer: TransferOptions::default(),
            v2: V2Options::default(),
            stream: StreamOptions::default(),
            emotions: vec!["angry".into(), "happy".into(), "sad".into()],
            max_walks: None,
        }
    }
}

/// Why the protocol could not run.
#[derive(Debug, thiserror::Error)]
pub enum NewPerformerError {
    #[error("{dir}: cannot list the folder ({error}); expected a folder of BVH walks")]
    Dir { dir: String, error: std::io::Error },
    #[error(
        "{dir}: no BVH file whose name contains '{WALK_PATTERN}' (looked in the folder and its data/); expected a new performer's neutral walks, such as ../shared/data/bandai-namco-dataset-2"
    )]
    NoWalks { dir: String },
    #[error(
        "the pairs file has no pair of style '{style}' for action '{action}'; the new-performer protocol needs every style recorded in {held_out} (their real change is the reference)"
    )]
    NoReference {
        style: String,
        action: String,
        held_out: String,
    },
    #[error("style '{style}' is not in the pairs file; it has: {known}")]
    UnknownStyle { style: String, known: String },
    #[error("walk {walk}, style '{style}', mode {mode}: {error}")]
    Case {
        walk: String,
        style: String,
        mode: String,
        error: Box<NewPerformerError>,
    },
    #[error("style '{style}', learned without {held_out}: {error}")]
    Learn {
        style: String,
        held_out: String,
        error: Box<LearnError>,
    },
    #[error(transparent)]
    LearnSetup(#[from] LearnError),
    #[error(transparent)]
    Stylize(#[from] StylizeError),
    #[error(transparent)]
    Features(#[from] FeatureError),
    #[error(transparent)]
    Format(#[from] FormatError),
    #[error(transparent)]
    JointMap(#[from] JointMapError),
}

/// One stylized walk, ranked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NewPerformerCase {
    /// The walk's file name.
    pub walk: String,
    /// The style it was given.
    pub style: String,
    /// The mode (`v2`, `live-v2`, ...), or [`NO_CHANGE`].
    pub mode: String,
    /// The rank of the style's own real change (1 = nearest).
    pub rank: usize,
    /// The label of the nearest real change.
    pub nearest: String,
    /// What the transfer used (class or chosen actions; empty for the live rows).
    pub used: String,
    /// The change itself: the output's cues minus the input's (units of each cue).
    pub change: Features,
}

/// Accuracy and mean rank of one mode over a set of styles (here also one style's own
/// row), as leave-one-action-out reports them.
pub type NewPerformerRow = crate::style::recognition::RecognitionRow;

/// The whole run, in the shape of a `Recognition`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NewPerformer {
    /// The walks' file names.
    pub walks: Vec<String>,
    /// The actions whose real change is the reference (left out of learning).
    pub held_out: Vec<String>,
    /// The styles, in order (the confusion matrix' rows).
    pub styles: Vec<String>,
    /// The real changes' labels: the styles, then [`NEUTRAL`] (its columns).
    pub labels: Vec<String>,
    /// Per label, the real change of each cue (output units of the cue: m, m/s, deg,
    /// deg/s); `null` where a clip lacks the cue.
    pub real_changes: Vec<Features>,
    pub cases: Vec<NewPerformerCase>,
    /// Per mode (the no-change row first, then the offline modes, then the live ones):
    /// all styles, the emotions, then each style.
    pub rows: Vec<NewPerformerRow>,
    /// Per mode: `confusion[mode][style][label]` counts of nearest real changes.
    pub confusion: BTreeMap<String, Vec<Vec<usize>>>,
}

/// A [`Features`] whose every cue is `cue(c)` (frames and duration 0).
fn features_from(source: &str, cue: impl Fn(Cue) -> Option<f64>) -> Features {
    Features {
        source: source.to_string(),
        frames: 0,
        duration_s: 0.0,
        walking_speed_m_s: cue(Cue::WalkingSpeed),
        elbow_angle_mean_deg: cue(Cue::ElbowAngleMean),
        elbow_angle_range_deg: cue(Cue::ElbowAngleRange),
        elbow_extension_velocity_deg_s: cue(Cue::ElbowExtensionVelocity),
        wrist_speed_m_s: cue(Cue::WristSpeed),
        head_inclination_deg: cue(Cue::HeadInclination),
        trunk_inclination_deg: cue(Cue::TrunkInclination),
        hand_spread_m: cue(Cue::HandSpread),
        hand_reach_m: cue(Cue::HandReach),
        hand_height_m: cue(Cue::HandHeight),
        pelvis_bounce_m: cue(Cue::PelvisBounce),
    }
}

/// The change from `before` to `after`, cue by cue (absent where either lacks it).
pub fn change(before: &Features, after: &Features, source: &str) -> Features {
    features_from(source, |c| Some(after.get(c)? - before.get(c)?))
}

/// The per-cue mean of `changes` (absent where any lacks the cue).
pub fn mean_change(changes: &[Features], source: &str) -> Features {
    features_from(source, |c| {
        let v: Option<Vec<f64>> = changes.iter().map(|f| f.get(c)).collect();
        let v = v?;
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    })
}

/// The zero change (every cue 0).
pub fn zero_change(source: &str) -> Features {
    features_from(source, |_| Some(0.0))
}

/// The neutral walks of `dir` (and of `dir/data`, where the Bandai Namco folders keep
/// them): BVH files whose name contains [`WALK_PATTERN`], sorted by name.
pub fn find_walks(dir: &Path) -> Result<Vec<PathBuf>, NewPerformerError> {
    let list = |d: &Path| -> Result<Vec<PathBuf>, NewPerformerError> {
        let entries = std::fs::read_dir(d).map_err(|error| NewPerformerError::Dir {
            dir: d.display().to_string(),
            error,
        })?;
        Ok(entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                let name = p
                    .file_name()
                    .map(|n| n.to_string_lossy())
                    .unwrap_or_default();
                name.contains(WALK_PATTERN) && name.to_ascii_lowercase().ends_with(".bvh")
            })
            .collect())
    };
    let mut walks = list(dir)?;
    let data = dir.join("data");
    if data.is_dir() {
        walks.extend(list(&data)?);
    }
    walks.sort_by_key(|p| p.file_name().map(|n| n.to_os_string()));
    walks.dedup();
    if walks.is_empty() {
        return Err(NewPerformerError::NoWalks {
            dir: dir.display().to_string(),
        });
    }
    Ok(walks)
}

/// The real change of every style (styled − neutral, averaged over the held-out
/// actions), then the zero change of [`NEUTRAL`].
fn real_changes(
    pairs: &PairsFile,
    data_dir: &Path,
    styles: &[String],
    options: &NewPerformerOptions,
    read: &ReadOptions,
) -> Result<Vec<Features>, NewPerformerError> {
    let mut cues = BTreeMap::new();
    let mut cues_of = |name: &str| -> Result<Features, NewPerformerError> {
        if let Some(f) = cues.get(name) {
            return Ok(Features::clone(f));
        }
        let (clip, _) = read_clip(&data_dir.join(name), read)?;
        let f = compute(&clip)?;
        cues.insert(name.to_string(), f.clone());
        Ok(f)
    };
    let mut real = Vec::with_capacity(styles.len() + 1);
    for style in styles {
        let mut changes = Vec::with_capacity(options.held_out.len());
        for action in &options.held_out {
            let entry =
                pairs
                    .entry(style, action)
                    .ok_or_else(|| NewPerformerError::NoReference {
                        style: style.clone(),
                        action: action.clone(),
                        held_out: options.held_out.join(" and "),
                    })?;
            let styled = cues_of(&entry.styled)?;
            let neutral = cues_of(&entry.neutral)?;
            changes.push(change(&neutral, &styled, &entry.styled));
        }
        real.push(mean_change(&changes, style));
    }
    real.push(zero_change(NEUTRAL));
    Ok(real)
}

/// Every style's model, learned from its pairs without the held-out actions.
fn learn_models(
    pairs: &PairsFile,
    data_dir: &Path,
    styles: &[String],
    options: &NewPerformerOptions,
) -> Result<Vec<StyleModel>, NewPerformerError> {
    let mut analyses = ClipAnalyses::new(data_dir, pairs.joint_map.as_deref(), &options.learn)?;
    let held_out = options.held_out.join(", ");
    let description = format!("new performer: learned without {held_out}");
    styles
        .iter()
        .map(|style| {
            let wrap = |error: LearnError| NewPerformerError::Learn {
                style: style.clone(),
                held_out: held_out.clone(),
                error: Box::new(error),
            };
            model_without(
                &mut analyses,
                pairs,
                style,
                &options.held_out,
                &description,
                &options.learn,
            )
            .map_err(wrap)
        })
        .collect()
}

/// One way of stylizing a walk: an offline mode, or a mode streamed live.
#[derive(Debug, Clone, Copy)]
enum Run {
    Offline(TransferMode),
    Live(TransferMode),
}

impl Run {
    fn name(self) -> String {
        match self {
            Run::Offline(m) => m.name().to_string(),
            Run::Live(m) => format!("{LIVE_PREFIX}{}", m.name()),
        }
    }

    /// `input` stylized with `model`, and what was used.
    fn apply(
        self,
        input: &Clip,
        model: &StyleModel,
        options: &NewPerformerOptions,
    ) -> Result<(Clip, String), NewPerformerError> {
        let (mode, live) = match self {
            Run::Offline(m) => (m, false),
            Run::Live(m) => (m, true),
        };
        let out = stylize_run(
            input,
            model,
            mode,
            live,
            &options.transfer,
            &options.v2,
            &options.stream,
        )?;
        Ok((out.clip, out.used))
    }
}

/// The styles asked for, checked against the pairs file.
fn styles_of(
    pairs: &PairsFile,
    options: &NewPerformerOptions,
) -> Result<Vec<String>, NewPerformerError> {
    let known = pairs.styles();
    if options.styles.is_empty() {
        return Ok(known);
    }
    for s in &options.styles {
        if !known.contains(s) {
            return Err(NewPerformerError::UnknownStyle {
                style: s.clone(),
                known: known.join(", "),
            });
        }
    }
    Ok(options.styles.clone())
}

/// Runs the protocol: models from `pairs` (clip names relative to `data_dir`), the
/// new performer's walks from `walks_dir`; `progress(done, total)` is called after every
/// stylized walk.
pub fn new_performer(
    pairs: &PairsFile,
    data_dir: &Path,
    walks_dir: &Path,
    options: &NewPerformerOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<NewPerformer, NewPerformerError> {
    let styles = styles_of(pairs, options)?;
    let mut walks = find_walks(walks_dir)?;
    if let Some(n) = options.max_walks {
        walks.truncate(n.max(1));
    }
    let read = pairs.read_options()?;
    let mut labels = styles.clone();
    labels.push(NEUTRAL.into());
    let real = real_changes(pairs, data_dir, &styles, options, &read)?;
    let cues = usable_cues(&real);
    let models = learn_models(pairs, data_dir, &styles, options)?;
    let runs: Vec<Run> = (options.modes.iter().map(|&m| Run::Offline(m)))
        .chain(options.live_modes.iter().map(|&m| Run::Live(m)))
        .collect();
    let mode_names: Vec<String> = std::iter::once(NO_CHANGE.to_string())
        .chain(runs.iter().map(|r| r.name()))
        .collect();
    let mut confusion: BTreeMap<String, Vec<Vec<usize>>> = mode_names
        .iter()
        .map(|m| (m.clone(), vec![vec![0; labels.len()]; styles.len()]))
        .collect();
    let total = walks.len() * styles.len() * runs.len();
    let mut done = 0;
    let mut cases = Vec::with_capacity(walks.len() * styles.len() * mode_names.len());
    let zero = zero_change(NO_CHANGE);
    for path in &walks {
        let walk = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| path.display().to_string());
        let (input, _) = read_clip(path, &read)?;
        let before = compute(&input)?;
        for (si, (style, model)) in styles.iter().zip(&models).enumerate() {
            let mut push = |mode: &str, out: &Features, used: String| {
                let (rank, nearest) = rank_of(out, &real, &labels, si, &cues);
                if let Some(m) = confusion.get_mut(mode)
                    && let Some(li) = labels.iter().position(|l| *l == nearest)
                {
                    m[si][li] += 1;
                }
                cases.push(NewPerformerCase {
                    walk: walk.clone(),
                    style: style.clone(),
                    mode: mode.to_string(),
                    rank,
                    nearest,
                    used,
                    change: out.clone(),
                });
            };
            push(NO_CHANGE, &zero, String::new());
            for &run in &runs {
                let wrap = |error: NewPerformerError| NewPerformerError::Case {
                    walk: walk.clone(),
                    style: style.clone(),
                    mode: run.name(),
                    error: Box::new(error),
                };
                let (out, used) = run.apply(&input, model, options).map_err(wrap)?;
                let after = compute(&out).map_err(|e| wrap(e.into()))?;
                push(&run.name(), &change(&before, &after, &walk), used);
                done += 1;
                progress(done, total);
            }
        }
    }
    let rows = summarize(&cases, &mode_names, &styles, &options.emotions);
    Ok(NewPerformer {
        walks: walks
            .iter()
            .map(|p| {
                p.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            })
            .collect(),
        held_out: options.held_out.clone(),
        styles,
        labels,
        real_changes: real,
        cases,
        rows,
        confusion,
    })
}

/// Per mode: the row of all styles, of the emotions, then of each style.
fn summarize(
    cases: &[NewPerformerCase],
    modes: &[String],
    styles: &[String],
    emotions: &[String],
) -> Vec<NewPerformerRow> {
    let mut rows = Vec::new();
    for mode in modes {
        let of = |filter: &dyn Fn(&NewPerformerCase) -> bool, name: &str| {
            let c: Vec<&NewPerformerCase> = cases
                .iter()
                .filter(|c| &c.mode == mode && filter(c))
                .collect();
            NewPerformerRow {
                mode: mode.clone(),
                styles: name.to_string(),
                cases: c.len(),
                recognised: c.iter().filter(|c| c.rank == 1).count(),
                mean_rank: c.iter().map(|c| c.rank as f64).sum::<f64>() / c.len().max(1) as f64,
            }
        };
        rows.push(of(&|_| true, "all"));
        rows.push(of(&|c| emotions.contains(&c.style), "emotions"));
        for s in styles {
            rows.push(of(&|c| &c.style == s, s));
        }
    }
    rows
}

impl NewPerformer {
    /// The row of `mode` over `styles` ("all", "emotions" or a style's name).
    pub fn row(&self, mode: &str, styles: &str) -> Option<&NewPerformerRow> {
        self.rows
            .iter()
            .find(|r| r.mode == mode && r.styles == styles)
    }

    /// The modes, in row order (the no-change row first).
    pub fn modes(&self) -> Vec<&str> {
        let mut modes: Vec<&str> = Vec::new();
        for r in &self.rows {
            if !modes.contains(&r.mode.as_str()) {
                modes.push(&r.mode);
            }
        }
        modes
    }

    /// The table: per mode, recognised / cases and mean rank over all styles and over
    /// the emotions, then every style's recognised / walks per mode.
    pub fn table(&self) -> String {
        let chance = self.labels.len();
        let modes = self.modes();
        let all_cases = self.row(NO_CHANGE, "all").map(|r| r.cases).unwrap_or(0);
        let emotion_cases = self
            .row(NO_CHANGE, "emotions")
            .map(|r| r.cases)
            .unwrap_or(0);
        let mut s = format!(
            "new performer: {} walks x {} styles, each change ranked against {} real changes of {} (chance 1 in {chance}: {:.1}/{all_cases}, {:.1}/{emotion_cases}; mean rank {:.2})\n",
            self.walks.len(),
            self.styles.len(),
            self.labels.len(),
            self.held_out.join(" + "),
            all_cases as f64 / chance as f64,
            emotion_cases as f64 / chance as f64,
            (chance as f64 + 1.0) / 2.0
        );
        s.push_str(&format!(
            "{:<15} {:>12} {:>10} {:>16} {:>10}\n",
            "mode", "all styles", "mean rank", "angry/happy/sad", "mean rank"
        ));
        for &m in &modes {
            let (Some(a), Some(e)) = (self.row(m, "all"), self.row(m, "emotions")) else {
                continue;
            };
            s.push_str(&format!(
                "{:<15} {:>12} {:>10.2} {:>16} {:>10.2}\n",
                m,
                format!("{}/{}", a.recognised, a.cases),
                a.mean_rank,
                format!("{}/{}", e.recognised, e.cases),
                e.mean_rank
            ));
        }
        s.push_str(&format!(
            "\nper style, recognised / walks:\n{:<15}",
            "style"
        ));
        for m in &modes {
            s.push_str(&format!("{m:>15}"));
        }
        s.push('\n');
        for style in &self.styles {
            s.push_str(&format!("{style:<15}"));
            for m in &modes {
                let cell = self
                    .row(m, style)
                    .map(|r| format!("{}/{}", r.recognised, r.cases))
                    .unwrap_or_else(|| "-".into());
                s.push_str(&format!("{cell:>15}"));
            }
            s.push('\n');
        }
        s
    }

    /// The confusion matrix of `mode` as text: a row per style given, a column per real
    /// change that came out nearest.
    pub fn confusion_table(&self, mode: &str) -> Option<String> {
        let m = self.confusion.get(mode)?;
        let short = |l: &str| l.chars().take(5).collect::<String>();
        let mut s = format!(
            "new performer, confusion, mode {mode} (rows: style given; columns: nearest real change)\n{:<14}",
            ""
        );
        for l in &self.labels {
            s.push_str(&format!("{:>6}", short(l)));
        }
        s.push('\n');
        for (style, row) in self.styles.iter().zip(m) {
            s.push_str(&format!("{style:<14}"));
            for v in row {
                s.push_str(&format!("{v:>6}"));
            }
            s.push('\n');
        }
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn change_of(values: [f64; 3]) -> Features {
        features_from("test", |c| match c {
            Cue::WalkingSpeed => Some(values[0]),
            Cue::HandSpread => Some(values[1]),
            Cue::TrunkInclination => Some(values[2]),
            _ => None,
        })
    }

    #[test]
    fn new_performer_a_change_equal_to_a_real_change_ranks_first() {
        let real = vec![
            change_of([0.3, 0.02, -4.0]),
            change_of([-0.2, 0.05, 6.0]),
            change_of([0.1, -0.03, 1.0]),
            zero_change(NEUTRAL),
        ];
        let labels: Vec<String> = ["angry", "sad", "happy", NEUTRAL]
            .map(String::from)
            .to_vec();
        let cues = usable_cues(&real);
        // The zero change lacks no cue, but the other changes lack all but three.
        assert_eq!(cues.len(), 3);
        for (i, r) in real.iter().enumerate() {
            let (rank, nearest) = rank_of(r, &real, &labels, i, &cues);
            assert_eq!((rank, nearest.as_str()), (1, labels[i].as_str()));
        }
        // The zero change ranks "sad" behind the neutral label and "happy" (the smallest
        // real change).
        let (rank, nearest) = rank_of(&zero_change(NO_CHANGE), &real, &labels, 1, &cues);
        assert_eq!(nearest, NEUTRAL);
        assert!(rank >= 2, "{rank}");
        // A change near sad's, not equal, still ranks it first.
        let near = change_of([-0.19, 0.05, 5.5]);
        assert_eq!(rank_of(&near, &real, &labels, 1, &cues).0, 1);
    }

    #[test]
    fn new_performer_changes_are_differences_and_means_per_cue() {
        let a = change_of([1.0, 2.0, 3.0]);
        let b = change_of([1.5, 1.0, 3.0]);
        let d = change(&a, &b, "d");
        assert_eq!(d.get(Cue::WalkingSpeed), Some(0.5));
        assert_eq!(d.get(Cue::HandSpread), Some(-1.0));
        assert_eq!(d.get(Cue::HeadInclination), None);
        let m = mean_change(&[a, b], "m");
        assert_eq!(m.get(Cue::WalkingSpeed), Some(1.25));
        assert_eq!(m.get(Cue::PelvisBounce), None);
    }

    #[test]
    fn new_performer_a_folder_without_walks_is_named() {
        let dir = std::env::temp_dir().join(format!("moodcast-np-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&dir);
        let e = find_walks(&dir).unwrap_err().to_string();
        assert!(
            e.contains(WALK_PATTERN) && e.contains(&dir.display().to_string()),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
        let e = find_walks(Path::new("/nonexistent/walks"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/walks"), "{e}");
    }
}
