//! The live pipeline's threads and channels (DESIGN.md, "Data flow"):
//!
//! ```text
//! capture thread ─▶ [bounded] ─▶ process thread ─▶ [bounded] ─▶ sink thread ─▶ UDP
//!   Source            frames       Stage            frames        every Sink
//!   (+ raw recorder)                (+ control)                   (+ output writer)
//!        ▲──────────────────── recycled frames [bounded] ◀──────────────┘
//! ```
//!
//! - Every queue is bounded. For live sources (Kinect, OSC in, paced replay) a full queue
//!   drops its OLDEST frame, counted in telemetry: the capture thread never waits for the
//!   rest. A file replayed as fast as possible (speed 0) gets backpressure instead, so
//!   every frame is processed and sent.
//! - Frames are recycled from the sink thread back to the capture thread, so in steady
//!   state no frame, body or joint buffer is allocated per frame.
//! - The pipeline ends at the end of input, on a source error, or when `stop` is set
//!   (Ctrl-C); queued frames are still processed and sent before the threads exit.

use crate::capture::{CaptureError, Source};
use crate::formats::FormatError;
use crate::settings::KeyError;
use crate::sink::{Sink, SinkStats};
use crate::skeleton::glitch::GlitchFilter;
use crate::skeleton::{CaptureStamp, Frame, Skeleton};
pub use crate::stage::{ControlCommand, PassThrough, Stage};
use crate::telemetry::{Telemetry, TelemetrySnapshot, human_us};
use crossbeam_channel::{Receiver, SendTimeoutError, Sender, TrySendError, bounded};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::time::{Duration, Instant};

/// `[stream]`: what the pipeline runs (the source) and how: pacing, trimming, queues,
/// the status line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StreamConfig {
    /// `FILE` (.bvh, .csv, .mcr), `kinect`, or `osc:PORT`.
    pub source: String,
    /// Replay speed factor: 1 = real time, 2 = twice as fast, 0 = as fast as possible.
    pub speed: f64,
    /// Replay the file again from the start when it ends.
    #[serde(rename = "loop")]
    pub looped: bool,
    /// Skip this much from the start of the file, seconds.
    pub trim_start_s: f64,
    /// Stop this far into the file, seconds (0 = to the end).
    pub trim_end_s: f64,
    /// Capacity of each bounded channel between threads, frames. When full, the oldest
    /// frame is dropped and counted.
    pub queue_frames: usize,
    /// Seconds between status-line updates on stderr (0 = no status line).
    pub status_interval_s: f64,
    /// Hold a bone that turns faster than a human can or stretches (the tracker's
    /// glitches) before the style and the sinks see it (`skeleton::glitch`).
    pub glitch_filter: bool,
}

impl Default for StreamConfig {
    fn default() -> StreamConfig {
        StreamConfig {
            source: DEFAULT_SOURCE.to_string(),
            speed: 1.0,
            looped: false,
            trim_start_s: 0.0,
            trim_end_s: 0.0,
            queue_frames: 8,
            status_interval_s: 1.0,
            glitch_filter: true,
        }
    }
}

/// The bundled recording `moodcast stream` replays when no source is given.
pub const DEFAULT_SOURCE: &str = "fixtures/kinect-v2/Ges01_wavehand.csv";

impl StreamConfig {
    pub(crate) fn validate(&self) -> Result<(), KeyError> {
        use crate::capture::replay::{MAX_SPEED, MIN_SPEED};
        if !(self.speed == 0.0 || (MIN_SPEED..=MAX_SPEED).contains(&self.speed)) {
            return Err(KeyError::new(
                "stream.speed",
                crate::formats::number_text(self.speed),
                format!("0 (as fast as possible) or {MIN_SPEED}..={MAX_SPEED} (1 = real time)"),
            ));
        }
        if !(self.trim_start_s.is_finite() && self.trim_start_s >= 0.0) {
            return Err(KeyError::new(
                "stream.trim_start_s",
                self.trim_start_s,
                "seconds >= 0",
            ));
        }
        if !(self.trim_end_s.is_finite() && self.trim_end_s >= 0.0) {
            return Err(KeyError::new(
                "stream.trim_end_s",
                self.trim_end_s,
                "seconds >= 0 (0 = to the end)",
            ));
        }
        if self.trim_end_s > 0.0 && self.trim_end_s <= self.trim_start_s {
            return Err(KeyError::new(
                "stream.trim_end_s",
                self.trim_end_s,
                format!("0 or more than stream.trim_start_s ({})", self.trim_start_s),
            ));
        }
        if self.queue_frames == 0 || self.queue_frames > 4096 {
            return Err(KeyError::new(
                "stream.queue_frames",
                self.queue_frames,
                "1..=4096 frames",
            ));
        }
        if !(self.status_interval_s.is_finite() && self.status_interval_s >= 0.0) {
            return Err(KeyError::new(
                "stream.status_interval_s",
                self.status_interval_s,
                "seconds >= 0",
            ));
        }
        if self.source.trim().is_empty() {
            return Err(KeyError::new(
                "stream.source",
                "\"\"",
                "a file path, `kinect` or `osc:PORT`",
            ));
        }
        Ok(())
    }
}

/// Writes frames somewhere (a recording, a CSV) as they pass. Errors end the pipeline:
/// a recording that silently stopped would lose data.
pub type FrameHook = Box<dyn FnMut(&Frame) -> Result<(), FormatError> + Send>;

