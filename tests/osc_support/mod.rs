//! Shared by the `osc_*` tests: peers (liblo's `oscdump`, python-osc, vmcp) started on
//! 127.0.0.1 with bounded waits, what they printed parsed back, synthetic frames.
#![allow(dead_code)]

use glam::{DQuat, DVec3};
use moodcast::skeleton::{Body, CaptureStamp, Frame, Joint, KinectJoint, StyleTag, TrackingState};
use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};

/// The address of the message that ends a test stream.
pub const STOP: &str = "/moodcast/test/stop";

/// Whether a peer is usable; when it is not: `None` outside CI (skip, reason printed),
/// a panic under `CI=true` (CI installs every peer, so a missing one is a failure).
pub fn require(peer: &str, available: bool, install: &str) -> Option<()> {
    if available {
        return Some(());
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{peer} is missing but CI=true: install it ({install})");
    }
    eprintln!("skipping: {peer} is not installed ({install})");
    None
}

pub fn have_oscdump() -> bool {
    Command::new("oscdump")
        .arg("-h")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
}

pub fn have_python_module(module: &str) -> bool {
    Command::new("python3")
        .args(["-c", &format!("import {module}")])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// A UDP port that was free a moment ago.
pub fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A child process whose stdout lines arrive on a channel; killed when dropped.
pub struct Peer {
    child: Child,
    lines: Receiver<String>,
    pub port: u16,
    pub seen: Vec<String>,
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Peer {
    pub fn spawn_command(mut cmd: Command, port: u16) -> Peer {
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawning the peer");
        let out = child.stdout.take().unwrap();
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Peer {
            child,
            lines: rx,
            port,
            seen: Vec::new(),
        }
    }

    /// The next line the peer prints within `timeout` (not kept in `seen`); `None` when
    /// none came (or the peer ended).
    pub fn next_line(&self, timeout: Duration) -> Option<String> {
        self.lines.recv_timeout(timeout).ok()
    }

    /// Reads lines until one satisfies `done` or `timeout` passes; true when found.
    pub fn wait_for(&mut self, timeout: Duration, done: impl Fn(&str) -> bool) -> bool {
        let end = Instant::now() + timeout;
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    let hit = done(&line);
                    self.seen.push(line);
                    if hit {
                        return true;
                    }
                }
                Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => {
                    return false;
                }
            }
        }
    }

    /// Reads lines until the peer has printed `count` lines besides the test's own
    /// (`/moodcast/test/…`) or `timeout` passes; true when it has. A sender that waits
    /// for this between bursts cannot overrun the peer's socket buffer while the peer is
    /// starved of CPU (loopback UDP drops what a full buffer cannot take).
    pub fn wait_for_count(&mut self, count: usize, timeout: Duration) -> bool {
        let printed = |seen: &[String]| {
            seen.iter()
                .filter(|l| !l.contains("/moodcast/test/"))
                .count()
        };
        let end = Instant::now() + timeout;
        while printed(&self.seen) < count {
            let left = end.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => self.seen.push(line),
                Err(_) => return false,
            }
        }
        true
    }

    /// Sends `address` (no arguments) to the peer until it shows up in its output.
    pub fn probe_until_ready(&mut self, address: &str, shows: impl Fn(&str) -> bool) {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        let msg = plain_message(address);
        for _ in 0..50 {
            let _ = s.send_to(&msg, ("127.0.0.1", self.port));
            if self.wait_for(Duration::from_millis(100), &shows) {
                return;
            }
        }
        panic!(
            "peer on port {} never showed {address}: {:?}",
            self.port, self.seen
        );
    }

    /// Sends [`STOP`] and waits (at most 10 s) until the peer printed it; returns every
    /// line printed before it (probes excluded).
    pub fn stop(&mut self) -> Vec<String> {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        let msg = plain_message(STOP);
        let _ = s.send_to(&msg, ("127.0.0.1", self.port));
        let ok = self.wait_for(Duration::from_secs(10), |l| l.contains(STOP));
        assert!(
            ok,
            "the peer never received the stop message; it printed {:?}",
            self.seen
        );
        let lines: Vec<String> = self
            .seen
            .iter()
            .filter(|l| !l.contains("/moodcast/test/"))
            .cloned()
            .collect();
        self.seen.clear();
        lines
    }
}

