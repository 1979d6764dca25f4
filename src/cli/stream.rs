//! `moodcast stream`: source -> style -> OSC targets, live.

use crate::capture::open_source;
use crate::capture::replay::ReplayOptions;
use crate::config::Config;
use crate::pipeline::{self, FrameHook, PassThrough, PipelineOptions, Stage};
use crate::sink::{self, SinkConfig};
use crate::telemetry::Telemetry;
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Stream skeletons to OSC targets, live, with an emotion added on the way.
///
/// The source is a recorded file (.bvh, Kinect v2 .csv, .mcr) replayed at its own pace, a
/// Kinect (`kinect`, OpenNI2 + NiTE2), or another tracker's OSC output (`osc:PORT`).
/// With no arguments it replays the bundled recording to 127.0.0.1:9010 in the native
/// `moodcast` schema: run `oscdump 9010` in another terminal to see it (add --loop to
/// keep it going while you try the controls below; Ctrl-C stops).
///
/// With --emotion other than neutral, engine v2 restyles each body's joint rotations
/// every frame from a sliding window of the last --window seconds, with the pairs of the
/// training actions most like what the body does (chosen every 0.5 s: "pairs 1: like
/// walk-left" in the status); the output shows the newest frame (--latency 0, the
/// default: the window's future is predicted) or the motion of --latency frames ago.
/// Each styled wrist stays within 0.25 m of the performer's, relative to the shoulder:
/// the avatar waves when the performer waves, and only then.
/// --mode positions streams the positional transfer (best at --latency 4). While it
/// runs, the emotion, intensity and bypass change smoothly (--crossfade) from keys 0-9 + - b on a terminal, or from OSC on
/// 127.0.0.1:--control-port (default 9100):
///   oscsend localhost 9100 /moodcast/emotion s happy
///   oscsend localhost 9100 /moodcast/intensity f 0.5
///   oscsend localhost 9100 /moodcast/bypass i 1
/// `--emotion neutral` (the default) is a plain pass-through (no delay, no live control:
/// a control command gets a warning saying how to start instead) unless --control-port
/// or --monitor is given, which starts the stage unstyled, ready to switch.
///
/// Receivers get `/new_user`-style announcements of the bodies present every
/// announce_s (1 s; a receiver started late still creates them) and a lost event for
/// each when the stream ends (end of file, Ctrl-C, the OSC tracker stops).
///
/// --monitor serves a live page on http://127.0.0.1:8090/ (or [HOST:]PORT): input and
/// output skeletons side by side (front and side views), the status (fps, bodies, drops,
/// latency, style, per-target counts) and buttons for every style, the intensity and
/// bypass, which act exactly like the OSC control port. Only pages of its own origin may
/// steer it; a slow page gets fewer frames, never slows the stream.
///
/// Examples:
///   moodcast stream --loop
///   moodcast stream --emotion Angry --loop
///   moodcast stream --source fixtures/bandai-namco/dataset-1_walk-left_normal_001.bvh --loop --emotion sad
///   moodcast stream --source kinect --emotion happy --osc 127.0.0.1:39539,vmc
///   moodcast stream --emotion neutral --control-port 9100 --source kinect
///   moodcast stream --loop --monitor          # then open http://127.0.0.1:8090/
///   moodcast stream --speed 0 --emotion angry --out stylized.mcr --stats-json stats.json
#[derive(Debug, Default, clap::Args)]
#[command(verbatim_doc_comment, allow_negative_numbers = true)]
pub struct StreamArgs {
    /// FILE (.bvh, .csv, .mcr), `kinect`, or `osc:PORT` [config: stream.source].
    #[arg(long, value_name = "FILE|kinect|osc:PORT")]
    pub source: Option<String>,
    /// Replay speed: 1 = real time, 0 = as fast as possible [stream.speed].
    #[arg(long, value_name = "X")]
    pub speed: Option<f64>,
    /// Replay the file again from the start when it ends [stream.loop].
    #[arg(long = "loop")]
    pub looped: bool,
    /// Skip this many seconds at the start of the file [stream.trim_start_s].
    #[arg(long, value_name = "SECONDS")]
    pub trim_start: Option<f64>,
    /// Stop this many seconds into the file [stream.trim_end_s].
    #[arg(long, value_name = "SECONDS")]
    pub trim_end: Option<f64>,
    /// Style to apply: neutral, a shipped style (angry, happy, sad, ...; any case) or a model file [style.emotion].
    #[arg(long, value_name = "NAME")]
    pub emotion: Option<String>,
    /// Intensity: 0 = bypass, 1 = as learned, 2 = exaggerated [style.intensity].
    #[arg(long, value_name = "A")]
    pub intensity: Option<f64>,
    /// OSC target HOST[:PORT][,SCHEMA][,KEY=VALUE...]; repeat for several. Replaces the
    /// config's [[sink]] entries. Schemas and the port used when none is given:
    /// moodcast 9010 (native, the default), osceleton 7110, vmc 39539, vrchat 9000 (VRChat's
    /// own), nimate 7000. Keys are a [[sink]] entry's: every, max_rate_hz, bodies,
    /// coordinates, bundles, announce_s, and the schema's table dotted, e.g.
    ///   --osc 127.0.0.1,vmc,max_rate_hz=60,vmc.legs=rest
    ///   --osc 127.0.0.1:7110,osceleton,osceleton.units=metres
    ///   --osc 127.0.0.1,vrchat,vrchat.avatar_height_m=1.7
    #[arg(long, value_name = "HOST[:PORT][,SCHEMA][,KEY=VALUE]", value_parser = SinkConfig::parse_flag, verbatim_doc_comment)]
    pub osc: Vec<SinkConfig>,
    /// Also write the frames exactly as sent to FILE.mcr or FILE.csv (a new file: an
    /// existing one is refused unless --force).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Replace an existing --out, --preview or --stats-json file (the source's file is
    /// never replaced).
    #[arg(long)]
    pub force: bool,
    /// Also render the first --preview-seconds of input beside output: .gif or .png.
    #[arg(long, value_name = "FILE.gif|FILE.png")]
    pub preview: Option<PathBuf>,
    /// How much of the stream the preview shows, seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = 10.0)]
    pub preview_seconds: f64,
    /// Write the end-of-run summary as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    pub stats_json: Option<PathBuf>,
    /// Streaming analysis window, seconds [style.window_s].
    #[arg(long, value_name = "SECONDS")]
    pub window: Option<f64>,
    /// Algorithmic delay d, frames: the output shows the motion of d frames ago [style.latency_frames].
    #[arg(long, value_name = "FRAMES")]
    pub latency: Option<usize>,
    /// Transfer mode: v2 (joint rotations, pairs chosen live), positions, thesis or ratio [style.mode].
    #[arg(long, value_name = "MODE")]
    pub mode: Option<String>,
    /// Analysis window: predictive, mirror, hann or rectangular [style.analysis_window].
    #[arg(long, value_name = "NAME")]
    pub analysis_window: Option<String>,
    /// Cross-fade time of emotion and intensity changes, seconds [style.crossfade_s].
    #[arg(long, value_name = "SECONDS")]
    pub crossfade: Option<f64>,
    /// Smooth the output with the One Euro filter [filter.enabled].
    #[arg(long)]
    pub filter: bool,
    /// Send the tracker's glitches as they come: no glitch filter (on by default, it
    /// holds a bone that turns faster than a human can or stretches, e.g. Kinect's
    /// flipping hands and thumbs) [stream.glitch_filter].
    #[arg(long)]
    pub no_glitch_filter: bool,
    /// Mirror the performer: left and right swapped and the scene flipped, as a webcam
    /// preview looks, for every schema (live: key m, /moodcast/mirror i, the page).
    #[arg(long)]
    pub mirror: bool,
    /// Keep each calibration in FILE (JSON, written atomically) and start with the one
    /// kept there, if any: its floor, standing hip height and recentre apply to every body
    /// from its first frame.
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
    /// OSC control port on 127.0.0.1 (/moodcast/emotion, /moodcast/intensity, /moodcast/bypass);
    /// default 9100; 0 = off. Given with --emotion neutral, starts the stage unstyled,
    /// ready to switch [control.port].
    #[arg(long, value_name = "PORT")]
    pub control_port: Option<u16>,
    /// Serve the live page on [HOST:]PORT (alone: [monitor] bind and port, default
    /// 127.0.0.1:8090); HOST an IP address, 127.0.0.1 = this machine only [monitor.enabled].
    #[arg(long, value_name = "[HOST:]PORT", num_args = 0..=1, default_missing_value = "")]
    pub monitor: Option<String>,
    /// No status line on stderr.
    #[arg(long)]
    pub no_status: bool,
    #[command(flatten)]
    pub read: super::input::ReadArgs,
}