/// Everything the pipeline needs besides the source, stage and sinks.
#[derive(Default)]
pub struct PipelineOptions {
    /// Capacity of each queue between threads, frames (at least 1).
    pub queue_frames: usize,
    /// Print a status line on stderr this often (`None`: never).
    pub status_interval: Option<Duration>,
    /// Writes the raw frames as captured (capture thread), e.g. `record`.
    pub raw_writer: Option<FrameHook>,
    /// Writes the frames exactly as sent (sink thread), e.g. `stream --out`.
    pub output_writer: Option<FrameHook>,
    /// Live control commands for the stage.
    pub controls: Option<Receiver<ControlCommand>>,
    /// Copies of each frame before and after the stage, for an observer (the monitor).
    pub tap: Option<Tap>,
    /// Take the tracker's impossible jumps out before the stage ([`GlitchFiltered`]).
    pub glitch_filter: bool,
}

/// A stage with the live glitch filter (`skeleton::glitch`) in front of it, counting
/// what it moves back into `Telemetry::joints_glitch_filtered`. The monitor's input copy
/// and `record`'s raw recording are made before it: they show what the tracker gave.
pub struct GlitchFiltered {
    filter: GlitchFilter,
    inner: Box<dyn Stage>,
    telemetry: Arc<Telemetry>,
}

impl GlitchFiltered {
    /// `inner` behind a glitch filter for bodies of `skeleton`.
    pub fn new(
        inner: Box<dyn Stage>,
        skeleton: &Skeleton,
        telemetry: Arc<Telemetry>,
    ) -> GlitchFiltered {
        GlitchFiltered {
            filter: GlitchFilter::new(skeleton),
            inner,
            telemetry,
        }
    }
}

impl Stage for GlitchFiltered {
    fn process(&mut self, frame: &mut Frame) {
        let moved = self.filter.apply(frame);
        if moved > 0 {
            self.telemetry
                .joints_glitch_filtered
                .fetch_add(moved, Relaxed);
        }
        self.inner.process(frame);
    }

    fn describe(&self) -> String {
        self.inner.describe()
    }

    fn latency_frames(&self) -> usize {
        self.inner.latency_frames()
    }

    fn control(&mut self, command: &ControlCommand) {
        self.inner.control(command);
    }
}

/// One frame before and after the stage, copied for an observer on another thread (the
/// monitor page). The observer preallocates them and puts them back after use, so that
/// copying into one allocates nothing once its buffers have the stream's size.
#[derive(Debug, Default, Clone)]
pub struct FramePair {
    /// The frame as the stage got it (as captured).
    pub input: Frame,
    /// The same frame as the stage made it (as sent; the stage's delay d included).
    pub output: Frame,
}

/// Where the process thread hands [`FramePair`]s to an observer: it takes an empty pair
/// from `free` without waiting, fills it, and `try_send`s it on `filled`. When no pair is
/// free or `filled` is full, the frame is not copied, counted in
/// `Telemetry::monitor_dropped`: a slow observer gets fewer frames, never slows the stream.
pub struct Tap {
    /// Empty pairs to fill (the observer returns each one after use).
    pub free: Receiver<FramePair>,
    /// Filled pairs, to the observer (bounded).
    pub filled: Sender<FramePair>,
    /// Where a pair that found `filled` full goes back (the sender of `free`).
    pub recycle: Sender<FramePair>,
}

impl Tap {
    /// A free pair with `input` copied in, or `None` (counted in `dropped`) when the
    /// observer holds every pair.
    pub fn begin(&self, input: &Frame, dropped: &AtomicU64) -> Option<FramePair> {
        match self.free.try_recv() {
            Ok(mut pair) => {
                pair.input.copy_from(input);
                Some(pair)
            }
            Err(_) => {
                dropped.fetch_add(1, Relaxed);
                None
            }
        }
    }

    /// Copies `output` into `pair` and hands it to the observer; when its queue is full
    /// (or it has gone), the pair goes back to the pool, counted in `dropped`.
    pub fn finish(&self, mut pair: FramePair, output: &Frame, dropped: &AtomicU64) {
        pair.output.copy_from(output);
        if let Err(e) = self.filled.try_send(pair) {
            dropped.fetch_add(1, Relaxed);
            let _ = self.recycle.try_send(e.into_inner());
        }
    }
}

/// Why a pipeline ended badly. The message holds the cause's own (not also chained as a
/// source: `{:#}` would print it twice).
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("capture failed: {0}")]
    Capture(CaptureError),
    #[error("writing frames failed: {0}")]
    Write(FormatError),
    #[error("the {0} thread panicked")]
    Panicked(&'static str),
}

impl From<CaptureError> for PipelineError {
    fn from(e: CaptureError) -> Self {
        PipelineError::Capture(e)
    }
}

impl From<FormatError> for PipelineError {
    fn from(e: FormatError) -> Self {
        PipelineError::Write(e)
    }
}

/// What a finished pipeline did.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The source's description.
    pub source: String,
    /// The stage's description at the end of the run (the style in effect after any live
    /// change).
    pub stage: String,
    /// Algorithmic delay of the stage, frames.
    pub algorithmic_latency_frames: usize,
    /// The source's nominal rate, Hz.
    pub nominal_rate_hz: f64,
    /// Wall-clock run time, seconds.
    pub elapsed_s: f64,
    /// Every counter.
    pub telemetry: TelemetrySnapshot,
    /// Per target: label and counters.
    pub sinks: Vec<SinkSummary>,
    /// True when the run ended because `stop` was set (Ctrl-C).
    pub interrupted: bool,
    /// Engine v2: the actions each body's pairs came from at the end ("1: like
    /// walk-left"; empty when the stage chose none).
    pub pairs: String,
}

