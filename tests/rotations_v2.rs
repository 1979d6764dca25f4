//! Engine v2 on real data: the rotation representation gives every clip back, the feet
//! stay planted, and bad input is an error that names what is missing.

use moodcast::formats::{ReadOptions, read_clip};
use moodcast::skeleton::{Clip, JointInfo, KinectJoint, Skeleton, SkeletonKind};
use moodcast::style::model::StyleModel;
use moodcast::style::v2::feet::{Leg, contacts, median_contact_speed};
use moodcast::style::v2::transfer::{V2Options, round_trip_error_m, stylize_clip};
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

fn files_under(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files_under(&p, ext));
        } else if p.extension().is_some_and(|x| x == ext) {
            out.push(p);
        }
    }
    out.sort();
    out
}

fn read(p: &Path) -> Clip {
    read_clip(p, &ReadOptions::default()).unwrap().0
}

#[test]
fn the_round_trip_gives_every_clip_back_within_a_micrometre() {
    let mut clips = files_under(&fixtures(), "bvh");
    clips.extend(files_under(&fixtures(), "csv"));
    if let Some(data) = moodcast::testdata::shared_data() {
        clips.extend(files_under(&data.join("bandai-namco-dataset-1"), "bvh"));
        clips.extend(files_under(&data.join("kinect-v2-labanotation"), "csv"));
    }
    let mut worst = (0.0f64, String::new());
    for p in &clips {
        let e = round_trip_error_m(&read(p)).unwrap();
        if e > worst.0 {
            worst = (e, p.display().to_string());
        }
    }
    println!(
        "{} clips, worst round trip {:.3e} m ({})",
        clips.len(),
        worst.0,
        worst.1
    );
    assert!(clips.len() >= 10);
    assert!(worst.0 < 1e-6, "{worst:?}");
}

/// The median ankle speed during the input's contacts, input and output (m/s), over both
/// feet; the output's contacts are those of the input frames each output frame shows.
fn contact_speeds(input: &Clip, output: &Clip) -> (f64, f64) {
    let legs = Leg::of(&input.skeleton);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let times = |c: &Clip| c.frames.iter().map(|f| f.time_us).collect::<Vec<_>>();
    let (ti, to) = (times(input), times(output));
    let ratio = (ti[ti.len() - 1] - ti[0]) as f64 / (to[to.len() - 1] - to[0]) as f64;
    for leg in &legs {
        let ankle = |c: &Clip| {
            c.frames
                .iter()
                .map(|f| f.bodies[0].joints[leg.ankle].position)
                .collect::<Vec<_>>()
        };
        let on = contacts(&ankle(input), &ti);
        let on_out: Vec<bool> = to
            .iter()
            .map(|&t| {
                let src = ti[0] as f64 + (t - to[0]) as f64 * ratio;
                let i = ti.partition_point(|&x| (x as f64) < src).min(on.len() - 1);
                on[i]
            })
            .collect();
        a.push(median_contact_speed(&ankle(input), &ti, &on).unwrap());
        b.push(median_contact_speed(&ankle(output), &to, &on_out).unwrap());
    }
    (
        a.iter().sum::<f64>() / a.len() as f64,
        b.iter().sum::<f64>() / b.len() as f64,
    )
}

#[test]
fn feet_stay_planted_during_the_inputs_contacts() {
    let mut walks = vec![fixtures().join("bandai-namco/dataset-1_walk-left_normal_001.bvh")];
    if let Some(data) = moodcast::testdata::shared_data() {
        let d = data.join("bandai-namco-dataset-1/data");
        for a in ["walk-left", "walk-right", "bow", "bye", "guide", "byebye"] {
            walks.push(d.join(format!("dataset-1_{a}_normal_001.bvh")));
        }
    }
    for p in &walks {
        let input = read(p);
        for style in ["angry", "happy", "sad", "old", "tired"] {
            let model = StyleModel::builtin(style).unwrap();
            let (out, _, _) = stylize_clip(&input, &model, &V2Options::default()).unwrap();
            let (vin, vout) = contact_speeds(&input, &out);
            let (free, _, _) = stylize_clip(
                &input,
                &model,
                &V2Options {
                    plant_feet: false,
                    ..V2Options::default()
                },
            )
            .unwrap();
            let (_, vfree) = contact_speeds(&input, &free);
            println!(
                "{} {style}: contact ankle speed input {vin:.3} m/s, output {vout:.3}, without IK {vfree:.3}",
                p.file_name().unwrap().to_string_lossy()
            );
            assert!(
                vout <= vin + 0.05,
                "{} {style}: {vout} vs {vin}",
                p.display()
            );
            for f in &out.frames {
                assert!(f.bodies[0].joints.iter().all(|j| j.position.is_finite()));
            }
        }
    }
}