/// An OSC message without arguments.
pub fn plain_message(address: &str) -> Vec<u8> {
    let mut v = address.as_bytes().to_vec();
    v.push(0);
    while !v.len().is_multiple_of(4) {
        v.push(0);
    }
    v.extend_from_slice(b",\0\0\0");
    v
}

/// liblo's oscdump on a free port, line-buffered, ready to receive.
pub fn oscdump() -> Peer {
    for _ in 0..5 {
        let port = free_port();
        let mut cmd = Command::new("oscdump");
        cmd.args(["-L", &port.to_string()]);
        let mut peer = Peer::spawn_command(cmd, port);
        std::thread::sleep(Duration::from_millis(50));
        if let Ok(Some(_)) = peer.child.try_wait() {
            continue; // the port was taken meanwhile
        }
        peer.probe_until_ready("/moodcast/test/probe", |l| {
            l.contains("/moodcast/test/probe")
        });
        peer.seen.clear();
        return peer;
    }
    panic!("could not start oscdump");
}

/// A python-osc receiver: prints one JSON object per message (`time`: the bundle's
/// timetag as Unix seconds or null, `addr`, `args` as
/// `[python type, value]`, `len` of the datagram), or `{"error": ...}` for a datagram
/// python-osc cannot parse.
pub const PYTHON_OSC_RECEIVER: &str = r#"
import json, socket, sys
from pythonosc.osc_packet import OscPacket
from pythonosc.osc_bundle import OscBundle
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
print(json.dumps({"port": s.getsockname()[1]}), flush=True)
s.settimeout(30.0)
while True:
    try:
        data, _ = s.recvfrom(65536)
    except socket.timeout:
        break
    try:
        packet = OscPacket(data)
    except Exception as e:
        print(json.dumps({"error": repr(e), "len": len(data)}), flush=True)
        continue
    bundle_time = OscBundle(data).timestamp if OscBundle.dgram_is_bundle(data) else None
    for tm in packet.messages:
        m = tm.message
        print(json.dumps({"time": bundle_time, "addr": m.address, "len": len(data),
                          "args": [[type(a).__name__, a] for a in m.params]}), flush=True)
"#;

pub fn python_osc() -> Peer {
    let mut cmd = Command::new("python3");
    cmd.args(["-u", "-c", PYTHON_OSC_RECEIVER]);
    let mut peer = Peer::spawn_command(cmd, 0);
    assert!(
        peer.wait_for(Duration::from_secs(20), |l| l.contains("\"port\"")),
        "python-osc receiver did not start: {:?}",
        peer.seen
    );
    let v: serde_json::Value = serde_json::from_str(peer.seen.last().unwrap()).unwrap();
    peer.port = v["port"].as_u64().unwrap() as u16;
    peer.seen.clear();
    peer.probe_until_ready("/moodcast/test/probe", |l| {
        l.contains("/moodcast/test/probe")
    });
    peer.seen.clear();
    peer
}