/// One target's line of the summary.
#[derive(Debug, Clone, Serialize)]
pub struct SinkSummary {
    pub label: String,
    #[serde(flatten)]
    pub stats: SinkStats,
}

impl Summary {
    /// The human-readable end-of-run report.
    pub fn report(&self) -> String {
        let t = &self.telemetry;
        let mut s = format!(
            "{} frames captured, {} processed{}, {} sent ({} body-frames, up to {} bodies) in {:.2} s ({:.1} frames/s)\n\
             dropped: {} at capture -> process, {} at process -> send\n\
             stage: {}{}\n\
             capture -> send latency: p50 {}, p99 {}, max {}, beyond the algorithmic delay of {} frames = {:.0} ms at {:.1} Hz",
            t.captured,
            t.processed,
            if t.flushed > 0 {
                format!(
                    " ({} empty after the source ended, to let the delayed motion out)",
                    t.flushed
                )
            } else {
                String::new()
            },
            t.sent,
            t.body_frames,
            t.bodies_max,
            self.elapsed_s,
            if self.elapsed_s > 0.0 {
                t.sent as f64 / self.elapsed_s
            } else {
                0.0
            },
            t.dropped_capture,
            t.dropped_process,
            self.stage,
            if self.pairs.is_empty() {
                String::new()
            } else {
                format!("; pairs {}", self.pairs)
            },
            human_us(t.latency.p50_us),
            human_us(t.latency.p99_us),
            human_us(t.latency.max_us),
            self.algorithmic_latency_frames,
            if self.nominal_rate_hz > 0.0 {
                self.algorithmic_latency_frames as f64 * 1e3 / self.nominal_rate_hz
            } else {
                0.0
            },
            self.nominal_rate_hz,
        );
        if t.bodies_started + t.bodies_released + t.bodies_rejected + t.joints_held > 0 {
            s.push_str(&format!(
                "\nstyle stage: {} bodies started, {} released, {} body-frames rejected; {} joint samples held (unreliable), {} frames with unreliable joints",
                t.bodies_started,
                t.bodies_released,
                t.bodies_rejected,
                t.joints_held,
                t.frames_with_bad_joints,
            ));
            if t.joints_derived > 0 {
                s.push_str(&format!(
                    "; {} joint samples made from tracked ones (the source lacks them: a pelvis from the hips, wrists from the hands, ...)",
                    t.joints_derived
                ));
            }
            if t.style_turns_limited > 0 {
                s.push_str(&format!(
                    "; {} bone-frames where the style's turn was slowed to {:.0}°/s (it would have snapped)",
                    t.style_turns_limited,
                    crate::style::live::turn_limit::MAX_STYLE_TURN_RAD_S.to_degrees()
                ));
            }
        }
        if t.joints_glitch_filtered > 0 {
            s.push_str(&format!(
                "\nglitch filter: {} joint samples moved back (a bone that turned faster than {:.0}°/s or stretched; --no-glitch-filter sends them as tracked)",
                t.joints_glitch_filtered,
                crate::skeleton::glitch::MAX_BONE_TURN_RAD_S.to_degrees()
            ));
        }
        if t.v2_pair_changes + t.bodies_restarted + t.v2_passthrough_body_frames > 0 {
            s.push_str(&format!(
                "\nengine v2: {} changes of a body's pairs (cross-faded), {} bodies restarted (bone lengths jumped), {} body-frames passed through (hips not tracked)",
                t.v2_pair_changes, t.bodies_restarted, t.v2_passthrough_body_frames,
            ));
        }
        if t.control_applied + t.control_malformed + t.control_rejected + t.control_dropped > 0 {
            s.push_str(&format!(
                "\ncontrol: {} commands applied, {} malformed datagrams dropped, {} rejected, {} dropped (queue full)",
                t.control_applied, t.control_malformed, t.control_rejected, t.control_dropped,
            ));
        }
        for sk in &self.sinks {
            s.push_str(&format!(
                "\n-> {}: {} frames, {} datagrams, {} bytes, {} send errors{}",
                sk.label,
                sk.stats.frames,
                sk.stats.datagrams,
                sk.stats.bytes,
                sk.stats.send_errors,
                if sk.stats.rate_limited > 0 {
                    format!(", {} skipped by its rate limit", sk.stats.rate_limited)
                } else {
                    String::new()
                }
            ));
        }
        s
    }
}

/// Pushes a frame into a bounded queue: blocking (backpressure) or dropping the oldest
/// queued frame (counted in `dropped`, recycled into `pool`). False when the receiving
/// side has gone or, while blocked, when `stop` is set (the consumer may have ended: this
/// side holds a receiver clone for dropping, so the channel never disconnects by itself).
fn push(
    frame: Frame,
    tx: &Sender<Frame>,
    oldest: &Receiver<Frame>,
    drop_oldest: bool,
    dropped: &std::sync::atomic::AtomicU64,
    pool: &Sender<Frame>,
    stop: &AtomicBool,
) -> bool {
    if !drop_oldest {
        let mut frame = frame;
        loop {
            match tx.send_timeout(frame, Duration::from_millis(20)) {
                Ok(()) => return true,
                Err(SendTimeoutError::Disconnected(_)) => return false,
                Err(SendTimeoutError::Timeout(f)) => {
                    if stop.load(Relaxed) {
                        return false;
                    }
                    frame = f;
                }
            }
        }
    }
    match tx.try_send(frame) {
        Ok(()) => true,
        Err(TrySendError::Disconnected(_)) => false,
        Err(TrySendError::Full(frame)) => {
            if let Ok(old) = oldest.try_recv() {
                dropped.fetch_add(1, Relaxed);
                let _ = pool.try_send(old);
            }
            match tx.try_send(frame) {
                Ok(()) => true,
                Err(TrySendError::Disconnected(_)) => false,
                Err(TrySendError::Full(frame)) => {
                    // The consumer refilled the slot meanwhile: drop this frame instead.
                    dropped.fetch_add(1, Relaxed);
                    let _ = pool.try_send(frame);
                    true
                }
            }
        }
    }
}

