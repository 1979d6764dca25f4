//! Pipeline throughput at speed 0 (replay as fast as possible, with backpressure so that
//! nothing is dropped): the real Kinect recording `fixtures/kinect-v2/Ges01_wavehand.csv`
//! looped to 4,800 frames (160 s), one body and six bodies (the performer six times, 0.8 m apart),
//! fully stylized (`angry`, the default predictive window, d = 4), sent as OSC in the
//! native schema to a UDP socket on 127.0.0.1 that a thread drains. The counter is
//! body-frames; divan reports them per second. Also the same run with the neutral
//! pass-through stage, for the pipeline's own cost.
//!
//! At speed 1 (real time, 30 fps) the same stylized runs of 15 s (450 frames) report the
//! capture-to-send latency beyond the algorithmic delay d (p50, p99, max over the run),
//! printed to stderr; divan's time for them is the replay's own 15 s.
//!
//! `cargo bench --bench pipeline_throughput`

use divan::Bencher;
use divan::counter::ItemsCount;
use moodcast::capture::replay::{ReplayOptions, ReplaySource};
use moodcast::formats::read_clip;
use moodcast::pipeline::{self, PassThrough, PipelineOptions, Stage};
use moodcast::sink::{self, SinkConfig};
use moodcast::skeleton::Clip;
use moodcast::style::stream::{StreamOptions, StreamStage};
use moodcast::telemetry::Telemetry;
use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

fn main() {
    divan::main();
}

const FRAMES: usize = 4800;

/// Frames of the real-time runs (15 s at 30 fps).
const REAL_TIME_FRAMES: usize = 450;

/// The fixture looped to `frames` frames with `bodies` performers.
fn clip(bodies: usize, frames: usize) -> Clip {
    let path = moodcast::testdata::fixtures().join("kinect-v2/Ges01_wavehand.csv");
    let (c, _) = read_clip(&path, &Default::default()).expect("the Kinect fixture");
    let mut out = c.clone();
    out.frames = moodcast::style::stream::testkit::crowd(&c, bodies, frames);
    out
}

/// A UDP socket on 127.0.0.1 drained by a thread for the rest of the run.
fn receiver() -> u16 {
    let sock = UdpSocket::bind("127.0.0.1:0").expect("a local socket");
    let port = sock.local_addr().expect("its address").port();
    std::thread::spawn(move || {
        let mut buf = [0u8; 65536];
        while sock.recv(&mut buf).is_ok() {}
    });
    port
}

fn run(bencher: Bencher, bodies: usize, styled: bool) {
    run_at(bencher, bodies, styled, 0.0, FRAMES);
}

fn run_at(bencher: Bencher, bodies: usize, styled: bool, speed: f64, frames: usize) {
    let c = clip(bodies, frames);
    let port = receiver();
    let target = SinkConfig::parse_flag(&format!("127.0.0.1:{port}")).expect("a target");
    bencher
        .counter(ItemsCount::new(frames * bodies))
        .with_inputs(|| {
            let source = ReplaySource::new(
                c.clone(),
                ReplayOptions {
                    speed,
                    ..ReplayOptions::default()
                },
            )
            .expect("a replay");
            let stage: Box<dyn Stage> = if styled {
                let options = StreamOptions {
                    emotion: "angry".into(),
                    ..StreamOptions::default()
                };
                Box::new(StreamStage::new(c.skeleton.clone(), 30.0, &options).expect("a stage"))
            } else {
                Box::new(PassThrough)
            };
            let sinks = sink::build_all(std::slice::from_ref(&target)).expect("the sink");
            (source, stage, sinks)
        })
        .bench_local_values(|(source, stage, sinks)| {
            let summary = pipeline::run(
                Box::new(source),
                stage,
                sinks,
                PipelineOptions {
                    queue_frames: 8,
                    ..PipelineOptions::default()
                },
                Arc::new(AtomicBool::new(false)),
                Arc::new(Telemetry::new()),
            )
            .expect("the pipeline runs");
            // The styled stage also sends d flushed frames after the source ends.
            assert_eq!(
                summary.telemetry.sent,
                (frames + summary.algorithmic_latency_frames) as u64
            );
            if speed > 0.0 {
                let l = &summary.telemetry.latency;
                eprintln!(
                    "speed {speed}, {bodies} bodies, {frames} frames: capture -> send p50 {} µs, p99 {} µs, max {} µs beyond d = {} frames",
                    l.p50_us, l.p99_us, l.max_us, summary.algorithmic_latency_frames
                );
            }
            summary
        });
}

#[divan::bench(sample_count = 10)]
fn stylized_one_body(bencher: Bencher) {
    run(bencher, 1, true);
}

#[divan::bench(sample_count = 10)]
fn stylized_six_bodies(bencher: Bencher) {
    run(bencher, 6, true);
}

#[divan::bench(sample_count = 10)]
fn pass_through_one_body(bencher: Bencher) {
    run(bencher, 1, false);
}

#[divan::bench(sample_count = 1, sample_size = 1)]
fn real_time_latency_one_body(bencher: Bencher) {
    run_at(bencher, 1, true, 1.0, REAL_TIME_FRAMES);
}

#[divan::bench(sample_count = 1, sample_size = 1)]
fn real_time_latency_six_bodies(bencher: Bencher) {
    run_at(bencher, 6, true, 1.0, REAL_TIME_FRAMES);
}
