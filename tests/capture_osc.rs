//! The `osc:PORT` source against real senders on 127.0.0.1: liblo's `oscsend` and
//! `oscsendfile` (liblo-tools) and python-osc, speaking OSCeleton's and KinectV2-OSC's formats, and a
//! flood of malformed datagrams.

mod osc_sender;
use moodcast::capture::osc_in::{OscEvent, OscSource};
use moodcast::capture::{CaptureConfig, Source};
use moodcast::skeleton::{Frame, KinectJoint, TrackingState};
use osc_sender::OSCELETON_JOINTS;
use std::net::UdpSocket;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn bind() -> OscSource {
    OscSource::bind(0, &CaptureConfig::default()).expect("bind 127.0.0.1:0")
}

/// Runs the source in a thread until `want` frames arrived or `limit` passed.
fn collect(mut source: OscSource, want: usize, limit: Duration) -> (Vec<Frame>, OscSource) {
    let stop = Arc::new(AtomicBool::new(false));
    let timer = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let end = Instant::now() + limit;
            while !stop.load(Ordering::Relaxed) && Instant::now() < end {
                std::thread::sleep(Duration::from_millis(5));
            }
            stop.store(true, Ordering::Relaxed);
        })
    };
    let mut frames = Vec::new();
    while frames.len() < want {
        match source
            .next_frame(&stop)
            .expect("the OSC source never fails")
        {
            Some(f) => frames.push(f),
            None => break,
        }
    }
    stop.store(true, Ordering::Relaxed);
    timer.join().unwrap();
    (frames, source)
}

