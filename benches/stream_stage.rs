//! Per-frame cost of the streaming spectral stage (`style::stream::StreamStage::process`)
//! in steady state: one body and six bodies of the Kinect v2 skeleton (25 joints), the
//! real Kinect recording `fixtures/kinect-v2/Ges01_wavehand.csv` (six bodies: the same
//! performer six times, 0.8 m apart, time-shifted), styled with `angry` learned from the
//! fixtures, the default predictive window, d = 4, at window lengths N = 32, 64 and 128
//! samples (30 Hz); also the rectangular window, and the stage with no style (its floor).
//! These are the positional stage (`--mode positions`). Engine v2 live (`v2_*`, the
//! default): the shipped `angry` model, N = 64, d = 2, one and six bodies, with the
//! choice of pairs every 0.5 s, feet IK and forward kinematics included; and the same
//! with the style changing every 2 s (cross-fades and pair changes in the measured
//! frames). Each iteration copies one input frame and processes it.
//!
//! `cargo bench --bench stream_stage`

use divan::{Bencher, black_box};
use moodcast::formats::read_clip;
use moodcast::pipeline::Stage;
use moodcast::skeleton::{Clip, Frame};
use moodcast::style::live::window::AnalysisWindow;
use moodcast::style::positional::transfer::TransferMode;
use moodcast::style::stream::testkit::{crowd, fixture_model};
use moodcast::style::stream::{StreamOptions, StreamStage};
use std::sync::OnceLock;

fn main() {
    divan::main();
}

fn clip() -> &'static Clip {
    static CLIP: OnceLock<Clip> = OnceLock::new();
    CLIP.get_or_init(|| {
        let path = moodcast::testdata::fixtures().join("kinect-v2/Ges01_wavehand.csv");
        read_clip(&path, &Default::default())
            .expect("the Kinect fixture")
            .0
    })
}

/// The clip's frames with `bodies` copies of its performer (time-shifted, 0.8 m apart).
fn frames(bodies: usize) -> Vec<Frame> {
    crowd(clip(), bodies, clip().frames.len())
}

fn stage(n: usize, window: AnalysisWindow, styled: bool) -> StreamStage {
    let model = fixture_model("angry").expect("a model from the fixtures");
    let options = StreamOptions {
        emotion: "neutral".into(),
        window_s: n as f64 / 30.0,
        latency_frames: 4,
        analysis_window: window,
        mode: TransferMode::Positions,
        ..StreamOptions::default()
    };
    let mut s = StreamStage::new(clip().skeleton.clone(), 30.0, &options).expect("a stage");
    s.library().insert("angry", &model).expect("the model fits");
    if styled {
        s.control(&moodcast::pipeline::ControlCommand::Emotion("angry".into()));
    }
    s
}

fn run(bencher: Bencher, bodies: usize, n: usize, window: AnalysisWindow) {
    run_styled(bencher, bodies, n, window, true);
}

fn run_styled(bencher: Bencher, bodies: usize, n: usize, window: AnalysisWindow, styled: bool) {
    let input = frames(bodies);
    let mut s = stage(n, window, styled);
    let mut work = Frame::default();
    // Warm up: every window full, every buffer grown, the style faded in.
    for f in input.iter().cycle().take(2 * n + 40) {
        work.copy_from(f);
        s.process(&mut work);
    }
    let mut i = 0;
    bencher.bench_local(|| {
        work.copy_from(&input[i % input.len()]);
        i += 1;
        s.process(black_box(&mut work));
    });
}

#[divan::bench(args = [32, 64, 128])]
fn one_body(bencher: Bencher, n: usize) {
    run(bencher, 1, n, AnalysisWindow::default());
}

#[divan::bench(args = [32, 64, 128])]
fn six_bodies(bencher: Bencher, n: usize) {
    run(bencher, 6, n, AnalysisWindow::default());
}

#[divan::bench(args = [64])]
fn one_body_rectangular(bencher: Bencher, n: usize) {
    run(bencher, 1, n, AnalysisWindow::Rectangular);
}

/// The floor: the same stage with no style (delay line, held joints, output bodies).
#[divan::bench(args = [64])]
fn one_body_neutral(bencher: Bencher, n: usize) {
    run_styled(bencher, 1, n, AnalysisWindow::default(), false);
}

/// An engine v2 stage with the shipped angry style (sad and happy prepared).
fn v2_stage() -> StreamStage {
    let options = StreamOptions {
        emotion: "angry".into(),
        window_s: 64.0 / 30.0,
        latency_frames: 0,
        mode: TransferMode::V2,
        ..StreamOptions::default()
    };
    let s = StreamStage::new(clip().skeleton.clone(), 30.0, &options).expect("a v2 stage");
    for name in ["sad", "happy"] {
        s.library().prepare(name).expect("a shipped style");
    }
    s
}

fn run_v2(bencher: Bencher, bodies: usize, switching: bool) {
    use moodcast::pipeline::ControlCommand;
    let input = frames(bodies);
    let mut s = v2_stage();
    let mut work = Frame::default();
    for f in input.iter().cycle().take(200) {
        work.copy_from(f);
        s.process(&mut work);
    }
    let styles = ["sad", "happy", "angry"].map(|e| ControlCommand::Emotion(e.into()));
    let mut i = 0;
    bencher.bench_local(|| {
        if switching && i % 60 == 0 {
            s.control(&styles[(i / 60) % 3]);
        }
        work.copy_from(&input[i % input.len()]);
        i += 1;
        s.process(black_box(&mut work));
    });
}

#[divan::bench]
fn v2_one_body_n64(bencher: Bencher) {
    run_v2(bencher, 1, false);
}

#[divan::bench]
fn v2_six_bodies_n64(bencher: Bencher) {
    run_v2(bencher, 6, false);
}

#[divan::bench]
fn v2_six_bodies_n64_switching_styles(bencher: Bencher) {
    run_v2(bencher, 6, true);
}
