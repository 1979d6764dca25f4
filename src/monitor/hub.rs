//! The monitor's shared state: the open pages, the counters, the last status, and the
//! frame thread that encodes each frame pair once and offers it to every page.

use super::MonitorSetup;
use super::message::{self, Hello, PageMalformed};
use crate::pipeline::FramePair;
use crate::stage::ControlCommand;
use crate::telemetry::{TargetCounters, Telemetry};
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender, TrySendError};
use serde::Serialize;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::time::{Duration, Instant};
use tungstenite::{Bytes, Utf8Bytes};

/// How often the status is rebuilt and sent to the pages.
pub(crate) const STATUS_EVERY: Duration = Duration::from_millis(250);
/// Frames queued for one page, at most: a page that cannot keep up gets the next ones.
pub(crate) const PAGE_QUEUE: usize = 2;

/// The monitor's own counters.
#[derive(Debug, Default, Serialize)]
pub struct MonitorCounters {
    /// Pages connected now.
    pub pages: AtomicU64,
    /// Pages that ever connected.
    pub pages_total: AtomicU64,
    /// Frames encoded for the pages (none while no page is open).
    pub frames: AtomicU64,
    /// Frames a page skipped because its queue or socket was full (summed over pages).
    pub frames_skipped: AtomicU64,
    /// Requests refused: a foreign Origin or Host, too many pages.
    pub refused: AtomicU64,
    /// Control messages (POST or WebSocket) dropped as malformed.
    pub malformed: AtomicU64,
    /// Control commands passed on to the stage.
    pub commands: AtomicU64,
    /// Connections closed because their whole request did not arrive in time.
    pub timed_out: AtomicU64,
    /// Connections still sending their request closed to make room for a new one.
    pub evicted: AtomicU64,
    /// Pages closed because they answered no ping for `page::SILENCE_LIMIT` (15 s).
    pub silent: AtomicU64,
}

/// One open page: where its frames and statuses go.
struct PageSlot {
    id: u64,
    frames: Sender<Bytes>,
    status: Sender<Utf8Bytes>,
}

/// What a page's thread receives.
pub(crate) struct PageQueues {
    pub id: u64,
    pub frames: Receiver<Bytes>,
    pub status: Receiver<Utf8Bytes>,
}

/// Shared by the HTTP thread, the frame thread and every page's thread.
pub(crate) struct Hub {
    pub setup: MonitorSetup,
    pub counters: MonitorCounters,
    /// The server's port, for the Host and Origin checks.
    pub port: u16,
    pub max_pages: usize,
    /// The `hello` message, built once.
    pub hello: Utf8Bytes,
    pages: Mutex<Vec<PageSlot>>,
    next_page: AtomicU64,
    /// The last status message (`/status.json`).
    status: Mutex<Utf8Bytes>,
    last_warning: Mutex<Option<Instant>>,
}

impl Hub {
    pub fn new(setup: MonitorSetup, port: u16, max_pages: usize) -> Hub {
        let (skeleton, colors) = message::skeleton_view(&setup.skeleton);
        let hello = serde_json::to_string(&Hello {
            kind: "hello",
            version: env!("CARGO_PKG_VERSION"),
            source: &setup.source,
            delay_ms: setup.delay_ms,
            skeleton,
            colors,
            styles: &setup.styles,
            controls: setup.controls.is_some(),
        })
        .unwrap_or_default();
        Hub {
            setup,
            counters: MonitorCounters::default(),
            port,
            max_pages,
            hello: hello.into(),
            pages: Mutex::new(Vec::new()),
            next_page: AtomicU64::new(1),
            status: Mutex::new("{}".into()),
            last_warning: Mutex::new(None),
        }
    }

    /// Registers a page; `None` when `max_pages` are open already.
    pub fn open_page(&self) -> Option<PageQueues> {
        let mut pages = self.pages.lock().ok()?;
        if pages.len() >= self.max_pages {
            return None;
        }
        let id = self.next_page.fetch_add(1, Relaxed);
        let (ftx, frx) = crossbeam_channel::bounded(PAGE_QUEUE);
        let (stx, srx) = crossbeam_channel::bounded(1);
        pages.push(PageSlot {
            id,
            frames: ftx,
            status: stx,
        });
        self.counters.pages.store(pages.len() as u64, Relaxed);
        self.counters.pages_total.fetch_add(1, Relaxed);
        Some(PageQueues {
            id,
            frames: frx,
            status: srx,
        })
    }

