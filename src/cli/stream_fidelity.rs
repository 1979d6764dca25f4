//! `moodcast stream-fidelity`: how close the streaming stage comes to the offline
//! transfer, per delay d and analysis window (see `style::stream::fidelity`).

use crate::config::Config;
use crate::formats::read_clip;
use crate::skeleton::Clip;
use crate::style::live::window::AnalysisWindow;
use crate::style::model::StyleModel;
use crate::style::positional::transfer::{TransferMode, TransferOptions};
use crate::style::stream::StreamOptions;
use crate::style::stream::fidelity::{ClassChoice, FidelitySums, measure_clip};
use anyhow::Context;
use std::path::{Path, PathBuf};

/// Measure the streaming stage against the offline transfer of the same clips.
///
/// For every clip, emotion, analysis window and delay d: ‖y_stream − y_offline‖ /
/// ‖y_offline − x‖, the same against the centred stream (d = N/2), and the mean squared
/// jerk of the stream over the offline output's, pooled over all clips. Without clips it
/// measures the neutral clips of fixtures/ and, when present, of ../shared/data (the
/// Bandai Namco BVH clips and the Kinect v2 recordings). Build with --release: it streams
/// every clip once per delay.
///
/// Example:
///   moodcast stream-fidelity fixtures/kinect-v2/Ges01_wavehand.csv --emotion angry --emotion sad --analysis-window all
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Clips to measure (.bvh, .csv, .mcr); default: the neutral fixtures and shared data.
    pub clips: Vec<PathBuf>,
    /// Style to measure (repeatable): a shipped name or a model file [default: angry, happy, sad].
    #[arg(long, value_name = "NAME|FILE")]
    pub emotion: Vec<String>,
    /// Delays d to measure, frames (comma-separated); d = N/2 is always added.
    #[arg(long, value_name = "D,...", value_delimiter = ',', default_values_t = [0usize, 1, 2, 4])]
    pub latency: Vec<usize>,
    /// Analysis window: predictive, mirror, hann, rectangular or all (repeatable) [default: style.analysis_window].
    #[arg(long, value_name = "NAME")]
    pub analysis_window: Vec<String>,
    /// Analysis window length, seconds [default: style.window_s].
    #[arg(long, value_name = "SECONDS")]
    pub window: Option<f64>,
    /// Transfer mode: v2 (against offline engine v2 with --keep-timing), positions,
    /// thesis or ratio [default: style.mode].
    #[arg(long, value_name = "MODE")]
    pub mode: Option<String>,
    /// Intensity [default: style.intensity].
    #[arg(long, value_name = "A")]
    pub intensity: Option<f64>,
    /// Use this class's pairs (upper-body, lower-body, whole-body) offline and in the
    /// stream, instead of detecting it (offline: on the clip; stream: on each window).
    #[arg(long, value_name = "CLASS")]
    pub class: Option<crate::style::analysis::classes::BodyClass>,
    /// The most a bin's amplitude may grow by in the stream (0 = no limit) [default: style.max_gain].
    #[arg(long, value_name = "FACTOR")]
    pub max_gain: Option<f64>,
    /// Let the stream detect each body's class on its own windows, as `moodcast stream`
    /// does (default: the class the offline transfer detected on the whole clip).
    #[arg(long, conflicts_with = "class")]
    pub live_class: bool,
    /// Also print one line per clip.
    #[arg(long)]
    pub per_clip: bool,
    /// Write the table as JSON to FILE as well.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Replace an existing --json file (a clip measured is never replaced).
    #[arg(long)]
    pub force: bool,
}

/// The neutral clips measured by default: fixtures, then the shared data's (skipping
/// files already taken from fixtures).
fn default_clips() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out: Vec<PathBuf> = Vec::new();
    let mut add = |dir: PathBuf, keep: &dyn Fn(&str) -> bool| {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            return;
        };
        let mut files: Vec<PathBuf> = entries.flatten().map(|e| e.path()).collect();
        files.sort();
        for f in files {
            let name = f
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default();
            if keep(&name) && !out.iter().any(|o| o.file_name() == f.file_name()) {
                out.push(f);
            }
        }
    };
    let bvh = |n: &str| n.ends_with(".bvh") && n.contains("_normal_");
    let csv = |n: &str| n.ends_with(".csv");
    add(root.join("fixtures/bandai-namco"), &bvh);
    add(root.join("fixtures/kinect-v2"), &csv);
    add(
        root.join("../shared/data/bandai-namco-dataset-1/data"),
        &bvh,
    );
    add(root.join("../shared/data/kinect-v2-labanotation"), &csv);
    out
}