/// Applies the flags over the configuration.
pub fn effective_config(args: &StreamArgs, config: &Config) -> anyhow::Result<Config> {
    let mut c = config.clone();
    if let Some(s) = &args.source {
        c.stream.source = s.clone();
    }
    if let Some(v) = args.speed {
        c.stream.speed = v;
    }
    if args.looped {
        c.stream.looped = true;
    }
    if let Some(v) = args.trim_start {
        c.stream.trim_start_s = v;
    }
    if let Some(v) = args.trim_end {
        c.stream.trim_end_s = v;
    }
    if let Some(e) = &args.emotion {
        c.style.emotion = style_name(e);
    }
    if let Some(a) = args.intensity {
        c.style.intensity = a;
    }
    if !args.osc.is_empty() {
        c.sink = args.osc.clone();
    }
    if args.no_status {
        c.stream.status_interval_s = 0.0;
    }
    if let Some(w) = args.window {
        c.style.window_s = w;
    }
    if let Some(d) = args.latency {
        c.style.latency_frames = d;
    }
    if let Some(m) = &args.mode {
        c.style.mode = m.clone();
    }
    if let Some(w) = &args.analysis_window {
        c.style.analysis_window = w.clone();
    }
    if let Some(x) = args.crossfade {
        c.style.crossfade_s = x;
    }
    if args.filter {
        c.filter.enabled = true;
    }
    if args.no_glitch_filter {
        c.stream.glitch_filter = false;
    }
    if let Some(p) = args.control_port {
        c.control.port = p;
    }
    match args.monitor.as_deref() {
        None => {}
        Some("") => c.monitor.enabled = true,
        Some(v) => c.monitor.apply_flag(v).map_err(|e| {
            anyhow::anyhow!("{}: found {}, expected {}", e.key, e.found, e.expected)
        })?,
    }
    check_flags(&c)?;
    Ok(c)
}

