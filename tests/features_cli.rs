//! `moodcast features` on real files (fixtures/: Kinect v2 CSV, MIT; Bandai Namco BVH,
//! CC BY-NC 4.0) and on clips it can only partly measure or not at all.

use glam::DVec3;
use moodcast::formats::write_clip;
use moodcast::skeleton::{
    Body, Clip, Frame, Joint, JointInfo, KinectJoint, Skeleton, SkeletonKind, StyleTag,
};
use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::Arc;

fn moodcast(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_moodcast"))
        .args(args)
        .output()
        .unwrap()
}

fn fixture(dir: &str, name: &str) -> String {
    moodcast::testdata::fixtures()
        .join(dir)
        .join(name)
        .display()
        .to_string()
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn a_kinect_recording_has_every_cue() {
    let v = json(&moodcast(&[
        "features",
        &fixture("kinect-v2", "Ges01_wavehand.csv"),
        "--json",
    ]));
    for key in [
        "walking_speed_m_s",
        "elbow_angle_mean_deg",
        "elbow_angle_range_deg",
        "elbow_extension_velocity_deg_s",
        "wrist_speed_m_s",
        "head_inclination_deg",
        "trunk_inclination_deg",
        "hand_spread_m",
        "hand_reach_m",
        "hand_height_m",
        "pelvis_bounce_m",
    ] {
        assert!(v[key].is_f64(), "{key}: {}", v[key]);
    }
    // A standing wave: the hand moves, the body does not walk.
    assert!(v["walking_speed_m_s"].as_f64().unwrap() < 0.3, "{v}");
    assert!(v["wrist_speed_m_s"].as_f64().unwrap() > 0.1, "{v}");
    assert!(v["elbow_angle_range_deg"].as_f64().unwrap() > 20.0, "{v}");
}

#[test]
fn a_sad_walk_is_slower_and_more_bowed_than_a_neutral_one() {
    let (neutral, sad) = (
        fixture("bandai-namco", "dataset-1_walk-left_normal_001.bvh"),
        fixture("bandai-namco", "dataset-1_walk-left_sad_001.bvh"),
    );
    let v = json(&moodcast(&[
        "features",
        &neutral,
        "--compare",
        &sad,
        "--json",
    ]));
    let change = |cue: &str| {
        v["changes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["cue"] == cue)
            .unwrap()["change"]
            .as_f64()
            .unwrap()
    };
    assert!(change("walking_speed") < -0.3, "{v}");
    assert!(change("wrist_speed") < 0.0, "{v}");
    assert!(change("trunk_inclination") > 10.0, "{v}");
    assert!(change("head_inclination") > 10.0, "{v}");
    let speed = v["a"]["walking_speed_m_s"].as_f64().unwrap();
    assert!((0.8..1.5).contains(&speed), "{speed}");
    // The table prints both, the change and the percentage.
    let table = moodcast(&["features", &neutral, "--compare", &sad]);
    let text = String::from_utf8_lossy(&table.stdout);
    assert!(table.status.success());
    assert!(
        text.contains("walking speed") && text.contains('%') && text.contains("B-A"),
        "{text}"
    );
}

/// A clip whose skeleton has a trunk, a head and legs but no arms, walking at 1 m/s.
fn armless(frames: usize) -> Clip {
    let joints = [
        (KinectJoint::SpineBase, None, DVec3::new(0.0, 1.0, 0.0)),
        (KinectJoint::HipLeft, Some(0), DVec3::new(-0.1, 0.95, 0.0)),
        (KinectJoint::HipRight, Some(0), DVec3::new(0.1, 0.95, 0.0)),
        (KinectJoint::KneeLeft, Some(1), DVec3::new(-0.1, 0.5, 0.0)),
        (KinectJoint::KneeRight, Some(2), DVec3::new(0.1, 0.5, 0.0)),
        (
            KinectJoint::SpineShoulder,
            Some(0),
            DVec3::new(0.0, 1.45, 0.0),
        ),
        (KinectJoint::Head, Some(5), DVec3::new(0.0, 1.65, 0.0)),
    ];
    let skeleton = Skeleton::new(
        SkeletonKind::Other,
        "armless",
        joints
            .iter()
            .map(|&(k, parent, _)| JointInfo {
                name: k.name().into(),
                parent,
                kinect: Some(k),
            })
            .collect(),
    )
    .unwrap();
    Clip {
        skeleton: Arc::new(skeleton),
        frames: (0..frames)
            .map(|i| {
                let t = i as f64 / 30.0;
                Frame {
                    time_us: (t * 1e6).round() as i64,
                    seq: i as u64,
                    bodies: vec![Body {
                        id: 1,
                        joints: joints
                            .iter()
                            .map(|&(_, _, p)| Joint::tracked(p + DVec3::NEG_Z * t))
                            .collect(),
                    }],
                    captured: None,
                    style: StyleTag::default(),
                }
            })
            .collect(),
        rate_hz: 30.0,
        source: "armless".into(),
    }
}

fn write(dir: &tempfile::TempDir, name: &str, clip: &Clip) -> PathBuf {
    let path = dir.path().join(name);
    write_clip(&path, clip).unwrap();
    path
}

#[test]
fn a_skeleton_without_arms_gives_the_cues_it_can() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(&dir, "armless.mcr", &armless(30));
    let v = json(&moodcast(&["features", path.to_str().unwrap(), "--json"]));
    assert!(
        (v["walking_speed_m_s"].as_f64().unwrap() - 1.0).abs() < 1e-3,
        "{v}"
    );
    assert!(
        v["trunk_inclination_deg"].is_f64() && v["head_inclination_deg"].is_f64(),
        "{v}"
    );
    for key in [
        "elbow_angle_mean_deg",
        "wrist_speed_m_s",
        "hand_height_m",
        "hand_reach_m",
    ] {
        assert!(v[key].is_null(), "{key}: {v}");
    }
    let table = moodcast(&["features", path.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&table.stdout).contains(" - deg"));
}

#[test]
fn too_short_empty_and_broken_clips_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let one = write(&dir, "one.mcr", &armless(1));
    let out = moodcast(&["features", one.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("1 frame(s)") && err.contains("at least 2"),
        "{err}"
    );
    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, "").unwrap();
    let nan = dir.path().join("nan.csv");
    let line = format!("0,{}\n", "nan,0,0,2,".repeat(25));
    std::fs::write(&nan, line).unwrap();
    for path in [&empty, &nan] {
        let out = moodcast(&["features", path.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{}", path.display());
        assert!(err.contains(&path.display().to_string()), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let out = moodcast(&[
        "features",
        one.to_str().unwrap(),
        "--compare",
        "/nonexistent/x.bvh",
    ]);
    assert!(!out.status.success());
}