    /// Forgets a page.
    pub fn close_page(&self, id: u64) {
        if let Ok(mut pages) = self.pages.lock() {
            pages.retain(|p| p.id != id);
            self.counters.pages.store(pages.len() as u64, Relaxed);
        }
    }

    /// The last status, as JSON.
    pub fn status(&self) -> Utf8Bytes {
        self.status
            .lock()
            .map(|s| s.clone())
            .unwrap_or_else(|_| "{}".into())
    }

    /// The frame thread: until `stop`, encodes each filled pair from `filled` once (when
    /// a page is open), puts the pair back on `free`, and offers the message to every page (never waiting:
    /// a page whose queue is full skips it); every [`STATUS_EVERY`], the status too.
    pub fn run_frames(
        &self,
        filled: &Receiver<FramePair>,
        free: &Sender<FramePair>,
        stop: &AtomicBool,
    ) {
        let joints = self.setup.skeleton.len();
        let mut buf = Vec::new();
        let mut rate = RateWindow::default();
        let mut last_status: Option<Instant> = None;
        while !stop.load(Relaxed) {
            match filled.recv_timeout(Duration::from_millis(50)) {
                // Nobody watching: the pair goes straight back.
                Ok(pair) if self.counters.pages.load(Relaxed) == 0 => {
                    let _ = free.try_send(pair);
                }
                Ok(pair) => {
                    buf.clear();
                    message::encode_frame(&pair, joints, &mut buf);
                    let _ = free.try_send(pair);
                    self.counters.frames.fetch_add(1, Relaxed);
                    // One copy for every page (a `Bytes` clone shares it).
                    let frame = Bytes::copy_from_slice(&buf);
                    self.offer(|p| match p.frames.try_send(frame.clone()) {
                        Err(TrySendError::Full(_)) => Some(true),
                        _ => None,
                    });
                }
                Err(RecvTimeoutError::Timeout) => {}
                // The stream has ended: the page keeps showing the last status.
                Err(RecvTimeoutError::Disconnected) => {
                    std::thread::sleep(Duration::from_millis(50))
                }
            }
            if last_status.is_none_or(|t| t.elapsed() >= STATUS_EVERY) {
                last_status = Some(Instant::now());
                let text: Utf8Bytes = self.build_status(&mut rate).into();
                if let Ok(mut s) = self.status.lock() {
                    *s = text.clone();
                }
                // A page with a status still queued gets the next one instead.
                self.offer(|p| {
                    let _ = p.status.try_send(text.clone());
                    None
                });
            }
        }
    }

    /// Runs `send` for every page (under the registry's lock: no I/O there); counts the
    /// pages whose queue was full (`send` gives `Some(true)`).
    fn offer(&self, send: impl Fn(&PageSlot) -> Option<bool>) {
        let Ok(pages) = self.pages.lock() else {
            return;
        };
        for p in pages.iter() {
            if send(p) == Some(true) {
                self.counters.frames_skipped.fetch_add(1, Relaxed);
            }
        }
    }

    /// The status message, as JSON.
    fn build_status(&self, rate: &mut RateWindow) -> String {
        let t: &Telemetry = &self.setup.telemetry;
        let s = t.snapshot();
        let fps = rate.push(s.sent);
        let pairs = t.pairs();
        let controls = self.setup.controls.as_ref();
        let status = Status {
            kind: "status",
            fps,
            frames: s.sent,
            bodies: s.bodies_now,
            unstyled: s.bodies_unstyled_now,
            unstyled_reason: if s.bodies_unstyled_now > 0 {
                crate::telemetry::UNSTYLED_REASON
            } else {
                ""
            },
            drops_capture: s.dropped_capture,
            drops_process: s.dropped_process,
            latency_p50_ms: s.latency.p50_us as f64 / 1e3,
            latency_p99_ms: s.latency.p99_us as f64 / 1e3,
            delay_ms: self.setup.delay_ms,
            style: t.style(),
            intensity: controls.map(|c| c.sink.state().intensity()),
            bypass: controls.map(|c| c.sink.state().bypassed()),
            pairs: (!pairs.is_empty()).then_some(pairs),
            performer: self.setup.performer.as_ref().map(|p| p.status()),
            mirror: self.setup.performer.as_ref().map(|p| p.mirrored()),
            smoothing: self.setup.performer.as_ref().map(|p| p.smoothing_knob()),
            smoothing_ms: self
                .setup
                .performer
                .as_ref()
                .and_then(|p| p.smoothing.lag_ms()),
            smoothing_text: self.setup.performer.as_ref().map(|p| p.smoothing_status()),
            targets: t.targets(),
            control: ControlCounts {
                applied: s.control_applied,
                malformed: s.control_malformed,
                rejected: s.control_rejected,
                dropped: s.control_dropped,
            },
            monitor: MonitorStatus {
                pages: self.counters.pages.load(Relaxed),
                frames: self.counters.frames.load(Relaxed),
                skipped: self.counters.frames_skipped.load(Relaxed),
                not_copied: s.monitor_dropped,
                refused: self.counters.refused.load(Relaxed),
                malformed: self.counters.malformed.load(Relaxed),
                timed_out: self.counters.timed_out.load(Relaxed),
                evicted: self.counters.evicted.load(Relaxed),
                silent: self.counters.silent.load(Relaxed),
            },
        };
        serde_json::to_string(&status).unwrap_or_default()
    }

