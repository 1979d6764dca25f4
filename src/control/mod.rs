//! Live control of the streaming style while `moodcast stream` runs: the OSC control port
//! and the keyboard. Both turn what they receive into [`ControlCommand`]s on one bounded
//! channel, which the pipeline's process thread drains before each frame
//! ([`crate::pipeline::PipelineOptions::controls`]).
//!
//! OSC (UDP, bound to `[control] bind`, 127.0.0.1 by default, so that only this machine
//! can steer the stream):
//! - `/moodcast/emotion s` — a shipped style's name, `neutral`, the style the stream
//!   started with, or the file name of a model in the styles folder
//!   (`control.styles_dir`; `mine.json` is `styles_dir/mine.json`). Nothing else: no paths, so
//!   that whoever can reach the port cannot make moodcast read `/dev/zero`, a FIFO or any
//!   other file ([`StylePolicy`]). Model files are read with a size limit
//!   ([`crate::file_limits::MAX_SMALL_FILE_BYTES`]), non-blocking, on the port's own
//!   thread;
//! - `/moodcast/intensity f` — α, 0..2 (ints and doubles are taken too; a value outside
//!   0..2 is refused and counted, not clamped);
//! - `/moodcast/bypass i` — 1 bypasses the style (cross-faded to the input), 0 applies it
//!   again (bools and floats are taken too).
//!
//! Messages may come alone or in bundles (nested at most [`MAX_BUNDLE_DEPTH`] deep).
//! Anything else — not OSC, another address, wrong argument types, NaN — is dropped and
//! counted in `Telemetry::control_malformed`; a style that cannot be loaded is dropped and
//! counted in `control_rejected`; a command that finds the queue full is dropped and
//! counted in `control_dropped`. None of it can stop or slow the stream: the port has its
//! own thread, and styles are loaded and prepared there, not on the process thread.
//!
//! Keyboard (only when stdin is a terminal; the keys are printed at the start): `0`
//! neutral, `1`–`9` the listed styles, `+`/`-` intensity ±0.1, `b` bypass on/off.
//!
//! The performer's calibrate, recentre and mirror come through the same port and keys:
//! [`performer`].

mod malformed;
pub mod performer;

pub use self::malformed::Malformed;
use crate::capture::osc_in::number;
use crate::post::calibration::{PerformerCommand, PerformerControls};
use crate::settings::{KeyError, echo_text as shorten};
use crate::stage::ControlCommand;
use crate::style::stream::library::{NEUTRAL, StyleLibrary};
use crate::telemetry::Telemetry;
use crossbeam_channel::{Receiver, Sender, TrySendError, bounded};
use rosc::{OscPacket, OscType};
use serde::{Deserialize, Serialize};
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Capacity of the control queue, commands.
pub const CONTROL_QUEUE: usize = 64;

pub use crate::capture::osc_in::{MAX_BUNDLE_DEPTH, nesting_ok};

/// `[control]`: the OSC control port (`/moodcast/emotion s`, `/moodcast/intensity f`,
/// `/moodcast/bypass i`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlConfig {
    /// UDP port to listen on; 0 = no control port.
    pub port: u16,
    /// Address to bind (127.0.0.1: only this machine can steer the stream).
    pub bind: String,
    /// Folder of style models `/moodcast/emotion` may name by file name (`mine.json`);
    /// empty: shipped styles only. Nothing outside it is ever read for the port.
    pub styles_dir: String,
}

impl Default for ControlConfig {
    fn default() -> ControlConfig {
        ControlConfig {
            port: 9100,
            bind: "127.0.0.1".into(),
            styles_dir: String::new(),
        }
    }
}

impl ControlConfig {
    pub(crate) fn validate(&self) -> Result<(), KeyError> {
        KeyError::check_ip("control.bind", &self.bind)?;
        if !self.styles_dir.is_empty() && !std::path::Path::new(&self.styles_dir).is_dir() {
            return Err(KeyError::new(
                "control.styles_dir",
                format!("{:?}", self.styles_dir),
                "an existing folder of style models (or \"\": shipped styles only)",
            ));
        }
        Ok(())
    }

    /// What the port may switch to: see [`StylePolicy`].
    pub fn style_policy(&self) -> StylePolicy {
        StylePolicy {
            dir: (!self.styles_dir.is_empty()).then(|| self.styles_dir.clone().into()),
        }
    }
}

