//! `moodcast study new`: reads the clips, plans the trials, stylizes and renders each
//! trial's clip once, and writes the study file.

use super::design::{self, ClipLabel, Mode, NEUTRAL, NONE, TrialSpec};
use super::{StudyError, schema};
use crate::formats::{ReadOptions, read_clip};
use crate::render::{self, Panel, RenderOptions};
use crate::skeleton::Clip;
use crate::style::model::StyleModel;
use crate::style::positional::transfer::{TransferMode, TransferOptions};
use crate::style::v2::transfer::V2Options;
use rusqlite::params;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The most trials a study may have (each one a rendered animation in the file).
pub const MAX_TRIALS: usize = 5000;
/// The longest a style name may be, characters.
const MAX_STYLE_CHARS: usize = 32;

/// What `study new` is asked for.
#[derive(Debug, Clone)]
pub struct NewStudy {
    /// Clip files, or folders whose .bvh, .csv and .mcr files are all taken (sorted).
    pub clips: Vec<PathBuf>,
    /// The study's emotions: the choices, and the styles applied (`neutral`: the source
    /// unchanged). Shipped style names or any name `StyleModel::resolve` takes.
    pub styles: Vec<String>,
    /// The stylizing modes compared (the real clips are added where they exist).
    pub modes: Vec<Mode>,
    /// Style models from files, by style name (`fear` → `fear.json` from `moodcast
    /// learn`); the other styles are shipped ones.
    pub models: Vec<(String, PathBuf)>,
    /// Seeds the base order and every participant's order.
    pub seed: u64,
    /// Main trials each participant answers (default: all of them).
    pub per_participant: Option<usize>,
    /// Attention checks each participant gets.
    pub attention: usize,
    /// Style intensity α of the stylized clips (1: as learned).
    pub intensity: f64,
    /// The title on the consent page.
    pub title: String,
    /// How BVH files are read.
    pub read: ReadOptions,
    /// How each clip is drawn (one panel).
    pub render: RenderOptions,
}

/// What `study new` made.
#[derive(Debug, Clone, PartialEq)]
pub struct NewSummary {
    pub clips: usize,
    /// Main trials (attention checks aside).
    pub trials: usize,
    pub attention_trials: usize,
    pub renders: usize,
    /// Bytes of rendered animation stored.
    pub gif_bytes: usize,
    pub per_participant: usize,
    /// Files given that name a style the study does not ask for (left out).
    pub skipped: Vec<String>,
}

/// One clip read, with its label.
struct Source {
    path: PathBuf,
    clip: Clip,
    label: ClipLabel,
}

/// A rendered animation of one trial's clip.
struct Rendered {
    gif: Vec<u8>,
    summary: render::RenderSummary,
}

/// The clip files named by `inputs`: files as given, folders' motion files sorted.
pub fn expand_inputs(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, StudyError> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let io = |error| StudyError::Io {
                path: p.display().to_string(),
                error,
            };
            let mut files: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(io)?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.is_file()
                        && f.extension()
                            .and_then(|e| e.to_str())
                            .is_some_and(|e| ["bvh", "csv", "mcr"].contains(&e))
                })
                .collect();
            files.sort();
            out.extend(files);
        } else {
            out.push(p.clone());
        }
    }
    if out.is_empty() {
        return Err(StudyError::Invalid(
            "--clips: no .bvh, .csv or .mcr files found".into(),
        ));
    }
    Ok(out)
}

/// Checks the styles: 2 or more, distinct, short lower-case names, not `none`.
fn check_styles(styles: &[String]) -> Result<(), StudyError> {
    let bad = |why: String| StudyError::Invalid(format!("--styles: {why}"));
    if styles.len() < 2 {
        return Err(bad(format!(
            "{} style(s); expected at least 2 to choose between, e.g. angry,happy,sad,neutral",
            styles.len()
        )));
    }
    for (i, s) in styles.iter().enumerate() {
        let ok = !s.is_empty()
            && s.len() <= MAX_STYLE_CHARS
            && s.bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-');
        if !ok || s == NONE {
            return Err(bad(format!(
                "{s:?}: expected a lower-case name of at most {MAX_STYLE_CHARS} letters, digits or '-', not \"{NONE}\" (the page adds \"none of these\" itself)"
            )));
        }
        if styles[..i].contains(s) {
            return Err(bad(format!("{s:?} is given twice")));
        }
    }
    Ok(())
}

