//! Whole-command tests of `moodcast stream`: the real binary, a real UDP socket.

use rosc::{OscPacket, OscType};
use std::net::UdpSocket;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn moodcast() -> Command {
    Command::new(env!("CARGO_BIN_EXE_moodcast"))
}

fn fixture(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(rel)
        .display()
        .to_string()
}

fn messages(packet: OscPacket, out: &mut Vec<rosc::OscMessage>) {
    match packet {
        OscPacket::Message(m) => out.push(m),
        OscPacket::Bundle(b) => b.content.into_iter().for_each(|p| messages(p, out)),
    }
}

/// Receives datagrams until `quiet` passes without one (or `limit` overall).
fn receive_all(sock: &UdpSocket, quiet: Duration, limit: Duration) -> Vec<Vec<u8>> {
    sock.set_read_timeout(Some(quiet)).unwrap();
    let start = Instant::now();
    let mut buf = [0u8; 65536];
    let mut out = Vec::new();
    while start.elapsed() < limit {
        match sock.recv(&mut buf) {
            Ok(n) => out.push(buf[..n].to_vec()),
            Err(_) => break,
        }
    }
    out
}

#[test]
fn every_frame_arrives_as_decodable_bundles_in_order_and_the_summary_matches() {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = sock.local_addr().unwrap().port();
    let stats = tempfile::NamedTempFile::new().unwrap();
    let mut child = moodcast()
        .args([
            "stream",
            "--source",
            &fixture("kinect-v2/Ges01_wavehand.csv"),
            "--speed",
            "0",
            "--no-status",
        ])
        .args(["--osc", &format!("127.0.0.1:{port}")])
        .args(["--stats-json", &stats.path().display().to_string()])
        .spawn()
        .unwrap();
    // Read while the child runs so the socket buffer never overflows.
    let datagrams = receive_all(&sock, Duration::from_secs(3), Duration::from_secs(60));
    assert!(child.wait().unwrap().success());

    let mut frames: Vec<(i32, usize)> = Vec::new(); // (seq, joints)
    for d in &datagrams {
        assert!(d.len() <= 1472, "datagram of {} bytes", d.len());
        let (rest, packet) = rosc::decoder::decode_udp(d).expect("a decodable OSC packet");
        assert!(rest.is_empty());
        assert!(
            matches!(packet, OscPacket::Bundle(_)),
            "every datagram is a bundle"
        );
        let mut ms = Vec::new();
        messages(packet, &mut ms);
        for m in ms {
            match m.addr.as_str() {
                "/moodcast/frame" => {
                    let OscType::Int(seq) = m.args[0] else {
                        panic!("{m:?}")
                    };
                    if frames.last().map(|f| f.0) != Some(seq) {
                        frames.push((seq, 0));
                    }
                }
                "/moodcast/joint" => {
                    assert_eq!(m.args.len(), 7, "{m:?}");
                    assert!(matches!(m.args[1], OscType::String(_)));
                    frames.last_mut().expect("a joint after its frame").1 += 1;
                }
                _ => {}
            }
        }
    }
    assert_eq!(
        frames.len(),
        154,
        "every frame of the 154-frame fixture arrives"
    );
    for (i, (seq, joints)) in frames.iter().enumerate() {
        assert_eq!(*seq, i as i32, "frames arrive in order");
        assert_eq!(*joints, 25, "frame {seq} has all 25 Kinect joints");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(stats.path()).unwrap()).unwrap();
    assert_eq!(summary["telemetry"]["captured"], 154);
    assert_eq!(summary["telemetry"]["sent"], 154);
    assert_eq!(summary["telemetry"]["dropped_capture"], 0);
    assert_eq!(summary["sinks"][0]["frames"], 154);
    assert_eq!(summary["sinks"][0]["datagrams"], datagrams.len() as u64);
}

