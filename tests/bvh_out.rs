//! BVH out: a BVH written from a real Kinect v2 recording re-reads through moodcast's own
//! BVH reader and an independent one (PyPI `bvhio`) to joint positions within 1 cm of
//! the input (interpolated at the written frame times, the half turn that makes the
//! performer face +Z undone); `convert IN x.bvh` writes it.

use glam::DVec3;
use moodcast::formats::bvh_write::{
    BvhUnit, BvhWriteOptions, BvhWriteReport, RotationOrder, write_file,
};
use moodcast::formats::{ReadOptions, read_clip};
use moodcast::skeleton::{Clip, KinectJoint, TrackingState};
use std::path::{Path, PathBuf};
use std::process::Command;

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/kinect-v2/Ges01_wavehand.csv")
}

/// The input position of Kinect joint `k` at `t_us`, linearly interpolated (`None` when
/// either neighbour does not track it).
fn input_at(clip: &Clip, k: KinectJoint, t_us: i64) -> Option<DVec3> {
    let j = clip.skeleton.kinect_index(k)?;
    let f = &clip.frames;
    let i = f.iter().rposition(|fr| fr.time_us <= t_us)?;
    let a = f[i].bodies.first()?.joints.get(j)?;
    if a.state == TrackingState::NotTracked {
        return None;
    }
    if i + 1 == f.len() || f[i].time_us == t_us {
        return Some(a.position);
    }
    let b = f[i + 1].bodies.first()?.joints.get(j)?;
    if b.state == TrackingState::NotTracked {
        return None;
    }
    let w = (t_us - f[i].time_us) as f64 / (f[i + 1].time_us - f[i].time_us) as f64;
    Some(a.position.lerp(b.position, w))
}

/// A position read from a written BVH in the input's world: the half turn undone (the
/// writer turns a performer facing the sensor to face +Z), the floor added back.
fn unturn(p: DVec3, report: &BvhWriteReport) -> DVec3 {
    let p = if report.turned {
        DVec3::new(-p.x, p.y, -p.z)
    } else {
        p
    };
    p + DVec3::new(0.0, report.floor_offset_m, 0.0)
}

/// Errors (m) between every Kinect joint of `back` (a re-read BVH, see [`unturn`]) and
/// the input at the same times: (max, median, count).
fn errors(
    input: &Clip,
    back: &Clip,
    report: &BvhWriteReport,
    time_offset_us: i64,
) -> (f64, f64, usize) {
    let mut e = Vec::new();
    for f in &back.frames {
        let t = f.time_us + time_offset_us;
        let body = &f.bodies[0];
        for k in KinectJoint::ALL {
            let Some(j) = back.skeleton.kinect_index(k) else {
                continue;
            };
            let Some(want) = input_at(input, k, t) else {
                continue;
            };
            let got = unturn(body.joints[j].position, report);
            e.push((got - want).length());
        }
    }
    e.sort_by(f64::total_cmp);
    (*e.last().unwrap(), e[e.len() / 2], e.len())
}

/// Reads a written BVH back with moodcast's reader. The rig's CMU-style names make the
/// reader pick its `cmu` joint map, whose unit is CMU's (0.0564 m), so the file's unit is
/// given explicitly (as `--unit` does on the command line).
fn reread(path: &Path, unit: BvhUnit) -> Clip {
    let options = ReadOptions {
        bvh_unit_m: Some(1.0 / unit.per_metre()),
        ..ReadOptions::default()
    };
    read_clip(path, &options).unwrap().0
}

