//! `moodcast evaluate`: the leave-one-action-out evaluation of the style transfer (see
//! `style::evaluate`, `style::recognition`) and the new-performer protocol (see
//! `style::new_performer`).

use crate::config::Config;
use crate::style::action_check::{
    ActionCheck, ActionCheckOptions, Run, check_leave_one_action_out, check_recordings, recordings,
};
use crate::style::analysis::classes::BodyClass;
use crate::style::evaluate::{EvaluateOptions, evaluate};
use crate::style::learn::{LearnOptions, PairsFile};
use crate::style::new_performer::{NewPerformer, NewPerformerOptions, new_performer};
use crate::style::positional::transfer::{TransferMode, TransferOptions};
use crate::style::recognition::{Recognition, RecognitionOptions, recognize};
use crate::style::stream::StreamOptions;
use crate::style::v2::transfer::{DEFAULT_PAIRS_K, V2Options};
use anyhow::Context;
use std::path::{Path, PathBuf};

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
/// New performer (--new-performer DIR, after the two above; --no-loao skips them): a
/// performer the models never saw. Every style is learned without walk-left and
/// walk-right; each neutral walk of DIR (BVH files named `*walk_normal*`, such as
/// dataset-2's 18) is stylized with every style, offline (v2, positions, thesis) and
/// streamed live (live-v2, live-positions), and the CHANGE it makes (output cues − input
/// cues) is ranked against dataset-1's real walk-left/walk-right change (styled − normal)
/// of each style and the neutral label's zero change. Recognised = its own style's change
/// is nearest (chance 1 in 15). The `none` row ranks the zero change.
///
/// Action kept (--action-kept PATH, --action-kept-loao): a style changes how an action is
/// done, never which. Each moving arm (its wrist height varies by at least 3 cm SD) is
/// broken when the output's wrist height, relative to its shoulder, correlates with the
/// input's below r = 0.9 or its wrist ends up more than 0.3 m (p95) from the input's.
///
/// Examples:
///   moodcast evaluate --pairs config/styles/bandai-pairs.toml --data ../shared/data/bandai-namco-dataset-1
///   moodcast evaluate --data ../shared/data/bandai-namco-dataset-1 --confusion --json > eval.json
///   moodcast evaluate --data ../shared/data/bandai-namco-dataset-1 --new-performer ../shared/data/bandai-namco-dataset-2 --no-loao
///   moodcast evaluate --no-loao --action-kept ../shared/data/kinect-v2-labanotation
///   moodcast evaluate --no-loao --action-kept fixtures/kinect-v2/Ges01_wavehand.csv --style angry --style sad --mode v2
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
    /// v2: a walk styled like a gesture keeps its pace (otherwise its tempo and speed
    /// change are those of the style's walking action nearest its stride rate).
    #[arg(long)]
    pub no_walk_tempo: bool,
    /// Skip the recognition measure (only the toward/away table).
    #[arg(long)]
    pub no_recognition: bool,
    /// Also print the recognition confusion matrix of every mode (and the new-performer
    /// ones with --new-performer).
    #[arg(long)]
    pub confusion: bool,
    /// Also run the new-performer protocol on the neutral walks (`*walk_normal*.bvh`) of
    /// DIR or DIR/data, read with the pairs file's joint map: the change each style makes
    /// on them against dataset-1's real walk-left/walk-right change. About a minute for
    /// dataset-2's 18 walks.
    #[arg(long, value_name = "DIR")]
    pub new_performer: Option<PathBuf>,
    /// Skip the leave-one-action-out measures (toward/away and recognition): with
    /// --new-performer or --action-kept, only their tables.
    #[arg(long)]
    pub no_loao: bool,
    /// Also check that the styles keep the performer's action on the recordings of PATH
    /// (a file, or a folder of .csv/.bvh/.mcr): every --style (default angry, happy, sad;
    /// shipped styles or model files), every mode offline and live; per moving arm the
    /// wrist height's correlation with the input's and its p95 distance from the input's
    /// wrist, both relative to the shoulder. Broken: r < 0.9 or p95 > 0.3 m.
    #[arg(long, value_name = "PATH")]
    pub action_kept: Option<PathBuf>,
    /// Also run the action check on the pairs file's neutral clips, each stylized by
    /// models learned without its action (leave one action out), every style of the file.
    #[arg(long)]
    pub action_kept_loao: bool,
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