#[derive(serde::Serialize)]
struct Row {
    analysis_window: String,
    latency_frames: usize,
    delay_ms: f64,
    vs_offline: f64,
    vs_centred: f64,
    jerk_ratio: f64,
    samples: usize,
}

pub fn run(args: Args, config: &Config) -> anyhow::Result<()> {
    if let Some(p) = &args.json {
        let inputs: Vec<&Path> = args.clips.iter().map(PathBuf::as_path).collect();
        super::check_out("--json", p, &inputs, args.force)?;
    }
    let base = stream_options(&args, config)?;
    let transfer = TransferOptions {
        class: args.class,
        ..TransferOptions::default()
    };
    let choice = if args.live_class || args.class.is_some() {
        ClassChoice::Stream
    } else {
        ClassChoice::Offline
    };
    let windows = analysis_windows(&args, &base)?;
    let emotions = if args.emotion.is_empty() {
        vec!["angry".to_string(), "happy".to_string(), "sad".to_string()]
    } else {
        args.emotion.clone()
    };
    let models = load_models(&emotions)?;
    let loaded = load_clips(&args)?;
    let mut rows = Vec::new();
    let mut measured: Vec<&Path> = Vec::new();
    let mut window_frames = 0;
    let mut rate = 30.0;
    let bar = super::progress::bar("stream-fidelity");
    bar.set_length((windows.len() * loaded.len() * models.len()) as u64);
    for &w in &windows {
        let mut pooled: Vec<(usize, FidelitySums)> = Vec::new();
        for (path, clip) in &loaded {
            for (name, model) in &models {
                let options = StreamOptions {
                    emotion: name.clone(),
                    analysis_window: w,
                    ..base.clone()
                };
                let m = measure_clip(clip, model, &options, &transfer, &args.latency, choice)
                    .with_context(|| format!("{} with {name}", path.display()))?;
                bar.inc(1);
                window_frames = m.window_frames;
                rate = clip.rate_hz;
                if m.compared_frames == 0 {
                    if w == windows[0] && name == &models[0].0 {
                        eprintln!(
                            "skipped {}: {} frames is too short for a {}-sample window plus {} frames",
                            path.display(),
                            clip.frames.len(),
                            m.window_frames,
                            m.centred
                        );
                    }
                    continue;
                }
                if !measured.contains(&path.as_path()) {
                    measured.push(path);
                }
                if args.per_clip {
                    for (d, s) in &m.rows {
                        println!(
                            "{w:<11} {name:<8} d={d:<3} vs offline {:.3}  vs centred {:.3}  jerk {:.2}  {}",
                            s.vs_offline(),
                            s.vs_centred(),
                            s.jerk_ratio(),
                            path.display()
                        );
                    }
                }
                for (d, s) in m.rows {
                    match pooled.iter_mut().find(|(pd, _)| *pd == d) {
                        Some((_, acc)) => acc.add(&s),
                        None => pooled.push((d, s)),
                    }
                }
            }
        }
        for (d, s) in pooled {
            rows.push(Row {
                analysis_window: w.name().to_string(),
                latency_frames: d,
                delay_ms: d as f64 * 1e3 / rate,
                vs_offline: s.vs_offline(),
                vs_centred: s.vs_centred(),
                jerk_ratio: s.jerk_ratio(),
                samples: s.samples,
            });
        }
    }
    bar.finish_and_clear();
    println!(
        "streaming vs offline, {} clips (of {} given; the others are too short) x {} styles ({}), window {} s = {} samples, mode {}, intensity {}",
        measured.len(),
        loaded.len(),
        models.len(),
        emotions.join(", "),
        base.window_s,
        window_frames,
        base.mode,
        base.intensity
    );
    println!();
    print_table(&rows);
    if let Some(p) = &args.json {
        let text = serde_json::to_string_pretty(&rows).context("encoding the table")?;
        crate::file_out::write_bytes_atomically(p, (text + "\n").as_bytes())
            .with_context(|| format!("--json: writing {}", p.display()))?;
    }
    Ok(())
}