/// The keyboard's intensity step.
pub const INTENSITY_STEP: f64 = 0.1;

/// Why the control port could not start.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    #[error("control.bind: {bind:?} is not an IP address; expected e.g. 127.0.0.1")]
    Address { bind: String },
    #[error(
        "control port {addr}: cannot listen: {error} (another moodcast running? set control.port or --control-port, 0 = off)"
    )]
    Bind { addr: String, error: std::io::Error },
    #[error("control port {addr}: {error}")]
    Socket { addr: String, error: std::io::Error },
}

/// Which styles the OSC control port may switch to: shipped names, `neutral`, the styles
/// prepared before the port started (the one configured), and model files by file name
/// in `dir` (`[control] styles_dir`) only.
#[derive(Debug, Clone, Default)]
pub struct StylePolicy {
    /// The styles folder, if one is configured.
    pub dir: Option<std::path::PathBuf>,
}

impl StylePolicy {
    /// The key to prepare for `name` (itself, or the model's path in the styles folder),
    /// or why the port refuses it. `ready` tells whether the library has a style prepared
    /// under a name.
    pub fn resolve(&self, name: &str, ready: impl Fn(&str) -> bool) -> Result<String, Malformed> {
        let refuse = |why: String| Malformed::Style(format!("{:?}", shorten(name)), why);
        if ready(name) {
            return Ok(name.to_string());
        }
        // Shipped names in any case, as `--emotion` takes them.
        let lower = name.to_ascii_lowercase();
        if lower == NEUTRAL
            || crate::style::model::StyleModel::builtin_names().contains(&lower.as_str())
        {
            return Ok(lower);
        }
        let Some(dir) = &self.dir else {
            return Err(refuse(
                "not a shipped style; model files are taken from the styles folder only, and control.styles_dir is not set".into(),
            ));
        };
        let plain = !name.is_empty()
            && !name.starts_with('.')
            && !name.contains(['/', '\\', '\0'])
            && name.ends_with(".json");
        if !plain {
            return Err(refuse(format!(
                "not a shipped style nor the file name of a model (NAME.json, no folders) in the styles folder {}",
                dir.display()
            )));
        }
        let path = dir.join(name);
        match std::fs::symlink_metadata(&path) {
            Ok(m) if m.file_type().is_file() => Ok(path.display().to_string()),
            Ok(_) => Err(refuse(format!("{} is not a regular file", path.display()))),
            Err(e) => Err(refuse(format!("{}: {e}", path.display()))),
        }
    }
}

/// The intensity and bypass last commanded, shared by the OSC port and the keyboard so
/// that `+`/`-` step from what is in effect.
#[derive(Debug)]
pub struct ControlState {
    intensity_bits: AtomicU64,
    bypass: AtomicBool,
}

impl ControlState {
    /// The state at the start of the stream.
    pub fn new(intensity: f64) -> ControlState {
        ControlState {
            intensity_bits: AtomicU64::new(intensity.to_bits()),
            bypass: AtomicBool::new(false),
        }
    }

    /// The intensity last commanded.
    pub fn intensity(&self) -> f64 {
        f64::from_bits(self.intensity_bits.load(Relaxed))
    }

    /// Whether the style is bypassed.
    pub fn bypassed(&self) -> bool {
        self.bypass.load(Relaxed)
    }

    /// Notes a command that is about to be sent.
    pub fn note(&self, command: &ControlCommand) {
        match command {
            ControlCommand::Intensity(a) => self
                .intensity_bits
                .store(a.clamp(0.0, 2.0).to_bits(), Relaxed),
            ControlCommand::Bypass(b) => self.bypass.store(*b, Relaxed),
            ControlCommand::Emotion(_) => {}
        }
    }
}

