//! Period, features, looping and the leave-one-action-out evaluation: what `inspect`,
//! `features`, `extend` and `evaluate` cost. On the Bandai Namco walk-left fixture (135
//! frames at 30 Hz, 27 joints); the evaluation on the shared data (skipped when
//! `../shared/data` is absent): 3 styles × 9 held-out actions, learned, stylized in the
//! thesis and default modes and measured.
//!
//! `cargo bench --bench style_eval`

use divan::counter::ItemsCount;
use divan::{Bencher, black_box};
use moodcast::formats::{ReadOptions, read_clip};
use moodcast::skeleton::Clip;
use moodcast::style::analysis::features::compute;
use moodcast::style::analysis::period::{ClipLength, ExtendOptions, extend, find_period};
use moodcast::style::evaluate::{EvaluateOptions, evaluate};
use moodcast::style::learn::PairsFile;
use std::path::Path;

fn main() {
    divan::main();
}

fn walk() -> Clip {
    let path =
        moodcast::testdata::fixtures().join("bandai-namco/dataset-1_walk-left_normal_001.bvh");
    read_clip(&path, &ReadOptions::default()).unwrap().0
}

#[divan::bench]
fn find_period_walk(bencher: Bencher) {
    let clip = walk();
    bencher
        .counter(ItemsCount::new(clip.frames.len()))
        .bench(|| black_box(find_period(black_box(&clip)).unwrap()));
}

#[divan::bench]
fn features_walk(bencher: Bencher) {
    let clip = walk();
    bencher
        .counter(ItemsCount::new(clip.frames.len()))
        .bench(|| black_box(compute(black_box(&clip)).unwrap()));
}

/// Output frames per second of looping the walk to 30 s (900 frames).
#[divan::bench]
fn extend_walk_to_30s(bencher: Bencher) {
    let clip = walk();
    let options = ExtendOptions::default();
    bencher.counter(ItemsCount::new(900usize)).bench(|| {
        black_box(extend(black_box(&clip), ClipLength::Seconds(30.0), &options).unwrap())
    });
}

/// The whole evaluation, counted in held-out cases (27 clips × 2 modes).
#[divan::bench(sample_count = 5)]
fn evaluate_leave_one_action_out(bencher: Bencher) {
    let Some(data) = moodcast::testdata::shared_data() else {
        return;
    };
    let data = data.join("bandai-namco-dataset-1");
    let pairs = PairsFile::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("config/styles/bandai-pairs.toml"),
    )
    .unwrap();
    let options = EvaluateOptions::default();
    bencher
        .counter(ItemsCount::new(54usize))
        .bench(|| black_box(evaluate(&pairs, &data, &options).unwrap()));
}