/// `--emotion` as the style library names it: a style name in any case (`Angry`) is
/// lower-cased; a model file (a path or `.json`) is kept as given.
pub(crate) fn style_name(emotion: &str) -> String {
    let is_file = emotion.contains(['/', '\\']) || emotion.to_ascii_lowercase().ends_with(".json");
    if is_file {
        emotion.to_string()
    } else {
        emotion.to_ascii_lowercase()
    }
}

/// Validates a configuration the command-line flags were applied over.
pub(crate) fn check_flags(config: &Config) -> anyhow::Result<()> {
    config.validate().map_err(|e| {
        anyhow::anyhow!(
            "{}: found {}, expected {} (from a flag or the config)",
            e.key,
            e.found,
            e.expected
        )
    })
}

/// A stop flag that Ctrl-C sets; a second Ctrl-C while shutting down exits at once
/// (everything written is on disk: writers flush every frame).
pub(crate) fn stop_on_ctrl_c() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let _ = ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::Relaxed) {
            std::process::exit(130);
        }
    });
    stop
}

/// How often the status line is printed (`None`: never, `stream.status_interval_s` = 0).
pub(crate) fn status_interval(config: &Config) -> Option<Duration> {
    (config.stream.status_interval_s > 0.0)
        .then(|| Duration::from_secs_f64(config.stream.status_interval_s))
}

/// The process stage for the configured style, and the style library live control
/// commands go through (`None` for pass-through).
pub struct BuiltStage {
    pub stage: Box<dyn Stage>,
    pub library: Option<crate::style::stream::library::StyleLibrary>,
}

/// The process stage for the configured style: pass-through for `neutral` unless
/// `live_control` (no delay, the input exactly, no live style control), else the
/// streaming spectral stage (`style::stream`) for bodies of `skeleton` at `rate_hz`,
/// counting into `telemetry`. With `live_control` a neutral start builds the streaming
/// stage unstyled, so that an emotion can be switched on later.
pub fn build_style_stage(
    config: &Config,
    skeleton: &Arc<crate::skeleton::Skeleton>,
    rate_hz: f64,
    telemetry: &Arc<Telemetry>,
    live_control: bool,
) -> anyhow::Result<BuiltStage> {
    use crate::style::stream::{StreamOptions, StreamStage};
    if config.style.emotion == crate::style::stream::library::NEUTRAL && !live_control {
        return Ok(BuiltStage {
            stage: Box::new(PassThrough),
            library: None,
        });
    }
    let options = StreamOptions::from_config(&config.style, &config.filter)?;
    let stage = StreamStage::new(skeleton.clone(), rate_hz, &options)
        .with_context(|| {
            format!(
                "the streaming style stage (--emotion {})",
                config.style.emotion
            )
        })?
        .with_telemetry(telemetry.clone());
    let library = stage.library();
    Ok(BuiltStage {
        stage: Box::new(stage),
        library: Some(library),
    })
}