#[test]
fn with_no_receiver_listening_stream_still_runs_to_the_end() {
    // Bind then drop a socket to get a port nobody listens on.
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let stats = tempfile::NamedTempFile::new().unwrap();
    let out = moodcast()
        .args([
            "stream",
            "--source",
            &fixture("kinect-v2/Ges01_wavehand.csv"),
            "--speed",
            "0",
            "--no-status",
        ])
        .args(["--osc", &format!("127.0.0.1:{port}")])
        .args(["--stats-json", &stats.path().display().to_string()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(stats.path()).unwrap()).unwrap();
    assert_eq!(summary["telemetry"]["sent"], 154);
    assert!(
        summary["sinks"][0]["send_errors"].as_u64().unwrap() > 0,
        "refused sends are counted: {summary}"
    );
}

#[test]
fn bad_flags_and_files_give_clear_errors() {
    let out = moodcast()
        .args(["stream", "--speed", "-1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("stream.speed") && err.contains("-1"), "{err}");

    let out = moodcast()
        .args(["stream", "--source", "/nonexistent/clip.bvh"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/clip.bvh"), "{err}");

    let out = moodcast()
        .args(["stream", "--osc", "127.0.0.1:notaport"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("HOST:PORT"));

    let bad = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    std::fs::write(bad.path(), "[stream]\nqueue_frames = 0\n").unwrap();
    let out = moodcast()
        .args([
            "--config",
            &bad.path().display().to_string(),
            "inspect",
            &fixture("kinect-v2/Ges01_wavehand.csv"),
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("stream.queue_frames") && err.contains(&bad.path().display().to_string()),
        "{err}"
    );
}

#[test]
fn stream_out_writes_what_was_sent_and_it_replays() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("sent.mcr");
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let out = moodcast()
        .args([
            "stream",
            "--source",
            &fixture("kinect-v2/Ges01_wavehand.csv"),
            "--speed",
            "0",
            "--no-status",
        ])
        .args([
            "--osc",
            &format!("127.0.0.1:{port}"),
            "--out",
            &out_path.display().to_string(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (clip, report) = moodcast::formats::read_clip(&out_path, &Default::default()).unwrap();
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    assert_eq!(clip.frames.len(), 154);
    let (orig, _) = moodcast::formats::read_clip(
        Path::new(&fixture("kinect-v2/Ges01_wavehand.csv")),
        &Default::default(),
    )
    .unwrap();
    for (a, b) in clip.frames.iter().zip(&orig.frames) {
        assert_eq!(a.bodies[0].joints, b.bodies[0].joints);
    }
}

#[test]
fn inspect_and_convert_work_on_the_fixtures() {
    let out = moodcast()
        .args(["inspect", &fixture("kinect-v2/Rec01_joints.csv")])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("25 joints") && text.contains("frames:") && text.contains("inferred"),
        "{text}"
    );
    let out = moodcast()
        .args([
            "inspect",
            &fixture("bandai-namco/dataset-1_walk-left_normal_001.bvh"),
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("class:     whole-body"), "{text}");
    let period_line = text
        .lines()
        .find(|l| l.starts_with("period:"))
        .expect("a period line");
    let seconds: f64 = period_line
        .split_whitespace()
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (1.0..1.25).contains(&seconds),
        "a walk cycle of about 1.1 s: {period_line}"
    );
    let dir = tempfile::tempdir().unwrap();
    for ext in ["mcr", "csv"] {
        let dst = dir.path().join(format!("bow.{ext}"));
        let out = moodcast()
            .args([
                "convert",
                &fixture("bandai-namco/dataset-1_bow_normal_001.bvh"),
                &dst.display().to_string(),
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let out = moodcast()
            .args(["inspect", "--json", &dst.display().to_string()])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["frames"], 138, "{ext}");
    }
}

#[test]
fn ctrl_c_shuts_a_looped_stream_down_cleanly_with_a_summary() {
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let stats = tempfile::NamedTempFile::new().unwrap();
    let child = moodcast()
        .args([
            "stream",
            "--source",
            &fixture("kinect-v2/Ges01_wavehand.csv"),
            "--loop",
            "--no-status",
        ])
        .args(["--osc", &format!("127.0.0.1:{port}")])
        .args(["--stats-json", &stats.path().display().to_string()])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(800));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let t = Instant::now();
    let out = child.wait_with_output().unwrap();
    assert!(
        t.elapsed() < Duration::from_secs(5),
        "shutdown took {:?}",
        t.elapsed()
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("frames captured"),
        "the summary is printed: {err}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(stats.path()).unwrap()).unwrap();
    assert_eq!(summary["interrupted"], true);
    let sent = summary["telemetry"]["sent"].as_u64().unwrap();
    assert!(
        (10..=40).contains(&sent),
        "about 0.8 s at 30 fps, got {sent}"
    );
    assert_eq!(
        summary["telemetry"]["captured"],
        summary["telemetry"]["sent"]
    );
}
