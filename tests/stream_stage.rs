//! The streaming stage on real recordings (the repository's fixtures): bodies that appear,
//! leave and return; an emotion switch mid-stream; NaN and inferred joints. The stage is
//! driven frame by frame as the pipeline's process thread drives it.

use glam::DVec3;
use moodcast::formats::read_clip;
use moodcast::pipeline::{ControlCommand, Stage};
use moodcast::skeleton::{Body, Clip, Frame, TrackingState};
use moodcast::style::stream::{StreamOptions, StreamStage};
use moodcast::telemetry::Telemetry;
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;

fn fixture(rel: &str) -> Clip {
    let path = moodcast::testdata::fixtures().join(rel);
    read_clip(&path, &Default::default()).expect("a fixture").0
}

fn options(emotion: &str) -> StreamOptions {
    StreamOptions {
        emotion: emotion.into(),
        ..StreamOptions::default()
    }
}

/// Runs `frames` through `stage`, returning what came out.
fn run(stage: &mut StreamStage, frames: &[Frame]) -> Vec<Frame> {
    frames
        .iter()
        .map(|f| {
            let mut out = f.clone();
            stage.process(&mut out);
            out
        })
        .collect()
}

#[test]
fn a_body_appearing_mid_stream_leaving_and_returning() {
    // The Kinect performer as body 1 all along; the same performer, shifted and
    // time-shifted, as body 2 in frames 40..90, 110..130 (back within the timeout) and
    // from 180 (back after it: a new start).
    let clip = fixture("kinect-v2/Ges01_wavehand.csv");
    let n = clip.frames.len();
    let present = |i: usize| (40..90).contains(&i) || (110..130).contains(&i) || i >= 180;
    let frames: Vec<Frame> = (0..260)
        .map(|i| {
            let mut f = clip.frames[i % n].clone();
            f.time_us = (i as f64 * 1e6 / 30.0).round() as i64;
            f.seq = i as u64;
            if present(i) {
                let mut b = clip.frames[(i + 50) % n].bodies[0].clone();
                b.id = 2;
                for j in &mut b.joints {
                    j.position.x += 1.0;
                }
                f.bodies.push(b);
            }
            f.bodies[0].id = 1;
            f
        })
        .collect();
    let telemetry = Arc::new(Telemetry::new());
    // One frame of delay (the default is none): the delayed output is part of the test.
    let delayed = StreamOptions {
        latency_frames: 1,
        ..options("angry")
    };
    let mut stage = StreamStage::new(clip.skeleton.clone(), 30.0, &delayed)
        .unwrap()
        .with_telemetry(telemetry.clone());
    let d = stage.latency_frames();
    assert_eq!(d, 1);
    let out = run(&mut stage, &frames);
    for (i, f) in out.iter().enumerate() {
        let ids: Vec<u32> = f.bodies.iter().map(|b| b.id).collect();
        let has2 = ids.contains(&2);
        // The output shows the bodies of d frames earlier, in id order.
        assert!(ids.windows(2).all(|w| w[0] < w[1]), "frame {i}: {ids:?}");
        assert_eq!(ids.contains(&1), i >= d, "frame {i}: {ids:?}");
        let expect2 = match i {
            i if i < 40 + d => false,
            // Present, then d frames to drain after it left at 90.
            i if i < 90 + d => true,
            // Gone; back at 110 with its state kept (the gap is interpolated, so the
            // delayed output has a sample at once).
            i if i < 110 => false,
            i if i < 130 + d => true,
            i if i < 180 + d => false,
            _ => true,
        };
        assert_eq!(has2, expect2, "frame {i}: {ids:?}");
        for b in &f.bodies {
            assert!(b.joints.iter().all(|j| j.position.is_finite()), "frame {i}");
        }
    }
    // Body 2 fades in from pass-through: its first output (d + 1 samples into its window,
    // fade weight 1.7 %) is within a few millimetres of its input, and the style grows
    // from there.
    let moved = |t: usize| -> f64 {
        let (o, x) = (out[t].body(2).unwrap(), frames[t - d].body(2).unwrap());
        o.joints
            .iter()
            .zip(&x.joints)
            .map(|(a, b)| a.position.distance(b.position))
            .fold(0.0, f64::max)
    };
    assert!(moved(40 + d) < 5e-3, "{}", moved(40 + d));
    assert!(
        moved(40 + d) < moved(40 + d + 30),
        "{} {}",
        moved(40 + d),
        moved(40 + d + 30)
    );
    // Fully faded in later: the style shows.
    let late = out[175].body(1).unwrap();
    let late_in = frames[175 - d].body(1).unwrap();
    let moved: f64 = late
        .joints
        .iter()
        .zip(&late_in.joints)
        .map(|(a, b)| a.position.distance(b.position))
        .sum();
    assert!(moved > 0.01, "the style is applied: {moved} m");
    // Started: 1, 2, and 2 again after the long absence; released once.
    assert_eq!(telemetry.bodies_started.load(Relaxed), 3);
    assert_eq!(telemetry.bodies_released.load(Relaxed), 1);
}