/// Stylizes `clip` with `model` in `mode` at `intensity`.
fn stylize(clip: &Clip, model: &StyleModel, mode: Mode, intensity: f64) -> Result<Clip, String> {
    let positional = |mode| {
        let options = TransferOptions {
            mode,
            intensity,
            ..TransferOptions::default()
        };
        crate::style::positional::transfer::stylize_clip(clip, model, &options)
            .map(|(c, _)| c)
            .map_err(|e| e.to_string())
    };
    match mode {
        Mode::V2 => {
            let options = V2Options {
                intensity,
                ..V2Options::default()
            };
            crate::style::v2::transfer::stylize_clip(clip, model, &options)
                .map(|(c, _, _)| c)
                .map_err(|e| e.to_string())
        }
        Mode::Positions => positional(TransferMode::Positions),
        Mode::Thesis => positional(TransferMode::Thesis),
        Mode::Real => Ok(clip.clone()),
    }
}

/// Draws one clip as the participant sees it: one panel, no title, no style line.
fn render_clip(clip: &Clip, options: &RenderOptions, name: &str) -> Result<Rendered, StudyError> {
    let mut panel = Panel::new(clip).with_label("");
    panel.title = String::new();
    let mut gif = Vec::new();
    let summary = render::animate_gif_to(&[panel], options, &mut gif, name)?;
    Ok(Rendered { gif, summary })
}

/// The work of one render: a trial's clip (the source, stylized unless real).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Job {
    clip: usize,
    style: String,
    mode: Mode,
}

impl Job {
    fn of(t: &TrialSpec) -> Job {
        // Real clips and attention checks show the clip as recorded: one render each.
        let style = if t.mode == Mode::Real {
            String::new()
        } else {
            t.style.clone()
        };
        Job {
            clip: t.clip,
            style,
            mode: t.mode,
        }
    }
}

/// Stylizes and renders every job on up to `threads` threads; `progress(done, total)`.
fn run_jobs(
    jobs: &[Job],
    sources: &[Source],
    models: &[(String, StyleModel)],
    spec: &NewStudy,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Rendered>, StudyError> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 8);
    let work = || -> Result<Vec<(usize, Rendered)>, StudyError> {
        let mut out = Vec::new();
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(job) = jobs.get(i) else {
                return Ok(out);
            };
            let source = &sources[job.clip];
            let name = source.path.display().to_string();
            let clip = if job.mode == Mode::Real {
                source.clip.clone()
            } else {
                let model = &models
                    .iter()
                    .find(|(n, _)| *n == job.style)
                    .expect("every stylized style has a model")
                    .1;
                stylize(&source.clip, model, job.mode, spec.intensity).map_err(|message| {
                    StudyError::Clip {
                        clip: name.clone(),
                        message: format!("{} mode {}: {message}", job.style, job.mode.name()),
                    }
                })?
            };
            out.push((i, render_clip(&clip, &spec.render, &name)?));
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, jobs.len());
        }
    };
    let mut results: Vec<(usize, Rendered)> = Vec::new();
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads).map(|_| s.spawn(work)).collect();
        for h in handles {
            match h.join() {
                Ok(r) => results.extend(r?),
                Err(_) => {
                    return Err(StudyError::Invalid(
                        "a render thread panicked (a bug: please report it)".into(),
                    ));
                }
            }
        }
        Ok(())
    })?;
    results.sort_by_key(|(i, _)| *i);
    Ok(results.into_iter().map(|(_, r)| r).collect())
}