/// The transfer, engine v2 and learning options of `args`, and the modes compared.
fn transfer_options(args: &Args) -> (Vec<TransferMode>, TransferOptions, V2Options, LearnOptions) {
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
        walk_tempo: !args.no_walk_tempo,
        ..V2Options::default()
    };
    let learn = LearnOptions {
        window_s: args.window_s,
        ..LearnOptions::default()
    };
    (modes, transfer, v2, learn)
}

/// Recognition, leave one action out, with a progress bar.
fn run_recognition(
    args: &Args,
    pairs: &PairsFile,
    data: &Path,
    context: &dyn Fn() -> String,
) -> anyhow::Result<Recognition> {
    let (modes, transfer, v2, learn) = transfer_options(args);
    let options = RecognitionOptions {
        modes,
        learn,
        transfer,
        v2,
        ..RecognitionOptions::default()
    };
    super::progress::with_bar("recognition", |progress| {
        recognize(pairs, data, &options, progress).with_context(context)
    })
}

/// The new-performer protocol on the walks of `dir`, with a progress bar.
fn run_new_performer(
    args: &Args,
    pairs: &PairsFile,
    data: &Path,
    dir: &Path,
) -> anyhow::Result<NewPerformer> {
    let (modes, transfer, v2, learn) = transfer_options(args);
    let options = NewPerformerOptions {
        modes,
        learn,
        transfer,
        v2,
        ..NewPerformerOptions::default()
    };
    super::progress::with_bar("new performer", |progress| {
        new_performer(pairs, data, dir, &options, progress).with_context(|| {
            format!(
                "new-performer protocol: walks of {}, styles of {} with clips under {}",
                dir.display(),
                args.pairs.display(),
                data.display()
            )
        })
    })
}

pub fn run(args: Args, _config: &Config) -> anyhow::Result<()> {
    if args.no_loao
        && args.new_performer.is_none()
        && args.action_kept.is_none()
        && !args.action_kept_loao
    {
        anyhow::bail!(
            "--no-loao skips the leave-one-action-out measures, which leaves nothing to run; give --new-performer DIR or --action-kept PATH too (e.g. --new-performer ../shared/data/bandai-namco-dataset-2)"
        );
    }
    super::check_analysis(args.window_s, LearnOptions::default().rate_hz, None)?;
    if !(args.intensity.is_finite() && (0.0..=2.0).contains(&args.intensity)) {
        anyhow::bail!(
            "--intensity {}: expected a number in 0..=2",
            crate::settings::number_text(args.intensity)
        );
    }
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
    let (modes, transfer, v2, learn) = transfer_options(&args);
    let context = || {
        format!(
            "evaluating {} with clips under {}",
            args.pairs.display(),
            data.display()
        )
    };
    let evaluation = if args.no_loao {
        None
    } else {
        let options = EvaluateOptions {
            styles: if args.style.is_empty() {
                defaults.styles
            } else {
                args.style.clone()
            },
            modes,
            actions: args.action.clone(),
            learn,
            transfer,
            v2,
        };
        Some(evaluate(&pairs, &data, &options).with_context(context)?)
    };
    let recognition = if args.no_loao || args.no_recognition {
        None
    } else {
        Some(run_recognition(&args, &pairs, &data, &context)?)
    };
    let performer = match &args.new_performer {
        Some(dir) => Some(run_new_performer(&args, &pairs, &data, dir)?),
        None => None,
    };
    let kept = match &args.action_kept {
        Some(path) => Some(run_action_kept(&args, path)?),
        None => None,
    };
    let kept_loao = if args.action_kept_loao {
        Some(run_action_kept_loao(&args, &pairs, &data)?)
    } else {
        None
    };
    if args.json {
        let json = serde_json::json!({
            "toward_away": evaluation,
            "recognition": recognition,
            "new_performer": performer,
            "action_kept": kept,
            "action_kept_loao": kept_loao,
        });
        println!("{}", serde_json::to_string_pretty(&json)?);
        return Ok(());
    }
    print_tables(
        &args,
        evaluation.as_ref(),
        recognition.as_ref(),
        performer.as_ref(),
    );
    for (check, title) in [
        (&kept, "action kept (recordings)"),
        (&kept_loao, "action kept (leave one action out)"),
    ] {
        if let Some(c) = check {
            println!();
            print!("{}", c.table(title));
            for line in c.broken_lines() {
                println!("  broken: {line}");
            }
        }
    }
    Ok(())
}