/// One decoded message, as any of the decoders report it.
#[derive(Debug, Clone, PartialEq)]
pub enum Val {
    I(i64),
    F(f64),
    S(String),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Msg {
    /// NTP timetag of the bundle (`None`: a plain message).
    pub timetag: Option<u64>,
    pub addr: String,
    pub types: String,
    pub args: Vec<Val>,
}

/// Every message of `datagrams`, decoded by rosc.
pub fn decode_rosc<'a>(datagrams: impl Iterator<Item = &'a [u8]>) -> Vec<Msg> {
    fn walk(p: rosc::OscPacket, tt: Option<u64>, out: &mut Vec<Msg>) {
        match p {
            rosc::OscPacket::Bundle(b) => {
                let t = (u64::from(b.timetag.seconds) << 32) | u64::from(b.timetag.fractional);
                for c in b.content {
                    walk(c, Some(t), out);
                }
            }
            rosc::OscPacket::Message(m) => {
                let mut types = String::new();
                let args = m
                    .args
                    .into_iter()
                    .map(|a| match a {
                        rosc::OscType::Int(i) => {
                            types.push('i');
                            Val::I(i64::from(i))
                        }
                        rosc::OscType::Float(f) => {
                            types.push('f');
                            Val::F(f64::from(f))
                        }
                        rosc::OscType::Double(d) => {
                            types.push('d');
                            Val::F(d)
                        }
                        rosc::OscType::String(s) => {
                            types.push('s');
                            Val::S(s)
                        }
                        other => panic!("unexpected OSC type {other:?}"),
                    })
                    .collect();
                out.push(Msg {
                    timetag: tt,
                    addr: m.addr,
                    types,
                    args,
                });
            }
        }
    }
    let mut out = Vec::new();
    for d in datagrams {
        walk(
            rosc::decoder::decode_udp(d)
                .expect("rosc decodes every datagram")
                .1,
            None,
            &mut out,
        );
    }
    out
}

/// Parses oscdump's lines: `SSSSSSSS.FFFFFFFF /address types arg arg ...`.
pub fn parse_oscdump(lines: &[String]) -> Vec<Msg> {
    lines
        .iter()
        .map(|line| {
            let mut it = line.split_whitespace();
            let tt = it.next().expect("timetag");
            let (s, f) = tt.split_once('.').expect("timetag s.f");
            let timetag =
                (u64::from_str_radix(s, 16).unwrap() << 32) | u64::from_str_radix(f, 16).unwrap();
            let addr = it.next().expect("address").to_string();
            let types = it.next().unwrap_or("").to_string();
            let args = types
                .chars()
                .map(|t| {
                    let tok = it
                        .next()
                        .unwrap_or_else(|| panic!("missing argument in {line:?}"));
                    match t {
                        'i' | 'h' => Val::I(tok.parse().unwrap()),
                        'f' | 'd' => Val::F(tok.parse().unwrap()),
                        's' => Val::S(tok.trim_matches('"').to_string()),
                        other => panic!("unexpected type {other} in {line:?}"),
                    }
                })
                .collect();
            Msg {
                timetag: Some(timetag),
                addr,
                types,
                args,
            }
        })
        .collect()
}

/// Parses the python-osc receiver's JSON lines (types from Python's: int, float, str),
/// each with its bundle's time in Unix seconds (`None` for a plain message).
pub fn parse_python(lines: &[String]) -> Vec<(Option<f64>, Msg)> {
    lines
        .iter()
        .map(|line| {
            let v: serde_json::Value =
                serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"));
            assert!(
                v.get("error").is_none(),
                "python-osc could not parse a datagram: {line}"
            );
            let mut types = String::new();
            let args = v["args"]
                .as_array()
                .unwrap()
                .iter()
                .map(|a| match a[0].as_str().unwrap() {
                    "int" => {
                        types.push('i');
                        Val::I(a[1].as_i64().unwrap())
                    }
                    "float" => {
                        types.push('f');
                        Val::F(a[1].as_f64().unwrap())
                    }
                    "str" => {
                        types.push('s');
                        Val::S(a[1].as_str().unwrap().to_string())
                    }
                    other => panic!("unexpected python type {other}"),
                })
                .collect();
            let msg = Msg {
                timetag: None,
                addr: v["addr"].as_str().unwrap().to_string(),
                types,
                args,
            };
            (v["time"].as_f64(), msg)
        })
        .collect()
}

/// Asserts two decoded streams carry the same messages with the same values (floats
/// within `tol`; `types` compared as given, python's `f` standing for `f` and `d`).
pub fn assert_same(expected: &[Msg], got: &[Msg], tol: f64, who: &str) {
    assert_eq!(
        expected.len(),
        got.len(),
        "{who}: {} messages expected, {} received",
        expected.len(),
        got.len()
    );
    for (k, (e, g)) in expected.iter().zip(got).enumerate() {
        assert_eq!(e.addr, g.addr, "{who}: message {k}");
        let et: String = if who.contains("python") {
            e.types.replace('d', "f")
        } else {
            e.types.clone()
        };
        assert_eq!(et, g.types, "{who}: types of message {k} ({})", e.addr);
        for (a, b) in e.args.iter().zip(&g.args) {
            match (a, b) {
                (Val::F(x), Val::F(y)) => assert!(
                    (x - y).abs() <= tol * (1.0 + x.abs()),
                    "{who}: {} {x} vs {y}",
                    e.addr
                ),
                _ => assert_eq!(a, b, "{who}: {}", e.addr),
            }
        }
    }
}