/// The command of one OSC message.
pub fn command_of(message: &rosc::OscMessage) -> Result<ControlCommand, Malformed> {
    let wrong = |expected: &'static str| Malformed::Arguments {
        addr: message.addr.clone(),
        found: shorten(&format!("{:?}", message.args)),
        expected,
    };
    match message.addr.as_str() {
        "/moodcast/emotion" => match message.args.as_slice() {
            [OscType::String(s)] if !s.trim().is_empty() => {
                Ok(ControlCommand::Emotion(s.trim().to_string()))
            }
            _ => Err(wrong("one string (a style name or model file)")),
        },
        "/moodcast/intensity" => {
            let [arg] = message.args.as_slice() else {
                return Err(wrong("one number (0..2)"));
            };
            let v = number(arg).ok_or_else(|| wrong("one number (0..2)"))?;
            if v.is_finite() && (0.0..=2.0).contains(&v) {
                Ok(ControlCommand::Intensity(v))
            } else {
                Err(Malformed::Intensity(crate::formats::number_text(v)))
            }
        }
        "/moodcast/bypass" => performer::switch_of(&message.args)
            .map(ControlCommand::Bypass)
            .ok_or_else(|| wrong("one of 0, 1, true, false (1 = bypass, 0 = apply)")),
        other => Err(Malformed::Address(shorten(other))),
    }
}

/// Decodes one datagram into commands (appended to `out`, in order; the performer's to
/// `performer`) and the problems of the messages that were dropped (appended to
/// `problems`). A datagram that is not OSC at all gives one problem and no command.
pub fn parse_datagram(
    bytes: &[u8],
    out: &mut Vec<ControlCommand>,
    performer: &mut Vec<PerformerCommand>,
    problems: &mut Vec<Malformed>,
) {
    if !nesting_ok(bytes) {
        problems.push(Malformed::TooDeep);
        return;
    }
    let packet = match rosc::decoder::decode_udp(bytes) {
        Ok(([], p)) => p,
        Ok((rest, _)) => {
            problems.push(Malformed::NotOsc(format!(
                "{} bytes after the packet",
                rest.len()
            )));
            return;
        }
        Err(e) => {
            problems.push(Malformed::NotOsc(e.to_string()));
            return;
        }
    };
    let mut pending = vec![packet];
    while let Some(p) = pending.pop() {
        match p {
            OscPacket::Message(m) => match performer::command_of(&m) {
                Some(Ok(c)) => performer.extend(c),
                Some(Err(e)) => problems.push(e),
                None => match command_of(&m) {
                    Ok(c) => out.push(c),
                    Err(e) => problems.push(e),
                },
            },
            // Reversed so that the bundle's elements come out in order.
            OscPacket::Bundle(b) => pending.extend(b.content.into_iter().rev()),
        }
    }
}

/// Where commands go: the queue to the stage, the shared state, the counters, and the
/// library that prepares styles before they are passed on.
#[derive(Clone)]
pub struct CommandSink {
    tx: Sender<ControlCommand>,
    state: Arc<ControlState>,
    telemetry: Arc<Telemetry>,
    library: Option<StyleLibrary>,
    last_warning: Arc<std::sync::Mutex<Option<Instant>>>,
    performer: Option<Arc<PerformerControls>>,
}

impl CommandSink {
    /// A sink into `tx`.
    pub fn new(
        tx: Sender<ControlCommand>,
        state: Arc<ControlState>,
        telemetry: Arc<Telemetry>,
        library: Option<StyleLibrary>,
    ) -> CommandSink {
        CommandSink {
            tx,
            state,
            telemetry,
            library,
            last_warning: Arc::new(std::sync::Mutex::new(None)),
            performer: None,
        }
    }

    /// The same sink, also carrying out the performer's commands on `controls`.
    pub fn with_performer(mut self, controls: Arc<PerformerControls>) -> CommandSink {
        self.performer = Some(controls);
        self
    }

    /// The performer's controls, if this sink carries them out.
    pub fn performer(&self) -> Option<&Arc<PerformerControls>> {
        self.performer.as_ref()
    }

    /// Carries out a performer's command and logs it with where it came `from`; false
    /// (and counted as rejected) when this stream has no performer's controls.
    pub fn perform(&self, command: PerformerCommand, from: &str) -> bool {
        match &self.performer {
            Some(p) => {
                p.apply(command);
                self.telemetry.control_applied.fetch_add(1, Relaxed);
                tracing::info!("control: {command} ({from})");
                true
            }
            None => {
                self.telemetry.control_rejected.fetch_add(1, Relaxed);
                self.warn(format_args!(
                    "control: {command} ({from}) ignored: this stream has no performer's controls"
                ));
                false
            }
        }
    }

    /// The shared intensity/bypass state.
    pub fn state(&self) -> &ControlState {
        &self.state
    }

