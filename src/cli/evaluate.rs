//! `moodcast evaluate`: the leave-one-action-out evaluation of the style transfer (see
//! `style::evaluate`).

use crate::config::Config;
use crate::style::classes::BodyClass;
use crate::style::evaluate::{EvaluateOptions, evaluate};
use crate::style::learn::{LearnOptions, PairsFile};
use crate::style::recognition::{RecognitionOptions, recognize};
use crate::style::rotations::transfer::{DEFAULT_PAIRS_K, V2Options};
use crate::style::transfer::{TransferMode, TransferOptions};
use anyhow::Context;
use std::path::PathBuf;

/// Measure styles on actions left out of learning (leave one action out).
///
/// Two measures, each with models that never saw the action they are tested on:
///
/// Toward/away (for --style, default angry, happy, sad): for each pair, learns the style
/// from the pairs of every other action, stylizes the held-out neutral clip in each mode,
/// and counts on how many kinematic cues (`moodcast features`) the output moved toward the
/// action's real styled clip (|out − styled| < |in − styled|), with the mean and median
/// progress 1 − |out − styled| / |in − styled|.
///
/// Recognition (every style of the pairs file, on every action recorded in all of them):
/// ranks the action's real clips (each style's and the neutral one) by the distance of
/// their cues to the output's, each cue over its standard deviation across those clips.
/// Recognised = the style's own clip comes out nearest (rank 1). Reports accuracy, mean
/// rank and, with --confusion, the confusion matrices; `moodcast plot confusion` draws
/// one from --json output.
///
/// Examples:
///   moodcast evaluate --pairs config/styles/bandai-pairs.toml --data ../shared/data/bandai-namco-dataset-1
///   moodcast evaluate --data ../shared/data/bandai-namco-dataset-1 --confusion --json > eval.json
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
    /// Modes to compare (repeatable; default: v2, positions and thesis).
    #[arg(long, value_name = "MODE")]
    pub mode: Vec<TransferMode>,
    /// v2: how many of the style's training actions most like the input to use.
    #[arg(long, value_name = "K", default_value_t = DEFAULT_PAIRS_K)]
    pub pairs_k: usize,
    /// v2: keep the input's timing and travel (no tempo change).
    #[arg(long)]
    pub keep_timing: bool,
    /// Skip the recognition measure (only the toward/away table).
    #[arg(long)]
    pub no_recognition: bool,
    /// Also print the recognition confusion matrix of every mode.
    #[arg(long)]
    pub confusion: bool,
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
    let modes = if args.mode.is_empty() {
        vec![
            TransferMode::V2,
            TransferMode::Positions,
            TransferMode::Thesis,
        ]
    } else {
        args.mode.clone()
    };
    let transfer = TransferOptions {
        intensity: args.intensity,
        class: args.class,
        body_scale: super::stylize::body_scale(args.no_body_scale),
        ..TransferOptions::default()
    };
    let v2 = V2Options {
        intensity: args.intensity,
        pairs_k: args.pairs_k,
        keep_timing: args.keep_timing,
        ..V2Options::default()
    };
    let learn = LearnOptions {
        window_s: args.window_s,
        ..LearnOptions::default()
    };
    let options = EvaluateOptions {
        styles: if args.style.is_empty() {
            defaults.styles
        } else {
            args.style.clone()
        },
        modes: modes.clone(),
        actions: args.action.clone(),
        learn: learn.clone(),
        transfer: transfer.clone(),
        v2: v2.clone(),
    };
    let context = || {
        format!(
            "evaluating {} with clips under {}",
            args.pairs.display(),
            data.display()
        )
    };
    let evaluation = evaluate(&pairs, &data, &options).with_context(context)?;
    let recognition = if args.no_recognition {
        None
    } else {
        let options = RecognitionOptions {
            modes,
            learn,
            transfer,
            v2,
            ..RecognitionOptions::default()
        };
        let bar = super::progress::bar("recognition");
        let r = recognize(&pairs, &data, &options, &mut |done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        })
        .with_context(context)?;
        bar.finish_and_clear();
        Some(r)
    };
    if args.json {
        let json = serde_json::json!({
            "toward_away": evaluation,
            "recognition": recognition,
        });
        println!("{}", serde_json::to_string_pretty(&json)?);
        return Ok(());
    }
    print!("{}", evaluation.table());
    if args.cues {
        println!();
        print!("{}", evaluation.cue_table());
    }
    if let Some(r) = &recognition {
        println!();
        print!("{}", r.table());
        if args.confusion {
            for mode in r.confusion.keys() {
                if let Some(t) = r.confusion_table(mode) {
                    println!();
                    print!("{t}");
                }
            }
        }
    }
    Ok(())
}
