//! The performer's controls allocate nothing per frame in steady state: a counting global
//! allocator (`tests/alloc_support`) around 1,000 frames of six bodies (the real Kinect
//! wave six times) through the performer's stage (calibrated, recentred, mirrored, hands
//! read) and two targets' encoders, a VMC one with its finger bones and a native one with
//! smoothing at 0.5.

mod alloc_support;

use alloc_support::allocations_during;
use moodcast::formats::read_clip;
use moodcast::pipeline::{PassThrough, PerformerStage, Stage};
use moodcast::post::calibration::{CalibrationPose, PerformerCommand, PerformerControls};
use moodcast::sink::{FrameEncoder, SinkConfig};
use moodcast::skeleton::Frame;
use std::sync::Arc;

#[test]
fn a_thousand_frames_of_six_performers_allocate_nothing() {
    let path = moodcast::testdata::fixtures().join("kinect-v2/Ges01_wavehand.csv");
    let (clip, _) = read_clip(&path, &Default::default()).expect("the Kinect fixture");
    let mut input = moodcast::style::stream::testkit::crowd(&clip, 6, 1200);
    for f in input.iter_mut() {
        for (b, body) in f.bodies.iter_mut().enumerate() {
            body.id = 10 + b as u32;
        }
    }
    let skeleton = clip.skeleton.clone();
    let controls = Arc::new(PerformerControls::new(true));
    let mut stage = PerformerStage::new(Box::new(PassThrough), &skeleton, controls.clone());
    let mut vmc =
        FrameEncoder::new(&SinkConfig::parse_flag("127.0.0.1:39539,vmc,vmc.fingers=true").unwrap())
            .unwrap();
    let mut native = FrameEncoder::new(
        &SinkConfig::parse_flag("127.0.0.1:9010,moodcast,smoothing=0.5").unwrap(),
    )
    .unwrap();
    vmc.attach_performer(controls.clone());
    native.attach_performer(controls.clone());
    let mut work = Frame::default();
    let mut run = |frames: &[Frame], work: &mut Frame| {
        for f in frames {
            work.copy_from(f);
            stage.process(work);
            std::hint::black_box(vmc.encode(work, &skeleton).map(|p| p.iter().count()));
            std::hint::black_box(native.encode(work, &skeleton).map(|p| p.iter().count()));
        }
    };
    // Warm up: a calibration measured and faded through, a recentre, every buffer at size.
    controls.apply(PerformerCommand::Calibrate(CalibrationPose::Stand));
    run(&input[..60], &mut work);
    controls.apply(PerformerCommand::Recentre);
    run(&input[60..200], &mut work);
    assert!(
        controls.status().starts_with("calibrated"),
        "{}",
        controls.status()
    );
    let allocations = allocations_during(|| run(&input[200..1200], &mut work));
    assert_eq!(work.bodies.len(), 6);
    assert_eq!(
        allocations, 0,
        "{allocations} allocations in 1,000 frames of six bodies"
    );
}
