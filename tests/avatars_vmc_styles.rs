//! Every shipped style on the wave (Ges01) and the seated recording (Rec01), streamed to
//! a VMC receiver (python-osc) and applied as EVMC4U and VMC4B do (local rotations and
//! positions, forward kinematics): no bone may turn more than 30° in a frame beyond the
//! input's own turn of the segment it aims along. A style may make a wave sharper or
//! slacker; a snap the performer did not make is a glitch in front of an audience.

mod avatars_support;

use avatars_support::*;
use glam::DVec3;
use moodcast::formats::{ReadOptions, read_clip};
use moodcast::skeleton::{Clip, KinectJoint as K, TrackingState};

/// The turn allowed beyond the input's own, degrees a frame (the bound).
const ALLOWED_EXCESS_DEG: f64 = 30.0;

/// Every style of `config/styles`, by name, and neutral.
fn styles() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(root().join("config/styles"))
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "json").then(|| p.file_stem().unwrap().to_string_lossy().into())
        })
        .collect();
    names.sort();
    names.push("neutral".into());
    names
}

/// The position of `k` in input frame `f` where the tracker gives one (tracked or
/// inferred).
fn seen(clip: &Clip, f: usize, k: K) -> Option<DVec3> {
    let j = &clip.frames[f].bodies.first()?.joints[clip.skeleton.kinect_index(k)?];
    (j.state != TrackingState::NotTracked && j.position.is_finite()).then_some(j.position)
}

/// The input's own turn of segment `a → b` from frame `f - 1` to `f`, degrees: 0 where
/// the tracker gives no direction for it.
fn own_turn(clip: &Clip, f: usize, a: K, b: K) -> f64 {
    match (
        seen(clip, f - 1, a),
        seen(clip, f - 1, b),
        seen(clip, f, a),
        seen(clip, f, b),
    ) {
        (Some(a0), Some(b0), Some(a1), Some(b1)) => (b0 - a0).angle_between(b1 - a1).to_degrees(),
        _ => 0.0,
    }
}

/// The input's own turn of the hand frame from frame `f - 1` to `f`, degrees: the
/// wrist → hand direction with the thumb, as the issue measures a hand (its twist comes
/// from the thumb); `None` where the thumb is not seen.
fn own_hand_turn(clip: &Clip, f: usize, wrist: K, hand: K, thumb: K) -> Option<f64> {
    let frame = |f: usize| {
        let (w, h, t) = (
            seen(clip, f, wrist)?,
            seen(clip, f, hand)?,
            seen(clip, f, thumb)?,
        );
        let along = (h - w).try_normalize()?;
        let side = ((t - w) - along * (t - w).dot(along)).try_normalize()?;
        Some(glam::DQuat::from_mat3(&glam::DMat3::from_cols(
            along,
            side,
            along.cross(side),
        )))
    };
    Some(frame(f - 1)?.angle_between(frame(f)?).to_degrees())
}

/// The input's own turn of what VMC bone `name` follows.
fn own_turn_of(clip: &Clip, f: usize, name: &str, a: K, b: K) -> f64 {
    let segment = own_turn(clip, f, a, b);
    let thumb = match name {
        "LeftHand" => K::ThumbLeft,
        "RightHand" => K::ThumbRight,
        _ => return segment,
    };
    own_hand_turn(clip, f, a, b, thumb).map_or(segment, |t| t.max(segment))
}

