//! `moodcast record`: the real binary recording live sessions to `.mcr`, including a
//! SIGKILL in the middle of one.

mod cli_support;
mod osc_sender;
use cli_support::{fails, free_port, moodcast};
use osc_sender::osceleton_bundle;

#[cfg(feature = "kinect")]
mod nite_double;

use moodcast::formats::{ReadOptions, read_clip};
use moodcast::skeleton::KinectJoint;
use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Starts the command with stderr piped; returns the child and the stderr lines as they come.
fn spawn(cmd: &mut Command) -> (Child, mpsc::Receiver<String>) {
    let mut child = cmd
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("run moodcast");
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    (child, rx)
}

/// Waits for a stderr line containing `needle`; returns every line seen.
fn wait_for(rx: &mpsc::Receiver<String>, needle: &str, limit: Duration) -> Vec<String> {
    let end = Instant::now() + limit;
    let mut seen = Vec::new();
    while let Some(left) = end.checked_duration_since(Instant::now()) {
        match rx.recv_timeout(left) {
            Ok(line) => {
                let found = line.contains(needle);
                seen.push(line);
                if found {
                    return seen;
                }
            }
            Err(_) => break,
        }
    }
    panic!("no stderr line with {needle:?} within {limit:?}; got: {seen:#?}");
}

/// One OSCeleton bundle (user 1, 15 joints, raw millimetres): head X = `n` mm.
fn osceleton_frame(n: u32) -> Vec<u8> {
    osceleton_bundle(1, |j| {
        [n as f32 + 100.0 * j as f32, -200.0 * j as f32, 2000.0]
    })
}

fn complete_lines(path: &Path) -> usize {
    std::fs::read(path)
        .map(|b| b.iter().filter(|&&c| c == b'\n').count())
        .unwrap_or(0)
}

#[test]
fn an_osc_session_killed_with_sigkill_replays_every_frame_written_before_the_kill() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("session.mcr");
    let port = free_port();
    let (mut child, rx) = spawn(moodcast().args([
        "record",
        "--source",
        &format!("osc:{port}"),
        "--out",
        out.to_str().unwrap(),
        "--no-status",
    ]));
    wait_for(&rx, "recording osc:", Duration::from_secs(30));

    let stop = Arc::new(AtomicBool::new(false));
    let sent = Arc::new(AtomicU32::new(0));
    let sender = {
        let (stop, sent) = (stop.clone(), sent.clone());
        std::thread::spawn(move || {
            let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut n = 0;
            while !stop.load(Ordering::Relaxed) {
                socket
                    .send_to(&osceleton_frame(n), ("127.0.0.1", port))
                    .unwrap();
                n += 1;
                sent.store(n, Ordering::Relaxed);
                std::thread::sleep(Duration::from_millis(5));
            }
        })
    };
    let start = Instant::now();
    while complete_lines(&out) < 41 {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the recording does not grow"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    // Mid-session, while frames keep coming: SIGKILL (no chance to flush or clean up).
    child.kill().unwrap();
    let status = child.wait().unwrap();
    stop.store(true, Ordering::Relaxed);
    sender.join().unwrap();
    assert!(!status.success());

    let lines = complete_lines(&out);
    let (clip, report) =
        read_clip(&out, &ReadOptions::default()).expect("the killed recording reads back");
    assert_eq!(
        clip.frames.len(),
        lines - 1,
        "every complete line is a frame ({:?})",
        report.warnings
    );
    assert!(clip.frames.len() >= 40);
    assert_eq!(clip.skeleton.len(), 25);
    // The frames are the bundles sent, in order, none missing: head X = 0, 1, 2, ... mm.
    let head = clip.skeleton.kinect_index(KinectJoint::Head).unwrap();
    for (i, f) in clip.frames.iter().enumerate() {
        assert_eq!(f.bodies.len(), 1);
        let p = f.bodies[0].joints[head].position;
        assert!(
            (p.x - i as f64 * 1e-3).abs() < 1e-6,
            "frame {i}: head x {}",
            p.x
        );
        assert!((p.z - 2.0).abs() < 1e-9);
        let elbow = f.bodies[0].joints[clip.skeleton.kinect_index(KinectJoint::ElbowLeft).unwrap()];
        assert!((elbow.position.y - -0.8).abs() < 1e-6);
    }
    assert!(sent.load(Ordering::Relaxed) as usize >= clip.frames.len());
}

/// `record --source osc:PORT --out OUT --duration SECONDS` while `frames` OSCeleton
/// bundles go to it `every` apart: its stderr lines up to the summary, and its status.
fn record_while_sending(
    out: &Path,
    seconds: &str,
    frames: u32,
    every: Duration,
) -> (Vec<String>, std::process::ExitStatus) {
    let port = free_port();
    let (mut child, rx) = spawn(moodcast().args([
        "record",
        "--source",
        &format!("osc:{port}"),
        "--out",
        out.to_str().unwrap(),
        "--duration",
        seconds,
    ]));
    wait_for(&rx, "recording osc:", Duration::from_secs(30));
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    for n in 0..frames {
        socket
            .send_to(&osceleton_frame(n), ("127.0.0.1", port))
            .unwrap();
        std::thread::sleep(every);
    }
    let lines = wait_for(&rx, "recorded ", Duration::from_secs(10));
    (lines, child.wait().unwrap())
}

