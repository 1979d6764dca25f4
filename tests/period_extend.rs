//! `moodcast extend` on a real walk (fixtures/, Bandai Namco, CC BY-NC 4.0): the requested
//! length, no joint jump at the seams beyond the clip's own fastest motion, bone lengths
//! kept, the walk keeps walking; clear refusals for clips and arguments it cannot use.

use moodcast::formats::{ReadOptions, read_clip};
use moodcast::post::bones::BoneRestorer;
use moodcast::skeleton::{BodyFrame, Clip};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fixture(name: &str) -> PathBuf {
    moodcast::testdata::fixtures()
        .join("bandai-namco")
        .join(name)
}

fn moodcast(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_moodcast"))
        .args(args)
        .output()
        .unwrap()
}

fn read(path: &Path) -> Clip {
    read_clip(path, &ReadOptions::default()).unwrap().0
}

/// Per joint, the largest distance it moves between consecutive frames, metres.
fn max_steps(clip: &Clip) -> Vec<f64> {
    let mut out = vec![0.0f64; clip.skeleton.len()];
    for w in clip.frames.windows(2) {
        for (j, (a, b)) in w[0].bodies[0]
            .joints
            .iter()
            .zip(&w[1].bodies[0].joints)
            .enumerate()
        {
            out[j] = out[j].max(a.position.distance(b.position));
        }
    }
    out
}

#[test]
fn extends_a_walk_to_thirty_seconds_seamlessly() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("dataset-1_walk-left_normal_001.bvh");
    let out = dir.path().join("walk-30s.mcr");
    let run = moodcast(&[
        "extend",
        input.to_str().unwrap(),
        "--duration",
        "30s",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("period 1.1"), "{stdout}");

    let original = read(&input);
    let looped = read(&out);
    assert_eq!(looped.frames.len(), 900);
    assert!((looped.frames.len() as f64 / looped.rate_hz - 30.0).abs() < 1e-3);
    // No jump: no joint moves faster than the same joint ever does in the original (up
    // to the recording's written precision, 10 µm), nor faster than the fastest joint.
    let (a, b) = (max_steps(&original), max_steps(&looped));
    let fastest = a.iter().copied().fold(0.0, f64::max);
    for (j, (a, b)) in a.iter().zip(&b).enumerate() {
        let name = &original.skeleton.joints()[j].name;
        if name == "joint_Root" {
            // The ground root is world-fixed in the original and follows the walk here.
            assert!(*b <= fastest, "{name}: {b} m per frame");
            continue;
        }
        assert!(
            b <= &(a + 1e-5),
            "{name}: looped clip moves {b} m in a frame, the original at most {a} m"
        );
    }
    // Bones: the same lengths as the original's (rigid motion capture).
    let restorer = BoneRestorer::new(&original.skeleton);
    let first = &original.frames[0].bodies[0].joints;
    for f in &looped.frames {
        let j = &f.bodies[0].joints;
        for &(p, c) in restorer.bones() {
            let l0 = first[p].position.distance(first[c].position);
            let l = j[p].position.distance(j[c].position);
            assert!((l - l0).abs() < 1e-6, "bone {p}-{c}: {l} vs {l0}");
        }
    }
    // The walk goes on at its own speed: the pelvis covers speed × 30 s.
    let sk = &original.skeleton;
    let pelvis = |c: &Clip, i: usize| BodyFrame::pelvis(sk, &c.frames[i].bodies[0]).unwrap();
    let horizontal = |v: glam::DVec3| (v.x * v.x + v.z * v.z).sqrt();
    let n = original.frames.len() - 1;
    let speed = horizontal(pelvis(&original, n) - pelvis(&original, 0)) / original.duration_s();
    let travelled = horizontal(pelvis(&looped, 899) - pelvis(&looped, 0));
    assert!(
        (travelled / looped.duration_s() - speed).abs() < 0.1 * speed,
        "travelled {travelled} m in 30 s; the original walks {speed} m/s"
    );
}

#[test]
fn frames_and_minutes_and_csv_out() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("dataset-1_walk-left_happy_001.bvh");
    for (duration, file, frames) in [
        ("900f", "a.csv", 900),
        ("0.5m", "b.mcr", 900),
        ("250ms", "c.mcr", 8),
    ] {
        let out = dir.path().join(file);
        let run = moodcast(&[
            "extend",
            input.to_str().unwrap(),
            "-d",
            duration,
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        assert_eq!(read(&out).frames.len(), frames, "{duration}");
    }
}

#[test]
fn refuses_what_it_cannot_loop() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.mcr");
    // A bow does not repeat.
    let run = moodcast(&[
        "extend",
        fixture("dataset-1_bow_normal_001.bvh").to_str().unwrap(),
        "--duration",
        "30s",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(
        err.contains("not cyclic") && err.contains("bow_normal"),
        "{err}"
    );
    assert!(!out.exists());
    // A duration without a unit.
    let walk = fixture("dataset-1_walk-left_normal_001.bvh");
    let run = moodcast(&[
        "extend",
        walk.to_str().unwrap(),
        "--duration",
        "30",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(
        err.contains("30s (seconds)") && err.contains("900f (frames)"),
        "{err}"
    );
    // BVH out.
    let bvh = dir.path().join("x.bvh");
    let run = moodcast(&[
        "extend",
        walk.to_str().unwrap(),
        "--duration",
        "3s",
        "--out",
        bvh.to_str().unwrap(),
    ]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains(".mcr"));
    // An empty file.
    let empty = dir.path().join("empty.mcr");
    std::fs::write(&empty, "").unwrap();
    let run = moodcast(&[
        "extend",
        empty.to_str().unwrap(),
        "--duration",
        "3s",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && err.contains("empty.mcr"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}
