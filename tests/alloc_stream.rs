//! The streaming stage allocates nothing per frame in steady state: a counting global
//! allocator (`tests/alloc_support`) around 1,000 frames of six bodies through
//! `StreamStage::process`, with the real Kinect recording `fixtures/kinect-v2/Ges01_wavehand.csv`
//! (the performer six times, 0.8 m apart), the shipped `angry` style, the One Euro filter
//! on, and NaN and inferred joints mixed in.

mod alloc_support;

use alloc_support::allocations_during;
use moodcast::formats::read_clip;
use moodcast::pipeline::{ControlCommand, Stage};
use moodcast::post::one_euro::OneEuroParams;
use moodcast::skeleton::{Frame, TrackingState};
use moodcast::style::stream::{StreamOptions, StreamStage};
use moodcast::telemetry::Telemetry;
use std::sync::Arc;

/// The fixture's frames with six performers, on a monotonic 30 Hz clock.
fn six_body_frames(count: usize) -> (Arc<moodcast::skeleton::Skeleton>, Vec<Frame>) {
    let path = moodcast::testdata::fixtures().join("kinect-v2/Ges01_wavehand.csv");
    let (clip, _) = read_clip(&path, &Default::default()).expect("the Kinect fixture");
    let mut frames = moodcast::style::stream::testkit::crowd(&clip, 6, count);
    for (i, f) in frames.iter_mut().enumerate() {
        for (b, body) in f.bodies.iter_mut().enumerate() {
            body.id = 10 + b as u32;
            // Unreliable joints now and then: the held path must not allocate either.
            if i % 10 == b {
                body.joints[7].position.y = f64::NAN;
                body.joints[13].state = TrackingState::Inferred;
            }
        }
    }
    (clip.skeleton.clone(), frames)
}

#[test]
fn a_thousand_frames_of_six_bodies_allocate_nothing() {
    let (skeleton, input) = six_body_frames(1200);
    let options = StreamOptions {
        emotion: "angry".into(),
        filter: Some(OneEuroParams {
            min_cutoff_hz: 1.0,
            beta: 0.3,
            d_cutoff_hz: 1.0,
        }),
        ..StreamOptions::default()
    };
    let mut stage = StreamStage::new(skeleton, 30.0, &options)
        .expect("a stage with the shipped angry style")
        .with_telemetry(Arc::new(Telemetry::new()));
    let mut work = Frame::default();
    // Warm up: every window full, every buffer at its size, a style switch faded through.
    for (i, f) in input[..200].iter().enumerate() {
        if i == 100 {
            stage.control(&ControlCommand::Intensity(1.5));
        }
        work.copy_from(f);
        stage.process(&mut work);
    }
    assert_eq!(work.bodies.len(), 6);
    let allocations = allocations_during(|| {
        for f in &input[200..1200] {
            work.copy_from(f);
            stage.process(&mut work);
        }
    });
    assert_eq!(work.bodies.len(), 6);
    assert!(
        work.bodies
            .iter()
            .all(|b| b.joints.iter().all(|j| j.position.is_finite()))
    );
    assert_eq!(
        allocations, 0,
        "{allocations} allocations in 1,000 frames of six bodies"
    );
    // The counter itself works.
    let mut v = Vec::new();
    assert!(allocations_during(|| v = std::hint::black_box(vec![1u8; 64])) > 0);
    drop(v);
}

/// Six bodies whose motion switches between the two bundled Kinect recordings (a hand
/// wave and a seated session) every four seconds, so that engine v2 changes the actions
/// it takes pairs from (and restarts bodies whose bone lengths jump) while counted.
fn switching_frames(count: usize) -> (Arc<moodcast::skeleton::Skeleton>, Vec<Frame>) {
    let read = |name: &str| {
        let path = moodcast::testdata::fixtures().join(name);
        read_clip(&path, &Default::default())
            .expect("a Kinect fixture")
            .0
    };
    let wave = read("kinect-v2/Ges01_wavehand.csv");
    let seated = read("kinect-v2/Rec01_joints.csv");
    let a = moodcast::style::stream::testkit::crowd(&wave, 6, count);
    let b = moodcast::style::stream::testkit::crowd(&seated, 6, count);
    let mut frames = a.clone();
    for (i, f) in frames.iter_mut().enumerate() {
        for (k, body) in f.bodies.iter_mut().enumerate() {
            body.id = 20 + k as u32;
            if (i / 120 + k) % 2 == 1
                && let Some(other) = b[i].bodies.get(k)
            {
                body.joints.clone_from(&other.joints);
            }
        }
    }
    (wave.skeleton.clone(), frames)
}

#[test]
fn engine_v2_allocates_nothing_through_pair_changes_and_cross_fades() {
    let (skeleton, input) = switching_frames(1400);
    let options = StreamOptions {
        emotion: "angry".into(),
        mode: moodcast::style::positional::transfer::TransferMode::V2,
        ..StreamOptions::default()
    };
    let telemetry = Arc::new(Telemetry::new());
    let mut stage = StreamStage::new(skeleton, 30.0, &options)
        .expect("an engine v2 stage with the shipped angry style")
        .with_telemetry(telemetry.clone());
    // Every style the counted frames switch to is prepared before (as the control
    // thread does), so the stage only looks it up.
    for name in ["sad", "happy"] {
        stage.library().prepare(name).expect("a shipped style");
    }
    let mut work = Frame::default();
    for f in &input[..400] {
        work.copy_from(f);
        stage.process(&mut work);
    }
    let changes_before = telemetry
        .v2_pair_changes
        .load(std::sync::atomic::Ordering::Relaxed);
    // Commands are made before the count: a control thread makes them.
    let [sad, happy, angry] = ["sad", "happy", "angry"].map(|e| ControlCommand::Emotion(e.into()));
    let allocations = allocations_during(|| {
        for (i, f) in input[400..1400].iter().enumerate() {
            match i {
                100 => stage.control(&sad),
                400 => stage.control(&ControlCommand::Intensity(1.6)),
                600 => stage.control(&happy),
                610 => stage.control(&angry),
                800 => stage.control(&ControlCommand::Bypass(true)),
                810 => stage.control(&ControlCommand::Bypass(false)),
                _ => {}
            }
            work.copy_from(f);
            stage.process(&mut work);
        }
    });
    let changes = telemetry
        .v2_pair_changes
        .load(std::sync::atomic::Ordering::Relaxed)
        - changes_before;
    assert!(changes > 0, "the counted frames changed no body's pairs");
    assert_eq!(work.bodies.len(), 6);
    assert!(
        work.bodies
            .iter()
            .all(|b| b.joints.iter().all(|j| j.position.is_finite()))
    );
    assert_eq!(
        allocations, 0,
        "{allocations} allocations in 1,000 frames of six engine v2 bodies ({changes} pair changes)"
    );
}