#[test]
fn ctrl_c_or_duration_ends_a_recording_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("short.mcr");
    let (lines, status) = record_while_sending(&out, "1.0", 20, Duration::from_millis(10));
    assert!(status.success(), "{lines:#?}");
    let (clip, report) = read_clip(&out, &ReadOptions::default()).unwrap();
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    // The 20 frames sent, then (from 250 ms of silence on) the source's empty frames at
    // its rate until the end.
    let with_bodies = clip
        .frames
        .iter()
        .take_while(|f| !f.bodies.is_empty())
        .count();
    assert_eq!(with_bodies, 20);
    assert!(clip.frames[20..].iter().all(|f| f.bodies.is_empty()));
    let idle = clip.frames.len() - 20;
    assert!((3..=30).contains(&idle), "{idle} empty frames");
    assert!(
        lines
            .last()
            .unwrap()
            .contains(&format!("recorded {} frames", clip.frames.len())),
        "{lines:#?}"
    );
}

#[test]
fn a_file_source_is_refused_with_a_hint() {
    let dir = tempfile::tempdir().unwrap();
    let err = fails(
        moodcast()
            .args([
                "record",
                "--source",
                "fixtures/kinect-v2/Ges01_wavehand.csv",
                "--out",
            ])
            .arg(dir.path().join("x.mcr")),
    );
    assert!(
        err.contains("moodcast convert") && err.contains("osc:PORT"),
        "{err}"
    );
    assert!(
        fails(
            moodcast()
                .args(["record", "--source", "osc:7110", "--out"])
                .arg(dir.path().join("x.csv"))
        )
        .contains(".mcr")
    );
}

#[cfg(not(feature = "kinect"))]
#[test]
fn without_the_kinect_feature_record_says_how_to_get_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = moodcast()
        .args(["record", "--source", "kinect", "--out"])
        .arg(dir.path().join("k.mcr"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--features kinect")
            && err.contains("libopenni2-dev")
            && !err.contains("panicked"),
        "{err}"
    );
}

#[cfg(feature = "kinect")]
#[test]
fn a_kinect_session_through_the_nite2_double_is_recorded_raw_and_stylized() {
    let redist = nite_double::Redist::new("rate_hz 60\ncalibration_frames 1");
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("kinect.toml");
    std::fs::write(
        &config,
        format!(
            "[capture]\nnite2_path = {:?}\ndevice_uri = \"Dummy\"\n",
            redist.path().display().to_string()
        ),
    )
    .unwrap();
    let out = dir.path().join("kinect.mcr");
    let run = moodcast()
        .args([
            "--config",
            config.to_str().unwrap(),
            "record",
            "--source",
            "kinect",
            "--stylized",
            "--emotion",
            "angry",
            "--duration",
            "1.5",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    assert!(
        err.contains("user 1 tracked"),
        "the user events are logged: {err}"
    );
    let (clip, _) = read_clip(&out, &ReadOptions::default()).unwrap();
    assert_eq!(clip.skeleton.len(), 15, "NiTE2's joints");
    assert!(clip.frames.len() > 40, "{} frames", clip.frames.len());
    assert!(clip.frames.iter().any(|f| f.body(1).is_some()));
    let scene = nite_double::scene();
    let f = clip.frames.iter().find(|f| f.body(1).is_some()).unwrap();
    let head = f.body(1).unwrap().joints[0].position;
    assert!(
        scene.iter().any(|s| s
            .users
            .iter()
            .any(|u| u.id == 1 && (u.joints[0][0] as f64 * 1e-3 - head.x).abs() < 1e-9)),
        "the recorded joints are the played ones"
    );
    let (stylized, _) = read_clip(
        &out.with_file_name("kinect.stylized.mcr"),
        &ReadOptions::default(),
    )
    .unwrap();
    assert_eq!(
        stylized.skeleton.len(),
        15,
        "the stage runs on NiTE2's joints"
    );
    assert!(
        err.contains("stylized output (angry 1.00") && err.contains("d = 0"),
        "the streaming stage is named: {err}"
    );
    assert!(!stylized.frames.is_empty());
    // Angry changes the motion: some joint moves away from the raw joint of the frame d
    // frames earlier (the stage shows the motion of d = 0 frames ago, the default).
    let d = 0;
    let mut moved = 0.0f64;
    for f in &stylized.frames {
        let raw = clip.frames.iter().find(|r| r.seq + d == f.seq);
        if let (Some(s), Some(r)) = (f.body(1), raw.and_then(|r| r.body(1))) {
            for (a, b) in s.joints.iter().zip(&r.joints) {
                moved = moved.max((a.position - b.position).length());
            }
        }
    }
    assert!(
        moved > 1e-3,
        "stylized joints differ from the raw ones by {moved} m"
    );
}

#[test]
fn a_full_disk_is_reported_with_the_frames_the_file_holds() {
    // Issue 22: the summary said "recorded 135 frames" after the disk filled at 51.
    let Some(disk) = cli_support::SmallDisk::mount() else {
        return;
    };
    let out = disk.path.join("full.mcr");
    let (lines, _) = record_while_sending(&out, "4.0", 120, Duration::from_millis(25));
    let (clip, _) = read_clip(&out, &ReadOptions::default()).unwrap();
    let last = lines.last().unwrap();
    println!("full disk: {last}; {} frames read back", clip.frames.len());
    let written: usize = last
        .split("recorded ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!(
        last.contains(" of ") && last.contains("writing stopped"),
        "{last}"
    );
    assert!(
        clip.frames.len() >= written && clip.frames.len() <= written + 1,
        "{last}"
    );
}