/// Runs source -> stage -> sinks until the end of input or `stop`, then returns what
/// happened. The caller decides what `stop` is wired to (Ctrl-C in the CLI).
pub fn run(
    mut source: Box<dyn Source>,
    mut stage: Box<dyn Stage>,
    mut sinks: Vec<Box<dyn Sink>>,
    mut options: PipelineOptions,
    stop: Arc<AtomicBool>,
    telemetry: Arc<Telemetry>,
) -> Result<Summary, PipelineError> {
    let capacity = options.queue_frames.max(1);
    let skeleton: Arc<Skeleton> = source.skeleton();
    if options.glitch_filter {
        stage = Box::new(GlitchFiltered::new(stage, &skeleton, telemetry.clone()));
    }
    let live = source.is_live();
    let source_label = source.describe();
    let nominal_rate_hz = source.nominal_rate_hz();
    let stage_label = stage.describe();
    let latency_frames = stage.latency_frames();
    if let Ok(mut s) = telemetry.style_label.lock() {
        *s = stage_label;
    }
    let (cap_tx, proc_rx) = bounded::<Frame>(capacity);
    let (proc_tx, sink_rx) = bounded::<Frame>(capacity);
    let (pool_tx, pool_rx) = bounded::<Frame>(2 * capacity + 4);
    let sinks_done = AtomicBool::new(false);
    let started = Instant::now();
    let mut raw_writer = options.raw_writer.take();
    let mut output_writer = options.output_writer.take();
    let controls = options.controls.take();
    let tap = options.tap.take();
    let flush = Flush {
        frames: latency_frames,
        rate_hz: nominal_rate_hz,
    };

    let (capture_result, process_result, sink_result) = std::thread::scope(|scope| {
        let shared = Shared {
            stop: &stop,
            telemetry: &telemetry,
            live,
        };
        let capture = {
            let out = Outlet {
                tx: cap_tx,
                oldest: proc_rx.clone(),
                pool: pool_tx.clone(),
            };
            let raw_writer = &mut raw_writer;
            std::thread::Builder::new()
                .name("moodcast-capture".into())
                .spawn_scoped(scope, move || {
                    capture_loop(source.as_mut(), raw_writer, &pool_rx, &out, shared)
                })
                .expect("spawning the capture thread")
        };
        let process = {
            let out = Outlet {
                tx: proc_tx,
                oldest: sink_rx.clone(),
                pool: pool_tx.clone(),
            };
            let stage = &mut stage;
            std::thread::Builder::new()
                .name("moodcast-process".into())
                .spawn_scoped(scope, move || {
                    process_loop(
                        stage.as_mut(),
                        &proc_rx,
                        controls.as_ref(),
                        tap.as_ref(),
                        &out,
                        flush,
                        shared,
                    )
                })
                .expect("spawning the process thread")
        };
        let sink = {
            let (rx, pool_tx) = (sink_rx, pool_tx);
            let sinks = &mut sinks;
            let output_writer = &mut output_writer;
            let skeleton = &skeleton;
            let done = &sinks_done;
            let caller = std::thread::current();
            std::thread::Builder::new()
                .name("moodcast-sink".into())
                .spawn_scoped(scope, move || -> Result<(), PipelineError> {
                    let t = shared.telemetry;
                    let result = sink_loop(&rx, sinks, skeleton, output_writer, &pool_tx, t);
                    done.store(true, Relaxed);
                    if result.is_err() {
                        shared.stop.store(true, Relaxed);
                    }
                    // The calling thread waits in `park_timeout`: wake it now.
                    caller.unpark();
                    result
                })
                .expect("spawning the sink thread")
        };

        // The calling thread prints the status line until the sinks are done.
        let delay_ms = if nominal_rate_hz > 0.0 {
            latency_frames as f64 * 1e3 / nominal_rate_hz
        } else {
            0.0
        };
        print_status(&sinks_done, options.status_interval, delay_ms, &telemetry);
        (
            capture
                .join()
                .map_err(|_| PipelineError::Panicked("capture")),
            process
                .join()
                .map_err(|_| PipelineError::Panicked("process")),
            sink.join().map_err(|_| PipelineError::Panicked("sink")),
        )
    });
    capture_result??;
    process_result?;
    sink_result??;
    Ok(Summary {
        source: source_label,
        // The style in effect at the end (live control may have changed it).
        stage: stage.describe(),
        algorithmic_latency_frames: latency_frames,
        nominal_rate_hz,
        elapsed_s: started.elapsed().as_secs_f64(),
        telemetry: telemetry.snapshot(),
        sinks: sinks
            .iter()
            .map(|s| SinkSummary {
                label: s.label(),
                stats: s.stats(),
            })
            .collect(),
        interrupted: stop.load(Relaxed),
        pairs: telemetry.pairs(),
    })
}

/// What every pipeline thread reads: the stop flag, the counters, and whether the source
/// is live (a full queue drops its oldest frame) or not (the producer waits).
#[derive(Clone, Copy)]
struct Shared<'a> {
    stop: &'a AtomicBool,
    telemetry: &'a Telemetry,
    live: bool,
}