/// The action check's runs: every mode of `args`, offline and live.
fn action_options(args: &Args) -> ActionCheckOptions {
    let (modes, transfer, v2, _) = transfer_options(args);
    let runs = modes
        .iter()
        .flat_map(|&mode| [false, true].map(|live| Run { mode, live }))
        .collect();
    ActionCheckOptions {
        runs,
        transfer,
        v2,
        stream: StreamOptions {
            pairs_k: args.pairs_k,
            ..StreamOptions::default()
        },
    }
}

/// The action check on the recordings of `path`, with a progress bar.
fn run_action_kept(args: &Args, path: &Path) -> anyhow::Result<ActionCheck> {
    let files = recordings(path).with_context(|| format!("--action-kept {}", path.display()))?;
    let styles = if args.style.is_empty() {
        EvaluateOptions::default().styles
    } else {
        args.style.clone()
    };
    super::progress::with_bar("action kept", |progress| {
        check_recordings(&files, &styles, &action_options(args), progress)
            .with_context(|| format!("--action-kept {}", path.display()))
    })
}

/// The action check under leave one action out, with a progress bar.
fn run_action_kept_loao(
    args: &Args,
    pairs: &PairsFile,
    data: &Path,
) -> anyhow::Result<ActionCheck> {
    let (_, _, _, learn) = transfer_options(args);
    let styles = if args.style.is_empty() {
        pairs.styles()
    } else {
        args.style.clone()
    };
    super::progress::with_bar("action kept, leave one action out", |progress| {
        check_leave_one_action_out(
            pairs,
            data,
            &styles,
            &learn,
            &action_options(args),
            progress,
        )
        .with_context(|| {
            format!(
                "--action-kept-loao: clips of {} under {}",
                args.pairs.display(),
                data.display()
            )
        })
    })
}

/// Prints the tables that were measured, in order: toward/away, recognition, new
/// performer (and the confusion matrices with --confusion).
fn print_tables(
    args: &Args,
    evaluation: Option<&crate::style::evaluate::Evaluation>,
    recognition: Option<&Recognition>,
    performer: Option<&NewPerformer>,
) {
    let mut first = true;
    let mut section = |text: &str| {
        if !first {
            println!();
        }
        first = false;
        print!("{text}");
    };
    if let Some(e) = evaluation {
        section(&e.table());
        if args.cues {
            section(&e.cue_table());
        }
    }
    if let Some(r) = recognition {
        section(&r.table());
        if args.confusion {
            for mode in r.confusion.keys() {
                if let Some(t) = r.confusion_table(mode) {
                    section(&t);
                }
            }
        }
    }
    if let Some(p) = performer {
        section(&p.table());
        if args.confusion {
            for mode in p.modes() {
                if let Some(t) = p.confusion_table(mode) {
                    section(&t);
                }
            }
        }
    }
}