#[test]
fn a_skeleton_without_hips_is_an_error_that_names_them() {
    let joints = vec![
        JointInfo {
            name: "root".into(),
            parent: None,
            kinect: Some(KinectJoint::SpineBase),
        },
        JointInfo {
            name: "chest".into(),
            parent: Some(0),
            kinect: Some(KinectJoint::SpineShoulder),
        },
    ];
    let sk = std::sync::Arc::new(Skeleton::new(SkeletonKind::Other, "two", joints).unwrap());
    let clip = Clip::single_body(
        sk,
        30.0,
        0,
        "two-joints.mcr",
        (0..40).map(|i| {
            (
                i * 33_333,
                vec![
                    moodcast::skeleton::Joint::tracked(glam::DVec3::new(0.0, 1.0, 2.0)),
                    moodcast::skeleton::Joint::tracked(glam::DVec3::new(0.0, 1.5, 2.0)),
                ],
            )
        }),
    );
    let model = StyleModel::builtin("sad").unwrap();
    let e = stylize_clip(&clip, &model, &V2Options::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("two-joints.mcr") && e.contains("HipLeft") && e.contains("joint map"),
        "{e}"
    );
}

#[test]
fn every_shared_and_bundled_clip_stylizes_to_finite_motion() {
    let mut clips = files_under(&fixtures(), "bvh");
    clips.extend(files_under(&fixtures(), "csv"));
    if let Some(data) = moodcast::testdata::shared_data() {
        clips.extend(files_under(&data.join("bandai-namco-dataset-1"), "bvh"));
        clips.extend(files_under(&data.join("kinect-v2-labanotation"), "csv"));
    }
    let styles = ["angry", "sad", "giant"];
    for (i, p) in clips.iter().enumerate() {
        let input = read(p);
        let model = StyleModel::builtin(styles[i % styles.len()]).unwrap();
        let (out, bodies, _) = stylize_clip(&input, &model, &V2Options::default())
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert_eq!(bodies.len(), input.body_ids().len());
        assert!(!out.frames.is_empty());
        for f in &out.frames {
            for b in &f.bodies {
                assert!(
                    b.joints.iter().all(|j| j.position.is_finite()),
                    "{}: frame {}",
                    p.display(),
                    f.seq
                );
            }
        }
        // Times rise strictly, at the clip's rate when retimed.
        assert!(out.frames.windows(2).all(|w| w[1].time_us > w[0].time_us));
    }
}

#[test]
fn a_retimed_clip_goes_through_every_writer_and_extend() {
    let dir = tempfile::tempdir().unwrap();
    let input = read(&fixtures().join("bandai-namco/dataset-1_walk-left_normal_001.bvh"));
    let model = StyleModel::builtin("sad").unwrap();
    let (out, bodies, _) = stylize_clip(&input, &model, &V2Options::default()).unwrap();
    assert!(bodies[0].tempo < 0.9, "{:?}", bodies[0]);
    assert!(out.frames.len() > input.frames.len() + 10);
    for ext in ["mcr", "csv", "bvh"] {
        let p = dir.path().join(format!("sad.{ext}"));
        moodcast::formats::write_clip(&p, &out).unwrap();
        let back = read(&p);
        assert_eq!(back.frames.len(), out.frames.len(), "{ext}");
        let d = back.duration_s() - out.duration_s();
        assert!(
            d.abs() < 0.01,
            "{ext}: {} s vs {} s",
            back.duration_s(),
            out.duration_s()
        );
    }
    // `extend` loops the slower walk to 12 s.
    let p = dir.path().join("sad.mcr");
    let long = dir.path().join("sad-12s.mcr");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_moodcast"))
        .arg("extend")
        .arg(&p)
        .args(["--duration", "12s", "--out"])
        .arg(&long)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let long = read(&long);
    assert!(
        (long.duration_s() - 12.0).abs() < 0.1,
        "{}",
        long.duration_s()
    );
}

/// A walk whose nearest training actions are gestures (walk-left and walk-right left
/// out, as the new-performer protocol does) still changes its pace as the style's
/// walking action nearest its stride rate does (walk-back): sad slows it and shortens
/// its travel, more than angry; with `walk_tempo` off it keeps its pace (issue 20).
#[test]
fn a_walk_styled_like_a_gesture_takes_the_pace_of_the_styles_walks() {
    let input = read(&fixtures().join("bandai-namco/dataset-1_walk-left_normal_001.bvh"));
    let excluded = vec!["walk-left".to_string(), "walk-right".to_string()];
    let run = |style: &str, walk_tempo: bool| {
        let model = StyleModel::builtin(style).unwrap();
        let options = V2Options {
            excluded_actions: excluded.clone(),
            walk_tempo,
            ..V2Options::default()
        };
        let (_, bodies, _) = stylize_clip(&input, &model, &options).unwrap();
        bodies[0].clone()
    };
    let sad = run("sad", true);
    assert!(
        sad.chosen_actions().iter().all(|a| !a.starts_with("walk")),
        "{sad:?}"
    );
    assert!(sad.tempo < 0.95, "{sad:?}");
    assert!(sad.tempo * sad.travel_scale < 0.8, "{sad:?}");
    let angry = run("angry", true);
    assert!(sad.tempo < angry.tempo, "{sad:?} {angry:?}");
    let kept = run("sad", false);
    assert_eq!((kept.tempo, kept.travel_scale), (1.0, 1.0), "{kept:?}");
}