/// Per joint, the largest per-frame change of `y[t] − x[t − d]` in frames `range`.
fn largest_step_of_the_effect(
    x: &Clip,
    y: &[Frame],
    d: usize,
    range: std::ops::Range<usize>,
) -> Vec<f64> {
    let joints = x.skeleton.len();
    let effect = |t: usize, j: usize| {
        y[t].bodies[0].joints[j].position - x.frames[t - d].bodies[0].joints[j].position
    };
    (0..joints)
        .map(|j| {
            range
                .clone()
                .map(|t| (effect(t, j) - effect(t - 1, j)).length())
                .fold(0.0, f64::max)
        })
        .collect()
}

#[test]
fn an_emotion_switch_mid_stream_stays_within_the_input_motion() {
    // A real walk (Bandai Namco, 135 frames); angry, switched to sad at frame 70.
    let clip = fixture("bandai-namco/dataset-1_walk-left_normal_001.bvh");
    let joints = clip.skeleton.len();
    // The input's own largest per-frame motion, per joint.
    let bound: Vec<f64> = (0..joints)
        .map(|j| {
            clip.frames
                .windows(2)
                .map(|w| {
                    w[1].bodies[0].joints[j]
                        .position
                        .distance(w[0].bodies[0].joints[j].position)
                })
                .fold(0.0, f64::max)
        })
        .collect();
    let switch_at = 70;
    let with_crossfade = |crossfade_s: f64| {
        let mut stage = StreamStage::new(
            clip.skeleton.clone(),
            30.0,
            &StreamOptions {
                crossfade_s,
                ..options("angry")
            },
        )
        .unwrap();
        let mut out = run(&mut stage, &clip.frames[..switch_at]);
        stage.control(&ControlCommand::Emotion("sad".into()));
        out.extend(run(&mut stage, &clip.frames[switch_at..]));
        assert_eq!(out.last().unwrap().style.emotion.as_deref(), Some("sad"));
        (out, stage.latency_frames())
    };
    let (out, d) = with_crossfade(0.5);
    let steps = largest_step_of_the_effect(&clip, &out, d, switch_at..clip.frames.len());
    for j in 0..joints {
        assert!(
            steps[j] <= bound[j] + 1e-9,
            "joint {}: the switch moved it {:.4} m in a frame; the input moves at most {:.4} m",
            clip.skeleton.joints()[j].name,
            steps[j],
            bound[j]
        );
    }
    // The bound is not trivially met: switching at once jumps beyond it somewhere.
    let (instant, d) = with_crossfade(0.0);
    let steps = largest_step_of_the_effect(&clip, &instant, d, switch_at..switch_at + 2);
    assert!(
        (0..joints).any(|j| steps[j] > bound[j]),
        "an instant switch should jump: {steps:?} vs {bound:?}"
    );
}