/// One stream's bone-frames that turn beyond the allowance: (frame, bone, turn, own).
fn snaps(source: &str, style: &str) -> (usize, Vec<(usize, &'static str, f64, f64)>) {
    let (input, _) = read_clip(&fixture(source), &ReadOptions::default()).unwrap();
    let (frames, _) = stream_vmc(source, style, "");
    assert_eq!(frames.len(), input.frames.len(), "{source} {style}");
    let mut out = Vec::new();
    let mut previous = None;
    for (f, frame) in frames.iter().enumerate() {
        let pose = receiver_pose(frame, true);
        if let Some(prev) = &previous {
            for (name, a, b) in SEGMENTS {
                let rotation = |pose: &Vec<(String, DVec3, glam::DQuat)>| {
                    pose.iter().find(|(n, _, _)| n == name).map(|(_, _, q)| *q)
                };
                let (Some(q0), Some(q1)) = (rotation(prev), rotation(&pose)) else {
                    continue;
                };
                let turn = q0.angle_between(q1).to_degrees();
                let own = own_turn_of(&input, f, name, a, b);
                if turn > own + ALLOWED_EXCESS_DEG {
                    if std::env::var("DEBUG_SNAPS").is_ok() {
                        let child = PARENT
                            .iter()
                            .find(|(_, p)| *p == Some(name))
                            .map(|(c, _)| *c);
                        let dir = |pose: &Vec<(String, DVec3, glam::DQuat)>| {
                            let at =
                                |n: &str| pose.iter().find(|(m, _, _)| m == n).map(|(_, p, _)| *p);
                            Some(at(child?)? - at(name)?)
                        };
                        let swing = match (dir(prev), dir(&pose)) {
                            (Some(a), Some(b)) => a.angle_between(b).to_degrees(),
                            _ => f64::NAN,
                        };
                        eprintln!(
                            "  {style} f{f} {name}: turn {turn:.0} swing {swing:.0} own {own:.0}"
                        );
                    }
                    out.push((f, name, turn, own));
                }
            }
        }
        previous = Some(pose);
    }
    (frames.len(), out)
}

#[test]
fn no_style_snaps_a_bone_the_performer_does_not_turn() {
    if require_python_osc().is_none() {
        return;
    }
    let mut failures = Vec::new();
    for source in ["kinect-v2/Ges01_wavehand.csv", "kinect-v2/Rec01_joints.csv"] {
        for style in styles() {
            let (n, found) = snaps(source, &style);
            let worst = found.iter().map(|s| s.2 - s.3).fold(0.0, f64::max);
            eprintln!(
                "{source} {style}: {} of {} bone-frames turn over {ALLOWED_EXCESS_DEG}° beyond the input's own turn (worst {worst:.1}° beyond){}",
                found.len(),
                n * SEGMENTS.len(),
                match found.first() {
                    Some((f, bone, turn, own)) => format!(
                        "; first frame {f} {bone} {turn:.0}° where the input turns {own:.0}°"
                    ),
                    None => String::new(),
                }
            );
            failures.extend(found.into_iter().map(|s| (source, style.clone(), s)));
        }
    }
    // Measured: 0 bone-frames for every style on both recordings. Rec01 had 1 for 5
    // styles (frame 133, its right hand held while Kinect inferred it flipped the 3 cm
    // wrist-hand bone round as the wrist moved past it; now held relative to the wrist),
    // and `active` 2 more at frames 222 and 229 (a forearm swung from a tightly bent
    // elbow twisted 35° beyond; an arm kept by IK after the turn limit swung its elbow).
    assert!(failures.is_empty(), "{failures:?}");
}

/// The glitch filter is on by default and counts what it moves back; `--out` gets the
/// frames as sent (filtered), `record` would get the raw input (it writes before the
/// stage). On the wave, Kinect's right hand turns 129° at frame 61.
#[test]
fn the_tracker_s_glitches_are_filtered_by_default_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let source = fixture("kinect-v2/Ges01_wavehand.csv");
    let run = |extra: &[&str], out: &str| {
        let out = dir.path().join(out);
        let mut args = vec![
            "--source",
            source.to_str().unwrap(),
            "--speed",
            "0",
            "--control-port",
            "0",
            "--osc",
            "127.0.0.1:9,vmc",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let stderr = stream(&args);
        let (clip, _) = read_clip(&out, &ReadOptions::default()).unwrap();
        (stderr, clip)
    };
    let (filtered_log, filtered) = run(&[], "filtered.mcr");
    let (raw_log, raw) = run(&["--no-glitch-filter"], "raw.mcr");
    let moved: u64 = filtered_log
        .lines()
        .find_map(|l| l.strip_prefix("glitch filter: "))
        .and_then(|p| p.split_whitespace().next()?.parse().ok())
        .unwrap_or_else(|| panic!("no glitch count in: {filtered_log}"));
    eprintln!("Ges01: {moved} joint samples moved back by the glitch filter");
    assert!(moved >= 1, "{filtered_log}");
    assert!(!raw_log.contains("glitch filter"), "{raw_log}");
    // Without the filter the frames as sent are the input; with it the hand's worst
    // turn in a frame is within the filter's limit.
    let (input, _) = read_clip(&source, &ReadOptions::default()).unwrap();
    let hand_turn = |clip: &Clip| {
        (1..clip.frames.len())
            .filter_map(|f| {
                let d =
                    |f: usize| Some(seen(clip, f, K::HandRight)? - seen(clip, f, K::WristRight)?);
                Some(d(f - 1)?.angle_between(d(f)?).to_degrees())
            })
            .fold(0.0, f64::max)
    };
    let (before, unfiltered, after) = (hand_turn(&input), hand_turn(&raw), hand_turn(&filtered));
    eprintln!(
        "Ges01 right hand, worst turn in a frame: input {before:.0}°, sent without the filter {unfiltered:.0}°, with it {after:.0}°"
    );
    assert!((unfiltered - before).abs() < 1e-6);
    assert!(before > 100.0 && after <= 60.0 + 1e-6, "{before} {after}");
}
