//! Encoding cost per frame per OSC schema, for one and six bodies: the real Kinect v2
//! fixture (`fixtures/kinect-v2/Ges01_wavehand.csv`), six bodies made by placing copies
//! of the performer side by side. Measures `FrameEncoder::encode` (rate limit, body
//! selection, retargeting for VMC/VRChat/NI mate orientations, OSC encoding into the
//! reusable datagram buffer), no socket.
//!
//! Run: `cargo bench --bench sink_encode`

use glam::DVec3;
use moodcast::formats::{ReadOptions, read_clip};
use moodcast::sink::{FrameEncoder, SinkConfig};
use moodcast::skeleton::{Clip, Frame};
use std::path::Path;

fn main() {
    divan::main();
}

/// The fixture's frames with `bodies` performers (ids 1..), each 0.8 m further along X.
fn frames(bodies: usize) -> (Clip, Vec<Frame>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/kinect-v2/Ges01_wavehand.csv");
    let (clip, _) = read_clip(&path, &ReadOptions::default()).expect("the fixture reads");
    let frames = clip
        .frames
        .iter()
        .map(|f| {
            let mut f = f.clone();
            let one = f.bodies[0].clone();
            f.bodies = (0..bodies)
                .map(|k| {
                    let mut b = one.clone();
                    b.id = 1 + k as u32;
                    for j in &mut b.joints {
                        j.position += DVec3::new(0.8 * k as f64, 0.0, 0.0);
                    }
                    b
                })
                .collect();
            f
        })
        .collect();
    (clip, frames)
}

fn bench_schema(bencher: divan::Bencher, flag: &str, bodies: usize) {
    let (clip, frames) = frames(bodies);
    let mut encoder =
        FrameEncoder::new(&SinkConfig::parse_flag(&format!("127.0.0.1:9000,{flag}")).unwrap())
            .unwrap();
    // Warm up: buffers grown, rest pose measured.
    for f in &frames {
        encoder.encode(f, &clip.skeleton);
    }
    let mut k = 0;
    bencher.bench_local(|| {
        let f = &frames[k % frames.len()];
        k += 1;
        divan::black_box(encoder.encode(f, &clip.skeleton).map(|p| p.total_bytes()))
    });
}

const BODIES: [usize; 2] = [1, 6];

#[divan::bench(args = BODIES)]
fn moodcast(bencher: divan::Bencher, bodies: usize) {
    bench_schema(bencher, "moodcast", bodies);
}

#[divan::bench(args = BODIES)]
fn osceleton(bencher: divan::Bencher, bodies: usize) {
    bench_schema(bencher, "osceleton", bodies);
}

/// VMC drives one avatar: six bodies in view, the first is retargeted and sent.
#[divan::bench(args = BODIES)]
fn vmc(bencher: divan::Bencher, bodies: usize) {
    bench_schema(bencher, "vmc", bodies);
}

#[divan::bench(args = BODIES)]
fn vrchat(bencher: divan::Bencher, bodies: usize) {
    bench_schema(bencher, "vrchat", bodies);
}

/// NI mate with orientations (retargeting) and every body (`_<id>` addresses).
#[divan::bench(args = BODIES)]
fn nimate(bencher: divan::Bencher, bodies: usize) {
    bench_schema(
        bencher,
        "nimate,nimate.orientation=true,nimate.user_suffix=true,bodies=all",
        bodies,
    );
}
