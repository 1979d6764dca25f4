//! Shared by the `avatars_*` tests: moodcast's own binary streaming to python-osc (a
//! decoder nobody here wrote) with a large receive buffer, what it received parsed back
//! by frame, and the receiver-side maths of the tools (a VMC receiver's forward
//! kinematics on a humanoid T-pose).
#![allow(dead_code)]

// The peers' own support module, loaded here too: a test that also declares
// `mod osc_support;` (for its own peers) has it twice, which is harmless.
#[path = "../osc_support/mod.rs"]
#[allow(clippy::duplicate_mod)]
mod osc_support;

use glam::{DQuat, DVec3};
use moodcast::skeleton::KinectJoint as K;
use osc_support::Peer;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A python-osc receiver: binds 127.0.0.1:`argv[1]` (0: any free port) with a 8 MiB
/// receive buffer, prints `{"port": N}`, then one JSON object per message: `wall` (Unix
/// seconds when the datagram arrived), `time` (the bundle's timetag, or null), `addr`,
/// `args`. Ends after 60 s without a datagram.
pub const RECEIVER: &str = r#"
import json, socket, sys, time
from pythonosc.osc_packet import OscPacket
from pythonosc.osc_bundle import OscBundle
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
s.bind(("127.0.0.1", int(sys.argv[1])))
print(json.dumps({"port": s.getsockname()[1]}), flush=True)
s.settimeout(60.0)
while True:
    try:
        data, _ = s.recvfrom(65536)
    except socket.timeout:
        break
    wall = time.time()
    packet = OscPacket(data)
    tt = OscBundle(data).timestamp if OscBundle.dgram_is_bundle(data) else None
    for tm in packet.messages:
        m = tm.message
        print(json.dumps({"wall": wall, "time": tt, "addr": m.address, "args": list(m.params)}), flush=True)
"#;

/// Whether python-osc is there; `None` (skip, reason printed) when not, a panic under
/// `CI=true`.
pub fn require_python_osc() -> Option<()> {
    osc_support::require(
        "python-osc",
        osc_support::have_python_module("pythonosc"),
        "pip install python-osc",
    )
}

/// One message as python-osc decoded it.
#[derive(Debug, Clone)]
pub struct Got {
    /// When it arrived, Unix seconds.
    pub wall: f64,
    pub addr: String,
    pub args: Vec<serde_json::Value>,
}

impl Got {
    pub fn f(&self, i: usize) -> f64 {
        self.args[i].as_f64().unwrap()
    }
    pub fn s(&self, i: usize) -> &str {
        self.args[i].as_str().unwrap()
    }
    pub fn i(&self, i: usize) -> i64 {
        self.args[i].as_i64().unwrap()
    }
}

/// A running python-osc receiver ([`RECEIVER`], run as an `osc_support` peer); killed
/// when dropped.
pub struct Listener {
    peer: Peer,
    pub port: u16,
}

impl Listener {
    /// Starts the receiver on `port` (0: any) and waits until it is bound.
    pub fn start(port: u16) -> Listener {
        let mut cmd = Command::new("python3");
        cmd.args(["-u", "-c", RECEIVER, &port.to_string()]);
        let peer = Peer::spawn_command(cmd, port);
        let first = peer
            .next_line(Duration::from_secs(20))
            .expect("the python-osc receiver did not start");
        let v: serde_json::Value = serde_json::from_str(&first).unwrap();
        Listener {
            peer,
            port: v["port"].as_u64().unwrap() as u16,
        }
    }

    /// Every message received until `quiet` passes without one (at most `limit`).
    pub fn collect(&self, quiet: Duration, limit: Duration) -> Vec<Got> {
        let end = Instant::now() + limit;
        let mut out = Vec::new();
        while Instant::now() < end {
            let Some(line) = self.peer.next_line(quiet) else {
                break;
            };
            let v: serde_json::Value = serde_json::from_str(&line).unwrap();
            out.push(Got {
                wall: v["wall"].as_f64().unwrap(),
                addr: v["addr"].as_str().unwrap().to_string(),
                args: v["args"].as_array().unwrap().clone(),
            });
        }
        out
    }
}

pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

pub fn fixture(rel: &str) -> PathBuf {
    root().join("fixtures").join(rel)
}

pub fn moodcast() -> Command {
    Command::new(env!("CARGO_BIN_EXE_moodcast"))
}

/// Runs `moodcast stream ARGS --no-status` to completion
/// and returns its stderr.
pub fn stream(args: &[&str]) -> String {
    let out = moodcast()
        .arg("stream")
        .args(args)
        .args(["--no-status"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "stream {args:?} failed: {stderr}");
    stderr
}

/// Unix time now, seconds.
pub fn now_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

/// Starts `moodcast stream ARGS --no-status --control-port 0` (stdin closed, stderr
/// piped) and returns it running.
pub fn spawn_stream(args: &[&str]) -> Child {
    moodcast()
        .arg("stream")
        .args(args)
        .args(["--no-status", "--control-port", "0"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Sends SIGINT (what Ctrl-C sends) and waits for the process to end (at most 10 s).
pub fn interrupt(child: &mut Child) -> std::process::ExitStatus {
    // SAFETY: kill(2) on the pid of a child this test started and has not reaped.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    let end = Instant::now() + Duration::from_secs(10);
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(Instant::now() < end, "moodcast did not stop on SIGINT");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Starts `moodcast stream --source osc:PORT --emotion angry --osc TARGET`, plays a
/// tracker into it for `play` (`frame(t)` at 30 Hz, `t` in seconds), then stops the
/// tracker; returns the running stream, the frames sent and when the tracker stopped
/// (Unix seconds).
pub fn track_then_stop(
    target: &str,
    play: Duration,
    frame: impl Fn(f64) -> Vec<u8>,
) -> (Child, usize, f64) {
    let input = free_port();
    let child = spawn_stream(&[
        "--source",
        &format!("osc:{input}"),
        "--emotion",
        "angry",
        "--osc",
        target,
    ]);
    std::thread::sleep(Duration::from_millis(500));
    let sender = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let start = Instant::now();
    let mut k = 0;
    while start.elapsed() < play {
        let _ = sender.send_to(&frame(k as f64 / 30.0), ("127.0.0.1", input));
        k += 1;
        std::thread::sleep(Duration::from_micros(33_333));
    }
    (child, k, now_s())
}

fn bundle(content: Vec<rosc::OscPacket>) -> Vec<u8> {
    rosc::encoder::encode(&rosc::OscPacket::Bundle(rosc::OscBundle {
        timetag: rosc::OscTime::from((0, 1)),
        content,
    }))
    .unwrap()
}

/// OSCeleton's 15 joints (raw millimetres, user 1) of Kinect v2 `joints` (metres), as a
/// tracker sends them: one bundle per frame.
pub fn osceleton_frame(joints: &[moodcast::skeleton::Joint]) -> Vec<u8> {
    osceleton_bundle(joints, false)
}

/// The same, and OpenNI1's `waist` (the pelvis) when `waist`.
pub fn osceleton_bundle(joints: &[moodcast::skeleton::Joint], waist: bool) -> Vec<u8> {
    use rosc::{OscMessage, OscPacket, OscType};
    let names = [
        ("head", K::Head),
        ("neck", K::Neck),
        ("torso", K::SpineMid),
        ("l_shoulder", K::ShoulderLeft),
        ("l_elbow", K::ElbowLeft),
        ("l_hand", K::HandLeft),
        ("r_shoulder", K::ShoulderRight),
        ("r_elbow", K::ElbowRight),
        ("r_hand", K::HandRight),
        ("l_hip", K::HipLeft),
        ("l_knee", K::KneeLeft),
        ("l_foot", K::AnkleLeft),
        ("r_hip", K::HipRight),
        ("r_knee", K::KneeRight),
        ("r_foot", K::AnkleRight),
    ];
    let content = names
        .iter()
        .chain(waist.then_some(&("waist", K::SpineBase)))
        .map(|(name, k)| {
            let p = joints[k.index()].position * 1000.0;
            OscPacket::Message(OscMessage {
                addr: "/joint".into(),
                args: vec![
                    OscType::String((*name).into()),
                    OscType::Int(1),
                    OscType::Float(p.x as f32),
                    OscType::Float(p.y as f32),
                    OscType::Float(p.z as f32),
                ],
            })
        })
        .collect();
    bundle(content)
}

/// KinectV2-OSC's 25 joints of body `id` (`/bodies/{id}/joints/{Name} fff s`, metres,
/// each with its state: "Tracked", "Inferred" or "NotTracked"), one bundle per frame.
pub fn kinect_osc_frame(id: u64, joints: &[moodcast::skeleton::Joint]) -> Vec<u8> {
    use rosc::{OscMessage, OscPacket, OscType};
    let content = K::ALL
        .iter()
        .map(|k| {
            let j = joints[k.index()];
            let state = match j.state {
                moodcast::skeleton::TrackingState::Tracked => "Tracked",
                moodcast::skeleton::TrackingState::Inferred => "Inferred",
                moodcast::skeleton::TrackingState::NotTracked => "NotTracked",
            };
            OscPacket::Message(OscMessage {
                addr: format!("/bodies/{id}/joints/{}", k.name()),
                args: vec![
                    OscType::Float(j.position.x as f32),
                    OscType::Float(j.position.y as f32),
                    OscType::Float(j.position.z as f32),
                    OscType::String(state.into()),
                ],
            })
        })
        .collect();
    bundle(content)
}

/// A free UDP port.
pub fn free_port() -> u16 {
    osc_support::free_port()
}

/// One VMC frame as received: its `/VMC/Ext/OK` arguments, its `/VMC/Ext/T` time and
/// every bone's local transform.
#[derive(Debug, Clone, Default)]
pub struct VmcFrame {
    /// `/VMC/Ext/OK`'s arguments: loaded, calibration state, calibration mode, tracking.
    pub ok: Vec<i64>,
    /// When the datagram holding `/VMC/Ext/OK` arrived, Unix seconds.
    pub wall: f64,
    pub time_s: f64,
    pub root: DVec3,
    pub bones: Vec<(String, DVec3, DQuat)>,
    pub blend: Vec<(String, f64)>,
}

impl VmcFrame {
    pub fn bone(&self, name: &str) -> Option<(DVec3, DQuat)> {
        self.bones
            .iter()
            .find(|(n, _, _)| n == name)
            .map(|(_, p, q)| (*p, *q))
    }
    pub fn blend(&self, name: &str) -> Option<f64> {
        self.blend.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
    }
}

/// Groups VMC messages into frames (each starts with `/VMC/Ext/OK`).
pub fn vmc_frames(msgs: &[Got]) -> Vec<VmcFrame> {
    let mut out: Vec<VmcFrame> = Vec::new();
    for m in msgs {
        match m.addr.as_str() {
            "/VMC/Ext/OK" => out.push(VmcFrame {
                ok: m.args.iter().filter_map(|a| a.as_i64()).collect(),
                wall: m.wall,
                ..VmcFrame::default()
            }),
            "/VMC/Ext/T" => out.last_mut().unwrap().time_s = m.f(0),
            "/VMC/Ext/Root/Pos" => {
                out.last_mut().unwrap().root = DVec3::new(m.f(1), m.f(2), m.f(3));
            }
            "/VMC/Ext/Bone/Pos" => {
                let p = DVec3::new(m.f(1), m.f(2), m.f(3));
                let q = DQuat::from_xyzw(m.f(4), m.f(5), m.f(6), m.f(7));
                out.last_mut()
                    .unwrap()
                    .bones
                    .push((m.s(0).to_string(), p, q));
            }
            "/VMC/Ext/Blend/Val" => out
                .last_mut()
                .unwrap()
                .blend
                .push((m.s(0).to_string(), m.f(1))),
            _ => {}
        }
    }
    out
}

/// Unity's humanoid parents of the 22 bones VMC performers send.
pub const PARENT: [(&str, Option<&str>); 22] = [
    ("Hips", None),
    ("Spine", Some("Hips")),
    ("Chest", Some("Spine")),
    ("UpperChest", Some("Chest")),
    ("Neck", Some("UpperChest")),
    ("Head", Some("Neck")),
    ("LeftShoulder", Some("UpperChest")),
    ("LeftUpperArm", Some("LeftShoulder")),
    ("LeftLowerArm", Some("LeftUpperArm")),
    ("LeftHand", Some("LeftLowerArm")),
    ("RightShoulder", Some("UpperChest")),
    ("RightUpperArm", Some("RightShoulder")),
    ("RightLowerArm", Some("RightUpperArm")),
    ("RightHand", Some("RightLowerArm")),
    ("LeftUpperLeg", Some("Hips")),
    ("LeftLowerLeg", Some("LeftUpperLeg")),
    ("LeftFoot", Some("LeftLowerLeg")),
    ("LeftToes", Some("LeftFoot")),
    ("RightUpperLeg", Some("Hips")),
    ("RightLowerLeg", Some("RightUpperLeg")),
    ("RightFoot", Some("RightLowerLeg")),
    ("RightToes", Some("RightFoot")),
];

/// A standard humanoid's T-pose (VRM's normalised humanoid: every rest rotation the
/// identity), local positions in Unity axes, metres, about 1.6 m tall: what a receiver
/// that applies rotations only keeps.
pub fn standard_t_pose(name: &str) -> DVec3 {
    let v = DVec3::new;
    match name {
        "Hips" => v(0.0, 0.9, 0.0),
        "Spine" => v(0.0, 0.08, 0.0),
        "Chest" => v(0.0, 0.12, 0.0),
        "UpperChest" => v(0.0, 0.12, 0.0),
        "Neck" => v(0.0, 0.12, 0.0),
        "Head" => v(0.0, 0.08, 0.0),
        "LeftShoulder" => v(-0.02, 0.09, 0.0),
        "RightShoulder" => v(0.02, 0.09, 0.0),
        "LeftUpperArm" => v(-0.08, 0.0, 0.0),
        "RightUpperArm" => v(0.08, 0.0, 0.0),
        "LeftLowerArm" => v(-0.26, 0.0, 0.0),
        "RightLowerArm" => v(0.26, 0.0, 0.0),
        "LeftHand" => v(-0.24, 0.0, 0.0),
        "RightHand" => v(0.24, 0.0, 0.0),
        "LeftUpperLeg" => v(-0.08, -0.05, 0.0),
        "RightUpperLeg" => v(0.08, -0.05, 0.0),
        "LeftLowerLeg" | "RightLowerLeg" => v(0.0, -0.4, 0.0),
        "LeftFoot" | "RightFoot" => v(0.0, -0.38, 0.0),
        "LeftToes" | "RightToes" => v(0.0, -0.05, 0.12),
        other => panic!("unknown bone {other}"),
    }
}

/// What a VMC receiver does with a frame: sets every bone's local rotation (and, with
/// `positions`, local position, as EVMC4U's `BonePositionSynchronize` and VMC4B do;
/// otherwise the T-pose's) on a humanoid whose rest rotations are the identity, then
/// forward kinematics: each bone's world position and rotation, Unity axes, Hips at the
/// received Hips position.
pub fn receiver_pose(frame: &VmcFrame, positions: bool) -> Vec<(String, DVec3, DQuat)> {
    let mut out: Vec<(String, DVec3, DQuat)> = Vec::new();
    for (name, parent) in PARENT {
        let Some((p, q)) = frame.bone(name) else {
            continue;
        };
        let local_p = if positions { p } else { standard_t_pose(name) };
        let (wp, wq) = match parent {
            None => (local_p, q),
            Some(pa) => {
                let (_, pp, pq) = out.iter().find(|(n, _, _)| n == pa).unwrap();
                (*pp + *pq * local_p, *pq * q)
            }
        };
        out.push((name.to_string(), wp, wq));
    }
    out
}

/// The twist (degrees, (−180, 180]) of `q` about the unit `axis`.
pub fn twist_deg(q: DQuat, axis: DVec3) -> f64 {
    let along = DVec3::new(q.x, q.y, q.z).dot(axis);
    let mut a = 2.0 * along.atan2(q.w).to_degrees();
    if a > 180.0 {
        a -= 360.0;
    } else if a <= -180.0 {
        a += 360.0;
    }
    a
}

/// The `p`-th percentile of `v` (sorted in place).
pub fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// Streams `source` with `emotion` to a VMC receiver (python-osc) and returns what it
/// received, by frame, and the frames as sent.
pub fn stream_vmc(
    source: &str,
    emotion: &str,
    extra: &str,
) -> (Vec<VmcFrame>, moodcast::skeleton::Clip) {
    let listener = Listener::start(0);
    let dir = tempfile::tempdir().unwrap();
    let sent = dir.path().join("sent.mcr");
    let target = format!("127.0.0.1:{},vmc{extra}", listener.port);
    stream(&[
        "--source",
        fixture(source).to_str().unwrap(),
        "--speed",
        "0",
        "--emotion",
        emotion,
        "--control-port",
        "0",
        "--osc",
        &target,
        "--out",
        sent.to_str().unwrap(),
    ]);
    let msgs = listener.collect(Duration::from_millis(1500), Duration::from_secs(60));
    let mut frames = vmc_frames(&msgs);
    // The stream's end: no bones, tracking lost (tests/avatars_vmc_end.rs).
    let end = frames.pop().unwrap();
    assert!(end.bones.is_empty() && end.ok[3] == 0, "{end:?}");
    let (clip, _) =
        moodcast::formats::read_clip(&sent, &moodcast::formats::ReadOptions::default()).unwrap();
    assert_eq!(
        frames.len(),
        clip.frames.len(),
        "every frame sent arrives (python-osc, 8 MiB buffer)"
    );
    (frames, clip)
}

/// The input segment each VMC bone aims along (both Kinect joints), for the bones whose
/// direction comes from one: a bone may turn fast only where the input's tracked joints
/// turn that segment as fast.
pub const SEGMENTS: [(&str, K, K); 19] = [
    ("Hips", K::SpineBase, K::SpineMid),
    ("Spine", K::SpineBase, K::SpineMid),
    ("Chest", K::SpineMid, K::SpineShoulder),
    ("UpperChest", K::SpineMid, K::SpineShoulder),
    ("Neck", K::SpineShoulder, K::Neck),
    ("Head", K::Neck, K::Head),
    ("LeftUpperArm", K::ShoulderLeft, K::ElbowLeft),
    ("LeftLowerArm", K::ElbowLeft, K::WristLeft),
    ("LeftHand", K::WristLeft, K::HandLeft),
    ("RightUpperArm", K::ShoulderRight, K::ElbowRight),
    ("RightLowerArm", K::ElbowRight, K::WristRight),
    ("RightHand", K::WristRight, K::HandRight),
    ("LeftUpperLeg", K::HipLeft, K::KneeLeft),
    ("LeftLowerLeg", K::KneeLeft, K::AnkleLeft),
    ("LeftFoot", K::AnkleLeft, K::FootLeft),
    ("RightUpperLeg", K::HipRight, K::KneeRight),
    ("RightLowerLeg", K::KneeRight, K::AnkleRight),
    ("RightFoot", K::AnkleRight, K::FootRight),
    ("LeftShoulder", K::SpineShoulder, K::ShoulderLeft),
];
