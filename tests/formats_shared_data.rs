//! Every real recording parses, with the invariants issue 2 names: for each BVH the frame
//! count matches `Frames:`, every bone keeps its length over all frames and the Bandai
//! hips stand 0.7..1.2 m above the lowest foot point (median frame; no frame above); for each Kinect CSV all 25 joints
//! are read and timestamps increase. The shared data (`../shared/data`) is skipped when
//! absent (a failure under `CI=true`); the fixtures are always checked.
//!
//! Also here, on the fixtures: conversions to `.mcr` and `.csv` and back are exact, and
//! the streaming writers allocate nothing per frame (a counting global allocator
//! watches the test's own thread).

mod alloc_support;

use alloc_support::allocations_during;
use moodcast::formats::bvh::{self, BvhFile};
use moodcast::formats::{self, ReadOptions};
use moodcast::skeleton::{Clip, KinectJoint, Skeleton, SkeletonKind};
use std::path::{Path, PathBuf};

fn files_with_ext(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .collect();
    v.sort();
    v
}

/// Runs `check` on every path on two threads (the machine has two cores; the BVH check
/// reads 144 files) and returns one line per file.
fn for_each_parallel(paths: &[PathBuf], check: fn(&Path) -> String) -> Vec<String> {
    let half = paths.len().div_ceil(2).max(1);
    std::thread::scope(|s| {
        let handles: Vec<_> = paths
            .chunks(half)
            .map(|chunk| s.spawn(move || chunk.iter().map(|p| check(p)).collect::<Vec<_>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a check panicked"))
            .collect()
    })
}

/// The `Frames:` number as written in the file, read independently of the parser.
fn declared_frames(text: &str) -> usize {
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("Frames:"))
        .expect("a Frames: line");
    line.trim_start()["Frames:".len()..].trim().parse().unwrap()
}

/// The joint indices at and below joint `root` of `s`.
fn subtree(s: &Skeleton, root: usize) -> Vec<usize> {
    (0..s.len())
        .filter(|&i| {
            let mut cur = Some(i);
            while let Some(c) = cur {
                if c == root {
                    return true;
                }
                cur = s.joints()[c].parent;
            }
            false
        })
        .collect()
}

/// Checks one BVH file; returns a summary line.
fn check_bvh(path: &Path) -> String {
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    let text = std::fs::read_to_string(path).unwrap();
    let file = BvhFile::parse(&text, &name).unwrap_or_else(|e| panic!("{e}"));
    let (clip, report) = file
        .to_clip(&name, &ReadOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(report.warnings.is_empty(), "{name}: {:?}", report.warnings);
    assert_eq!(
        clip.frames.len(),
        declared_frames(&text),
        "{name}: frame count"
    );
    assert!(
        (clip.rate_hz - 30.0).abs() < 1e-3,
        "{name}: {} Hz",
        clip.rate_hz
    );
    let s = &clip.skeleton;
    assert_eq!(s.kind(), SkeletonKind::Bvh);
    assert_eq!(s.len(), 27, "{name}: 22 joints and 5 End Sites");

    // Joints whose translation channels vary: their link to the parent is a trajectory,
    // not a bone. In this dataset that is Hips (and joint_Root, a root, in a few clips).
    let animated: Vec<&str> = file
        .joints
        .iter()
        .filter(|j| {
            j.channels.iter().enumerate().any(|(k, ch)| {
                ch.is_position() && {
                    let c = j.first_channel + k;
                    let first = file.frame(0)[c];
                    (0..file.frame_count()).any(|f| (file.frame(f)[c] - first).abs() > 1e-9)
                }
            })
        })
        .map(|j| j.name.as_str())
        .collect();
    assert!(
        animated == ["Hips"] || animated == ["joint_Root", "Hips"],
        "{name}: {animated:?}"
    );
    let mut bones = 0;
    for (p, c) in s.bones() {
        if s.joints()[c].name == "Hips" {
            continue;
        }
        let lengths: Vec<f64> = clip
            .frames
            .iter()
            .map(|f| {
                f.bodies[0].joints[p]
                    .position
                    .distance(f.bodies[0].joints[c].position)
            })
            .collect();
        let (lo, hi) = lengths
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), &l| {
                (lo.min(l), hi.max(l))
            });
        let mean = lengths.iter().sum::<f64>() / lengths.len() as f64;
        // Most files give every End Site an OFFSET of 0 0 0: a bone of length zero,
        // which must stay zero.
        let constant = if mean < 1e-9 {
            hi < 1e-9
        } else {
            (hi - lo) / mean < 1e-6
        };
        assert!(
            constant,
            "{name}: bone {}-{} spreads {lo}..{hi} m",
            s.joints()[p].name,
            s.joints()[c].name
        );
        bones += 1;
    }
    assert_eq!(bones, 25, "{name}");

    // Hips above the lowest point of either foot (ankle and below), every frame.
    let hips = s.kinect_index(KinectJoint::SpineBase).unwrap();
    let mut feet = subtree(s, s.kinect_index(KinectJoint::AnkleLeft).unwrap());
    feet.extend(subtree(s, s.kinect_index(KinectJoint::AnkleRight).unwrap()));
    assert_eq!(feet.len(), 6, "{name}: Foot, Toes, Toes_End on each side");
    let mut heights: Vec<f64> = clip
        .frames
        .iter()
        .map(|f| {
            let j = &f.bodies[0].joints;
            let lowest = feet
                .iter()
                .map(|&k| j[k].position.y)
                .fold(f64::INFINITY, f64::min);
            j[hips].position.y - lowest
        })
        .collect();
    heights.sort_by(f64::total_cmp);
    let (lo, median, hi) = (
        heights[0],
        heights[heights.len() / 2],
        heights[heights.len() - 1],
    );
    // Standing height (the median frame) within 0.7..1.2 m; no frame above 1.2 m or with
    // the hips below the feet. Single frames dip lower where the action crouches: measured
    // minima 0.25 m (dance-short, a floor move), 0.66 m (punch), 0.68 m (byebye happy).
    assert!(
        (0.7..=1.2).contains(&median) && lo > 0.0 && hi <= 1.2,
        "{name}: hips {lo:.3} (min) {median:.3} (median) {hi:.3} (max) m above the lowest foot point"
    );
    format!(
        "{name}: {} frames, hips {lo:.3} {median:.3} {hi:.3} m",
        clip.frames.len()
    )
}