/// The sending end of one queue, with what [`push`] needs to make room in it: its
/// receiving end (to take the oldest frame from) and the pool dropped frames go back to.
/// Owned by the producing thread: when that thread ends, the queue disconnects.
struct Outlet {
    tx: Sender<Frame>,
    oldest: Receiver<Frame>,
    pool: Sender<Frame>,
}

impl Outlet {
    /// Queues `frame` (see [`push`]), counting drops in `dropped`; false when the
    /// pipeline is ending.
    fn push(&self, frame: Frame, shared: Shared<'_>, dropped: &AtomicU64) -> bool {
        push(
            frame,
            &self.tx,
            &self.oldest,
            shared.live,
            dropped,
            &self.pool,
            shared.stop,
        )
    }
}

/// How many empty frames the process thread runs the stage on once the source has ended
/// by itself (the stage's delay, frames), and their rate (the source's nominal rate, Hz).
#[derive(Clone, Copy)]
struct Flush {
    frames: usize,
    rate_hz: f64,
}

/// The capture thread: reads frames from `source` (recycled from `pool` when possible),
/// stamps and counts them, writes them raw, and queues them, until the source ends, fails
/// or the pipeline stops.
fn capture_loop(
    source: &mut dyn Source,
    raw_writer: &mut Option<FrameHook>,
    pool: &Receiver<Frame>,
    out: &Outlet,
    shared: Shared<'_>,
) -> Result<(), PipelineError> {
    let t = shared.telemetry;
    loop {
        let mut frame = pool.try_recv().unwrap_or_default();
        match source.next_frame_into(shared.stop, &mut frame) {
            Ok(true) => {}
            Ok(false) => return Ok(()),
            Err(e) => return Err(e.into()),
        }
        frame.captured = Some(CaptureStamp::now());
        t.captured.fetch_add(1, Relaxed);
        if let Some(w) = raw_writer.as_mut() {
            w(&frame)?;
        }
        if !out.push(frame, shared, &t.dropped_capture) {
            return Ok(());
        }
    }
}

/// The process thread: applies the pending control commands and the stage to each frame
/// from `rx` (copying it before and after into `tap`, if any), keeps the telemetry's
/// style label current, and queues the frame on; after the
/// source ended (or was stopped), flushes the stage's delay with empty frames.
fn process_loop(
    stage: &mut dyn Stage,
    rx: &Receiver<Frame>,
    controls: Option<&Receiver<ControlCommand>>,
    tap: Option<&Tap>,
    out: &Outlet,
    flush: Flush,
    shared: Shared<'_>,
) {
    let t = shared.telemetry;
    // The label shows the intensity to 2 decimals: it is rewritten (in place, no
    // allocation once long enough) only when that changes.
    let mut last_style: Option<(Option<Arc<str>>, i32)> = None;
    let mut incoming = rx.iter();
    // (time, seq) of the last frame from the source.
    let mut last_in: Option<(i64, u64)> = None;
    let mut flushed = 0usize;
    let mut present = BodiesPresent::new(stage.latency_frames());
    loop {
        let mut frame = match incoming.next() {
            Some(f) => {
                last_in = Some((f.time_us, f.seq));
                f
            }
            None => match flush_frame(last_in, &mut flushed, flush, shared) {
                Some(f) => f,
                None => break,
            },
        };
        if let Some(c) = controls {
            while let Ok(cmd) = c.try_recv() {
                stage.control(&cmd);
            }
        }
        let pair = tap.and_then(|tap| tap.begin(&frame, &t.monitor_dropped));
        present.note(&frame);
        let t0 = Instant::now();
        stage.process(&mut frame);
        t.process_time.record(t0.elapsed());
        present.keep_delayed(&mut frame);
        if let (Some(tap), Some(pair)) = (tap, pair) {
            tap.finish(pair, &frame, &t.monitor_dropped);
        }
        t.processed.fetch_add(1, Relaxed);
        update_style_label(&frame, &mut last_style, stage, t);
        if !out.push(frame, shared, &t.dropped_process) {
            break;
        }
    }
}

/// The ids of the bodies in each of the last d + 1 input frames, so that the output of
/// frame t, which holds the motion of t - d, holds exactly the bodies frame t - d had: a
/// body missing from an input frame is missing from its output too (the stage keeps a
/// body's slot, and would fill the gap), as at d = 0. Preallocated: no allocation in
/// steady state for up to [`BodiesPresent::BODIES`] bodies a frame.
struct BodiesPresent {
    /// Ring of id lists, `d + 1` long; `next` is where the next input frame goes.
    ids: Vec<Vec<u32>>,
    next: usize,
    /// Input frames noted so far (up to d + 1).
    seen: usize,
}

impl BodiesPresent {
    const BODIES: usize = 64;

    fn new(d: usize) -> BodiesPresent {
        BodiesPresent {
            ids: (0..=d).map(|_| Vec::with_capacity(Self::BODIES)).collect(),
            next: 0,
            seen: 0,
        }
    }

    /// Notes the bodies of an input frame (before the stage).
    fn note(&mut self, frame: &Frame) {
        let slot = &mut self.ids[self.next];
        slot.clear();
        slot.extend(frame.bodies.iter().map(|b| b.id));
        self.next = (self.next + 1) % self.ids.len();
        self.seen = (self.seen + 1).min(self.ids.len());
    }

    /// Drops from the stage's output the bodies input frame t - d did not have (none
    /// before d frames have been seen). Nothing to do at d = 0.
    fn keep_delayed(&self, frame: &mut Frame) {
        let d = self.ids.len() - 1;
        if d == 0 {
            return;
        }
        if self.seen <= d {
            frame.bodies.clear();
            return;
        }
        // The oldest list is frame t - d's: the one written d + 1 notes ago.
        let then = &self.ids[self.next];
        frame.bodies.retain(|b| then.contains(&b.id));
    }
}