    /// Warns at most every 5 s (the lock only decides; the warning is written after).
    fn warn(&self, message: std::fmt::Arguments<'_>) {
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

    /// Counts a dropped message.
    pub fn malformed(&self, problem: &Malformed) {
        self.telemetry.control_malformed.fetch_add(1, Relaxed);
        self.warn(format_args!("control: dropped a message: {problem}"));
    }

    /// Prepares the style an emotion command names (loading it here, not on the process
    /// thread), then queues the command and logs it once with where it came `from`
    /// (`control: emotion sad (key 3)`). False when it was dropped.
    pub fn send(&self, command: ControlCommand, from: &str) -> bool {
        if let (ControlCommand::Emotion(name), Some(lib)) = (&command, &self.library)
            && name != NEUTRAL
            && let Err(e) = lib.prepare(name)
        {
            self.telemetry.control_rejected.fetch_add(1, Relaxed);
            self.warn(format_args!("control: emotion {name} ({from}): {e}"));
            return false;
        }
        self.state.note(&command);
        let said = command.to_string();
        match self.tx.try_send(command) {
            Ok(()) => {
                tracing::info!("control: {said} ({from})");
                true
            }
            Err(TrySendError::Full(_)) => {
                self.telemetry.control_dropped.fetch_add(1, Relaxed);
                self.warn(format_args!(
                    "control: the stage's queue is full; a command was dropped"
                ));
                false
            }
            Err(TrySendError::Disconnected(_)) => false,
        }
    }
}

/// The control channel: commands in, the receiver for the pipeline.
pub fn channel() -> (Sender<ControlCommand>, Receiver<ControlCommand>) {
    bounded(CONTROL_QUEUE)
}

/// The OSC control port: a thread that listens until stopped (or dropped).
pub struct ControlPort {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl ControlPort {
    /// Binds `config.bind:config.port` and starts listening; emotion names go through
    /// `policy`.
    pub fn start(
        config: &ControlConfig,
        sink: CommandSink,
        policy: StylePolicy,
    ) -> Result<ControlPort, ControlError> {
        let ip: std::net::IpAddr = config.bind.parse().map_err(|_| ControlError::Address {
            bind: config.bind.clone(),
        })?;
        let addr = SocketAddr::new(ip, config.port);
        let socket = UdpSocket::bind(addr).map_err(|error| ControlError::Bind {
            addr: addr.to_string(),
            error,
        })?;
        let local = socket.local_addr().map_err(|error| ControlError::Socket {
            addr: addr.to_string(),
            error,
        })?;
        socket
            .set_read_timeout(Some(Duration::from_millis(100)))
            .map_err(|error| ControlError::Socket {
                addr: local.to_string(),
                error,
            })?;
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("moodcast-control".into())
                .spawn(move || listen(socket, sink, &policy, &stop))
                .map_err(|error| ControlError::Socket {
                    addr: local.to_string(),
                    error,
                })?
        };
        Ok(ControlPort {
            addr: local,
            stop,
            thread: Some(thread),
        })
    }

