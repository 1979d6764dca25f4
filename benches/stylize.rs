//! The offline transfer. Engine v2 (the default mode): one clip with one style
//! (`v2_walk_clip`: the bundled walk-left clip, 135 frames; `v2_kinect_clip`: the bundled
//! Kinect v2 wave, 154 frames) and every `normal`-style Bandai Namco clip of the shared
//! data (`v2_transfer_all`: 18 clips, 4 886 frames; the two fixture clips when
//! `../shared/data` is absent). The positional mode (`--mode positions`) on the same
//! clips in memory (`transfer_all`) and file to file as `moodcast stylize` does it
//! (`read_stylize_write_all`: BVH in, .mcr out). Throughput is in frames per second; the
//! total for the three emotions is three times one emotion's time. Also learning all 14
//! shipped styles from the shared data (`learn_all_styles`, engine v2's descriptors
//! included).
//!
//! `cargo bench --bench stylize`

use divan::counter::ItemsCount;
use divan::{Bencher, black_box};
use moodcast::formats::{ReadOptions, read_clip, write_clip};
use moodcast::skeleton::Clip;
use moodcast::style::learn::{LearnOptions, PairsFile, learn_pairs_file};
use moodcast::style::model::StyleModel;
use moodcast::style::positional::transfer::{TransferMode, TransferOptions, stylize_clip};
use moodcast::style::v2::transfer::{self as v2, V2Options};
use std::path::PathBuf;

fn main() {
    divan::main();
}

/// The neutral (`normal`) Bandai clips: the shared data's, else the fixtures'.
fn normal_clips() -> Vec<PathBuf> {
    let dir = moodcast::testdata::bandai_dir()
        .unwrap_or_else(|| moodcast::testdata::fixtures().join("bandai-namco"));
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| e == "bvh") && p.to_string_lossy().contains("_normal_")
        })
        .collect();
    paths.sort();
    paths
}

fn load(paths: &[PathBuf]) -> Vec<Clip> {
    paths
        .iter()
        .map(|p| read_clip(p, &ReadOptions::default()).unwrap().0)
        .collect()
}

fn fixture(name: &str) -> Clip {
    read_clip(
        &moodcast::testdata::fixtures().join(name),
        &ReadOptions::default(),
    )
    .unwrap()
    .0
}

#[divan::bench(args = ["angry", "happy", "sad"], sample_count = 20)]
fn v2_walk_clip(bencher: Bencher, emotion: &str) {
    let clip = fixture("bandai-namco/dataset-1_walk-left_normal_001.bvh");
    let model = StyleModel::builtin(emotion).unwrap();
    bencher
        .counter(ItemsCount::new(clip.frames.len()))
        .bench(|| v2::stylize_clip(black_box(&clip), &model, &V2Options::default()).unwrap());
}

#[divan::bench(sample_count = 20)]
fn v2_kinect_clip(bencher: Bencher) {
    let clip = fixture("kinect-v2/Ges01_wavehand.csv");
    let model = StyleModel::builtin("sad").unwrap();
    bencher
        .counter(ItemsCount::new(clip.frames.len()))
        .bench(|| v2::stylize_clip(black_box(&clip), &model, &V2Options::default()).unwrap());
}

#[divan::bench(args = ["angry", "happy", "sad"], sample_count = 5)]
fn v2_transfer_all(bencher: Bencher, emotion: &str) {
    let clips = load(&normal_clips());
    let frames: usize = clips.iter().map(|c| c.frames.len()).sum();
    let model = StyleModel::builtin(emotion).unwrap();
    bencher.counter(ItemsCount::new(frames)).bench(|| {
        for clip in &clips {
            black_box(v2::stylize_clip(black_box(clip), &model, &V2Options::default()).unwrap());
        }
    });
}

/// The positional transfer's options (the mode that was the default before engine v2).
fn positions() -> TransferOptions {
    TransferOptions {
        mode: TransferMode::Positions,
        ..TransferOptions::default()
    }
}

#[divan::bench(args = ["angry", "happy", "sad"], sample_count = 10)]
fn transfer_all(bencher: Bencher, emotion: &str) {
    let clips = load(&normal_clips());
    let frames: usize = clips.iter().map(|c| c.frames.len()).sum();
    let model = StyleModel::builtin(emotion).unwrap();
    let options = positions();
    bencher.counter(ItemsCount::new(frames)).bench(|| {
        for clip in &clips {
            black_box(stylize_clip(black_box(clip), &model, &options).unwrap());
        }
    });
}

#[divan::bench(args = ["angry", "happy", "sad"], sample_count = 5)]
fn read_stylize_write_all(bencher: Bencher, emotion: &str) {
    let paths = normal_clips();
    let frames: usize = load(&paths).iter().map(|c| c.frames.len()).sum();
    let out = tempfile::tempdir().unwrap();
    bencher.counter(ItemsCount::new(frames)).bench(|| {
        let model = StyleModel::resolve(emotion).unwrap();
        for (i, p) in paths.iter().enumerate() {
            let (clip, _) = read_clip(p, &ReadOptions::default()).unwrap();
            let (styled, _) = stylize_clip(&clip, &model, &positions()).unwrap();
            write_clip(&out.path().join(format!("{i}.mcr")), &styled).unwrap();
        }
    });
}

#[divan::bench(sample_count = 20)]
fn transfer_kinect_clip(bencher: Bencher) {
    let clip = read_clip(
        &moodcast::testdata::fixtures().join("kinect-v2/Ges01_wavehand.csv"),
        &ReadOptions::default(),
    )
    .unwrap()
    .0;
    let model = StyleModel::builtin("sad").unwrap();
    let options = positions();
    bencher
        .counter(ItemsCount::new(clip.frames.len()))
        .bench(|| stylize_clip(black_box(&clip), &model, &options).unwrap());
}

#[divan::bench(sample_count = 3)]
fn learn_all_styles(bencher: Bencher) {
    let Some(data) = moodcast::testdata::shared_data() else {
        return;
    };
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let file = PairsFile::load(&repo.join("config/styles/bandai-pairs.toml")).unwrap();
    let styles = file.styles();
    let data = data.join("bandai-namco-dataset-1");
    bencher.bench(|| learn_pairs_file(&file, &data, &styles, &LearnOptions::default()).unwrap());
}