/// Wall-clock stamp at a fixed instant (2023-11-14T22:13:20.25Z), for exact timetags.
pub fn stamp(offset_us: u64) -> CaptureStamp {
    CaptureStamp {
        instant: Instant::now(),
        unix_us: 1_700_000_000_250_000 + offset_us,
    }
}

/// A standing performer facing the sensor, waving the right arm, swaying and turning a
/// little, at `x` metres sideways; time `t` seconds.
pub fn performer(t: f64, x: f64) -> Vec<Joint> {
    use KinectJoint as K;
    let mut p = [DVec3::ZERO; 25];
    let mut set = |k: K, v: DVec3| p[k.index()] = v;
    let sway = 0.03 * (t * 1.3).sin();
    set(K::SpineBase, DVec3::new(sway, 0.0, 0.0));
    set(K::SpineMid, DVec3::new(sway * 1.2, 0.3, 0.02));
    set(K::SpineShoulder, DVec3::new(sway * 1.4, 0.52, 0.03));
    set(K::Neck, DVec3::new(sway * 1.4, 0.6, 0.02));
    set(K::Head, DVec3::new(sway * 1.5, 0.75, 0.0));
    // Left arm hanging, slightly bent.
    set(K::ShoulderLeft, DVec3::new(-0.18, 0.48, 0.03));
    set(K::ElbowLeft, DVec3::new(-0.22, 0.22, 0.05));
    set(K::WristLeft, DVec3::new(-0.23, -0.02, -0.02));
    set(K::HandLeft, DVec3::new(-0.235, -0.08, -0.03));
    set(K::HandTipLeft, DVec3::new(-0.24, -0.14, -0.04));
    set(K::ThumbLeft, DVec3::new(-0.2, -0.06, -0.06));
    // Right arm: upper arm raised sideways, forearm waving up.
    let sh = DVec3::new(0.18, 0.48, 0.03);
    let up = 1.2 + 0.2 * (t * 2.0).sin();
    let el = sh + 0.27 * DVec3::new(up.cos(), up.sin() - 0.9, 0.1).normalize();
    let wave = 1.4 + 0.5 * (t * 6.0).sin();
    let fore = DVec3::new(wave.cos(), wave.sin(), -0.15).normalize();
    set(K::ShoulderRight, sh);
    set(K::ElbowRight, el);
    set(K::WristRight, el + 0.25 * fore);
    set(K::HandRight, el + 0.31 * fore);
    set(K::HandTipRight, el + 0.38 * fore);
    set(
        K::ThumbRight,
        el + 0.28 * fore + DVec3::new(0.0, 0.0, -0.03),
    );
    for (s, hip, knee, ankle, foot) in [
        (-1.0, K::HipLeft, K::KneeLeft, K::AnkleLeft, K::FootLeft),
        (1.0, K::HipRight, K::KneeRight, K::AnkleRight, K::FootRight),
    ] {
        set(hip, DVec3::new(s * 0.08 + sway, -0.05, 0.0));
        set(knee, DVec3::new(s * 0.09 + sway * 0.5, -0.47, -0.04));
        set(ankle, DVec3::new(s * 0.09, -0.88, 0.0));
        set(foot, DVec3::new(s * 0.09, -0.93, -0.1));
    }
    let turn = DQuat::from_rotation_y(0.2 * (t * 0.7).sin());
    p.iter()
        .map(|&q| Joint::tracked(turn * q + DVec3::new(x, 0.0, 2.5)))
        .collect()
}