/// The next empty frame to flush the stage with, or `None` when done. The source has
/// ended, by itself or stopped (Ctrl-C): the stage shows the motion of d frames ago, so it
/// runs on d empty frames, one period apart, for the last d frames of motion to leave too
/// (at most d frames: a stop still ends the run at once).
/// `last_in` is the (time, seq) of the source's last frame; `flushed` counts the flushes.
fn flush_frame(
    last_in: Option<(i64, u64)>,
    flushed: &mut usize,
    flush: Flush,
    shared: Shared<'_>,
) -> Option<Frame> {
    match last_in {
        Some((time_us, seq)) if *flushed < flush.frames && flush.rate_hz > 0.0 => {
            *flushed += 1;
            shared.telemetry.flushed.fetch_add(1, Relaxed);
            Some(Frame {
                time_us: time_us + (*flushed as f64 * 1e6 / flush.rate_hz).round() as i64,
                seq: seq + *flushed as u64,
                captured: Some(CaptureStamp::now()),
                ..Frame::default()
            })
        }
        _ => None,
    }
}

/// Rewrites the telemetry's style label ("angry 0.80", else the stage's description)
/// when the frame's emotion or intensity (to 2 decimals) differs from `last_style`.
fn update_style_label(
    frame: &Frame,
    last_style: &mut Option<(Option<Arc<str>>, i32)>,
    stage: &dyn Stage,
    t: &Telemetry,
) {
    let style = (
        frame.style.emotion.clone(),
        (frame.style.intensity * 100.0).round() as i32,
    );
    if last_style.as_ref() != Some(&style) {
        if let Ok(mut s) = t.style_label.lock() {
            use std::fmt::Write;
            s.clear();
            let _ = match &style.0 {
                Some(e) => write!(s, "{e} {:.2}", style.1 as f32 / 100.0),
                None => s.write_str(&stage.describe()),
            };
        }
        *last_style = Some(style);
    }
}

/// The sink thread's work: sends each frame from `rx` to every sink, records latency and
/// counts, writes it as sent, and recycles it to `pool`; until the queue disconnects or
/// the writer fails.
fn sink_loop(
    rx: &Receiver<Frame>,
    sinks: &mut [Box<dyn Sink>],
    skeleton: &Skeleton,
    output_writer: &mut Option<FrameHook>,
    pool: &Sender<Frame>,
    t: &Telemetry,
) -> Result<(), PipelineError> {
    let mut published: Option<Instant> = None;
    for frame in rx.iter() {
        for s in sinks.iter_mut() {
            s.send(&frame, skeleton);
        }
        if published.is_none_or(|p| p.elapsed() >= TARGETS_EVERY) {
            publish_targets(sinks, t);
            published = Some(Instant::now());
        }
        if let Some(c) = frame.captured {
            t.latency.record(c.instant.elapsed());
        }
        t.note_bodies(frame.bodies.len());
        t.sent.fetch_add(1, Relaxed);
        if let Some(w) = output_writer.as_mut() {
            w(&frame)?;
        }
        let _ = pool.try_send(frame);
    }
    // The stream ended (the source ended, was stopped, or stopped sending): the
    // receivers learn that its bodies are gone.
    for s in sinks.iter_mut() {
        s.finish(skeleton);
    }
    publish_targets(sinks, t);
    Ok(())
}

/// How often the sink thread publishes its per-target counters (`Telemetry::targets`).
const TARGETS_EVERY: Duration = Duration::from_millis(100);

/// Copies every sink's counters into `Telemetry::targets` (labels only when the list is
/// new: no allocation after the first time). Skipped when a reader holds the lock.
fn publish_targets(sinks: &[Box<dyn Sink>], t: &Telemetry) {
    let Ok(mut targets) = t.targets.try_lock() else {
        return;
    };
    if targets.len() != sinks.len() {
        targets.clear();
        targets.extend(sinks.iter().map(|s| crate::telemetry::TargetCounters {
            label: s.label(),
            ..Default::default()
        }));
    }
    for (slot, s) in targets.iter_mut().zip(sinks) {
        let st = s.stats();
        (slot.frames, slot.datagrams, slot.bytes) = (st.frames, st.datagrams, st.bytes);
        (slot.send_errors, slot.rate_limited) = (st.send_errors, st.rate_limited);
        slot.problem = st.problem;
    }
}

/// Prints the status line on stderr every `interval` (`None`: never; in place on a
/// terminal, below the log lines ([`crate::term`]), one line each otherwise) until `done` is set, `delay_ms` being the stage's
/// delay, ms. Woken early by the sink thread when it ends.
fn print_status(done: &AtomicBool, interval: Option<Duration>, delay_ms: f64, t: &Telemetry) {
    let mut last_status = Instant::now();
    let mut last_sent = 0u64;
    while !done.load(Relaxed) {
        // Woken early by the sink thread when it ends (spurious wake-ups only mean one
        // more look at the flag).
        std::thread::park_timeout(Duration::from_millis(20));
        if let Some(every) = interval
            && last_status.elapsed() >= every
        {
            let snap = t.snapshot();
            let rate = (snap.sent - last_sent) as f64 / last_status.elapsed().as_secs_f64();
            last_sent = snap.sent;
            last_status = Instant::now();
            let mut line = status_line(&snap, rate, delay_ms, &t.style());
            let pairs = t.pairs();
            if !pairs.is_empty() {
                line.push_str(&format!("  pairs {pairs}"));
            }
            crate::term::draw_status(&line);
        }
    }
    crate::term::end_status();
}

