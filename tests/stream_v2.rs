//! The live stage on engine v2 (issue "The live stage on engine v2"), on the bundled
//! real Kinect recordings: hands do not flip, inferred legs are not stylized into flails,
//! a body without tracked hips passes through, a Kinect id taken over by another
//! performer starts afresh, dropped frames and clock jumps keep the output whole.

use moodcast::formats::read_clip;
use moodcast::pipeline::Stage;
use moodcast::skeleton::{Clip, Frame, KinectJoint, TrackingState};
use moodcast::style::positional::transfer::TransferMode;
use moodcast::style::stream::{StreamOptions, StreamStage, stream_clip};
use moodcast::telemetry::Telemetry;
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;

fn fixture(name: &str) -> Clip {
    let path = moodcast::testdata::fixtures().join(name);
    read_clip(&path, &Default::default())
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .0
}

fn v2(emotion: &str, d: usize) -> StreamOptions {
    StreamOptions {
        emotion: emotion.into(),
        mode: TransferMode::V2,
        latency_frames: d,
        ..StreamOptions::default()
    }
}

/// Per-frame angle changes (degrees) of the wrist→hand directions of body `id` over
/// frames `range`, both hands.
fn hand_turns(clip: &Clip, frames: std::ops::Range<usize>) -> Vec<f64> {
    let sk = &clip.skeleton;
    let pairs = [
        (KinectJoint::WristLeft, KinectJoint::HandLeft),
        (KinectJoint::WristRight, KinectJoint::HandRight),
    ]
    .map(|(w, h)| (sk.kinect_index(w).unwrap(), sk.kinect_index(h).unwrap()));
    let mut out = Vec::new();
    for i in frames.start + 1..frames.end {
        let (Some(a), Some(b)) = (
            clip.frames[i - 1].bodies.first(),
            clip.frames[i].bodies.first(),
        ) else {
            continue;
        };
        for &(w, h) in &pairs {
            let da = (a.joints[h].position - a.joints[w].position).normalize_or_zero();
            let db = (b.joints[h].position - b.joints[w].position).normalize_or_zero();
            if da != glam::DVec3::ZERO && db != glam::DVec3::ZERO {
                out.push(da.angle_between(db).to_degrees());
            }
        }
    }
    out
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[test]
fn styled_hands_turn_at_most_one_and_a_half_times_as_fast_as_the_input() {
    for (d, name) in [0usize, 1, 2].into_iter().flat_map(|d| {
        ["kinect-v2/Ges01_wavehand.csv", "kinect-v2/Rec01_joints.csv"].map(|n| (d, n))
    }) {
        let clip = fixture(name);
        let n = clip.frames.len();
        let input = hand_turns(&clip, 0..n - d);
        let (mi, pi) = (quantile(input.clone(), 0.5), quantile(input.clone(), 0.99));
        for emotion in ["angry", "happy", "sad"] {
            let out = stream_clip(&clip, &v2(emotion, d)).unwrap();
            let styled = hand_turns(&out, d..n);
            let (mo, po) = (quantile(styled.clone(), 0.5), quantile(styled, 0.99));
            println!(
                "{name} {emotion} d = {d}: wrist->hand turn per frame median {mi:.2}° -> {mo:.2}°, p99 {pi:.2}° -> {po:.2}°"
            );
            assert!(
                mo <= 1.5 * mi + 1e-9,
                "{name} {emotion}: median {mo} vs {mi}"
            );
            assert!(po <= 1.5 * pi + 1e-9, "{name} {emotion}: p99 {po} vs {pi}");
        }
    }
}

#[test]
fn inferred_legs_of_a_seated_performer_are_not_stylized_into_flails() {
    // Rec01: the performer sits; the tracker infers 94-98 % of the leg samples.
    let d = 2;
    let clip = fixture("kinect-v2/Rec01_joints.csv");
    let sk = &clip.skeleton;
    let legs: Vec<usize> = [
        KinectJoint::KneeLeft,
        KinectJoint::AnkleLeft,
        KinectJoint::FootLeft,
        KinectJoint::KneeRight,
        KinectJoint::AnkleRight,
        KinectJoint::FootRight,
    ]
    .iter()
    .map(|&k| sk.kinect_index(k).unwrap())
    .collect();
    let out = stream_clip(&clip, &v2("angry", d)).unwrap();
    let (mut moved, mut samples, mut inferred) = (0.0f64, 0usize, 0usize);
    for i in d + 1..clip.frames.len() {
        let (Some(a), Some(b), Some(x)) = (
            out.frames[i - 1].bodies.first(),
            out.frames[i].bodies.first(),
            clip.frames[i - d].bodies.first(),
        ) else {
            continue;
        };
        for &j in &legs {
            if x.joints[j].state == TrackingState::Inferred {
                inferred += 1;
                assert_eq!(b.joints[j].state, TrackingState::Inferred, "flag kept");
                moved = moved.max(a.joints[j].position.distance(b.joints[j].position));
                samples += 1;
            }
        }
    }
    println!("Rec01: {inferred} inferred leg samples; largest output step of one {moved:.3} m");
    assert!(samples > 1000);
    // Held or passed through: an inferred leg joint never jumps more than 15 cm a frame
    // (4.5 m/s), as a flail would.
    assert!(
        moved < 0.15,
        "an inferred leg joint moved {moved} m in one frame"
    );
}

#[test]
fn a_body_without_tracked_hips_passes_through_until_they_are_tracked() {
    let d = 2;
    let mut clip = fixture("kinect-v2/Ges01_wavehand.csv");
    let sk = clip.skeleton.clone();
    let hips = [
        KinectJoint::SpineBase,
        KinectJoint::HipLeft,
        KinectJoint::HipRight,
    ]
    .map(|k| sk.kinect_index(k).unwrap());
    for f in &mut clip.frames[70..110] {
        for b in &mut f.bodies {
            for &h in &hips {
                b.joints[h].state = TrackingState::NotTracked;
            }
        }
    }
    let telemetry = Arc::new(Telemetry::new());
    let mut stage = StreamStage::new(sk.clone(), clip.effective_rate_hz(), &v2("angry", d))
        .unwrap()
        .with_telemetry(telemetry.clone());
    let mut out = Vec::new();
    for f in &clip.frames {
        let mut w = Frame::default();
        w.copy_from(f);
        stage.process(&mut w);
        out.push(w);
    }
    // Well inside the untracked stretch (after the 0.5 s fade), the output is the input
    // of d frames earlier as the stage holds it: the arms and head as given.
    let hand = sk.kinect_index(KinectJoint::HandRight).unwrap();
    // Frames whose d predecessors are one period apart each (the recording drops a
    // frame now and then; there the grid interpolates).
    let on_grid = |i: usize| {
        let dt = clip.frames[i].time_us - clip.frames[i - d].time_us;
        (dt as f64 - d as f64 * 1e6 / 30.0).abs() < 5e3
    };
    let mut checked = 0;
    // (Joints the input marks unreliable are held by the stage, as in every mode.)
    let reliable = |i: usize| clip.frames[i - d].bodies[0].joints[hand].is_reliable();
    for i in (70 + 15 + d..110).filter(|&i| on_grid(i) && reliable(i)) {
        checked += 1;
        let got = &out[i].bodies[0].joints;
        let want = &clip.frames[i - d].bodies[0].joints;
        assert!(
            got[hand].position.distance(want[hand].position) < 1e-9,
            "frame {i}: styled while the hips are not tracked: {} vs {} ({:?} {:?})",
            got[hand].position,
            want[hand].position,
            got[hand].state,
            want[hand].state
        );
    }
    assert!(checked > 10, "{checked} frames checked");
    // Styled before and after.
    let styled = |i: usize| {
        out[i].bodies[0].joints[hand]
            .position
            .distance(clip.frames[i - d].bodies[0].joints[hand].position)
            > 1e-4
    };
    assert!(styled(65) && (130..150).any(styled));
    assert!(telemetry.v2_passthrough_body_frames.load(Relaxed) > 20);
}

#[test]
fn a_kinect_id_taken_over_by_another_performer_starts_afresh() {
    let d = 2;
    let clip = fixture("kinect-v2/Ges01_wavehand.csv");
    let mut frames: Vec<Frame> = clip.frames.clone();
    // A second performer, 30 % larger, under the same id from frame 80 on.
    for f in &mut frames[80..] {
        for b in &mut f.bodies {
            let base = b.joints[0].position;
            for j in &mut b.joints {
                j.position = base + (j.position - base) * 1.3;
            }
        }
    }
    let telemetry = Arc::new(Telemetry::new());
    let mut stage = StreamStage::new(clip.skeleton.clone(), 30.0, &v2("angry", d))
        .unwrap()
        .with_telemetry(telemetry.clone());
    let mut last = Frame::default();
    for f in &frames {
        last.copy_from(f);
        stage.process(&mut last);
        assert!(
            last.bodies
                .iter()
                .all(|b| b.joints.iter().all(|j| j.position.is_finite()))
        );
    }
    assert_eq!(telemetry.bodies_restarted.load(Relaxed), 1);
    // The new performer's forearm, not the old one's.
    let (e, w) = (
        clip.skeleton.kinect_index(KinectJoint::ElbowRight).unwrap(),
        clip.skeleton.kinect_index(KinectJoint::WristRight).unwrap(),
    );
    let got = last.bodies[0].joints[e]
        .position
        .distance(last.bodies[0].joints[w].position);
    let src = &frames[frames.len() - 1 - d].bodies[0].joints;
    let want = src[e].position.distance(src[w].position);
    assert!(
        (got / want - 1.0).abs() < 0.1,
        "forearm {got} m vs {want} m"
    );
}

#[test]
fn dropped_frames_and_clock_jumps_keep_engine_v2_whole() {
    let clip = fixture("kinect-v2/Ges01_wavehand.csv");
    let mut frames: Vec<Frame> = clip.frames.clone();
    frames.drain(60..66); // a dropped stretch: the grid advances, the gap is interpolated
    for f in &mut frames[100..] {
        f.time_us += 5_000_000; // the clock jumps 5 s ahead
    }
    let mut stage = StreamStage::new(clip.skeleton.clone(), 30.0, &v2("sad", 2)).unwrap();
    let mut shown = 0;
    for f in &frames {
        let mut w = Frame::default();
        w.copy_from(f);
        stage.process(&mut w);
        for b in &w.bodies {
            assert!(b.joints.iter().all(|j| j.position.is_finite()));
            shown += 1;
        }
    }
    assert!(
        shown > frames.len() - 10,
        "{shown} of {} frames shown",
        frames.len()
    );
}

/// "Done when": live engine v2 moves the kinematic cues (`moodcast features --compare`)
/// as the offline engine v2 with the input's timing does, on the bundled walk and both
/// Kinect recordings, for angry, happy and sad at d = 0, 1 and 2. A cue counts where
/// offline moves it by more than 2 % of its input value; it agrees when the live change
/// has the same sign.
#[test]
fn live_cues_move_as_the_offline_transfer_moves_them() {
    use moodcast::style::analysis::features::{Features, compare, compute};
    use moodcast::style::model::StyleModel;
    use moodcast::style::v2::transfer::{V2Options, stylize_clip};
    let inputs = [
        "bandai-namco/dataset-1_walk-left_normal_001.bvh",
        "kinect-v2/Ges01_wavehand.csv",
        "kinect-v2/Rec01_joints.csv",
    ];
    // Per input and style: the input's cues and the offline output's.
    let mut cases: Vec<(&str, &str, Clip, Features, Features)> = Vec::new();
    for name in inputs {
        let clip = fixture(name);
        let base = compute(&clip).expect("input cues");
        for emotion in ["angry", "happy", "sad"] {
            let model = StyleModel::builtin(emotion).expect("a shipped style");
            let offline_options = V2Options {
                keep_timing: true,
                ..V2Options::default()
            };
            let (offline, _, _) =
                stylize_clip(&clip, &model, &offline_options).expect("offline v2");
            let off = compute(&offline).expect("offline cues");
            cases.push((name, emotion, clip.clone(), base.clone(), off));
        }
    }
    for d in [0usize, 1, 2] {
        let (mut counted, mut agreed) = (0usize, 0usize);
        let mut ratios = Vec::new();
        for (name, emotion, clip, base, off) in &cases {
            let live = stream_clip(clip, &v2(emotion, d)).expect("live v2");
            let off = compare(base, off);
            let on = compare(base, &compute(&live).expect("live cues"));
            let (mut c, mut a) = (0, 0);
            for (o, l) in off.iter().zip(&on) {
                let (Some(x), Some(dof), Some(dl)) = (o.a, o.change, l.change) else {
                    continue;
                };
                if dof.abs() <= 0.02 * x.abs().max(1e-9) {
                    continue;
                }
                c += 1;
                if dof.signum() == dl.signum() {
                    a += 1;
                    ratios.push(dl / dof);
                }
            }
            println!("{name} {emotion} d = {d}: {a} of {c} cues move the same way live as offline");
            counted += c;
            agreed += a;
        }
        let ratio = quantile(ratios, 0.5);
        println!(
            "d = {d}: {agreed} of {counted} cues move the same way live as offline, at {ratio:.2} of the offline change (median)"
        );
        assert!(counted >= 60, "too few cues moved offline: {counted}");
        assert!(
            agreed as f64 >= 0.75 * counted as f64,
            "d = {d}: {agreed} of {counted} cues agree"
        );
        assert!(
            ratio >= 0.5,
            "d = {d}: live moves the agreeing cues by {ratio:.2} of offline"
        );
    }
}

/// Item 1, "feet kept planted": where the input's ankle is in contact (low and slow, as
/// offline), the styled ankle slides no more than the input's own does plus 0.08 m/s
/// (median), on the bundled walk and the shared Bandai walks, for angry, happy and sad.
#[test]
fn styled_feet_stay_planted_where_the_input_touches_down() {
    use moodcast::style::v2::feet::{Leg, contacts};
    let mut clips = vec![fixture("bandai-namco/dataset-1_walk-left_normal_001.bvh")];
    if let Some(data) = moodcast::testdata::bandai_dir() {
        let path = data.join("dataset-1_walk-right_normal_001.bvh");
        clips.push(read_clip(&path, &Default::default()).unwrap().0);
    }
    let speed = |clip: &Clip, ankle: usize, i: usize| {
        let p = |k: usize| clip.frames[k].bodies[0].joints[ankle].position;
        let dt = (clip.frames[i].time_us - clip.frames[i - 1].time_us) as f64 * 1e-6;
        let d = p(i) - p(i - 1);
        (d.x * d.x + d.z * d.z).sqrt() / dt
    };
    for d in [0usize, 1, 2] {
        for clip in &clips {
            for emotion in ["angry", "happy", "sad"] {
                let out = stream_clip(clip, &v2(emotion, d)).unwrap();
                let (mut input, mut styled) = (Vec::new(), Vec::new());
                for leg in Leg::of(&clip.skeleton) {
                    let ankle: Vec<_> = clip
                        .frames
                        .iter()
                        .map(|f| f.bodies[0].joints[leg.ankle].position)
                        .collect();
                    let times: Vec<i64> = clip.frames.iter().map(|f| f.time_us).collect();
                    let on = contacts(&ankle, &times);
                    // After the window has filled (the style faded in), aligned by d.
                    for i in 70..clip.frames.len() {
                        if on[i] && on[i - 1] && i + d < out.frames.len() {
                            input.push(speed(clip, leg.ankle, i));
                            styled.push(speed(&out, leg.ankle, i + d));
                        }
                    }
                }
                let (mi, mo) = (quantile(input, 0.5), quantile(styled, 0.5));
                println!(
                    "{} {emotion} d = {d}: contact speed median input {mi:.3} m/s, styled {mo:.3} m/s",
                    clip.source
                );
                assert!(
                    mo <= mi + 0.08,
                    "{} {emotion} d = {d}: feet slide at {mo:.3} m/s",
                    clip.source
                );
            }
        }
    }
}