#[test]
fn a_bvh_from_kinect_rereads_through_moodcasts_reader_within_1_cm() {
    let (input, _) = read_clip(&fixture(), &ReadOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (name, options) in [
        ("exact.bvh", BvhWriteOptions::default()),
        (
            "exact-m-xyz.bvh",
            BvhWriteOptions {
                unit: BvhUnit::Metres,
                order: RotationOrder::Xyz,
                ..BvhWriteOptions::default()
            },
        ),
        (
            "rigid.bvh",
            BvhWriteOptions {
                rigid: true,
                ..BvhWriteOptions::default()
            },
        ),
    ] {
        let path = dir.path().join(name);
        let report = write_file(&path, &input, &options).unwrap();
        let back = reread(&path, options.unit);
        assert_eq!(back.frames.len(), report.frames);
        assert!(
            back.skeleton
                .kinect_index(KinectJoint::ThumbRight)
                .is_some(),
            "the cmu map is detected"
        );
        let t0 = input.frames[0].time_us - back.frames[0].time_us;
        assert!(report.turned, "a Kinect recording faces the sensor (-Z)");
        let (max, median, n) = errors(&input, &back, &report, t0);
        eprintln!(
            "{name}: {n} joint positions, error max {:.2} mm, median {:.2} mm",
            max * 1e3,
            median * 1e3
        );
        assert!(n > 100 * 20, "{n}");
        if !options.rigid {
            assert!(max < 0.01, "{name}: max error {max} m");
        } else {
            // Rigid bones (median lengths): off by how much each frame's Kinect bone
            // lengths differ from the medians along the chain (up to 9 cm here).
            assert!(
                median < 0.015 && max < 0.12,
                "{name}: median {median} m, max {max} m"
            );
        }
    }
}

/// bvhio (PyPI): prints the world position of every joint of every frame as JSON.
const BVHIO_READER: &str = r#"
import json, sys
import bvhio
root = bvhio.readAsHierarchy(sys.argv[1])
joints = [j for j, _, _ in root.layout()]
frames = root.getKeyframeRange()[1] + 1
for f in range(frames):
    root.loadPose(f)
    print(json.dumps({j.Name: [j.PositionWorld.x, j.PositionWorld.y, j.PositionWorld.z] for j in joints}))
"#;

#[test]
fn an_independent_reader_bvhio_reads_the_same_positions() {
    let ok = Command::new("python3")
        .args(["-c", "import bvhio"])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("bvhio is missing but CI=true: pip install bvhio");
        }
        eprintln!("skipping: bvhio is not installed (pip install bvhio)");
        return;
    }
    let (input, _) = read_clip(&fixture(), &ReadOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (name, options) in [
        ("exact.bvh", BvhWriteOptions::default()),
        (
            "rigid-xyz.bvh",
            BvhWriteOptions {
                rigid: true,
                order: RotationOrder::Xyz,
                ..BvhWriteOptions::default()
            },
        ),
    ] {
        let path = dir.path().join(name);
        let report = write_file(&path, &input, &options).unwrap();
        let out = Command::new("python3")
            .args(["-c", BVHIO_READER, path.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "bvhio failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let frames: Vec<serde_json::Value> = String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(frames.len(), report.frames, "{name}");
        let ours = reread(&path, options.unit);
        let mut worst_vs_ours: f64 = 0.0;
        for (f, theirs) in ours.frames.iter().zip(&frames) {
            for (i, info) in ours.skeleton.joints().iter().enumerate() {
                let Some(p) = theirs.get(&info.name) else {
                    continue;
                };
                let p = DVec3::new(
                    p[0].as_f64().unwrap(),
                    p[1].as_f64().unwrap(),
                    p[2].as_f64().unwrap(),
                ) * 0.01;
                worst_vs_ours = worst_vs_ours.max((p - f.bodies[0].joints[i].position).length());
            }
        }
        eprintln!(
            "{name}: bvhio and moodcast's reader agree within {:.4} mm",
            worst_vs_ours * 1e3
        );
        assert!(worst_vs_ours < 1e-4, "{name}: {worst_vs_ours} m");
        if !options.rigid {
            // And bvhio's positions are within 1 cm of the recording.
            let mut worst: f64 = 0.0;
            let t_first = input.frames[0].time_us;
            for (k, theirs) in frames.iter().enumerate() {
                let t = t_first + (k as f64 * report.frame_time_s * 1e6).round() as i64;
                for kj in KinectJoint::ALL {
                    let Some(j) = ours.skeleton.kinect_index(kj) else {
                        continue;
                    };
                    let Some(want) = input_at(&input, kj, t) else {
                        continue;
                    };
                    let p = &theirs[&ours.skeleton.joints()[j].name];
                    let got = unturn(
                        DVec3::new(
                            p[0].as_f64().unwrap(),
                            p[1].as_f64().unwrap(),
                            p[2].as_f64().unwrap(),
                        ) * 0.01,
                        &report,
                    );
                    worst = worst.max((got - want).length());
                }
            }
            eprintln!(
                "{name}: bvhio positions within {:.3} mm of the recording",
                worst * 1e3
            );
            assert!(worst < 0.01, "{worst}");
        }
    }
}

#[test]
fn convert_writes_a_bvh_from_a_kinect_recording() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("wave.bvh");
    let run = Command::new(env!("CARGO_BIN_EXE_moodcast"))
        .args([
            "convert",
            fixture().to_str().unwrap(),
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "convert failed: {help}");
    let back = reread(&out, BvhUnit::Centimetres);
    assert!(back.frames.len() > 100);
    assert!(
        back.skeleton
            .kinect_index(KinectJoint::HandTipLeft)
            .is_some()
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("HIERARCHY\nROOT Hips\n") && text.contains("MOTION\nFrames: "));
}