/// What the status line and the monitor page add to the body count while bodies pass
/// through unstyled (engine v2 styles a body only while its hips, or a pelvis made from
/// them, are tracked).
pub fn unstyled_note(unstyled: u64) -> String {
    if unstyled == 0 {
        String::new()
    } else {
        format!(
            " ({unstyled} unstyled: {})",
            crate::telemetry::UNSTYLED_REASON
        )
    }
}

/// One status line: frames, rate, bodies, drops (capture -> process + process -> send),
/// capture-to-send latency beyond the algorithmic delay, the delay itself
/// (`delay_ms`), and the style.
pub fn status_line(s: &TelemetrySnapshot, rate: f64, delay_ms: f64, style: &str) -> String {
    format!(
        "moodcast: {} frames  {:.1} fps  bodies {}{}  drops {}+{}  latency p50 {} p99 {} max {} + d {:.0} ms  style {}",
        s.sent,
        rate,
        s.bodies_now,
        unstyled_note(s.bodies_unstyled_now),
        s.dropped_capture,
        s.dropped_process,
        human_us(s.latency.p50_us),
        human_us(s.latency.p99_us),
        human_us(s.latency.max_us),
        delay_ms,
        style
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::replay::{ReplayOptions, ReplaySource};
    use crate::skeleton::{Body, Clip, Joint};
    use glam::DVec3;
    use std::sync::Mutex;

    fn clip(n: usize) -> Clip {
        Clip::single_body(
            Skeleton::kinect_v2_arc(),
            30.0,
            1,
            "synthetic",
            (0..n).map(|i| {
                (
                    i as i64 * 33_333,
                    vec![Joint::tracked(DVec3::splat(i as f64)); 25],
                )
            }),
        )
    }

    /// A sink that keeps what it was given (and can be slow).
    struct Collect {
        seen: Arc<Mutex<Vec<(u64, f64)>>>,
        delay: Duration,
    }

    impl Sink for Collect {
        fn label(&self) -> String {
            "collect".into()
        }
        fn send(&mut self, frame: &Frame, _skeleton: &Skeleton) {
            std::thread::sleep(self.delay);
            let x = frame
                .bodies
                .first()
                .map_or(f64::NAN, |b| b.joints[0].position.x);
            self.seen.lock().unwrap().push((frame.seq, x));
        }
        fn stats(&self) -> SinkStats {
            SinkStats {
                frames: self.seen.lock().unwrap().len() as u64,
                ..SinkStats::default()
            }
        }
    }

    /// A stage that shows the bodies of `d` frames ago (a plain delay line).
    struct Delay {
        d: usize,
        line: std::collections::VecDeque<Vec<Body>>,
    }

    impl Stage for Delay {
        fn process(&mut self, frame: &mut Frame) {
            self.line.push_back(std::mem::take(&mut frame.bodies));
            if self.line.len() > self.d {
                frame.bodies = self.line.pop_front().unwrap_or_default();
            }
        }
        fn describe(&self) -> String {
            format!("delay {}", self.d)
        }
        fn latency_frames(&self) -> usize {
            self.d
        }
    }

    #[test]
    fn a_stage_with_a_delay_is_flushed_when_the_source_ends() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let src = ReplaySource::new(
            clip(10),
            ReplayOptions {
                speed: 0.0,
                ..Default::default()
            },
        )
        .unwrap();
        let summary = run(
            Box::new(src),
            Box::new(Delay {
                d: 3,
                line: Default::default(),
            }),
            vec![Box::new(Collect {
                seen: seen.clone(),
                delay: Duration::ZERO,
            })],
            PipelineOptions {
                queue_frames: 4,
                ..Default::default()
            },
            Arc::new(AtomicBool::new(false)),
            Arc::new(Telemetry::new()),
        )
        .unwrap();
        let seen = seen.lock().unwrap().clone();
        // 10 frames in, 3 more out: every body arrives, 3 frames late.
        assert_eq!(seen.len(), 13, "{seen:?}");
        assert!(
            seen.iter()
                .enumerate()
                .all(|(i, &(seq, _))| seq == i as u64)
        );
        assert!(seen[..3].iter().all(|(_, x)| x.is_nan()));
        let xs: Vec<f64> = seen[3..].iter().map(|&(_, x)| x).collect();
        assert_eq!(xs, (0..10).map(f64::from).collect::<Vec<_>>());
        let t = summary.telemetry;
        assert_eq!(
            (t.captured, t.processed, t.sent, t.flushed),
            (10, 13, 13, 3)
        );
        assert!(summary.report().contains("3 empty after the source ended"));
    }

    fn run_clip(n: usize, speed: f64, delay: Duration, queue: usize) -> (Summary, Vec<(u64, f64)>) {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let src = ReplaySource::new(
            clip(n),
            ReplayOptions {
                speed,
                ..Default::default()
            },
        )
        .unwrap();
        let summary = run(
            Box::new(src),
            Box::new(PassThrough),
            vec![Box::new(Collect {
                seen: seen.clone(),
                delay,
            })],
            PipelineOptions {
                queue_frames: queue,
                ..Default::default()
            },
            Arc::new(AtomicBool::new(false)),
            Arc::new(Telemetry::new()),
        )
        .unwrap();
        let v = seen.lock().unwrap().clone();
        (summary, v)
    }

    #[test]
    fn as_fast_as_possible_loses_nothing_and_keeps_order() {
        let (summary, seen) = run_clip(300, 0.0, Duration::ZERO, 2);
        assert_eq!(seen.len(), 300);
        assert!(
            seen.iter()
                .enumerate()
                .all(|(i, &(seq, x))| seq == i as u64 && x == i as f64)
        );
        assert_eq!(summary.telemetry.captured, 300);
        assert_eq!(summary.telemetry.sent, 300);
        assert_eq!(
            summary.telemetry.dropped_capture + summary.telemetry.dropped_process,
            0
        );
        assert_eq!(summary.telemetry.body_frames, 300);
        assert_eq!(summary.sinks[0].stats.frames, 300);
        assert!(!summary.interrupted);
    }

    #[test]
    fn a_slow_sink_makes_a_live_source_drop_oldest_frames_and_count_them() {
        // 60 frames at 30 Hz x 20 = 100 ms of capture; the sink needs 10 ms a frame.
        let (summary, seen) = run_clip(60, 20.0, Duration::from_millis(10), 2);
        let t = summary.telemetry;
        assert_eq!(t.captured, 60);
        assert!(t.dropped_capture + t.dropped_process > 0, "{t:?}");
        assert_eq!(t.sent + t.dropped_capture + t.dropped_process, 60, "{t:?}");
        assert_eq!(seen.len() as u64, t.sent);
        // What arrives is still in order, and the newest frame always gets through.
        assert!(seen.windows(2).all(|w| w[0].0 < w[1].0));
        assert_eq!(seen.last().unwrap().0, 59);
    }

    #[test]
    fn stop_ends_the_run_and_is_reported() {
        let stop = Arc::new(AtomicBool::new(false));
        let src = ReplaySource::new(
            clip(30),
            ReplayOptions {
                speed: 1.0,
                looped: true,
                ..Default::default()
            },
        )
        .unwrap();
        let s2 = stop.clone();
        let stopper = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(150));
            s2.store(true, Relaxed);
        });
        let t = Instant::now();
        let summary = run(
            Box::new(src),
            Box::new(PassThrough),
            vec![],
            PipelineOptions {
                queue_frames: 4,
                ..Default::default()
            },
            stop,
            Arc::new(Telemetry::new()),
        )
        .unwrap();
        stopper.join().unwrap();
        assert!(summary.interrupted);
        assert!(t.elapsed() < Duration::from_secs(2));
        assert!(summary.telemetry.sent >= 3, "{:?}", summary.telemetry);
    }

    #[test]
    fn a_tap_gets_each_frame_before_and_after_the_stage_and_never_holds_it_up() {
        let (free_tx, free_rx) = bounded::<FramePair>(3);
        let (filled_tx, filled_rx) = bounded::<FramePair>(3);
        for _ in 0..3 {
            free_tx.send(FramePair::default()).unwrap();
        }
        let tap = Tap {
            free: free_rx,
            filled: filled_tx,
            recycle: free_tx,
        };
        let src = ReplaySource::new(
            clip(40),
            ReplayOptions {
                speed: 0.0,
                ..Default::default()
            },
        )
        .unwrap();
        // The observer never gives a pair back: three frames reach it, the rest are counted.
        let summary = run(
            Box::new(src),
            Box::new(Delay {
                d: 2,
                line: Default::default(),
            }),
            vec![],
            PipelineOptions {
                queue_frames: 4,
                tap: Some(tap),
                ..Default::default()
            },
            Arc::new(AtomicBool::new(false)),
            Arc::new(Telemetry::new()),
        )
        .unwrap();
        let t = summary.telemetry;
        assert_eq!((t.sent, t.monitor_dropped), (42, 39), "{t:?}");
        let pairs: Vec<FramePair> = filled_rx.try_iter().collect();
        assert_eq!(pairs.len(), 3);
        // Frame 2: the input's own body in, the body of frame 0 out (the stage's delay).
        let x = |f: &Frame| f.bodies.first().map(|b| b.joints[0].position.x);
        assert_eq!(
            (x(&pairs[2].input), x(&pairs[2].output)),
            (Some(2.0), Some(0.0))
        );
        assert_eq!(x(&pairs[0].output), None);
    }

    #[test]
    fn writer_errors_end_the_pipeline_with_the_error() {
        let src = ReplaySource::new(
            clip(50),
            ReplayOptions {
                speed: 0.0,
                ..Default::default()
            },
        )
        .unwrap();
        let mut n = 0;
        let writer: FrameHook = Box::new(move |_f| {
            n += 1;
            if n == 10 {
                Err(FormatError::invalid("out.mcr", "disk full"))
            } else {
                Ok(())
            }
        });
        let e = run(
            Box::new(src),
            Box::new(PassThrough),
            vec![],
            PipelineOptions {
                queue_frames: 4,
                output_writer: Some(writer),
                ..Default::default()
            },
            Arc::new(AtomicBool::new(false)),
            Arc::new(Telemetry::new()),
        )
        .unwrap_err();
        assert!(e.to_string().contains("disk full"), "{e}");
        // Said once, also through anyhow's chain (as `main` prints it).
        let chained = format!("{:#}", anyhow::Error::from(e));
        assert_eq!(chained.matches("disk full").count(), 1, "{chained}");
    }

    #[test]
    fn the_status_line_says_while_bodies_pass_through_unstyled_and_why() {
        let mut snap = Telemetry::new().snapshot();
        snap.bodies_now = 2;
        let line = status_line(&snap, 30.0, 0.0, "angry 1.00");
        assert!(line.contains("bodies 2  drops"), "{line}");
        snap.bodies_unstyled_now = 1;
        let line = status_line(&snap, 30.0, 0.0, "angry 1.00");
        assert!(
            line.contains("bodies 2 (1 unstyled: hips not tracked)  drops"),
            "{line}"
        );
    }
}