/// Live style control for a stream: the OSC control port and the keyboard, feeding one
/// bounded queue. Dropping it stops the port and restores the terminal.
pub struct LiveControls {
    pub receiver: Option<crossbeam_channel::Receiver<crate::pipeline::ControlCommand>>,
    /// What the OSC port and keyboard send through, for the monitor page to share.
    pub page: Option<crate::monitor::PageControls>,
    _port: Option<crate::control::ControlPort>,
    _keyboard: Option<crate::control::Keyboard>,
}

/// Starts the control port (`[control]`) and, when stdin is a terminal, the keyboard,
/// for a stage built with a style `library`. A port that cannot be bound is a warning:
/// the stream runs without it.
pub fn start_controls(
    config: &Config,
    library: Option<crate::style::stream::library::StyleLibrary>,
    telemetry: &Arc<Telemetry>,
    performer: &Arc<crate::post::calibration::PerformerControls>,
) -> LiveControls {
    use crate::control::{CommandSink, ControlPort, ControlState, Keyboard, channel, key_styles};
    let Some(library) = library else {
        return pass_through_controls(config, telemetry, performer);
    };
    let (tx, rx) = channel();
    let sink = CommandSink::new(
        tx,
        Arc::new(ControlState::new(config.style.intensity)),
        telemetry.clone(),
        Some(library.clone()),
    )
    .with_performer(performer.clone());
    let page = crate::monitor::PageControls {
        sink: sink.clone(),
        policy: config.control.style_policy(),
        library,
    };
    let port = if config.control.port == 0 {
        None
    } else {
        match ControlPort::start(&config.control, sink.clone(), config.control.style_policy()) {
            Ok(p) => {
                tracing::info!(
                    "control: OSC on {} (/moodcast/emotion s, /moodcast/intensity f, /moodcast/bypass i)",
                    p.local_addr()
                );
                Some(p)
            }
            Err(e) => {
                tracing::warn!("{e}; streaming without it");
                None
            }
        }
    };
    let keyboard = Keyboard::start(key_styles(&config.style.emotion), sink);
    LiveControls {
        receiver: Some(rx),
        page: Some(page),
        _port: port,
        _keyboard: keyboard,
    }
}

/// The control port of a plain pass-through (neutral without --control-port): it listens
/// as configured, so that a command is not silently lost; the pass-through stage warns
/// that it cannot switch and says how to start instead.
fn pass_through_controls(
    config: &Config,
    telemetry: &Arc<Telemetry>,
    performer: &Arc<crate::post::calibration::PerformerControls>,
) -> LiveControls {
    use crate::control::{CommandSink, ControlPort, ControlState, channel};
    let mut controls = LiveControls {
        receiver: None,
        page: None,
        _port: None,
        _keyboard: None,
    };
    if config.control.port == 0 {
        return controls;
    }
    let (tx, rx) = channel();
    let state = Arc::new(ControlState::new(config.style.intensity));
    let sink =
        CommandSink::new(tx, state, telemetry.clone(), None).with_performer(performer.clone());
    if let Ok(p) = ControlPort::start(&config.control, sink, config.control.style_policy()) {
        controls.receiver = Some(rx);
        controls._port = Some(p);
    }
    controls
}