    /// Applies one control message from the page as the OSC control port applies its
    /// messages: parsed and validated ([`message::parse_control`]), the style name
    /// through the same policy, then the same command sink. The command passed on, or
    /// why it was dropped (counted).
    pub fn control(&self, bytes: &[u8]) -> Result<String, String> {
        if let Some(parsed) = message::parse_performer(bytes) {
            return self.perform(parsed);
        }
        let Some(c) = &self.setup.controls else {
            return Err("this stream has no live controls (pass-through stage)".into());
        };
        let command = match message::parse_control(bytes) {
            Ok(command) => command,
            Err(e) => return Err(self.malformed(&e)),
        };
        let command = match command {
            ControlCommand::Emotion(name) => {
                let ready = |n: &str| c.library.get(n).is_some();
                match c.policy.resolve(&name, ready) {
                    Ok(key) => ControlCommand::Emotion(key),
                    Err(problem) => {
                        self.setup.telemetry.control_rejected.fetch_add(1, Relaxed);
                        return Err(problem.to_string());
                    }
                }
            }
            other => other,
        };
        if c.sink.send(command.clone(), "monitor page") {
            self.counters.commands.fetch_add(1, Relaxed);
            Ok(command.to_string())
        } else {
            Err(format!(
                "{command} was dropped: the style could not be loaded or the stage's queue is full"
            ))
        }
    }

    /// Carries out a performer's command from the page (through the control port's sink
    /// when the stream has one, so that it is counted and logged alike).
    fn perform(
        &self,
        parsed: Result<crate::post::calibration::PerformerCommand, PageMalformed>,
    ) -> Result<String, String> {
        let command = parsed.map_err(|e| self.malformed(&e))?;
        let Some(performer) = &self.setup.performer else {
            return Err(format!(
                "{command}: this stream has no performer's controls"
            ));
        };
        match &self.setup.controls {
            Some(c) if c.sink.performer().is_some() => {
                c.sink.perform(command, "monitor page");
            }
            _ => {
                performer.apply(command);
                self.setup.telemetry.control_applied.fetch_add(1, Relaxed);
                tracing::info!("control: {command} (monitor page)");
            }
        }
        self.counters.commands.fetch_add(1, Relaxed);
        Ok(command.to_string())
    }

    /// Counts a malformed control message (here and in the control counters), warns at
    /// most every 5 s; the message for the page.
    fn malformed(&self, e: &PageMalformed) -> String {
        self.counters.malformed.fetch_add(1, Relaxed);
        self.setup.telemetry.control_malformed.fetch_add(1, Relaxed);
        self.warn(format_args!("monitor: dropped a control message: {e}"));
        e.to_string()
    }

    /// Warns at most every 5 s.
    pub fn warn(&self, message: std::fmt::Arguments<'_>) {
        let due = self.last_warning.lock().is_ok_and(|mut last| {
            let due = last.is_none_or(|t| t.elapsed() >= Duration::from_secs(5));
            if due {
                *last = Some(Instant::now());
            }
            due
        });
        if due {
            tracing::warn!("{message}");
        }
    }
}