/// `n` frames at 30 Hz with `bodies` performers (ids 1, 4, 7, ...), a style that
/// changes, one inferred and one untracked joint, capture stamps.
pub fn frames(n: usize, bodies: usize) -> Vec<Frame> {
    (0..n)
        .map(|k| {
            let t = k as f64 / 30.0;
            let mut bs: Vec<Body> = (0..bodies)
                .map(|b| Body {
                    id: 1 + 3 * b as u32,
                    joints: performer(t, b as f64 * 0.9 - 0.4),
                })
                .collect();
            if let Some(b) = bs.first_mut() {
                b.joints[KinectJoint::ThumbLeft.index()].state = TrackingState::Inferred;
                b.joints[KinectJoint::ThumbLeft.index()].confidence = 0.3;
                b.joints[KinectJoint::HandTipLeft.index()].state = TrackingState::NotTracked;
                b.joints[KinectJoint::HandTipLeft.index()].confidence = 0.0;
            }
            Frame {
                time_us: (t * 1e6).round() as i64,
                seq: k as u64,
                bodies: bs,
                captured: Some(stamp((t * 1e6) as u64)),
                style: StyleTag {
                    emotion: Some(if k < n / 2 { "happy" } else { "angry" }.into()),
                    intensity: 0.25 + 0.5 * (k as f32 / n as f32),
                    fading: None,
                },
            }
        })
        .collect()
}

/// vmcp (PyPI, with its osc4py3 backend) parses the VMC stream into its own events:
/// bone names must be Unity HumanBodyBones (its `Bone` enum rejects anything else).
/// Prints one JSON object per event (`kind`; `bone`, `p`, `q`; `key`, `value`; `state`:
/// model, calibration state, calibration mode, tracking as vmcp names them).
pub const VMCP_RECEIVER: &str = r#"
import json, sys, time
from vmcp.osc import OSC
from vmcp.osc.backend.osc4py3 import as_eventloop as backend
from vmcp.events import RootTransformEvent, BoneTransformEvent, BlendShapeEvent, BlendShapeApplyEvent, StateEvent, RelativeTimeEvent
from vmcp.facades import on_receive
port = int(sys.argv[1])
done = False
def emit(e):
    d = {"kind": type(e).__name__}
    if isinstance(e, BoneTransformEvent):
        d["bone"] = e.joint.value
    if hasattr(e, "position"):
        d["p"] = [e.position.x, e.position.y, e.position.z]
        d["q"] = [e.rotation.x, e.rotation.y, e.rotation.z, e.rotation.w]
    if isinstance(e, StateEvent):
        d["state"] = [e.model_state.name] + [x.name if x is not None else None for x in (e.calibration_state, e.calibration_mode, e.tracking_state)]
    if isinstance(e, BlendShapeEvent):
        d["key"] = str(e.key)
        d["value"] = e.value
    print(json.dumps(d), flush=True)
def stop(*args):
    global done
    done = True
osc = OSC(backend)
with osc.open():
    rx = osc.create_receiver("127.0.0.1", port, "rx").open()
    for ev in (RootTransformEvent, BoneTransformEvent, BlendShapeEvent, BlendShapeApplyEvent, StateEvent, RelativeTimeEvent):
        on_receive(rx, ev, emit)
    rx.register_handler("/moodcast/test/probe", lambda *a: print("probe", flush=True))
    rx.register_handler("/moodcast/test/stop", stop)
    end = time.time() + 30
    while not done and time.time() < end:
        osc.run()
        time.sleep(0.001)
print("/moodcast/test/stop", flush=True)
"#;

/// A vmcp receiver ([`VMCP_RECEIVER`]) on a free port, ready (it answered a probe).
pub fn vmcp_peer() -> Peer {
    let port = free_port();
    let mut cmd = Command::new("python3");
    cmd.args(["-u", "-c", VMCP_RECEIVER, &port.to_string()]);
    let mut peer = Peer::spawn_command(cmd, port);
    peer.probe_until_ready("/moodcast/test/probe", |l| l.trim() == "probe");
    peer.seen.clear();
    peer
}

/// The JSON objects among a peer's printed lines.
pub fn json_lines(lines: &[String]) -> Vec<serde_json::Value> {
    lines
        .iter()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}