/// Starts the live page when `[monitor]` is enabled (`--monitor`): it steers the stage
/// through the same commands as the control port. A port that cannot be bound is an
/// error (the page was asked for): the message says which port and what to do.
pub fn start_monitor(
    config: &Config,
    source: &dyn crate::capture::Source,
    stage: &dyn Stage,
    telemetry: &Arc<Telemetry>,
    controls: &LiveControls,
    performer: &Arc<crate::post::calibration::PerformerControls>,
) -> anyhow::Result<Option<crate::monitor::Monitor>> {
    use crate::monitor::{Monitor, MonitorSetup, page_styles};
    if !config.monitor.enabled {
        return Ok(None);
    }
    let rate = source.nominal_rate_hz();
    let setup = MonitorSetup {
        skeleton: source.skeleton(),
        telemetry: telemetry.clone(),
        source: source.describe(),
        delay_ms: if rate > 0.0 {
            stage.latency_frames() as f64 * 1e3 / rate
        } else {
            0.0
        },
        styles: page_styles(),
        controls: controls.page.clone(),
        performer: Some(performer.clone()),
    };
    let monitor = Monitor::start(&config.monitor, setup)?;
    crate::term::print_line(&format!(
        "monitor: {} (open it in a browser)",
        monitor.url()
    ));
    Ok(Some(monitor))
}

/// The longest `--preview-seconds`.
pub const MAX_PREVIEW_SECONDS: f64 = 60.0;
/// The most frames a preview keeps (60 s at 60 Hz), whatever the source's rate.
const MAX_PREVIEW_FRAMES: usize = 3600;

/// Keeps copies of the frames of the first `limit_us` of a stream (at most
/// [`MAX_PREVIEW_FRAMES`]), for `--preview`. Only used when a preview is asked for; it
/// stops copying (and allocating) once full.
#[derive(Default)]
struct PreviewBuffer {
    limit_us: i64,
    first_us: Option<i64>,
    frames: Vec<crate::skeleton::Frame>,
}

impl PreviewBuffer {
    fn keep(&mut self, frame: &crate::skeleton::Frame) {
        let first = *self.first_us.get_or_insert(frame.time_us);
        if frame.time_us - first <= self.limit_us && self.frames.len() < MAX_PREVIEW_FRAMES {
            self.frames.push(frame.clone());
        }
    }
}

type SharedPreview = Arc<std::sync::Mutex<PreviewBuffer>>;

fn preview_buffer(seconds: f64) -> SharedPreview {
    Arc::new(std::sync::Mutex::new(PreviewBuffer {
        limit_us: (seconds * 1e6) as i64,
        ..PreviewBuffer::default()
    }))
}

/// A hook that copies frames into `preview`, then runs `next` (if any).
fn keeping(preview: SharedPreview, mut next: Option<FrameHook>) -> FrameHook {
    Box::new(move |f| {
        if let Ok(mut p) = preview.lock() {
            p.keep(f);
        }
        match next.as_mut() {
            Some(w) => w(f),
            None => Ok(()),
        }
    })
}

/// How a live output file fared: set when writing it failed (the stream went on).
#[derive(Clone, Default)]
pub struct OutputStatus {
    failure: Arc<std::sync::Mutex<Option<String>>>,
    written: Arc<std::sync::atomic::AtomicU64>,
}

