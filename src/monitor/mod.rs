//! The live page: `moodcast stream --monitor [HOST:]PORT` serves one web page, from files
//! embedded in the binary (no CDN: stages are often offline), that shows the input and
//! output skeletons side by side (front and side views, the body-part colours of
//! `render`), the status (fps, bodies, drops, latency, the style, the chosen pairs,
//! per-target counters) and controls (a button per shipped style and neutral, the
//! intensity, bypass) that act exactly like the OSC control port.
//!
//! Threads and queues (every queue bounded, nothing waits on a page):
//!
//! ```text
//! process thread ──[Tap: FramePair pool, try_send]──▶ moodcast-monitor (encodes once)
//!                                                       └─[bounded(2) per page, try_send]─▶ one thread per page ─▶ WebSocket
//! moodcast-monitor-http: poll(2) on the listener and every connection not answered yet
//!                       (non-blocking; a whole-request deadline); answers files, status
//!                       and POST /control itself; one thread per page (WebSocket)
//! ```
//!
//! - The pipeline copies each frame before and after the stage into a preallocated
//!   [`FramePair`] ([`crate::pipeline::Tap`]): no allocation on its side; when the monitor
//!   holds every pair, the frame is not copied and `Telemetry::monitor_dropped` counts it.
//! - Each page gets the newest frames its socket can take: a page whose queue is full
//!   skips frames (counted per page and in the status), a stalled page never delays the
//!   others or the stream (non-blocking writes, a bounded write buffer).
//! - Security: bound to 127.0.0.1 unless configured. Every request's `Host` must be an
//!   IP address or `localhost` with the server's port (so that a DNS-rebinding page
//!   cannot reach it under its own name); a WebSocket upgrade and a `POST /control` must
//!   carry an `Origin` equal to the page's own (`http://` + that host), else `403`.
//!   Control messages that do not parse or validate are counted and dropped, as on the
//!   OSC port ([`message::parse_control`]).
//!
//! Routes: `GET /` (the page), `/app.js`, `/style.css`, `/status.json` (the last status),
//! `GET /ws` (WebSocket: a JSON `hello`, then binary frames and JSON `status` messages;
//! text messages from the page are control messages too), `POST /control` (one control
//! message as JSON: `{"emotion":"sad"}`, `{"intensity":0.5}`, `{"bypass":true}`).

pub(crate) mod assets;
pub(crate) mod conns;
pub(crate) mod http;
mod hub;
pub mod message;
mod page;

use crate::control::{CommandSink, StylePolicy};
use crate::pipeline::{FramePair, Tap};
use crate::settings::KeyError;
use crate::skeleton::Skeleton;
use crate::style::stream::library::StyleLibrary;
use crate::telemetry::Telemetry;
use serde::{Deserialize, Serialize};
use std::net::{SocketAddr, TcpListener};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::thread::JoinHandle;

pub use hub::MonitorCounters;

/// Frame pairs the pipeline and the monitor thread share (the pool's size).
pub const FRAME_PAIRS: usize = 4;

/// `[monitor]`: the live page. Off unless `enabled` or `--monitor` is given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MonitorConfig {
    /// Serve the page while `moodcast stream` runs.
    pub enabled: bool,
    /// Address to bind (127.0.0.1: only this machine can open the page).
    pub bind: String,
    /// TCP port of the page (0: any free port, printed at start).
    pub port: u16,
    /// Pages open at once, at most (each has its own thread); more are refused (503).
    pub max_pages: usize,
}

impl Default for MonitorConfig {
    fn default() -> MonitorConfig {
        MonitorConfig {
            enabled: false,
            bind: "127.0.0.1".into(),
            port: 8090,
            max_pages: 32,
        }
    }
}

impl MonitorConfig {
    pub(crate) fn validate(&self) -> Result<(), KeyError> {
        KeyError::check_ip("monitor.bind", &self.bind)?;
        if !(1..=256).contains(&self.max_pages) {
            return Err(KeyError::new(
                "monitor.max_pages",
                self.max_pages,
                "1..=256 pages",
            ));
        }
        Ok(())
    }