/// The streaming options to measure with: the configuration's, changed by the flags
/// (`--class`, `--max-gain`, `--window`, `--mode`, `--intensity`), without the filter.
fn stream_options(args: &Args, config: &Config) -> anyhow::Result<StreamOptions> {
    let mut base = StreamOptions::from_config(&config.style, &config.filter)?;
    base.filter = None;
    base.class = args.class;
    if let Some(g) = args.max_gain {
        anyhow::ensure!(
            g == 0.0 || (g.is_finite() && g >= 1.0),
            "--max-gain {}: expected 0 (no limit) or a factor >= 1",
            crate::settings::number_text(g)
        );
        base.max_gain = g;
    }
    if let Some(w) = args.window {
        // The range the configuration's style.window_s takes (checked before any work).
        anyhow::ensure!(
            w.is_finite() && (0.2..=20.0).contains(&w),
            "--window {}: expected seconds in 0.2..=20",
            crate::settings::number_text(w)
        );
        base.window_s = w;
    }
    if let Some(m) = &args.mode {
        base.mode = m
            .parse::<TransferMode>()
            .map_err(|e| anyhow::anyhow!("--mode: {e}"))?;
    }
    if let Some(a) = args.intensity {
        anyhow::ensure!(
            a.is_finite() && a > 0.0 && a <= 2.0,
            "--intensity {}: expected a number in (0, 2]",
            crate::settings::number_text(a)
        );
        base.intensity = a;
    } else if base.intensity == 0.0 {
        base.intensity = 1.0;
    }
    Ok(base)
}

/// The analysis windows to measure: `--analysis-window` (`all`: every one), else the
/// configured one.
fn analysis_windows(args: &Args, base: &StreamOptions) -> anyhow::Result<Vec<AnalysisWindow>> {
    Ok(if args.analysis_window.is_empty() {
        vec![base.analysis_window]
    } else if args.analysis_window.iter().any(|w| w == "all") {
        AnalysisWindow::ALL.to_vec()
    } else {
        args.analysis_window
            .iter()
            .map(|w| {
                w.parse::<AnalysisWindow>()
                    .map_err(|e| anyhow::anyhow!("--analysis-window: {e}"))
            })
            .collect::<anyhow::Result<_>>()?
    })
}

/// The style model of each emotion, with its name.
fn load_models(emotions: &[String]) -> anyhow::Result<Vec<(String, StyleModel)>> {
    let mut models = Vec::new();
    for e in emotions {
        models.push((
            e.clone(),
            StyleModel::resolve(e).with_context(|| format!("--emotion {e}"))?,
        ));
    }
    Ok(models)
}

/// The clips to measure (the given ones, else the default set), read, with their paths.
fn load_clips(args: &Args) -> anyhow::Result<Vec<(PathBuf, Clip)>> {
    let clips = if args.clips.is_empty() {
        default_clips()
    } else {
        args.clips.clone()
    };
    anyhow::ensure!(!clips.is_empty(), "no clips to measure: give clip files");
    let mut loaded = Vec::new();
    for p in &clips {
        let (clip, _) = read_clip(p, &Default::default())
            .with_context(|| format!("reading {}", p.display()))?;
        loaded.push((p.clone(), clip));
    }
    Ok(loaded)
}

/// Prints the pooled rows as a Markdown table on stdout.
fn print_table(rows: &[Row]) {
    println!(
        "| window | d (frames) | delay (ms) | ‖y_d − y_off‖ / ‖y_off − x‖ | ‖y_d − y_N/2‖ / ‖y_off − x‖ | jerk ratio |"
    );
    println!("|---|---:|---:|---:|---:|---:|");
    for r in rows {
        println!(
            "| {} | {} | {:.0} | {:.3} | {:.3} | {:.2} |",
            r.analysis_window,
            r.latency_frames,
            r.delay_ms,
            r.vs_offline,
            r.vs_centred,
            r.jerk_ratio
        );
    }
}