/// Checks one Kinect v2 CSV file; returns a summary line.
fn check_kinect(path: &Path) -> String {
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    let (clip, report) =
        formats::read_clip(path, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert!(report.warnings.is_empty(), "{name}: {:?}", report.warnings);
    let text = std::fs::read_to_string(path).unwrap();
    let lines = text.lines().filter(|l| !l.trim().is_empty()).count();
    assert_eq!(clip.frames.len(), lines, "{name}: every line is a frame");
    assert_eq!(clip.skeleton.kind(), SkeletonKind::KinectV2);
    for f in &clip.frames {
        assert_eq!(f.bodies.len(), 1);
        assert_eq!(f.bodies[0].joints.len(), 25);
        assert!(f.bodies[0].joints.iter().all(|j| j.position.is_finite()));
    }
    for w in clip.frames.windows(2) {
        assert!(w[1].time_us > w[0].time_us, "{name}: times increase");
        assert!(w[1].seq > w[0].seq, "{name}: seq increases");
    }
    // Dropped frames keep their real times: seq jumps where the gap is.
    for (i, dt) in clip.gaps() {
        assert!(
            clip.frames[i].seq >= clip.frames[i - 1].seq + 2,
            "{name}: gap of {dt} s at {i}"
        );
    }
    format!(
        "{name}: {} frames, {} gaps",
        clip.frames.len(),
        clip.gaps().len()
    )
}

#[test]
fn every_shared_bvh_parses_with_constant_bones_and_standing_hips() {
    let Some(dir) = moodcast::testdata::bandai_dir() else {
        return;
    };
    let paths = files_with_ext(&dir, "bvh");
    assert_eq!(paths.len(), 144, "{}", dir.display());
    let lines = for_each_parallel(&paths, check_bvh);
    assert_eq!(lines.len(), 144);
    lines.iter().for_each(|l| eprintln!("{l}"));
}

#[test]
fn every_shared_kinect_csv_parses_with_25_joints_and_increasing_times() {
    let Some(dir) = moodcast::testdata::kinect_dir() else {
        return;
    };
    let paths = files_with_ext(&dir, "csv");
    assert_eq!(paths.len(), 7, "{}", dir.display());
    let lines = for_each_parallel(&paths, check_kinect);
    lines.iter().for_each(|l| eprintln!("{l}"));
    let rec = lines.iter().find(|l| l.starts_with("Rec01")).unwrap();
    assert!(!rec.ends_with(" 0 gaps"), "Rec01 has dropped frames: {rec}");
}

#[test]
fn fixtures_parse_like_the_shared_data() {
    let dir = moodcast::testdata::fixtures();
    let bvh = files_with_ext(&dir.join("bandai-namco"), "bvh");
    assert_eq!(bvh.len(), 8);
    for_each_parallel(&bvh, check_bvh);
    let csv = files_with_ext(&dir.join("kinect-v2"), "csv");
    assert_eq!(csv.len(), 2);
    for_each_parallel(&csv, check_kinect);
    // Rec01 is the noisy case: many inferred joints, read with their state.
    let (clip, _) = formats::read_clip(
        &dir.join("kinect-v2/Rec01_joints.csv"),
        &ReadOptions::default(),
    )
    .unwrap();
    let inferred = clip
        .frames
        .iter()
        .flat_map(|f| &f.bodies[0].joints)
        .filter(|j| j.state == moodcast::skeleton::TrackingState::Inferred)
        .count();
    assert!(inferred > 100, "{inferred} inferred joints");
}

fn assert_same_motion(a: &Clip, b: &Clip) {
    assert_eq!(a.frames.len(), b.frames.len());
    for (x, y) in a.frames.iter().zip(&b.frames) {
        assert_eq!(x.time_us, y.time_us);
        assert_eq!(x.bodies.len(), y.bodies.len());
        for (bx, by) in x.bodies.iter().zip(&y.bodies) {
            assert_eq!(bx.id, by.id);
            let px: Vec<_> = bx.joints.iter().map(|j| j.position).collect();
            let py: Vec<_> = by.joints.iter().map(|j| j.position).collect();
            assert_eq!(px, py);
        }
    }
}

#[test]
fn fixtures_convert_to_mcr_and_csv_and_back_exactly() {
    let dir = moodcast::testdata::fixtures();
    let tmp = tempfile::tempdir().unwrap();
    for input in [
        dir.join("kinect-v2/Ges01_wavehand.csv"),
        dir.join("bandai-namco/dataset-1_bow_angry_001.bvh"),
    ] {
        let (clip, _) = formats::read_clip(&input, &ReadOptions::default()).unwrap();
        let mcr = tmp.path().join("x.mcr");
        formats::write_clip(&mcr, &clip).unwrap();
        let (back, report) = formats::read_clip(&mcr, &ReadOptions::default()).unwrap();
        assert!(report.warnings.is_empty());
        assert_eq!(back.frames, clip.frames, "{}", input.display());
        assert_eq!(*back.skeleton, *clip.skeleton);
        assert_eq!(back.rate_hz, clip.rate_hz);

        let csv = tmp.path().join("x.csv");
        formats::write_clip(&csv, &clip).unwrap();
        let (back, _) = formats::read_clip(&csv, &ReadOptions::default()).unwrap();
        assert_same_motion(&clip, &back);
        // And once more: the export read back converts again, identically.
        let csv2 = tmp.path().join("y.csv");
        formats::write_clip(&csv2, &back).unwrap();
        assert_eq!(std::fs::read(&csv).unwrap(), std::fs::read(&csv2).unwrap());
    }
    // BVH cannot be streamed: the retargeting writer needs the whole clip.
    let (clip, _) = formats::read_clip(
        &dir.join("kinect-v2/Ges01_wavehand.csv"),
        &ReadOptions::default(),
    )
    .unwrap();
    let header = formats::RecordingHeader::for_clip(&clip);
    let e = formats::FrameWriter::create(&tmp.path().join("x.bvh"), &header, false)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("x.bvh: BVH cannot be written frame by frame"),
        "{e}"
    );
    // The streaming writer gives the same bytes as the whole-clip writer.
    let streamed = tmp.path().join("s.mcr");
    let mut w = formats::FrameWriter::create(&streamed, &header, false).unwrap();
    for f in &clip.frames {
        w.write_frame(f).unwrap();
    }
    w.finish().unwrap();
    let whole = tmp.path().join("w.mcr");
    formats::write_clip(&whole, &clip).unwrap();
    assert_eq!(
        std::fs::read(&streamed).unwrap(),
        std::fs::read(&whole).unwrap()
    );
}