    /// Applies a `--monitor [HOST:]PORT` value: `8091`, `0.0.0.0:8091`, `[::1]:8091`
    /// (HOST an IP address); turns the monitor on.
    pub fn apply_flag(&mut self, value: &str) -> Result<(), KeyError> {
        let bad = || {
            KeyError::new(
                "--monitor",
                format!("{value:?}"),
                "[HOST:]PORT with HOST an IP address, e.g. 8090 or 127.0.0.1:8090",
            )
        };
        let value = value.trim();
        if let Ok(port) = value.parse::<u16>() {
            self.port = port;
        } else {
            let addr: SocketAddr = value.parse().map_err(|_| bad())?;
            self.bind = addr.ip().to_string();
            self.port = addr.port();
        }
        self.enabled = true;
        Ok(())
    }
}

/// Why the monitor could not start.
#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    #[error("monitor.bind: {bind:?} is not an IP address; expected e.g. 127.0.0.1")]
    Address { bind: String },
    #[error(
        "monitor {addr}: cannot listen: {error} (another moodcast or web server on that port? pick another with --monitor PORT or [monitor] port, 0 = any free port)"
    )]
    Bind { addr: String, error: std::io::Error },
    #[error("monitor {addr}: {error}")]
    Socket { addr: String, error: std::io::Error },
}

/// What the page shows and steers besides the frames.
pub struct MonitorSetup {
    /// The skeleton of every frame (bones and body parts for the drawing).
    pub skeleton: Arc<Skeleton>,
    /// The stream's counters (status).
    pub telemetry: Arc<Telemetry>,
    /// The source's description.
    pub source: String,
    /// The stage's algorithmic delay d, ms.
    pub delay_ms: f64,
    /// The style buttons: `neutral` and every shipped style.
    pub styles: Vec<String>,
    /// Where control commands go (`None`: the stage cannot be steered; no controls).
    pub controls: Option<PageControls>,
    /// The performer's calibrate, recentre and mirror (`None`: not on this stream).
    pub performer: Option<Arc<crate::post::calibration::PerformerControls>>,
}

/// The control port's machinery, shared with the page so that a click does exactly what
/// an OSC message does: the same command sink (queue, state, counters), the same style
/// policy, the same library of prepared styles.
#[derive(Clone)]
pub struct PageControls {
    pub sink: CommandSink,
    pub policy: StylePolicy,
    pub library: StyleLibrary,
}

/// The running monitor: the HTTP thread and the frame thread. Dropping it stops both
/// (open pages see the socket close).
pub struct Monitor {
    addr: SocketAddr,
    hub: Arc<hub::Hub>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    tap: Option<Tap>,
}

