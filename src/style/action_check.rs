//! The action-keeping check over recordings and styles (issue 20, item 0): every file of a
//! set (the Kinect recordings) stylized with every style asked for, in each mode, offline
//! and through the live stage, each moving arm judged by [`crate::style::action_kept`]; and the
//! same on the Bandai clips under leave-one-action-out (each action's neutral clip
//! stylized by models learned without that action).

use crate::formats::{FormatError, ReadOptions, read_clip};
use crate::skeleton::{Clip, JointMapError};
use crate::style::action_kept::{ActionKeptError, ActionKeptSummary, ArmCheck, check_clip};
use crate::style::learn::{ClipAnalyses, LearnError, LearnOptions, PairsFile, model_without};
use crate::style::model::{ModelError, StyleModel};
use crate::style::positional::transfer::{TransferMode, TransferOptions};
use crate::style::stream::StreamOptions;
use crate::style::stylize::{StylizeError, stylize_run};
use crate::style::v2::transfer::V2Options;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One way of stylizing: a mode, offline or live.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Run {
    pub mode: TransferMode,
    /// Through the live stage (frame by frame, pairs chosen live) rather than offline.
    pub live: bool,
}

impl Run {
    /// "v2", "live v2".
    pub fn label(self) -> String {
        if self.live {
            format!("live {}", self.mode.name())
        } else {
            self.mode.name().to_string()
        }
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct ActionCheckOptions {
    pub runs: Vec<Run>,
    /// How the positional modes stylize offline (intensity for every run).
    pub transfer: TransferOptions,
    /// How engine v2 stylizes offline (`keep_timing` is forced on: the check compares
    /// the same instants; a tempo change is mapped anyway).
    pub v2: V2Options,
    /// The live stage (its mode and style are set per run).
    pub stream: StreamOptions,
}

impl Default for ActionCheckOptions {
    fn default() -> ActionCheckOptions {
        ActionCheckOptions {
            runs: default_runs(),
            transfer: TransferOptions::default(),
            v2: V2Options::default(),
            stream: StreamOptions::default(),
        }
    }
}

/// v2, positions and thesis, each offline and live.
pub fn default_runs() -> Vec<Run> {
    let mut runs = Vec::new();
    for mode in [
        TransferMode::V2,
        TransferMode::Positions,
        TransferMode::Thesis,
    ] {
        for live in [false, true] {
            runs.push(Run { mode, live });
        }
    }
    runs
}

/// One clip stylized one way.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActionCase {
    /// The file (recordings) or action (leave-one-action-out).
    pub clip: String,
    pub style: String,
    pub run: String,
    pub arms: Vec<ArmCheck>,
}

impl ActionCase {
    pub fn broken(&self) -> usize {
        self.arms.iter().filter(|a| a.broken()).count()
    }
}

/// The whole check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActionCheck {
    pub cases: Vec<ActionCase>,
}

