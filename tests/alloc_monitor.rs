//! The pipeline's hook for the monitor page allocates nothing per frame: after a warm-up,
//! copying a frame of six bodies into a preallocated `FramePair` before the stage, the
//! stage itself (the shipped `angry` style), copying the output and handing the pair over
//! with `try_send` — or not copying at all when the observer holds every pair — makes no
//! allocation on the process thread (a counting global allocator watches). What the
//! observer gets is exactly the frame before and after the stage.

mod alloc_support;

use alloc_support::allocations_during;
use crossbeam_channel::bounded;
use moodcast::formats::read_clip;
use moodcast::pipeline::{FramePair, Stage, Tap};
use moodcast::skeleton::Frame;
use moodcast::style::stream::{StreamOptions, StreamStage};
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

#[test]
fn the_monitor_tap_allocates_nothing_per_frame() {
    let path = moodcast::testdata::fixtures().join("kinect-v2/Ges01_wavehand.csv");
    let (clip, _) = read_clip(&path, &Default::default()).expect("the Kinect fixture");
    let input = moodcast::style::stream::testkit::crowd(&clip, 6, 700);
    let options = StreamOptions {
        emotion: "angry".into(),
        ..StreamOptions::default()
    };
    let mut stage =
        StreamStage::new(clip.skeleton.clone(), 30.0, &options).expect("the shipped angry style");
    let (free_tx, free_rx) = bounded::<FramePair>(4);
    let (filled_tx, filled_rx) = bounded::<FramePair>(4);
    for _ in 0..4 {
        free_tx.send(FramePair::default()).unwrap();
    }
    let tap = Tap {
        free: free_rx,
        filled: filled_tx,
        recycle: free_tx.clone(),
    };
    let dropped = AtomicU64::new(0);
    let mut work = Frame::default();
    let mut step = |f: &Frame, work: &mut Frame| {
        work.copy_from(f);
        let pair = tap.begin(work, &dropped);
        stage.process(work);
        if let Some(pair) = pair {
            tap.finish(pair, work, &dropped);
        }
    };
    // Warm-up: every pair grown to six bodies, the stage's windows full.
    for (i, f) in input[..200].iter().enumerate() {
        step(f, &mut work);
        if i % 3 != 0 {
            while let Ok(p) = filled_rx.try_recv() {
                free_tx.send(p).unwrap();
            }
        }
    }
    let (mut allocations, mut delivered) = (0, 0);
    let dropped_before = dropped.load(Relaxed);
    for (i, f) in input[200..].iter().enumerate() {
        allocations += allocations_during(|| step(f, &mut work));
        // The observer: keeps up for a while, then stalls (every pair held), then returns.
        if (i / 50) % 2 == 0 {
            while let Ok(p) = filled_rx.try_recv() {
                assert_eq!(p.input.seq, p.output.seq);
                assert_eq!(p.input.bodies.len(), 6);
                delivered += 1;
                if p.input.seq == f.seq {
                    assert_eq!(p.input.bodies, f.bodies, "the input as the stage got it");
                    assert_eq!(
                        p.output.bodies, work.bodies,
                        "the output as the stage made it"
                    );
                }
                free_tx.send(p).unwrap();
            }
        }
    }
    assert_eq!(allocations, 0, "{allocations} allocations in 500 frames");
    assert!(delivered > 200, "{delivered}");
    assert!(
        dropped.load(Relaxed) > dropped_before,
        "a stalled observer must make frames go uncopied (counted)"
    );
}