#[test]
fn a_bandai_clip_read_in_metres_by_option_is_100_times_larger() {
    let path =
        moodcast::testdata::fixtures().join("bandai-namco/dataset-1_walk-left_normal_001.bvh");
    let (cm, _) = bvh::read_file(&path, &ReadOptions::default()).unwrap();
    let opts = ReadOptions {
        bvh_unit_m: Some(1.0),
        joint_map: None,
    };
    let (m, _) = bvh::read_file(&path, &opts).unwrap();
    let a = cm.frames[50].bodies[0].joints[7].position;
    let b = m.frames[50].bodies[0].joints[7].position;
    assert!((a * 100.0 - b).length() < 1e-9);
}

#[test]
fn streaming_writers_allocate_nothing_per_frame() {
    let dir = moodcast::testdata::fixtures();
    for input in [
        dir.join("kinect-v2/Rec01_joints.csv"),
        dir.join("bandai-namco/dataset-1_bow_sad_001.bvh"),
    ] {
        let (mut clip, _) = formats::read_clip(&input, &ReadOptions::default()).unwrap();
        // Styled frames with orientations exercise every field of a recording line.
        for (i, f) in clip.frames.iter_mut().enumerate() {
            f.style.emotion = Some("sad".into());
            f.style.intensity = 0.5;
            f.bodies[0].joints[i % 5].orientation = Some(glam::DQuat::from_rotation_y(0.25));
        }
        let header = formats::RecordingHeader::for_clip(&clip);
        let mut rec = formats::RecordingWriter::new(std::io::sink(), &header, "sink").unwrap();
        let mut csv = formats::CsvWriter::new(std::io::sink(), &clip.skeleton, "sink").unwrap();
        let n = allocations_during(|| {
            for f in &clip.frames {
                rec.write_frame(f).unwrap();
                csv.write_frame(f).unwrap();
            }
        });
        assert_eq!(
            n,
            0,
            "{}: {n} allocations writing {} frames",
            input.display(),
            clip.frames.len()
        );
    }
}
