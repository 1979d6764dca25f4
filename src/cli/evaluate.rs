//! `moodcast evaluate`: the leave-one-action-out evaluation of the style transfer (see
//! `style::evaluate`).

use crate::config::Config;
use crate::style::classes::BodyClass;
use crate::style::evaluate::{EvaluateOptions, evaluate};
use crate::style::learn::{LearnOptions, PairsFile};
use crate::style::transfer::{TransferMode, TransferOptions};
use anyhow::Context;
use std::path::PathBuf;

/// Measure styles on actions left out of learning (leave one action out).
///
/// For each style and each of its pairs in the pairs file, learns the style from the pairs
/// of every other action (leave one action out), stylizes the held-out neutral clip in
/// each mode, and counts on how many kinematic cues (`moodcast features`) the output moved
/// toward the action's real styled clip (|out − styled| < |in − styled|), with the mean and
/// median progress 1 − |out − styled| / |in − styled|.
///
/// Example: moodcast evaluate --pairs config/styles/bandai-pairs.toml --data ../shared/data/bandai-namco-dataset-1
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The pairs list (TOML), as for `moodcast learn`.
    #[arg(
        long,
        value_name = "FILE",
        default_value = "config/styles/bandai-pairs.toml"
    )]
    pub pairs: PathBuf,
    /// Folder the pairs file's clip paths are relative to (default: the file's folder).
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Styles to evaluate (repeatable; default: angry, happy, sad).
    #[arg(long, value_name = "NAME")]
    pub style: Vec<String>,
    /// Modes to compare (repeatable; default: thesis and default).
    #[arg(long, value_name = "MODE")]
    pub mode: Vec<TransferMode>,
    /// Hold out only these actions (repeatable; default: every action of each style).
    #[arg(long, value_name = "ACTION")]
    pub action: Vec<String>,
    /// Analysis window of the learned models, seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = LearnOptions::default().window_s)]
    pub window_s: f64,
    /// Intensity α of the transfer (0..=2).
    #[arg(long, value_name = "ALPHA", default_value_t = 1.0)]
    pub intensity: f64,
    /// Use the model's pairs of this body-part class for every clip instead of the class
    /// detected on it (upper-body, lower-body, whole-body).
    #[arg(long, value_name = "CLASS")]
    pub class: Option<BodyClass>,
    /// Do not scale the style by the performer's body size.
    #[arg(long)]
    pub no_body_scale: bool,
    /// Also print the per-cue table.
    #[arg(long)]
    pub cues: bool,
    /// Print JSON (every case and cue, and the summary) instead of tables.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args, _config: &Config) -> anyhow::Result<()> {
    let pairs = PairsFile::load(&args.pairs)?;
    let data = match &args.data {
        Some(d) => d.clone(),
        None => args
            .pairs
            .parent()
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from(".")),
    };
    let defaults = EvaluateOptions::default();
    let options = EvaluateOptions {
        styles: if args.style.is_empty() {
            defaults.styles
        } else {
            args.style.clone()
        },
        modes: if args.mode.is_empty() {
            defaults.modes
        } else {
            args.mode.clone()
        },
        actions: args.action.clone(),
        learn: LearnOptions {
            window_s: args.window_s,
            ..LearnOptions::default()
        },
        transfer: TransferOptions {
            intensity: args.intensity,
            class: args.class,
            body_scale: super::stylize::body_scale(args.no_body_scale),
            ..TransferOptions::default()
        },
    };
    let evaluation = evaluate(&pairs, &data, &options).with_context(|| {
        format!(
            "evaluating {} with clips under {}",
            args.pairs.display(),
            data.display()
        )
    })?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&evaluation)?);
        return Ok(());
    }
    print!("{}", evaluation.table());
    if args.cues {
        println!();
        print!("{}", evaluation.cue_table());
    }
    Ok(())
}