/// Reads every clip and labels it; clips labelled with a style the study does not ask
/// for are left out (their names returned).
fn read_sources(
    files: &[PathBuf],
    spec: &NewStudy,
) -> Result<(Vec<Source>, Vec<String>), StudyError> {
    let mut sources = Vec::new();
    let mut skipped = Vec::new();
    let all_styles: Vec<String> = StyleModel::builtin_names()
        .into_iter()
        .map(String::from)
        .chain(spec.styles.iter().cloned())
        .collect();
    for path in files {
        let label = design::label_of(path, &spec.styles);
        let other = design::label_of(path, &all_styles);
        if label.style.is_none() && other.style.is_some() {
            skipped.push(path.display().to_string());
            continue;
        }
        let (mut clip, _) = read_clip(path, &spec.read).map_err(|e| StudyError::Clip {
            clip: path.display().to_string(),
            message: e.to_string(),
        })?;
        crate::skeleton::outliers::hold_outliers(&mut clip);
        clip.source = path.display().to_string();
        sources.push(Source {
            path: path.clone(),
            clip,
            label,
        });
    }
    Ok((sources, skipped))
}

/// Makes the study file `out` (which must not exist) from `spec`.
pub fn create_study(
    spec: &NewStudy,
    out: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<NewSummary, StudyError> {
    check_styles(&spec.styles)?;
    if spec.modes.is_empty() {
        return Err(StudyError::Invalid(
            "--modes: none given; expected some of v2, positions, thesis".into(),
        ));
    }
    if !(spec.intensity.is_finite() && (0.0..=2.0).contains(&spec.intensity)) {
        return Err(StudyError::Invalid(format!(
            "--intensity {}: expected a number in 0..=2",
            crate::settings::number_text(spec.intensity)
        )));
    }
    spec.render.validate()?;
    if let Some((n, _)) = spec.models.iter().find(|(n, _)| !spec.styles.contains(n)) {
        return Err(StudyError::Invalid(format!(
            "--model {n}=...: {n:?} is not one of --styles {}",
            spec.styles.join(",")
        )));
    }
    let models: Vec<(String, StyleModel)> = spec
        .styles
        .iter()
        .filter(|s| *s != NEUTRAL)
        .map(|s| {
            let file = spec.models.iter().find(|(n, _)| n == s).map(|(_, f)| f);
            let (flag, name) = match file {
                Some(f) => ("--model", f.display().to_string()),
                None => ("--styles", s.clone()),
            };
            StyleModel::resolve(&name)
                .map(|m| (s.clone(), m))
                .map_err(|e| {
                    let hint = if file.is_none() {
                        format!("; or give its model with --model {s}=FILE")
                    } else {
                        String::new()
                    };
                    StudyError::Invalid(format!("{flag} {s}: {e}{hint}"))
                })
        })
        .collect::<Result<_, _>>()?;
    let files = expand_inputs(&spec.clips)?;
    let (sources, skipped) = read_sources(&files, spec)?;
    let labels: Vec<ClipLabel> = sources.iter().map(|s| s.label.clone()).collect();
    let trials = design::plan_trials(&labels, &spec.styles, &spec.modes);
    let main = trials.iter().filter(|t| !t.attention).count();
    if main == 0 {
        return Err(StudyError::Invalid(
            "--clips: no clip to show (every file names a style the study does not ask for)".into(),
        ));
    }
    if trials.len() > MAX_TRIALS {
        return Err(StudyError::Invalid(format!(
            "{} trials; at most {MAX_TRIALS} (give fewer clips, styles or modes)",
            trials.len()
        )));
    }
    let per_participant = spec.per_participant.unwrap_or(main);
    if !(1..=main).contains(&per_participant) {
        return Err(StudyError::Invalid(format!(
            "--per-participant {per_participant}: expected 1..={main} (the study has {main} trials besides the attention checks)"
        )));
    }
    let mut jobs: Vec<Job> = trials.iter().map(Job::of).collect();
    jobs.sort();
    jobs.dedup();
    let rendered = run_jobs(&jobs, &sources, &models, spec, progress)?;
    let gif_bytes = rendered.iter().map(|r| r.gif.len()).sum();
    write_study(
        out,
        spec,
        &sources,
        &trials,
        &jobs,
        &rendered,
        per_participant,
    )?;
    Ok(NewSummary {
        clips: sources.len(),
        trials: main,
        attention_trials: trials.len() - main,
        renders: rendered.len(),
        gif_bytes,
        per_participant,
        skipped,
    })
}

/// Writes everything in one transaction into a new file beside `out`, renamed over it
/// once complete: a failed `study new` leaves no half study behind.
fn write_study(
    out: &Path,
    spec: &NewStudy,
    sources: &[Source],
    trials: &[TrialSpec],
    jobs: &[Job],
    rendered: &[Rendered],
    per_participant: usize,
) -> Result<(), StudyError> {
    let partial = out.with_extension("partial.sqlite");
    let _ = std::fs::remove_file(&partial);
    let e = |error| StudyError::Db {
        path: partial.display().to_string(),
        error,
    };
    let mut conn = schema::create(&partial)?;
    let tx = conn.transaction().map_err(e)?;
    let mut choices = spec.styles.clone();
    choices.push(NONE.into());
    let json = |v: &[String]| serde_json::to_string(v).unwrap_or_default();
    let modes: Vec<String> = spec.modes.iter().map(|m| m.name().to_string()).collect();
    for (i, s) in sources.iter().enumerate() {
        tx.execute(
            "INSERT INTO clip (id, path, content, label, frames, rate_hz) VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
            params![i as i64 + 1, s.path.display().to_string(), s.label.content, s.label.style, s.clip.frames.len() as i64, s.clip.rate_hz],
        )
        .map_err(e)?;
    }
    for (i, r) in rendered.iter().enumerate() {
        tx.execute(
            "INSERT INTO render (id, key, gif, width, height, frames, fps) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
            params![i as i64 + 1, super::random_hex(12)?, r.gif, r.summary.width, r.summary.height, r.summary.frames as i64, r.summary.fps],
        )
        .map_err(e)?;
    }
    let mut main_ids = Vec::new();
    for (i, t) in trials.iter().enumerate() {
        let render = jobs
            .binary_search(&Job::of(t))
            .expect("every trial has its job") as i64
            + 1;
        tx.execute(
            "INSERT INTO trial (id, clip_id, style, mode, attention, render_id) VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
            params![i as i64 + 1, t.clip as i64 + 1, t.style, t.mode.name(), t.attention, render],
        )
        .map_err(e)?;
        if !t.attention {
            main_ids.push(i as i64 + 1);
        }
    }
    let base = design::base_order(spec.seed, &main_ids);
    tx.execute(
        "INSERT INTO study (id, title, created_utc, moodcast_version, seed, styles, choices, modes, per_participant, attention, intensity, base_order) VALUES (1, ?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)",
        params![
            spec.title,
            super::utc_now(),
            env!("CARGO_PKG_VERSION"),
            spec.seed as i64,
            json(&spec.styles),
            json(&choices),
            json(&modes),
            per_participant as i64,
            spec.attention as i64,
            spec.intensity,
            serde_json::to_string(&base).unwrap_or_default(),
        ],
    )
    .map_err(e)?;
    tx.commit().map_err(e)?;
    conn.close().map_err(|(_, error)| e(error))?;
    // A journal left beside a replaced study (a server killed while it ran) would be
    // replayed into the new file: it goes first.
    for suffix in ["-wal", "-shm"] {
        let mut journal = out.as_os_str().to_owned();
        journal.push(suffix);
        let _ = std::fs::remove_file(PathBuf::from(journal));
    }
    std::fs::rename(&partial, out).map_err(|error| StudyError::Io {
        path: out.display().to_string(),
        error,
    })
}
