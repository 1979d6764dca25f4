//! `moodcast stream` with a style, whole command: the stylized frames written with
//! `--out` are delayed by d frames and finite, the summary reports d and the stage's
//! counters, and the style flags are checked with the config key in the error.

mod cli_support;
use cli_support::{fast_replay, fixture, moodcast, succeeds};

use std::net::UdpSocket;
use std::path::Path;

#[test]
fn a_styled_stream_is_delayed_by_d_finite_and_reported() {
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let dir = tempfile::tempdir().unwrap();
    let (out_path, stats) = (dir.path().join("sent.mcr"), dir.path().join("stats.json"));
    let input = fixture("kinect-v2/Ges01_wavehand.csv");
    succeeds(
        moodcast()
            .args(["stream", "--source", &input, "--speed", "0", "--no-status"])
            .args([
                "--emotion",
                "happy",
                "--latency",
                "2",
                "--filter",
                "--control-port",
                "0",
            ])
            .args(["--osc", &format!("127.0.0.1:{port}")])
            .args(["--out", &out_path.display().to_string()])
            .args(["--stats-json", &stats.display().to_string()]),
    );
    let (sent, _) = moodcast::formats::read_clip(&out_path, &Default::default()).unwrap();
    let (orig, _) = moodcast::formats::read_clip(Path::new(&input), &Default::default()).unwrap();
    // d = 2 more frames than the input: after the source ends, two empty frames one
    // period apart let the last two frames of motion out.
    assert_eq!(sent.frames.len(), orig.frames.len() + 2);
    let last = orig.frames.last().unwrap().time_us;
    for (i, s) in sent.frames.iter().enumerate() {
        let time_us = match orig.frames.get(i) {
            Some(o) => o.time_us,
            None => last + ((i + 1 - orig.frames.len()) as f64 * 1e6 / orig.rate_hz).round() as i64,
        };
        assert_eq!(s.time_us, time_us, "frame {i} keeps its time");
        assert_eq!(
            s.bodies.len(),
            usize::from(i >= 2),
            "frame {i}: the body shows d = 2 frames late"
        );
        for b in &s.bodies {
            assert_eq!(b.joints.len(), 25);
            assert!(b.joints.iter().all(|j| j.position.is_finite()), "frame {i}");
        }
    }
    // Styled: the positions differ from the input of two frames earlier.
    let moved: f64 = sent.frames[120].bodies[0]
        .joints
        .iter()
        .zip(&orig.frames[118].bodies[0].joints)
        .map(|(a, b)| a.position.distance(b.position))
        .sum();
    assert!(moved > 0.01, "{moved}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(summary["algorithmic_latency_frames"], 2);
    let stage = summary["stage"].as_str().unwrap();
    assert!(
        stage.contains("happy") && stage.contains("d = 2") && stage.contains("One Euro"),
        "{stage}"
    );
    let t = &summary["telemetry"];
    assert_eq!(t["bodies_started"], 1, "{t}");
    assert_eq!(
        (t["captured"].as_u64(), t["sent"].as_u64()),
        (Some(154), Some(156))
    );
    assert_eq!(t["flushed"], 2, "{t}");
    assert!(
        t["joints_held"].as_u64().unwrap() > 0,
        "the fixture has inferred joints: {t}"
    );
    for key in [
        "control_malformed",
        "control_rejected",
        "control_dropped",
        "bodies_released",
        "bodies_rejected",
    ] {
        assert_eq!(t[key], 0, "{key}: {t}");
    }
}

#[test]
fn style_flags_out_of_range_name_their_config_key() {
    for (flags, key) in [
        (
            vec!["--emotion", "angry", "--latency", "60"],
            "style.latency_frames",
        ),
        (
            vec!["--emotion", "angry", "--analysis-window", "kaiser"],
            "style.analysis_window",
        ),
        (vec!["--emotion", "angry", "--mode", "loud"], "style.mode"),
        (
            vec!["--emotion", "angry", "--crossfade", "-1"],
            "style.crossfade_s",
        ),
        (
            vec!["--emotion", "angry", "--window", "0.05"],
            "style.window_s",
        ),
        (vec!["--emotion", "fear"], "fear"),
    ] {
        let out = fast_replay()
            .args(["--control-port", "0"])
            .args(&flags)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{flags:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(key), "{flags:?}: {err}");
    }
}