/// Frames per second over the last second or so, from the `sent` counter sampled at
/// each status.
#[derive(Default)]
struct RateWindow {
    samples: std::collections::VecDeque<(Instant, u64)>,
}

impl RateWindow {
    fn push(&mut self, sent: u64) -> f64 {
        let now = Instant::now();
        self.samples.push_back((now, sent));
        while self.samples.len() > 2
            && now.duration_since(self.samples[1].0) >= Duration::from_secs(1)
        {
            self.samples.pop_front();
        }
        let (t0, n0) = self.samples[0];
        let dt = now.duration_since(t0).as_secs_f64();
        if dt > 0.0 {
            (sent - n0) as f64 / dt
        } else {
            0.0
        }
    }
}

/// The status message.
#[derive(Serialize)]
struct Status {
    #[serde(rename = "type")]
    kind: &'static str,
    /// Frames sent per second, over the last second.
    fps: f64,
    frames: u64,
    bodies: u64,
    /// Bodies passing through unstyled now, and why ("" when none).
    unstyled: u64,
    unstyled_reason: &'static str,
    drops_capture: u64,
    drops_process: u64,
    /// Capture -> send latency beyond the stage's delay, ms.
    latency_p50_ms: f64,
    latency_p99_ms: f64,
    /// The stage's algorithmic delay d, ms.
    delay_ms: f64,
    style: String,
    /// The intensity and bypass last commanded (`None` without controls).
    intensity: Option<f64>,
    bypass: Option<bool>,
    /// The pairs the stage chose, when it reports them (`Telemetry::pairs`).
    pairs: Option<String>,
    /// The performer's calibration ("calibrating 0.6 s", "calibrated: hips 0.80 m") and
    /// mirror (`None`: no performer's controls).
    performer: Option<String>,
    mirror: Option<bool>,
    /// The smoothing knob in effect (0..1), the latency it adds as measured on the motion,
    /// ms, and in words (`None`: no performer's controls).
    smoothing: Option<f64>,
    smoothing_ms: Option<f64>,
    smoothing_text: Option<String>,
    targets: Vec<TargetCounters>,
    control: ControlCounts,
    monitor: MonitorStatus,
}

#[derive(Serialize)]
struct ControlCounts {
    applied: u64,
    malformed: u64,
    rejected: u64,
    dropped: u64,
}

#[derive(Serialize)]
struct MonitorStatus {
    pages: u64,
    frames: u64,
    /// Frames pages skipped (queue or socket full), summed over pages.
    skipped: u64,
    /// Frames the pipeline did not copy for the monitor (every buffer busy).
    not_copied: u64,
    refused: u64,
    malformed: u64,
    /// Connections closed for not sending their whole request in time.
    timed_out: u64,
    /// Waiting connections closed to make room for new ones.
    evicted: u64,
    /// Pages closed for answering no ping for 15 s.
    silent: u64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Skeleton;
    use std::sync::Arc;

    fn hub() -> Hub {
        let setup = MonitorSetup {
            skeleton: Skeleton::kinect_v2_arc(),
            telemetry: Arc::new(Telemetry::new()),
            source: "test".into(),
            delay_ms: 133.0,
            styles: super::super::page_styles(),
            controls: None,
            performer: None,
        };
        Hub::new(setup, 8090, 2)
    }

    #[test]
    fn the_status_shows_pairs_only_when_the_stage_reports_them() {
        let hub = hub();
        let mut rate = RateWindow::default();
        let s: serde_json::Value = serde_json::from_str(&hub.build_status(&mut rate)).unwrap();
        assert!(s["pairs"].is_null(), "{s}");
        assert_eq!(s["delay_ms"], 133.0);
        *hub.setup.telemetry.pairs.lock().unwrap() = "walk, walk-left".into();
        let s: serde_json::Value = serde_json::from_str(&hub.build_status(&mut rate)).unwrap();
        assert_eq!(s["pairs"], "walk, walk-left", "{s}");
    }

    #[test]
    fn pages_are_bounded_and_controls_need_a_controllable_stage() {
        let hub = hub();
        let a = hub.open_page().unwrap();
        let _b = hub.open_page().unwrap();
        assert!(hub.open_page().is_none(), "max_pages is 2");
        hub.close_page(a.id);
        assert!(hub.open_page().is_some());
        let e = hub.control(br#"{"emotion":"sad"}"#).unwrap_err();
        assert!(e.contains("no live controls"), "{e}");
    }
}