/// Why the check could not run.
#[derive(Debug, thiserror::Error)]
pub enum ActionCheckError {
    #[error(transparent)]
    Format(#[from] FormatError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Learn(#[from] LearnError),
    #[error(transparent)]
    JointMap(#[from] JointMapError),
    #[error("{clip}, style {style}, {run}: {error}")]
    Case {
        clip: String,
        style: String,
        run: String,
        error: Box<ActionCheckError>,
    },
    #[error(transparent)]
    Stylize(#[from] StylizeError),
    #[error(transparent)]
    Kept(#[from] ActionKeptError),
    #[error("{0}: no .csv, .bvh or .mcr recording in the folder")]
    NoRecordings(String),
}

/// The recordings of `path`: the file itself, or the folder's .csv/.bvh/.mcr files,
/// sorted.
pub fn recordings(path: &Path) -> Result<Vec<PathBuf>, ActionCheckError> {
    if !path.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let entries =
        std::fs::read_dir(path).map_err(|e| FormatError::io(&path.display().to_string(), e))?;
    let mut files: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e, "csv" | "bvh" | "mcr"))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(ActionCheckError::NoRecordings(path.display().to_string()));
    }
    Ok(files)
}

/// `clip` stylized by `model` one way, and its arms checked against the input.
pub fn check_run(
    clip: &Clip,
    model: &StyleModel,
    run: Run,
    options: &ActionCheckOptions,
) -> Result<Vec<ArmCheck>, ActionCheckError> {
    // Offline with the input's timing: the check compares the same instants (a tempo
    // change would be mapped anyway). Live, an instant leaves `d` frames later.
    let v2 = V2Options {
        keep_timing: true,
        ..options.v2.clone()
    };
    let out = stylize_run(
        clip,
        model,
        run.mode,
        run.live,
        &options.transfer,
        &v2,
        &options.stream,
    )?
    .clip;
    let delay_us = if run.live {
        options.stream.latency_frames as f64 * 1e6 / clip.effective_rate_hz()
    } else {
        0.0
    };
    Ok(check_clip(clip, &out, delay_us)?)
}

/// Every file × style × run; `progress(done, total)` after each.
pub fn check_recordings(
    files: &[PathBuf],
    styles: &[String],
    options: &ActionCheckOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ActionCheck, ActionCheckError> {
    let models: Vec<StyleModel> = styles
        .iter()
        .map(|s| StyleModel::resolve(s))
        .collect::<Result<_, _>>()?;
    let total = files.len() * styles.len() * options.runs.len();
    let mut cases = Vec::with_capacity(total);
    for file in files {
        let (clip, _) = read_clip(file, &ReadOptions::default())?;
        let name = file
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| file.display().to_string());
        for (style, model) in styles.iter().zip(&models) {
            for &run in &options.runs {
                let arms =
                    check_run(&clip, model, run, options).map_err(|e| ActionCheckError::Case {
                        clip: name.clone(),
                        style: style.clone(),
                        run: run.label(),
                        error: Box::new(e),
                    })?;
                cases.push(ActionCase {
                    clip: name.clone(),
                    style: style.clone(),
                    run: run.label(),
                    arms,
                });
                progress(cases.len(), total);
            }
        }
    }
    Ok(ActionCheck { cases })
}

/// Leave one action out on a pairs file: for every action and style, a model learned from
/// the style's pairs of the other actions stylizes the action's neutral clip, every run.
pub fn check_leave_one_action_out(
    pairs: &PairsFile,
    data_dir: &Path,
    styles: &[String],
    learn: &LearnOptions,
    options: &ActionCheckOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ActionCheck, ActionCheckError> {
    let read = pairs.read_options()?;
    let mut analyses = ClipAnalyses::new(data_dir, pairs.joint_map.as_deref(), learn)?;
    let actions = pairs.actions_in_every(styles);
    let total = actions.len() * styles.len() * options.runs.len();
    let mut cases = Vec::with_capacity(total);
    for action in &actions {
        let Some(first) = pairs.entry(&styles[0], action) else {
            continue;
        };
        let (input, _) = read_clip(&data_dir.join(&first.neutral), &read)?;
        for style in styles {
            let model = model_without(
                &mut analyses,
                pairs,
                style,
                std::slice::from_ref(action),
                "leave-one-action-out",
                learn,
            )?;
            for &run in &options.runs {
                let arms = check_run(&input, &model, run, options).map_err(|e| {
                    ActionCheckError::Case {
                        clip: action.clone(),
                        style: style.clone(),
                        run: run.label(),
                        error: Box::new(e),
                    }
                })?;
                cases.push(ActionCase {
                    clip: action.clone(),
                    style: style.clone(),
                    run: run.label(),
                    arms,
                });
                progress(cases.len(), total);
            }
        }
    }
    Ok(ActionCheck { cases })
}

impl ActionCheck {
    /// The summary of `run` over the cases whose style is in `styles` (empty: all).
    pub fn summary(&self, run: &str, styles: &[String]) -> ActionKeptSummary {
        ActionKeptSummary::of(
            self.cases
                .iter()
                .filter(|c| c.run == run && (styles.is_empty() || styles.contains(&c.style)))
                .flat_map(|c| &c.arms),
        )
    }

    /// The runs, in order of first appearance.
    pub fn runs(&self) -> Vec<String> {
        let mut runs: Vec<String> = Vec::new();
        for c in &self.cases {
            if !runs.contains(&c.run) {
                runs.push(c.run.clone());
            }
        }
        runs
    }

    /// How many (clip, style) cases of `run` break at least one arm, of how many.
    pub fn cases_broken(&self, run: &str) -> (usize, usize) {
        let of: Vec<&ActionCase> = self.cases.iter().filter(|c| c.run == run).collect();
        (of.iter().filter(|c| c.broken() > 0).count(), of.len())
    }

    /// The table: per run, moving arms, broken arms, cases with a broken arm, worst and
    /// median r, median and largest p95.
    pub fn table(&self, title: &str) -> String {
        let mut s = format!(
            "{title}\n{:<16} {:>6} {:>7} {:>13} {:>8} {:>9} {:>12} {:>9}\n",
            "run", "arms", "broken", "cases broken", "worst r", "median r", "median p95", "max p95"
        );
        for run in self.runs() {
            let m = self.summary(&run, &[]);
            let (cb, c) = self.cases_broken(&run);
            s.push_str(&format!(
                "{:<16} {:>6} {:>7} {:>13} {:>8.2} {:>9.2} {:>10.2} m {:>7.2} m\n",
                run,
                m.moving,
                m.broken,
                format!("{cb}/{c}"),
                m.worst_correlation,
                m.median_correlation,
                m.median_p95_m,
                m.max_p95_m
            ));
        }
        s
    }

    /// The broken arms, one line each: clip, style, run, side, r and p95.
    pub fn broken_lines(&self) -> Vec<String> {
        let mut lines = Vec::new();
        for c in &self.cases {
            for a in c.arms.iter().filter(|a| a.broken()) {
                lines.push(format!(
                    "{} {} {}: {} arm r {:.2}, p95 {:.2} m",
                    c.clip,
                    c.style,
                    c.run,
                    a.side.name(),
                    a.correlation,
                    a.p95_m
                ));
            }
        }
        lines
    }
}