impl Monitor {
    /// Binds `config.bind:config.port` and starts serving.
    pub fn start(config: &MonitorConfig, setup: MonitorSetup) -> Result<Monitor, MonitorError> {
        let ip: std::net::IpAddr = config.bind.parse().map_err(|_| MonitorError::Address {
            bind: config.bind.clone(),
        })?;
        let want = SocketAddr::new(ip, config.port);
        let listener = TcpListener::bind(want).map_err(|error| MonitorError::Bind {
            addr: want.to_string(),
            error,
        })?;
        let socket_error = |error| MonitorError::Socket {
            addr: want.to_string(),
            error,
        };
        let addr = listener.local_addr().map_err(socket_error)?;
        listener.set_nonblocking(true).map_err(socket_error)?;
        let (free_tx, free_rx) = crossbeam_channel::bounded::<FramePair>(FRAME_PAIRS);
        let (filled_tx, filled_rx) = crossbeam_channel::bounded::<FramePair>(FRAME_PAIRS);
        for _ in 0..FRAME_PAIRS {
            let _ = free_tx.try_send(FramePair::default());
        }
        let tap = Tap {
            free: free_rx,
            filled: filled_tx,
            recycle: free_tx.clone(),
        };
        let stop = Arc::new(AtomicBool::new(false));
        let hub = Arc::new(hub::Hub::new(setup, addr.port(), config.max_pages));
        let spawn = |name: &str, f: Box<dyn FnOnce() + Send>| {
            std::thread::Builder::new()
                .name(name.into())
                .spawn(f)
                .map_err(socket_error)
        };
        let frames = {
            let (hub, stop) = (hub.clone(), stop.clone());
            spawn(
                "moodcast-monitor",
                Box::new(move || hub.run_frames(&filled_rx, &free_tx, &stop)),
            )?
        };
        let server = {
            let (hub, stop) = (hub.clone(), stop.clone());
            spawn(
                "moodcast-monitor-http",
                Box::new(move || conns::serve(listener, hub, stop)),
            )?
        };
        Ok(Monitor {
            addr,
            hub,
            stop,
            threads: vec![frames, server],
            tap: Some(tap),
        })
    }

    /// The address it listens on (the real port when `port` was 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The page's address, for people.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// The pipeline's end of the frame queue (once; `None` after).
    pub fn take_tap(&mut self) -> Option<Tap> {
        self.tap.take()
    }

    /// The monitor's own counters (pages, frames, refusals, malformed messages).
    pub fn counters(&self) -> &MonitorCounters {
        &self.hub.counters
    }
}

impl Drop for Monitor {
    fn drop(&mut self) {
        self.stop.store(true, Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// The style buttons of the page: `neutral`, then every shipped style by name.
pub fn page_styles() -> Vec<String> {
    let mut v = vec![crate::style::stream::library::NEUTRAL.to_string()];
    v.extend(
        crate::style::model::StyleModel::builtin_names()
            .into_iter()
            .map(String::from),
    );
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flag_takes_a_port_or_an_address() {
        let mut c = MonitorConfig::default();
        c.apply_flag("8091").unwrap();
        assert_eq!(
            (c.bind.as_str(), c.port, c.enabled),
            ("127.0.0.1", 8091, true)
        );
        c.apply_flag("0.0.0.0:9999").unwrap();
        assert_eq!((c.bind.as_str(), c.port), ("0.0.0.0", 9999));
        c.apply_flag("[::1]:80").unwrap();
        assert_eq!((c.bind.as_str(), c.port), ("::1", 80));
        let e = c.apply_flag("localhost:80").unwrap_err();
        assert_eq!(e.key, "--monitor");
        assert!(e.expected.contains("[HOST:]PORT"), "{e:?}");
        assert!(c.apply_flag("70000").is_err());
    }

    #[test]
    fn validation_names_the_key() {
        let c = MonitorConfig {
            bind: "example.com".into(),
            ..Default::default()
        };
        assert_eq!(c.validate().unwrap_err().key, "monitor.bind");
        let c = MonitorConfig {
            max_pages: 0,
            ..Default::default()
        };
        assert_eq!(c.validate().unwrap_err().key, "monitor.max_pages");
        assert!(MonitorConfig::default().validate().is_ok());
    }

    #[test]
    fn a_port_in_use_says_which_and_what_to_do() {
        let busy = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = busy.local_addr().unwrap().port();
        let config = MonitorConfig {
            port,
            enabled: true,
            ..Default::default()
        };
        let setup = MonitorSetup {
            skeleton: Skeleton::kinect_v2_arc(),
            telemetry: Arc::new(Telemetry::new()),
            source: "test".into(),
            delay_ms: 0.0,
            styles: page_styles(),
            controls: None,
            performer: None,
        };
        let e = Monitor::start(&config, setup).err().unwrap().to_string();
        assert!(e.contains(&format!("127.0.0.1:{port}")), "{e}");
        assert!(e.contains("--monitor PORT"), "{e}");
    }
}