fn run_ok(cmd: &mut Command) {
    let out = cmd.output().unwrap_or_else(|e| {
        panic!("cannot run {cmd:?}: {e} (apt install liblo-tools / pip install python-osc)")
    });
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// OSCeleton's normalised x for a position X in mm (and back: X = 1280 - 2560 x).
fn norm_x(x_mm: f64) -> f64 {
    (1280.0 - x_mm) / 2560.0
}

/// A file for liblo's `oscsendfile` (oscdump's format): `(frame, address, types, args)`,
/// one frame every 1/30 s; messages of one frame share a timetag and leave in one burst
/// (real trackers send a frame's joints back to back; one `oscsend` process per message
/// would be far slower than any tracker).
fn oscsendfile(dir: &std::path::Path, lines: &[(u32, String, &str, String)]) -> std::path::PathBuf {
    let path = dir.join("messages.txt");
    let text: String = lines
        .iter()
        .map(|(frame, addr, types, args)| {
            let frac = ((*frame as f64 / 30.0) * 4_294_967_296.0) as u64;
            format!(
                "{:08x}.{:08x} {addr} {types} {args}\n",
                1 + (frac >> 32),
                frac & 0xffff_ffff
            )
        })
        .collect();
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn osceleton_messages_from_liblo_tools_arrive_as_frames() {
    let source = bind();
    let port = source.local_addr().port().to_string();
    let dir = tempfile::tempdir().unwrap();
    let mut lines = Vec::new();
    for frame in 0..2 {
        for (j, name) in OSCELETON_JOINTS.iter().enumerate() {
            // X = 100 j + 10 frame mm, Y = 0 mm (y = 0.5), Z = 2000 mm (z = 1.5625).
            let x = norm_x(100.0 * j as f64 + 10.0 * frame as f64);
            lines.push((
                frame,
                "/joint".to_string(),
                "sifff",
                format!("\"{name}\" 3 {x} 0.5 1.5625"),
            ));
        }
    }
    let file = oscsendfile(dir.path(), &lines);
    let sender = std::thread::spawn(move || {
        run_ok(
            Command::new("oscsendfile")
                .args(["127.0.0.1", &port])
                .arg(&file),
        );
        run_ok(Command::new("oscsend").args(["127.0.0.1", &port, "/lost_user", "i", "3"]));
    });
    let (frames, source) = collect(source, 2, Duration::from_secs(20));
    sender.join().unwrap();
    // Let the source read what came after the frames (/lost_user).
    let (more, mut source) = collect(source, 1, Duration::from_millis(300));
    assert!(more.is_empty());
    assert_eq!(frames.len(), 2, "{:?}", source.stats());
    for (n, f) in frames.iter().enumerate() {
        assert_eq!(f.bodies.len(), 1);
        let b = &f.bodies[0];
        assert_eq!(b.id, 3);
        assert_eq!(b.joints.len(), 25, "Kinect v2 skeleton");
        let head = b.joints[KinectJoint::Head.index()];
        assert!(
            (head.position - glam::DVec3::new(0.010 * n as f64, 0.0, 2.0)).length() < 1e-4,
            "{:?}",
            head.position
        );
        let foot = b.joints[KinectJoint::AnkleRight.index()];
        assert!((foot.position.x - (1.4 + 0.010 * n as f64)).abs() < 1e-4);
        assert_eq!(head.state, TrackingState::Tracked);
        // Not sent by OSCeleton: filled in, finite, not tracked.
        let thumb = b.joints[KinectJoint::ThumbLeft.index()];
        assert_eq!(thumb.state, TrackingState::NotTracked);
        assert!(thumb.position.is_finite());
        // The pelvis, not sent either: at the middle of the hips, not tracked.
        assert_eq!(
            b.joints[KinectJoint::SpineBase.index()].state,
            TrackingState::NotTracked
        );
    }
    assert!(frames[1].time_us > frames[0].time_us && frames[1].seq == frames[0].seq + 1);
    let stats = source.stats();
    assert_eq!((stats.joints, stats.malformed), (30, 0));
    assert_eq!(
        source.drain_events().collect::<Vec<_>>(),
        vec![OscEvent::LostUser(3)]
    );
}

#[test]
fn kinect_v2_osc_messages_from_liblo_tools_arrive_as_frames() {
    let source = bind();
    let port = source.local_addr().port().to_string();
    let id = "72057594037928123";
    let dir = tempfile::tempdir().unwrap();
    let lines: Vec<_> = KinectJoint::ALL
        .iter()
        .enumerate()
        .map(|(j, k)| {
            let state = if j % 5 == 0 { "Inferred" } else { "Tracked" };
            (
                0,
                format!("/bodies/{id}/joints/{}", k.name()),
                "fffs",
                format!("{} 1.0 2.5 \"{state}\"", 0.01 * j as f64),
            )
        })
        .collect();
    let file = oscsendfile(dir.path(), &lines);
    let sender = std::thread::spawn(move || {
        run_ok(
            Command::new("oscsendfile")
                .args(["127.0.0.1", &port])
                .arg(&file),
        );
        run_ok(Command::new("oscsend").args([
            "127.0.0.1",
            &port,
            &format!("/bodies/{id}/hands/Left"),
            "ss",
            "Open",
            "High",
        ]));
    });
    let (frames, source) = collect(source, 1, Duration::from_secs(20));
    sender.join().unwrap();
    assert_eq!(frames.len(), 1, "{:?}", source.stats());
    let b = &frames[0].bodies[0];
    for (j, joint) in b.joints.iter().enumerate() {
        assert!((joint.position - glam::DVec3::new(0.01 * j as f64, 1.0, 2.5)).length() < 1e-6);
        let want = if j % 5 == 0 {
            TrackingState::Inferred
        } else {
            TrackingState::Tracked
        };
        assert_eq!(joint.state, want, "joint {j}");
    }
    let stats = source.stats();
    assert_eq!((stats.joints, stats.ignored, stats.malformed), (25, 1, 0));
}

#[test]
fn python_osc_bundles_and_messages_arrive_as_frames() {
    let source = bind();
    let port = source.local_addr().port();
    // OSCeleton-style bundles (one per user per frame, two users) with a confidence
    // argument, then KinectV2-OSC messages, all from python-osc.
    let script = format!(
        r#"
import time
from pythonosc import udp_client, osc_bundle_builder, osc_message_builder
c = udp_client.SimpleUDPClient("127.0.0.1", {port})
names = {names:?}
for frame in range(3):
    for user in (1, 2):
        b = osc_bundle_builder.OscBundleBuilder(osc_bundle_builder.IMMEDIATELY)
        for j, name in enumerate(names):
            m = osc_message_builder.OscMessageBuilder(address="/joint")
            for a in (name, user, 100.0 * j + 1000.0 * user, -50.0 * frame, 2000.0 + frame, 0.75):
                m.add_arg(a)
            b.add_content(m.build())
        c.send(b.build())
    time.sleep(0.05)
time.sleep(0.1)
for j in range(25):
    c.send_message("/bodies/9/joints/" + {kinect:?}[j], [0.1 * j, 0.5, 3.0, "Tracked"])
"#,
        names = OSCELETON_JOINTS,
        kinect = KinectJoint::ALL
            .iter()
            .map(|k| k.name())
            .collect::<Vec<_>>(),
    );
    let sender = std::thread::spawn(move || run_ok(Command::new("python3").args(["-c", &script])));
    let (frames, source) = collect(source, 4, Duration::from_secs(20));
    sender.join().unwrap();
    assert_eq!(frames.len(), 4, "{:?}", source.stats());
    for (frame, f) in frames[..3].iter().enumerate() {
        let ids: Vec<u32> = f.bodies.iter().map(|b| b.id).collect();
        assert_eq!(ids, vec![1, 2], "both users' bundles make one frame");
        for b in &f.bodies {
            // Raw millimetres (|z| > 20) with a confidence: 0.75 is tracked.
            let torso = b.joints[KinectJoint::SpineMid.index()];
            let want = glam::DVec3::new(
                0.2 + b.id as f64,
                -0.05 * frame as f64,
                2.0 + 0.001 * frame as f64,
            );
            assert!(
                (torso.position - want).length() < 1e-6,
                "{:?} vs {want:?}",
                torso.position
            );
            assert_eq!(
                (torso.confidence, torso.state),
                (0.75, TrackingState::Tracked)
            );
        }
    }
    let k = &frames[3].bodies[0];
    assert_eq!(k.id, moodcast::capture::osc_in::kinect_v2_osc_body_id(9));
    assert!((k.joints[24].position.x - 2.4).abs() < 1e-6);
    assert_eq!(source.stats().malformed, 0);
}

#[test]
fn ten_thousand_malformed_datagrams_are_dropped_and_counted() {
    let source = bind();
    let addr = source.local_addr();
    let valid = rosc::encoder::encode(&rosc::OscPacket::Message(rosc::OscMessage {
        addr: "/joint".into(),
        args: vec![
            rosc::OscType::String("head".into()),
            rosc::OscType::Int(1),
            rosc::OscType::Float(0.5),
            rosc::OscType::Float(0.5),
            rosc::OscType::Float(1.5625),
        ],
    }))
    .unwrap();
    // One frame of a body: a bundle of three joints (fewer would be a fragment).
    let valid_frame = rosc::encoder::encode(&rosc::OscPacket::Bundle(rosc::OscBundle {
        timetag: rosc::OscTime {
            seconds: 0,
            fractional: 1,
        },
        content: ["head", "neck", "torso"]
            .into_iter()
            .map(|name| {
                rosc::OscPacket::Message(rosc::OscMessage {
                    addr: "/joint".into(),
                    args: vec![
                        rosc::OscType::String(name.into()),
                        rosc::OscType::Int(1),
                        rosc::OscType::Float(0.5),
                        rosc::OscType::Float(0.5),
                        rosc::OscType::Float(1.5625),
                    ],
                })
            })
            .collect(),
    }))
    .unwrap();
    let sender = std::thread::spawn(move || {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let bad_args = |args: Vec<rosc::OscType>| {
            rosc::encoder::encode(&rosc::OscPacket::Message(rosc::OscMessage {
                addr: "/joint".into(),
                args,
            }))
            .unwrap()
        };
        // 3,000 nested bundles around a valid joint: rosc would recurse 3,000 deep.
        let mut deep = valid.clone();
        for _ in 0..3000 {
            let mut b = b"#bundle\0".to_vec();
            b.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0, 1]);
            b.extend_from_slice(&(deep.len() as u32).to_be_bytes());
            b.extend_from_slice(&deep);
            deep = b;
        }
        for i in 0..10_000u32 {
            let datagram: Vec<u8> = match i % 7 {
                // Random bytes that are neither a message ('/') nor a bundle ('#').
                0 => {
                    let n = 1 + (next() % 200) as usize;
                    let mut v: Vec<u8> = (0..n).map(|_| next() as u8).collect();
                    v[0] = (v[0] % 0x22) + 1;
                    v
                }
                // A valid message cut short (after its address, so it stays a /joint).
                1 => valid[..12 + (next() as usize % (valid.len() - 12))].to_vec(),
                // Wrong argument types.
                2 => bad_args(vec![
                    rosc::OscType::Int(1),
                    rosc::OscType::String("head".into()),
                ]),
                // Non-finite coordinates.
                3 => bad_args(vec![
                    rosc::OscType::String("head".into()),
                    rosc::OscType::Int(1),
                    rosc::OscType::Float(f32::NAN),
                    rosc::OscType::Float(f32::INFINITY),
                    rosc::OscType::Float(1.0),
                ]),
                // A bundle header with a content size pointing past the end.
                4 => {
                    let mut v = b"#bundle\0".to_vec();
                    v.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0, 1]);
                    v.extend_from_slice(&[0x7f, 0xff, 0xff, 0xff, b'/', b'j']);
                    v
                }
                // Bundles nested 3,000 deep (60 kB).
                6 => deep.clone(),
                // KinectV2-OSC address with a body id that is not a number.
                _ => rosc::encoder::encode(&rosc::OscPacket::Message(rosc::OscMessage {
                    addr: "/bodies/abc/joints/Head".into(),
                    args: vec![
                        rosc::OscType::Float(0.0),
                        rosc::OscType::Float(0.0),
                        rosc::OscType::Float(1.0),
                    ],
                }))
                .unwrap(),
            };
            socket.send_to(&datagram, addr).unwrap();
            if i % 50 == 49 || datagram.len() > 1500 {
                // Keep within the receive buffer: a UDP flood beyond it is dropped by
                // the kernel, before moodcast could count it.
                std::thread::sleep(Duration::from_millis(2));
            }
        }
        std::thread::sleep(Duration::from_millis(50));
        socket.send_to(&valid_frame, addr).unwrap();
    });
    let start = Instant::now();
    let (frames, source) = collect(source, 1, Duration::from_secs(30));
    sender.join().unwrap();
    assert_eq!(
        frames.len(),
        1,
        "the valid frame after the flood arrives ({:?})",
        source.stats()
    );
    let stats = source.stats();
    assert_eq!(stats.datagrams, 10_001, "{stats:?}");
    assert_eq!(stats.malformed, 10_000, "{stats:?}");
    assert_eq!(stats.joints, 3);
    eprintln!(
        "10,000 malformed datagrams handled in {:.2} s",
        start.elapsed().as_secs_f64()
    );
}

#[test]
fn a_port_in_use_is_a_clear_error() {
    let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let e = OscSource::bind(port, &CaptureConfig::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("127.0.0.1:{port}")) && e.contains("osc:PORT"),
        "{e}"
    );
    let bad = CaptureConfig {
        osc_bind: "localhost".into(),
        ..CaptureConfig::default()
    };
    let e = OscSource::bind(0, &bad).unwrap_err().to_string();
    assert!(
        e.contains("capture.osc_bind") && e.contains("localhost"),
        "{e}"
    );
}

#[test]
fn the_senders_rate_comes_from_the_config_and_is_checked() {
    assert_eq!(bind().nominal_rate_hz(), 30.0, "Kinect senders by default");
    let at_60 = CaptureConfig {
        osc_rate_hz: 60.0,
        ..CaptureConfig::default()
    };
    assert_eq!(OscSource::bind(0, &at_60).unwrap().nominal_rate_hz(), 60.0);
    let e = moodcast::config::Config::from_toml("[capture]\nosc_rate_hz = 0.0\n", "live.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("live.toml") && e.contains("capture.osc_rate_hz") && e.contains("1..=1000"),
        "{e}"
    );
}
