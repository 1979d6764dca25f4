//! Motion file readers and writers: parse one Bandai Namco BVH clip (throughput in frames
//! per second), forward kinematics alone, one Kinect v2 CSV, one `.mcr` frame written,
//! and the whole shared data set (144 BVH + 7 CSV, when `../shared/data` is present).
//!
//! `cargo bench --bench formats`

use divan::counter::{BytesCount, ItemsCount};
use divan::{Bencher, black_box};
use glam::{DQuat, DVec3};
use moodcast::formats::bvh::{self, BvhFile};
use moodcast::formats::{self, ReadOptions, RecordingHeader, RecordingWriter, kinect_csv};
use std::path::PathBuf;

fn main() {
    divan::main();
}

fn fixture(rel: &str) -> PathBuf {
    moodcast::testdata::fixtures().join(rel)
}

/// The longest Bandai fixture (walk-left, sad: 412 KB).
const BANDAI: &str = "bandai-namco/dataset-1_walk-left_sad_001.bvh";

#[divan::bench]
fn bvh_parse_bandai_clip(bencher: Bencher) {
    let text = std::fs::read_to_string(fixture(BANDAI)).unwrap();
    let frames = BvhFile::parse(&text, "b").unwrap().frame_count();
    let options = ReadOptions::default();
    bencher
        .counter(ItemsCount::new(frames))
        .bench(|| bvh::parse(black_box(&text), "b", &options).unwrap());
}

#[divan::bench]
fn bvh_hierarchy_and_motion_table_only(bencher: Bencher) {
    let text = std::fs::read_to_string(fixture(BANDAI)).unwrap();
    bencher
        .counter(BytesCount::new(text.len()))
        .bench(|| BvhFile::parse(black_box(&text), "b").unwrap());
}

#[divan::bench]
fn bvh_forward_kinematics_one_frame(bencher: Bencher) {
    let file = BvhFile::read(&fixture(BANDAI)).unwrap();
    let mut p = vec![DVec3::ZERO; file.joints.len()];
    let mut r = vec![DQuat::IDENTITY; file.joints.len()];
    let mut i = 0;
    bencher.bench_local(|| {
        i = (i + 1) % file.frame_count();
        file.pose(black_box(i), &mut p, &mut r);
    });
}

#[divan::bench]
fn kinect_csv_parse_ges01(bencher: Bencher) {
    let text = std::fs::read_to_string(fixture("kinect-v2/Ges01_wavehand.csv")).unwrap();
    let frames = text.lines().count();
    bencher
        .counter(ItemsCount::new(frames))
        .bench(|| kinect_csv::parse(black_box(&text), "k").unwrap());
}

#[divan::bench]
fn recording_write_one_frame(bencher: Bencher) {
    let (clip, _) = kinect_csv::read_file(&fixture("kinect-v2/Ges01_wavehand.csv")).unwrap();
    let mut w =
        RecordingWriter::new(std::io::sink(), &RecordingHeader::for_clip(&clip), "sink").unwrap();
    let mut i = 0;
    bencher.bench_local(|| {
        i = (i + 1) % clip.frames.len();
        w.write_frame(black_box(&clip.frames[i])).unwrap();
    });
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn parse_all_shared_data(bencher: Bencher) {
    let Some(data) = moodcast::testdata::shared_data() else {
        return;
    };
    let mut paths: Vec<PathBuf> = Vec::new();
    for dir in ["bandai-namco-dataset-1/data", "kinect-v2-labanotation"] {
        for e in std::fs::read_dir(data.join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "bvh" || x == "csv") {
                paths.push(p);
            }
        }
    }
    let options = ReadOptions::default();
    bencher.counter(ItemsCount::new(paths.len())).bench(|| {
        for p in &paths {
            black_box(formats::read_clip(p, &options).unwrap());
        }
    });
}
