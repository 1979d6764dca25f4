//! `moodcast stylize` and `moodcast learn` as a user runs them, on the real fixture clips.

use moodcast::formats::{ReadOptions, read_clip, write_clip};
use moodcast::skeleton::{Body, Clip, Frame, Joint, Skeleton};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fixture(path: &str) -> PathBuf {
    moodcast::testdata::fixtures().join(path)
}

/// Runs the binary; the writers get `--force`, as these tests write the same outputs
/// again (that an existing file needs it is `hardening_corpus`'s to check).
fn moodcast(args: &[&std::ffi::OsStr]) -> Output {
    let writes = args.first().is_some_and(|c| {
        ["stylize", "learn", "convert", "extend"]
            .map(std::ffi::OsStr::new)
            .contains(c)
    });
    Command::new(env!("CARGO_BIN_EXE_moodcast"))
        .args(args)
        .args(writes.then_some("--force"))
        .current_dir(std::env::temp_dir())
        .output()
        .unwrap()
}

fn run(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Output {
    let a: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_ref()).collect();
    moodcast(&a)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn read(path: &Path) -> Clip {
    read_clip(path, &ReadOptions::default()).unwrap().0
}

#[test]
fn stylize_bvh_kinect_csv_and_recordings_into_mcr_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    let walk = fixture("bandai-namco/dataset-1_walk-left_normal_001.bvh");
    let input = read(&walk);
    // BVH in, .mcr out: same skeleton, joint names, frames and times; joints moved.
    // Engine v2 (the default): the actions it used are named; an angry walk is quicker
    // (fewer frames at the same rate) unless --keep-timing.
    let v2 = dir.path().join("walk-angry-v2.mcr");
    let o = run(&[&"stylize", &walk, &"--emotion", &"angry", &"--out", &v2]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("like walk-left") && e.contains("tempo x1.1"),
        "{e}"
    );
    let quick = read(&v2);
    assert!(
        quick.frames.len() < input.frames.len() * 95 / 100,
        "{} frames from {}",
        quick.frames.len(),
        input.frames.len()
    );
    let kept = dir.path().join("walk-angry-kept.mcr");
    let o = run(&[
        &"stylize",
        &walk,
        &"--emotion",
        &"angry",
        &"--keep-timing",
        &"--out",
        &kept,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("tempo x1.000"), "{}", stderr(&o));
    let kept = read(&kept);
    assert_eq!(kept.frames.len(), input.frames.len());
    for (a, b) in input.frames.iter().zip(&kept.frames) {
        assert_eq!(a.time_us, b.time_us);
    }
    // The positional transfer (the default before engine v2).
    let mcr = dir.path().join("walk-angry.mcr");
    let o = run(&[
        &"stylize",
        &walk,
        &"--emotion",
        &"angry",
        &"--mode",
        &"positions",
        &"--out",
        &mcr,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("class whole-body"), "{}", stderr(&o));
    let out = read(&mcr);
    assert_eq!(
        out.skeleton.joint_names().collect::<Vec<_>>(),
        input.skeleton.joint_names().collect::<Vec<_>>()
    );
    assert_eq!(out.frames.len(), input.frames.len());
    let mut moved = 0.0f64;
    for (a, b) in input.frames.iter().zip(&out.frames) {
        assert_eq!(a.time_us, b.time_us);
        for (ja, jb) in a.bodies[0].joints.iter().zip(&b.bodies[0].joints) {
            moved = moved.max(ja.position.distance(jb.position));
        }
    }
    assert!(
        moved > 0.01 && moved < 0.5,
        "largest joint change {moved} m"
    );
    // .mcr in (the stylized clip), thesis mode, .csv out.
    let csv = dir.path().join("walk-angry-happy.csv");
    let o = run(&[
        &"stylize",
        &mcr,
        &"--emotion",
        &"happy",
        &"--mode",
        &"thesis",
        &"--intensity",
        &"0.5",
        &"--out",
        &csv,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(
        text.starts_with("time_s,body,joint_Root.x"),
        "{}",
        &text[..80.min(text.len())]
    );
    assert_eq!(text.lines().count(), input.frames.len() + 1);
    // Kinect v2 CSV in: an upper-body gesture, styled with the upper-body pairs.
    let wave = fixture("kinect-v2/Ges01_wavehand.csv");
    let sad = dir.path().join("wave-sad.mcr");
    let o = run(&[
        &"stylize",
        &wave,
        &"--emotion",
        &"sad",
        &"--mode",
        &"positions",
        &"--out",
        &sad,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("class upper-body"), "{}", stderr(&o));
    assert_eq!(read(&sad).frames.len(), read(&wave).frames.len());
    // ... and with engine v2, like the waving and pointing actions (not a walk).
    let o = run(&[&"stylize", &wave, &"--emotion", &"sad", &"--out", &sad]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        ["bye", "byebye", "guide"]
            .iter()
            .any(|a| e.contains(&format!("like {a}"))),
        "{e}"
    );
    // Intensity 0 writes the input's positions unchanged.
    let same = dir.path().join("same.mcr");
    let o = run(&[
        &"stylize",
        &walk,
        &"--emotion",
        &"sad",
        &"--intensity",
        &"0",
        &"--out",
        &same,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for (a, b) in input.frames.iter().zip(&read(&same).frames) {
        for (ja, jb) in a.bodies[0].joints.iter().zip(&b.bodies[0].joints) {
            assert!(ja.position.distance(jb.position) < 1e-6);
        }
    }
}

#[test]
fn stylize_refuses_bad_input_with_clear_messages() {
    let dir = tempfile::tempdir().unwrap();
    let walk = fixture("bandai-namco/dataset-1_walk-left_normal_001.bvh");
    let out = dir.path().join("out.mcr");
    // Unknown emotion: the known ones are listed, and how to make fear.
    let o = run(&[&"stylize", &walk, &"--emotion", &"fear", &"--out", &out]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("'fear'") && e.contains("angry, childish") && e.contains("moodcast learn"),
        "{e}"
    );
    // BVH out goes through the retargeting writer and reads back at the right size.
    let bvh = dir.path().join("x.bvh");
    let o = run(&[&"stylize", &walk, &"--emotion", &"angry", &"--out", &bvh]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (back, _) = moodcast::formats::read_clip(&bvh, &Default::default()).unwrap();
    let hips = back
        .skeleton
        .kinect_index(moodcast::skeleton::KinectJoint::SpineBase)
        .unwrap();
    let height = back.frames[0].bodies[0].joints[hips].position.y;
    assert!(
        (0.7..1.2).contains(&height),
        "hips {height} m above the floor"
    );
    // Intensity out of range.
    let o = run(&[
        &"stylize",
        &walk,
        &"--emotion",
        &"angry",
        &"--intensity",
        &"3",
        &"--out",
        &out,
    ]);
    assert!(stderr(&o).contains("0..=2"), "{}", stderr(&o));
    // A model for another skeleton.
    let other = dir.path().join("nite.json");
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("config/styles/angry.json"),
    )
    .unwrap();
    std::fs::write(
        &other,
        text.replace("\"skeleton\": \"kinect-v2\"", "\"skeleton\": \"nite2\""),
    )
    .unwrap();
    let o = run(&[&"stylize", &walk, &"--emotion", &other, &"--out", &out]);
    let e = stderr(&o);
    assert!(
        !o.status.success()
            && e.contains("nite.json")
            && e.contains("'nite2'")
            && e.contains("kinect-v2"),
        "{e}"
    );
    // A one-frame recording.
    let full = read(&fixture("kinect-v2/Ges01_wavehand.csv"));
    let one = Clip {
        frames: full.frames[..1].to_vec(),
        source: "one".into(),
        ..full.clone()
    };
    let one_path = dir.path().join("one.mcr");
    write_clip(&one_path, &one).unwrap();
    let o = run(&[
        &"stylize",
        &one_path,
        &"--emotion",
        &"angry",
        &"--mode",
        &"positions",
        &"--out",
        &out,
    ]);
    let e = stderr(&o);
    assert!(
        !o.status.success() && e.contains("1 frame(s)") && e.contains("at least 2"),
        "{e}"
    );
    // Engine v2 stylizes it (the posture), with a warning that says why it is rough.
    let o = run(&[
        &"stylize",
        &one_path,
        &"--emotion",
        &"angry",
        &"--out",
        &out,
    ]);
    let e = stderr(&o);
    assert!(
        o.status.success() && e.contains("1 frames, fewer than the style's 60-frame"),
        "{e}"
    );
    // A Kinect CSV with a non-finite coordinate.
    let csv = std::fs::read_to_string(fixture("kinect-v2/Ges01_wavehand.csv")).unwrap();
    let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
    let fields: Vec<&str> = lines[5].split(',').collect();
    let mut f: Vec<String> = fields.iter().map(|s| s.to_string()).collect();
    f[1 + 4 * 5] = "inf".into();
    lines[5] = f.join(",");
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let o = run(&[&"stylize", &bad, &"--emotion", &"angry", &"--out", &out]);
    let e = stderr(&o);
    assert!(!o.status.success(), "{e}");
    assert!(
        e.contains("bad.csv") && (e.contains("not finite") || e.contains("inf")),
        "{e}"
    );
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn learn_a_style_from_your_own_pairs_then_use_it() {
    let dir = tempfile::tempdir().unwrap();
    let f = |n: &str| fixture(&format!("bandai-namco/dataset-1_{n}_001.bvh"));
    let model = dir.path().join("my-angry.json");
    let o = run(&[
        &"learn",
        &"--name",
        &"my-angry",
        &"--styled",
        &f("walk-left_angry"),
        &"--neutral",
        &f("walk-left_normal"),
        &"--styled",
        &f("bow_angry"),
        &"--neutral",
        &f("bow_normal"),
        &"--out",
        &model,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("upper-body (1 pairs)") && stdout.contains("whole-body (1 pairs)"),
        "{stdout}"
    );
    let m = moodcast::style::model::StyleModel::load(&model).unwrap();
    assert_eq!(m.provenance.pairs.len(), 2);
    let out = dir.path().join("walk.csv");
    let o = run(&[
        &"stylize",
        &f("walk-left_normal"),
        &"--emotion",
        &model,
        &"--out",
        &out,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Mismatched pairs and a missing name are refused.
    let o = run(&[
        &"learn",
        &"--name",
        &"x",
        &"--styled",
        &f("bow_angry"),
        &"--out",
        &model,
    ]);
    assert!(stderr(&o).contains("1 styled, 0 neutral"), "{}", stderr(&o));
    let o = run(&[
        &"learn",
        &"--styled",
        &f("bow_angry"),
        &"--neutral",
        &f("bow_normal"),
        &"--out",
        &model,
    ]);
    assert!(stderr(&o).contains("--name"), "{}", stderr(&o));
    // The help says how to make fear.
    let o = run(&[&"learn", &"--help"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("Fear is not in the shipped data"));
}

#[test]
fn a_multi_body_recording_styles_every_body() {
    let wave = read(&fixture("kinect-v2/Ges01_wavehand.csv"));
    let frames: Vec<Frame> = wave
        .frames
        .iter()
        .map(|f| {
            let b = &f.bodies[0];
            let shifted = Body {
                id: b.id + 1,
                joints: b
                    .joints
                    .iter()
                    .map(|j| Joint {
                        position: j.position + glam::DVec3::X,
                        ..*j
                    })
                    .collect(),
            };
            Frame {
                bodies: vec![b.clone(), shifted],
                ..f.clone()
            }
        })
        .collect();
    let clip = Clip {
        skeleton: Skeleton::kinect_v2_arc(),
        frames,
        ..wave
    };
    let model = moodcast::style::model::StyleModel::builtin("happy").unwrap();
    let (out, report) =
        moodcast::style::positional::transfer::stylize_clip(&clip, &model, &Default::default())
            .unwrap();
    assert_eq!(report.bodies.len(), 2);
    // Both bodies got the same change (the second is the first moved 1 m sideways).
    for f in &out.frames {
        let d = f.bodies[1].joints[7].position - f.bodies[0].joints[7].position;
        assert!((d - glam::DVec3::X).length() < 1e-9, "{d}");
    }
}