impl OutputStatus {
    /// Frames written to the file (all of them are in it, whatever happened after).
    pub fn written(&self) -> u64 {
        self.written.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// The failure, if writing stopped.
    pub fn failure(&self) -> Option<String> {
        self.failure.lock().ok().and_then(|f| f.clone())
    }

    /// `Err` with the failure, if writing stopped.
    pub fn check(&self) -> anyhow::Result<()> {
        match self.failure() {
            Some(f) => Err(anyhow::anyhow!("{f}")),
            None => Ok(()),
        }
    }
}

/// A writer for `--out`: a recording or a wide CSV, flushed every frame, never replacing a
/// file unless `overwrite`. With `as_sent`, joints whose position is not finite are
/// written as the sinks sent them (at the origin, not tracked). A write error (a full
/// disk) does not end the stream: it is logged as an error, writing stops, the file
/// keeps every frame written before, and the returned status holds the failure for the
/// summary.
pub fn output_writer(
    path: &Path,
    skeleton: &Arc<crate::skeleton::Skeleton>,
    rate_hz: f64,
    source: &str,
    overwrite: bool,
    as_sent: bool,
) -> anyhow::Result<(FrameHook, OutputStatus)> {
    use crate::formats::{FileKind, FrameWriter, RecordingHeader};
    if FileKind::of(path)? == FileKind::Bvh {
        anyhow::bail!(
            "--out {}: a live stream is written as .mcr or .csv; convert it afterwards with `moodcast convert {} out.bvh`",
            path.display(),
            path.with_extension("mcr").display()
        );
    }
    let header = RecordingHeader::new(skeleton.clone(), rate_hz, source);
    let mut writer = Some(FrameWriter::create(path, &header, overwrite)?);
    let status = OutputStatus::default();
    let failure = status.failure.clone();
    let count = status.written.clone();
    let mut scratch = crate::skeleton::Frame::default();
    let mut written = 0u64;
    let hook: FrameHook = Box::new(move |f| {
        let Some(w) = writer.as_mut() else {
            return Ok(());
        };
        let result = if as_sent && f.has_non_finite() {
            scratch.copy_from(f);
            scratch.mark_non_finite_missing();
            w.write_frame(&scratch)
        } else {
            w.write_frame(f)
        };
        match result {
            Ok(()) => {
                written += 1;
                count.store(written, std::sync::atomic::Ordering::Relaxed);
            }
            Err(e) => {
                let message = format!(
                    "writing stopped after {written} frames: {e} (the stream went on; the file keeps every frame written before)"
                );
                tracing::error!("{message}");
                if let Ok(mut slot) = failure.lock() {
                    *slot = Some(message);
                }
                writer = None;
            }
        }
        Ok(())
    });
    Ok((hook, status))
}

/// `--out`, `--preview` (and `--preview-seconds`) and `--stats-json`, checked before
/// anything starts: new files unless `--force`, and never the source's own file.
fn check_outputs(args: &StreamArgs, source: &str) -> anyhow::Result<()> {
    let source = crate::settings::resolve_data_path(source);
    let inputs: Vec<&Path> = source
        .is_file()
        .then_some(source.as_path())
        .into_iter()
        .collect();
    if let Some(p) = &args.preview {
        crate::render::ImageKind::of(p)?;
        if !(args.preview_seconds.is_finite()
            && args.preview_seconds > 0.0
            && args.preview_seconds <= MAX_PREVIEW_SECONDS)
        {
            anyhow::bail!(
                "--preview-seconds {}: expected seconds > 0 and at most {MAX_PREVIEW_SECONDS}",
                crate::settings::number_text(args.preview_seconds)
            );
        }
    }
    for (flag, path) in [
        ("--out", &args.out),
        ("--preview", &args.preview),
        ("--stats-json", &args.stats_json),
    ] {
        if let Some(p) = path {
            super::check_out(flag, p, &inputs, args.force)?;
        }
    }
    Ok(())
}

/// The configuration's OSC targets, a VMC face fading to neutral over the style's
/// cross-fade time when its body goes.
/// The performer's controls: `--mirror`, and the calibration kept in `--calibration FILE`.
fn performer_controls(
    args: &StreamArgs,
    config: &Config,
) -> anyhow::Result<Arc<crate::post::calibration::PerformerControls>> {
    let kept = match &args.calibration {
        Some(p) => crate::post::calibration_file::load(p)?,
        None => None,
    };
    if let (Some(k), Some(p)) = (&kept, &args.calibration) {
        tracing::info!(
            "calibration from {}: floor at {:.3} m, hips {:.3} m above it",
            p.display(),
            k.floor_y,
            k.hip_height_m
        );
    }
    let smoothing = config.sink.iter().map(|s| s.smoothing).fold(0.0, f64::max);
    Ok(Arc::new(
        crate::post::calibration::PerformerControls::new(args.mirror)
            .with_start(kept)
            .with_smoothing(smoothing),
    ))
}

/// The targets, following the performer's calibrations and recentres.
fn build_sinks(
    config: &Config,
    performer: &Arc<crate::post::calibration::PerformerControls>,
) -> Result<Vec<Box<dyn sink::Sink>>, sink::SinkError> {
    let mut configs = config.sink.clone();
    for s in &mut configs {
        s.vmc.face_fade_s = config.style.crossfade_s;
    }
    let mut sinks = sink::build_all(&configs)?;
    for s in &mut sinks {
        s.attach_performer(performer);
    }
    Ok(sinks)
}

pub fn run(args: StreamArgs, config: &Config) -> anyhow::Result<()> {
    let config = effective_config(&args, config)?;
    check_outputs(&args, &config.stream.source)?;
    let read = args.read.options()?;
    let replay = ReplayOptions {
        speed: config.stream.speed,
        looped: config.stream.looped,
        trim_start_s: config.stream.trim_start_s,
        trim_end_s: config.stream.trim_end_s,
    };
    let mut source = open_source(&config.stream.source, replay, &read, &config.capture)
        .with_context(|| format!("opening the source `{}`", config.stream.source))?;
    let skeleton = source.skeleton();
    let telemetry = Arc::new(Telemetry::new());
    let performer = performer_controls(&args, &config)?;
    source.report_hands_to(performer.source_hands.clone());
    let BuiltStage { stage, library } = build_style_stage(
        &config,
        &skeleton,
        source.nominal_rate_hz(),
        &telemetry,
        args.control_port.is_some_and(|p| p != 0) || config.monitor.enabled,
    )?;
    let controls = start_controls(&config, library, &telemetry, &performer);
    let mut monitor = start_monitor(
        &config,
        source.as_ref(),
        stage.as_ref(),
        &telemetry,
        &controls,
        &performer,
    )?;
    let sinks = build_sinks(&config, &performer)?;
    let (mut output, out_status) = match &args.out {
        Some(p) => {
            let (hook, status) = output_writer(
                p,
                &skeleton,
                source.nominal_rate_hz(),
                &source.describe(),
                args.force,
                true,
            )?;
            (Some(hook), Some(status))
        }
        None => (None, None),
    };
    let mut raw = None;
    let preview = match &args.preview {
        Some(p) => {
            let (input, sent) = (
                preview_buffer(args.preview_seconds),
                preview_buffer(args.preview_seconds),
            );
            raw = Some(keeping(input.clone(), None));
            output = Some(keeping(sent.clone(), output));
            Some((
                p.clone(),
                input,
                sent,
                source.nominal_rate_hz(),
                source.describe(),
            ))
        }
        None => None,
    };
    let stop = stop_on_ctrl_c();
    let source_counters = source.counters();
    tracing::info!("source: {}", source.describe());
    for s in &sinks {
        tracing::info!("target: {}", s.label());
    }
    let summary = pipeline::run(
        source,
        stage,
        sinks,
        PipelineOptions {
            queue_frames: config.stream.queue_frames,
            status_interval: status_interval(&config),
            output_writer: output,
            raw_writer: raw,
            controls: controls.receiver.clone(),
            tap: monitor.as_mut().and_then(crate::monitor::Monitor::take_tap),
            glitch_filter: config.stream.glitch_filter,
            performer: Some(performer),
            keep_calibration: args.calibration.clone(),
        },
        stop,
        telemetry,
    )?;
    drop(monitor);
    drop(controls);
    eprintln!("{}", summary.report());
    if let Some(c) = &source_counters {
        eprintln!("source {}: {}", summary.source, c.report());
    }
    let out_failure = out_status.as_ref().and_then(OutputStatus::failure);
    if let Some(f) = &out_failure {
        eprintln!("--out: {f}");
    }
    if let Some((path, input, sent, rate_hz, label)) = preview {
        let take = |b: &SharedPreview| {
            b.lock()
                .map(|mut p| std::mem::take(&mut p.frames))
                .unwrap_or_default()
        };
        let clip = |frames, what: &str| crate::skeleton::Clip {
            skeleton: skeleton.clone(),
            frames,
            rate_hz,
            source: format!("{label} ({what})"),
        };
        let (input, sent) = (clip(take(&input), "input"), clip(take(&sent), "sent"));
        if sent.frames.is_empty() {
            tracing::warn!(
                "--preview {}: no frame was sent, nothing to render",
                path.display()
            );
        } else {
            let r = crate::render::write_input_output_preview(&input, &sent, &path, None)?;
            eprintln!(
                "preview: {} ({}x{}, {} frames)",
                r.path, r.width, r.height, r.frames
            );
        }
    }
    if let Some(p) = &args.stats_json {
        let mut value = serde_json::to_value(&summary).context("encoding the summary")?;
        if let (Some(c), Some(map)) = (&source_counters, value.as_object_mut()) {
            let counters: serde_json::Map<String, serde_json::Value> = c
                .snapshot()
                .into_iter()
                .map(|(k, v)| (k.to_string(), v.into()))
                .collect();
            map.insert("source_counters".into(), counters.into());
        }
        if let Some(map) = value.as_object_mut() {
            map.insert("output_error".into(), out_failure.clone().into());
        }
        let json = serde_json::to_string_pretty(&value).context("encoding the summary")?;
        crate::file_out::write_bytes_atomically(p, (json + "\n").as_bytes())
            .with_context(|| format!("--stats-json: writing {}", p.display()))?;
    }
    if let Some(s) = &out_status {
        s.check().context("--out")?;
    }
    Ok(())
}