    /// The address it listens on (the real port when `port` was 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for ControlPort {
    fn drop(&mut self) {
        self.stop.store(true, Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn listen(socket: UdpSocket, sink: CommandSink, policy: &StylePolicy, stop: &AtomicBool) {
    let mut buf = vec![0u8; 65_536];
    let (mut commands, mut performer, mut problems) = (Vec::new(), Vec::new(), Vec::new());
    while !stop.load(Relaxed) {
        let (n, peer) = match socket.recv_from(&mut buf) {
            Ok(got) => got,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::Interrupted
                ) =>
            {
                continue;
            }
            Err(e) => {
                // ICMP errors and the like: not the sender's fault, not fatal.
                sink.warn(format_args!("control port: {e}"));
                std::thread::sleep(Duration::from_millis(10));
                continue;
            }
        };
        commands.clear();
        problems.clear();
        performer.clear();
        parse_datagram(&buf[..n], &mut commands, &mut performer, &mut problems);
        for p in &problems {
            sink.malformed(p);
        }
        for c in performer.drain(..) {
            sink.perform(c, &format!("OSC from {peer}"));
        }
        for c in commands.drain(..) {
            let c = match c {
                ControlCommand::Emotion(name) => {
                    match policy.resolve(&name, |n| {
                        sink.library.as_ref().is_some_and(|l| l.get(n).is_some())
                    }) {
                        Ok(key) => ControlCommand::Emotion(key),
                        Err(problem) => {
                            sink.telemetry.control_rejected.fetch_add(1, Relaxed);
                            sink.warn(format_args!("control: dropped a message: {problem}"));
                            continue;
                        }
                    }
                }
                other => other,
            };
            sink.send(c, &format!("OSC from {peer}"));
        }
    }
}

/// What a key does, given the listed styles (`1` is `styles[0]`) and the current state.
pub fn key_command(key: u8, styles: &[String], state: &ControlState) -> Option<ControlCommand> {
    match key {
        b'0' => Some(ControlCommand::Emotion(NEUTRAL.to_string())),
        b'1'..=b'9' => styles
            .get((key - b'1') as usize)
            .map(|s| ControlCommand::Emotion(s.clone())),
        b'+' | b'=' => Some(ControlCommand::Intensity(
            (state.intensity() + INTENSITY_STEP).min(2.0),
        )),
        b'-' | b'_' => Some(ControlCommand::Intensity(
            (state.intensity() - INTENSITY_STEP).max(0.0),
        )),
        b'b' | b'B' => Some(ControlCommand::Bypass(!state.bypassed())),
        _ => None,
    }
}

/// The key help printed at the start.
pub fn key_help(styles: &[String]) -> String {
    let mut s = String::from("keys: 0 neutral");
    for (i, name) in styles.iter().enumerate().take(9) {
        s.push_str(&format!(", {} {name}", i + 1));
    }
    s.push_str(", +/- intensity, b bypass, ");
    s.push_str(performer::KEY_HELP);
    s.push_str(", Ctrl-C stop");
    s
}

/// The styles keys 1–9 pick: `first` (the configured style, unless neutral), then the
/// shipped emotions angry, happy and sad, then the other shipped styles in name order,
/// at most nine.
pub fn key_styles(first: &str) -> Vec<String> {
    let shipped = crate::style::model::StyleModel::builtin_names();
    let mut order: Vec<&str> = Vec::new();
    if first != NEUTRAL {
        order.push(first);
    }
    order.extend(
        ["angry", "happy", "sad"]
            .into_iter()
            .filter(|n| shipped.contains(n)),
    );
    order.extend(shipped.iter().copied());
    let mut styles: Vec<String> = Vec::new();
    for n in order {
        if styles.len() < 9 && !styles.iter().any(|s| s == n) {
            styles.push(n.to_string());
        }
    }
    styles
}

/// The keyboard reader: a thread reading single keys from a terminal's stdin (in
/// non-canonical, no-echo mode, restored when this is dropped).
pub struct Keyboard {
    #[cfg(unix)]
    saved: Option<libc::termios>,
}

impl Keyboard {
    /// Starts reading keys when stdin is a terminal (`None` otherwise). The styles are
    /// prepared in the background so that a key switches at once.
    pub fn start(styles: Vec<String>, sink: CommandSink) -> Option<Keyboard> {
        use std::io::IsTerminal;
        if !std::io::stdin().is_terminal() {
            return None;
        }
        let keyboard = Keyboard {
            #[cfg(unix)]
            saved: raw_mode(),
        };
        crate::term::print_line(&key_help(&styles));
        let spawned = std::thread::Builder::new()
            .name("moodcast-keys".into())
            .spawn(move || {
                if let Some(lib) = &sink.library {
                    for s in &styles {
                        if let Err(e) = lib.prepare(s) {
                            tracing::warn!("keys: style {s}: {e}");
                        }
                    }
                }
                read_keys(&styles, &sink);
            });
        if let Err(e) = spawned {
            tracing::warn!("keys: cannot start the keyboard thread: {e}");
        }
        Some(keyboard)
    }
}

fn read_keys(styles: &[String], sink: &CommandSink) {
    use std::io::Read;
    let mut stdin = std::io::stdin().lock();
    let mut byte = [0u8; 1];
    while let Ok(1) = stdin.read(&mut byte) {
        if let Some(c) = key_command(byte[0], styles, sink.state()) {
            sink.send(c, &format!("key {}", byte[0] as char));
        } else if let Some(p) = sink.performer()
            && let Some(c) = performer::key_command(byte[0], p)
        {
            sink.perform(c, &format!("key {}", byte[0] as char));
        }
    }
}

/// Switches the terminal on stdin to single keys without echo; returns what to restore.
#[cfg(unix)]
fn raw_mode() -> Option<libc::termios> {
    // SAFETY: tcgetattr/tcsetattr on file descriptor 0 with a termios owned here; errors
    // are returned, not undefined behaviour.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        if libc::tcgetattr(0, &mut t) != 0 {
            return None;
        }
        let saved = t;
        t.c_lflag &= !(libc::ICANON | libc::ECHO);
        t.c_cc[libc::VMIN] = 1;
        t.c_cc[libc::VTIME] = 0;
        if libc::tcsetattr(0, libc::TCSANOW, &t) != 0 {
            return None;
        }
        Some(saved)
    }
}

impl Drop for Keyboard {
    fn drop(&mut self) {
        #[cfg(unix)]
        if let Some(t) = self.saved {
            // SAFETY: restores the settings read in `raw_mode` on the same descriptor.
            unsafe {
                libc::tcsetattr(0, libc::TCSANOW, &t);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rosc::{OscBundle, OscMessage, OscTime, encoder};

    fn message(addr: &str, args: Vec<OscType>) -> Vec<u8> {
        encoder::encode(&OscPacket::Message(OscMessage {
            addr: addr.into(),
            args,
        }))
        .unwrap()
    }

    fn parse(bytes: &[u8]) -> (Vec<ControlCommand>, Vec<Malformed>) {
        let (mut c, mut p) = (Vec::new(), Vec::new());
        parse_datagram(bytes, &mut c, &mut Vec::new(), &mut p);
        (c, p)
    }

    #[test]
    fn the_three_messages_and_their_argument_types() {
        let (c, p) = parse(&message(
            "/moodcast/emotion",
            vec![OscType::String("angry".into())],
        ));
        assert_eq!(
            (c, p),
            (vec![ControlCommand::Emotion("angry".into())], vec![])
        );
        for (arg, want) in [
            (OscType::Float(1.5), 1.5),
            (OscType::Double(0.25), 0.25),
            (OscType::Int(2), 2.0),
        ] {
            let (c, _) = parse(&message("/moodcast/intensity", vec![arg]));
            assert_eq!(c, vec![ControlCommand::Intensity(want)]);
        }
        for (arg, shown) in [
            (OscType::Float(7.0), "7"),
            (OscType::Int(-5), "-5"),
            (OscType::Double(1e300), "1e300"),
        ] {
            let (c, p) = parse(&message("/moodcast/intensity", vec![arg]));
            assert!(c.is_empty());
            assert_eq!(
                p[0].to_string(),
                format!(
                    "/moodcast/intensity {shown} is out of range; expected 0..2 (0 = bypass, 1 = as learned, 2 = exaggerated)"
                )
            );
        }
        for (arg, want) in [
            (OscType::Int(1), true),
            (OscType::Int(0), false),
            (OscType::Bool(true), true),
            (OscType::Long(1), true),
            (OscType::Float(0.0), false),
            (OscType::String("TRUE".into()), true),
            (OscType::String("0".into()), false),
        ] {
            let (c, _) = parse(&message("/moodcast/bypass", vec![arg]));
            assert_eq!(c, vec![ControlCommand::Bypass(want)]);
        }
        // A bundle of two, in order.
        let bundle = encoder::encode(&OscPacket::Bundle(OscBundle {
            timetag: OscTime {
                seconds: 0,
                fractional: 1,
            },
            content: vec![
                OscPacket::Message(OscMessage {
                    addr: "/moodcast/emotion".into(),
                    args: vec![OscType::String("sad".into())],
                }),
                OscPacket::Message(OscMessage {
                    addr: "/moodcast/intensity".into(),
                    args: vec![OscType::Float(0.5)],
                }),
            ],
        }))
        .unwrap();
        let (c, p) = parse(&bundle);
        assert!(p.is_empty());
        assert_eq!(
            c,
            vec![
                ControlCommand::Emotion("sad".into()),
                ControlCommand::Intensity(0.5)
            ]
        );
    }

    #[test]
    fn malformed_messages_are_dropped_with_the_reason() {
        let cases = [
            (b"hello".to_vec(), "not an OSC packet"),
            (
                message("/moodcast/volume", vec![OscType::Float(1.0)]),
                "unknown address",
            ),
            (
                message("/moodcast/intensity", vec![OscType::String("a lot".into())]),
                "one number",
            ),
            (
                message("/moodcast/intensity", vec![OscType::Float(f32::NAN)]),
                "out of range; expected 0..2",
            ),
            (message("/moodcast/intensity", vec![]), "one number"),
            (
                message("/moodcast/emotion", vec![OscType::Int(3)]),
                "one string",
            ),
            (
                message("/moodcast/emotion", vec![OscType::String("  ".into())]),
                "one string",
            ),
            (
                message("/moodcast/bypass", vec![OscType::String("yes".into())]),
                "one of 0, 1, true, false",
            ),
            (
                message("/moodcast/bypass", vec![OscType::Int(2)]),
                "one of 0, 1, true, false",
            ),
            (
                message("/moodcast/bypass", vec![OscType::Float(0.5)]),
                "one of 0, 1, true, false",
            ),
            (
                message(&format!("/x{}", "9".repeat(300)), vec![]),
                "... (302 characters)",
            ),
        ];
        for (bytes, why) in cases {
            let (c, p) = parse(&bytes);
            assert!(c.is_empty());
            assert_eq!(p.len(), 1);
            assert!(p[0].to_string().contains(why), "{} vs {why}", p[0]);
        }
    }

    #[test]
    fn deeply_nested_bundles_are_refused_before_decoding() {
        // 3000 nested bundles around one message: refused without recursing.
        let mut inner = message("/moodcast/bypass", vec![OscType::Int(1)]);
        for _ in 0..3000 {
            let mut b = b"#bundle\0".to_vec();
            b.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0, 1]);
            b.extend_from_slice(&(inner.len() as u32).to_be_bytes());
            b.extend_from_slice(&inner);
            inner = b;
        }
        assert!(!nesting_ok(&inner));
        let (c, p) = parse(&inner);
        assert!(c.is_empty());
        assert_eq!(p, vec![Malformed::TooDeep]);
        // Shallow nesting is fine.
        let mut shallow = message("/moodcast/bypass", vec![OscType::Int(1)]);
        for _ in 0..3 {
            let mut b = b"#bundle\0".to_vec();
            b.extend_from_slice(&[0; 8]);
            b.extend_from_slice(&(shallow.len() as u32).to_be_bytes());
            b.extend_from_slice(&shallow);
            shallow = b;
        }
        assert!(nesting_ok(&shallow));
        assert_eq!(parse(&shallow).0, vec![ControlCommand::Bypass(true)]);
    }

    #[test]
    fn keys_step_from_the_shared_state() {
        let state = ControlState::new(1.0);
        let styles = vec!["angry".to_string(), "sad".to_string()];
        assert_eq!(
            key_command(b'2', &styles, &state),
            Some(ControlCommand::Emotion("sad".into()))
        );
        assert_eq!(key_command(b'3', &styles, &state), None);
        assert_eq!(
            key_command(b'0', &styles, &state),
            Some(ControlCommand::Emotion("neutral".into()))
        );
        let up = key_command(b'+', &styles, &state).unwrap();
        assert_eq!(up, ControlCommand::Intensity(1.1));
        state.note(&up);
        state.note(&ControlCommand::Intensity(1.95));
        assert_eq!(
            key_command(b'+', &styles, &state),
            Some(ControlCommand::Intensity(2.0))
        );
        assert_eq!(
            key_command(b'b', &styles, &state),
            Some(ControlCommand::Bypass(true))
        );
        state.note(&ControlCommand::Bypass(true));
        assert_eq!(
            key_command(b'b', &styles, &state),
            Some(ControlCommand::Bypass(false))
        );
        assert_eq!(key_command(b'x', &styles, &state), None);
        let help = key_help(&styles);
        assert!(
            help.contains("1 angry") && help.contains("2 sad") && help.contains("b bypass"),
            "{help}"
        );
        let shipped = crate::style::model::StyleModel::builtin_names();
        let keys = key_styles("neutral");
        assert_eq!(keys.len(), shipped.len().min(9));
        assert!(keys.iter().all(|k| shipped.contains(&k.as_str())));
        if shipped.contains(&"angry") {
            assert_eq!(keys[0], "angry");
        }
        let mine = key_styles("my.json");
        assert_eq!(mine[0], "my.json");
        assert!(mine.len() <= 9);
        assert_eq!(
            key_styles("sad").iter().filter(|s| *s == "sad").count(),
            usize::from(shipped.contains(&"sad")).max(1)
        );
    }

    /// A command sink at intensity 1 without a style library, its queue and counters.
    fn test_sink() -> (
        CommandSink,
        crossbeam_channel::Receiver<ControlCommand>,
        Arc<Telemetry>,
    ) {
        let (tx, rx) = channel();
        let telemetry = Arc::new(Telemetry::new());
        let sink = CommandSink::new(
            tx,
            Arc::new(ControlState::new(1.0)),
            telemetry.clone(),
            None,
        );
        (sink, rx, telemetry)
    }

    #[test]
    fn a_full_queue_drops_and_counts() {
        let (sink, rx, telemetry) = test_sink();
        for _ in 0..CONTROL_QUEUE + 5 {
            sink.send(ControlCommand::Bypass(true), "test");
        }
        assert_eq!(rx.len(), CONTROL_QUEUE);
        assert_eq!(telemetry.control_dropped.load(Relaxed), 5);
        assert!(sink.state().bypassed());
    }

    #[test]
    fn the_port_forwards_commands_and_counts_junk() {
        let (sink, rx, telemetry) = test_sink();
        let port = ControlPort::start(
            &ControlConfig {
                port: 0,
                bind: "127.0.0.1".into(),
                ..Default::default()
            },
            sink,
            StylePolicy::default(),
        )
        .unwrap();
        let client = UdpSocket::bind("127.0.0.1:0").unwrap();
        client.send_to(b"junk", port.local_addr()).unwrap();
        client
            .send_to(
                &message("/moodcast/intensity", vec![OscType::Float(0.5)]),
                port.local_addr(),
            )
            .unwrap();
        let got = rx.recv_timeout(Duration::from_secs(5)).unwrap();
        assert_eq!(got, ControlCommand::Intensity(0.5));
        assert_eq!(telemetry.control_malformed.load(Relaxed), 1);
        drop(port);
        let e = ControlPort::start(
            &ControlConfig {
                port: 0,
                bind: "localhost".into(),
                ..Default::default()
            },
            CommandSink::new(
                channel().0,
                Arc::new(ControlState::new(1.0)),
                Arc::new(Telemetry::new()),
                None,
            ),
            StylePolicy::default(),
        )
        .err()
        .unwrap();
        assert!(e.to_string().contains("control.bind"), "{e}");
    }

    #[test]
    fn the_style_policy_takes_shipped_names_and_plain_files_of_the_styles_folder() {
        let none = |_: &str| false;
        let shipped = crate::style::model::StyleModel::builtin_names()[0];
        let no_dir = StylePolicy::default();
        assert_eq!(no_dir.resolve(shipped, none).unwrap(), shipped);
        assert_eq!(no_dir.resolve(NEUTRAL, none).unwrap(), NEUTRAL);
        // Any case, as `--emotion` takes them.
        assert_eq!(no_dir.resolve("HAPPY", none).unwrap(), "happy");
        assert_eq!(no_dir.resolve("Neutral", none).unwrap(), NEUTRAL);
        assert_eq!(
            no_dir
                .resolve("/tmp/x.json", |n| n == "/tmp/x.json")
                .unwrap(),
            "/tmp/x.json"
        );
        let e = no_dir.resolve("/dev/zero", none).unwrap_err().to_string();
        assert!(e.contains("control.styles_dir is not set"), "{e}");

        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("mine.json"), "{}").unwrap();
        std::os::unix::fs::symlink("/dev/zero", dir.path().join("zero.json")).unwrap();
        let fifo = dir.path().join("fifo.json");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let policy = StylePolicy {
            dir: Some(dir.path().to_path_buf()),
        };
        assert_eq!(
            policy.resolve("mine.json", none).unwrap(),
            dir.path().join("mine.json").display().to_string()
        );
        for bad in [
            "../mine.json",
            "sub/mine.json",
            ".hidden.json",
            "mine.toml",
            "zero.json",
            "fifo.json",
            "absent.json",
        ] {
            let e = policy.resolve(bad, none).unwrap_err().to_string();
            assert!(e.starts_with("/moodcast/emotion "), "{bad}: {e}");
        }
    }
}