#[test]
fn nan_and_inferred_joints_are_held_flagged_and_counted() {
    // The noisy Kinect recording (many inferred joints), with NaN joints added.
    let mut clip = fixture("kinect-v2/Rec01_joints.csv");
    for (i, f) in clip.frames.iter_mut().enumerate() {
        if i % 7 == 3
            && let Some(b) = f.bodies.first_mut()
        {
            b.joints[5].position = DVec3::new(f64::NAN, 1.0, 2.0);
            b.joints[9].position.z = f64::INFINITY;
        }
    }
    // A body is taken in from its first frame, reliable hips or not (before them it is
    // placed by its guessed hips and passes through unstyled): none is rejected.
    let unreliable: u64 = clip
        .frames
        .iter()
        .flat_map(|f| f.bodies.iter())
        .map(|b: &Body| b.joints.iter().filter(|j| !j.is_reliable()).count() as u64)
        .sum();
    assert!(unreliable > 100, "the recording is noisy: {unreliable}");
    let telemetry = Arc::new(Telemetry::new());
    let mut stage = StreamStage::new(clip.skeleton.clone(), 30.0, &options("happy"))
        .unwrap()
        .with_telemetry(telemetry.clone());
    let d = stage.latency_frames();
    let out = run(&mut stage, &clip.frames);
    // Every unreliable joint is held, but those made from tracked ones (a pelvis from
    // tracked hips: `style::live::derive`).
    let derived = telemetry.joints_derived.load(Relaxed);
    assert_eq!(telemetry.joints_held.load(Relaxed) + derived, unreliable);
    assert_eq!(telemetry.bodies_rejected.load(Relaxed), 0);
    let mut checked = 0;
    let mut made = 0;
    let derivable: Vec<usize> = {
        use moodcast::skeleton::KinectJoint as K;
        [
            K::SpineBase,
            K::SpineShoulder,
            K::WristLeft,
            K::WristRight,
            K::FootLeft,
            K::FootRight,
        ]
        .iter()
        .map(|&k| clip.skeleton.kinect_index(k).unwrap())
        .collect()
    };
    let period_us = 1e6 / 30.0;
    for (i, f) in out.iter().enumerate().skip(d) {
        // The output holds the sample d periods earlier (Rec01 drops frames, so that is
        // not always frame i − d; interpolated samples have no source frame).
        let want = f.time_us as f64 - d as f64 * period_us;
        let Some(src) = clip
            .frames
            .iter()
            .find(|s| (s.time_us as f64 - want).abs() < 0.5 * period_us)
        else {
            continue;
        };
        let (Some(b), Some(s)) = (f.bodies.first(), src.bodies.first()) else {
            continue;
        };
        for (j, (o, x)) in b.joints.iter().zip(&s.joints).enumerate() {
            assert!(
                o.position.is_finite(),
                "frame {i} joint {j}: {}",
                o.position
            );
            if o.state == TrackingState::Tracked && !x.is_reliable() {
                // Made from tracked joints (`style::live::derive`): it goes out tracked.
                assert!(
                    derivable.contains(&j),
                    "frame {i} joint {j}: {x:?} -> {o:?}"
                );
                made += 1;
            } else if x.position.is_finite() {
                // The tracker's own rating goes out unchanged.
                assert_eq!(
                    (o.state, o.confidence),
                    (x.state, x.confidence),
                    "frame {i} joint {j}"
                );
            } else {
                assert_eq!(
                    (o.state, o.confidence),
                    (TrackingState::NotTracked, 0.0),
                    "frame {i} joint {j}"
                );
            }
            checked += 1;
        }
    }
    assert!(checked > 1000);
    assert_eq!(made > 0, derived > 0, "made {made}, derived {derived}");
}
