//! Malformed inputs give a clear error that names the file and the line, never a panic:
//! a table of broken files read through `formats::read_clip` (as `inspect` and `convert`
//! do), and property tests that feed random bytes and mutated valid files to every reader.

use moodcast::formats::{self, ReadOptions, bvh, csv_export, kinect_csv, recording};
use moodcast::skeleton::{JointMap, Skeleton};
use proptest::prelude::*;
use std::path::Path;

const BVH_OK: &str = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n  JOINT Spine\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    End Site\n    {\n      OFFSET 0 5 0\n    }\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333333\n0 90 0 0 0 0 0 0 0\n1 90 0 -0 1e-3 0 5 0 0\n";

/// One Kinect v2 CSV line: a timestamp and 25 joints, with a trailing comma.
fn kinect_line(tick: i64) -> String {
    let mut s = tick.to_string();
    for j in 0..25 {
        s.push_str(&format!(",{},0.5,2.1,2", j as f64 * 0.01));
    }
    s.push(',');
    s
}

fn kinect_ok() -> String {
    format!(
        "{}\n{}\n{}\n",
        kinect_line(1000),
        kinect_line(334_333),
        kinect_line(667_666)
    )
}

fn recording_ok() -> Vec<u8> {
    let (clip, _) = kinect_csv::parse(&kinect_ok(), "k.csv").unwrap();
    let header = formats::RecordingHeader::for_clip(&clip);
    let mut w = recording::RecordingWriter::new(Vec::new(), &header, "mem").unwrap();
    for f in &clip.frames {
        w.write_frame(f).unwrap();
    }
    w.into_inner().unwrap()
}

/// Writes `bytes` as `name` in a fresh folder, reads it with `read_clip`, and returns the
/// error message with the folder replaced by `DIR`.
fn error_of(name: &str, bytes: &[u8], options: &ReadOptions) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    match formats::read_clip(&path, options) {
        Ok((clip, _)) => panic!("{name} read without error ({} frames)", clip.frames.len()),
        Err(e) => e
            .to_string()
            .replace(&dir.path().display().to_string(), "DIR"),
    }
}

#[test]
fn malformed_files_give_errors_naming_file_and_line() {
    let no_options = ReadOptions::default();
    let bad_map = JointMap::parse(
        "name = \"pelvis-map\"\n[joints]\nPelvis = \"SpineBase\"\n",
        "m.toml",
    )
    .unwrap();
    let with_bad_map = ReadOptions {
        bvh_unit_m: None,
        joint_map: Some(bad_map),
    };
    let rec = String::from_utf8(recording_ok()).unwrap();
    let rec_header = rec.lines().next().unwrap().to_string();
    let png: &[u8] = &[
        0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a, 0, 0, 0, 0x0d, b'I', b'H', b'D', b'R',
    ];

    let cases: Vec<(&str, Vec<u8>, &ReadOptions, &str)> = vec![
        // BVH
        (
            "empty.bvh",
            b"".to_vec(),
            &no_options,
            "DIR/empty.bvh:1: empty file: expected a BVH file starting with HIERARCHY",
        ),
        (
            "binary.bvh",
            png.to_vec(),
            &no_options,
            "DIR/binary.bvh:1: not a text file: byte 0 (0x89) is not UTF-8",
        ),
        (
            "nul.bvh",
            vec![0; 64],
            &no_options,
            "DIR/nul.bvh:1: expected HIERARCHY at the start of a BVH file, found '\\0\\0",
        ),
        (
            "no-motion.bvh",
            BVH_OK.as_bytes()[..BVH_OK.find("MOTION").unwrap()].to_vec(),
            &no_options,
            "DIR/no-motion.bvh:15: the file ends here, but ROOT or MOTION was expected",
        ),
        (
            "channels.bvh",
            BVH_OK
                .replace(
                    "CHANNELS 3 Zrotation Xrotation Yrotation",
                    "CHANNELS 4 Zrotation Xrotation Yrotation",
                )
                .into_bytes(),
            &no_options,
            "DIR/channels.bvh:10: CHANNELS 4 lists 3 channel names, then 'End', which is not a channel",
        ),
        (
            "channel-name.bvh",
            BVH_OK
                .replace(
                    "CHANNELS 3 Zrotation Xrotation Yrotation",
                    "CHANNELS 3 Zrotation Xrotation Wrotation",
                )
                .into_bytes(),
            &no_options,
            "DIR/channel-name.bvh:9: CHANNELS 3 lists 2 channel names, then 'Wrotation'",
        ),
        (
            "short-row.bvh",
            BVH_OK
                .replace("1 90 0 -0 1e-3 0 5 0 0", "1 90 0 -0 1e-3 0 5")
                .into_bytes(),
            &no_options,
            "DIR/short-row.bvh:20: frame 2 has 7 values, expected 9 (one per channel of the hierarchy)",
        ),
        (
            "long-row.bvh",
            BVH_OK
                .replace("1 90 0 -0 1e-3 0 5 0 0", "1 90 0 -0 1e-3 0 5 0 0 0")
                .into_bytes(),
            &no_options,
            "DIR/long-row.bvh:20: frame 2 has 10 values, expected 9",
        ),
        (
            "nan.bvh",
            BVH_OK
                .replace("1 90 0 -0 1e-3", "1 90 NaN -0 1e-3")
                .into_bytes(),
            &no_options,
            "DIR/nan.bvh:20: frame 2, value 3: 'NaN' is not a finite number",
        ),
        (
            "text-number.bvh",
            BVH_OK
                .replace("OFFSET 0 10 0", "OFFSET 0 1O 0")
                .into_bytes(),
            &no_options,
            "DIR/text-number.bvh:8: OFFSET y: '1O' is not a finite number",
        ),
        (
            "frames.bvh",
            BVH_OK.replace("Frames: 2", "Frames: 3").into_bytes(),
            &no_options,
            "DIR/frames.bvh:20: 'Frames: 3' declares 3 frames, but the file has 2 frame rows",
        ),
        (
            "frames-text.bvh",
            BVH_OK.replace("Frames: 2", "Frames: two").into_bytes(),
            &no_options,
            "DIR/frames-text.bvh:17: Frames: 'two' is not a whole number of frames",
        ),
        (
            "frame-time.bvh",
            BVH_OK
                .replace("Frame Time: 0.0333333", "Frame Time: 0")
                .into_bytes(),
            &no_options,
            "DIR/frame-time.bvh:18: Frame Time: 0 s is not a positive duration",
        ),
        (
            "no-offset.bvh",
            BVH_OK.replace("    OFFSET 0 10 0\n", "").into_bytes(),
            &no_options,
            "DIR/no-offset.bvh:6: joint 'Spine' has no OFFSET",
        ),
        (
            "duplicate.bvh",
            BVH_OK.replace("JOINT Spine", "JOINT Hips").into_bytes(),
            &no_options,
            "DIR/duplicate.bvh:6: joint name 'Hips' is used twice",
        ),
        (
            "unclosed.bvh",
            BVH_OK.replacen("}\nMOTION", "MOTION", 1).into_bytes(),
            &no_options,
            "DIR/unclosed.bvh:15: in joint 'Hips': expected OFFSET, CHANNELS, JOINT, End Site or '}', found 'MOTION'",
        ),
        (
            "end-site-channels.bvh",
            BVH_OK
                .replace(
                    "      OFFSET 0 5 0\n",
                    "      OFFSET 0 5 0\n CHANNELS 1 Xrotation\n",
                )
                .into_bytes(),
            &no_options,
            "DIR/end-site-channels.bvh:13: an End Site has no CHANNELS",
        ),
        (
            "bad-map.bvh",
            BVH_OK.as_bytes().to_vec(),
            &with_bad_map,
            "DIR/bad-map.bvh: joint map 'pelvis-map' names joint 'Pelvis', which skeleton 'Hips' does not have; its joints are: Hips, Spine, Spine_End",
        ),
        // Kinect v2 CSV
        (
            "empty.csv",
            b"".to_vec(),
            &no_options,
            "DIR/empty.csv: no frames: expected lines of a timestamp and 25 × (x, y, z, tracking state)",
        ),
        (
            "binary.csv",
            png.to_vec(),
            &no_options,
            "DIR/binary.csv:1: not a text file: byte 0 (0x89) is not UTF-8",
        ),
        (
            "short.csv",
            format!("{}\n{}\n", kinect_line(0), &kinect_line(10)[..60]).into_bytes(),
            &no_options,
            "DIR/short.csv:2: ",
        ),
        (
            "fields.csv",
            format!(
                "{}\n{}\n",
                kinect_line(0),
                kinect_line(10).trim_end_matches(",2,")
            )
            .into_bytes(),
            &no_options,
            "DIR/fields.csv:2: 100 fields, expected 101 (a timestamp and 25 joints × x, y, z, tracking state; a trailing comma is allowed)",
        ),
        (
            "nan.csv",
            kinect_ok().replacen(",0.5,", ",nan,", 2).into_bytes(),
            &no_options,
            "DIR/nan.csv:1: field 3 (SpineBase.y): 'nan' is not a finite number",
        ),
        (
            "tick.csv",
            format!("{}\n12:30:01{}\n", kinect_line(0), &kinect_line(10)[2..]).into_bytes(),
            &no_options,
            "DIR/tick.csv:2: timestamp '12:30:01' is not a whole number of 100 ns ticks",
        ),
        (
            "state.csv",
            kinect_ok().replacen(",2,", ",tracked,", 1).into_bytes(),
            &no_options,
            "DIR/state.csv:1: field 5 (SpineBase tracking state): 'tracked' is not 0 (not tracked), 1 (inferred) or 2 (tracked)",
        ),
        // Wide CSV export read back
        (
            "export.csv",
            b"time_s,body,A.x,A.y\n".to_vec(),
            &no_options,
            "DIR/export.csv:1: 2 joint columns, expected three (.x, .y, .z) per joint",
        ),
        (
            "export-row.csv",
            b"time_s,body,A.x,A.y,A.z\n0.0,zero,1,2,3\n".to_vec(),
            &no_options,
            "DIR/export-row.csv:2: body 'zero' is not a body id (a whole number)",
        ),
        // Recordings
        (
            "empty.mcr",
            b"".to_vec(),
            &no_options,
            "DIR/empty.mcr: empty file: expected a 'moodcast-recording' header line",
        ),
        (
            "binary.mcr",
            png.to_vec(),
            &no_options,
            "DIR/binary.mcr:1: not a moodcast recording header (a JSON object with \"format\": \"moodcast-recording\"): expected value (column 1)",
        ),
        (
            "bvh.mcr",
            BVH_OK.as_bytes().to_vec(),
            &no_options,
            "DIR/bvh.mcr:1: not a moodcast recording header",
        ),
        (
            "format.mcr",
            rec.replacen("moodcast-recording", "mocap-recording", 1)
                .into_bytes(),
            &no_options,
            "DIR/format.mcr:1: format is 'mocap-recording', expected 'moodcast-recording'",
        ),
        (
            "units.mcr",
            rec.replacen("\"units\":\"m\"", "\"units\":\"cm\"", 1)
                .into_bytes(),
            &no_options,
            "DIR/units.mcr:1: units are 'cm', expected \"m\" (metres)",
        ),
        (
            "kinect-name.mcr",
            rec.replacen("\"kinect\":\"Head\"", "\"kinect\":\"Hed\"", 1)
                .into_bytes(),
            &no_options,
            "DIR/kinect-name.mcr:1: joint 'Head' maps to 'Hed', which is not a Kinect v2 joint",
        ),
        (
            "mid-header.mcr",
            rec_header.as_bytes()[..rec_header.len() / 2].to_vec(),
            &no_options,
            "DIR/mid-header.mcr:1: the file ends inside its header",
        ),
        (
            "joints.mcr",
            rec.replacen("[[0.0,0.5,2.1],", "[", 1).into_bytes(),
            &no_options,
            "DIR/joints.mcr:2: body 0: 24 positions, but the skeleton has 25 joints",
        ),
        (
            "frame.mcr",
            format!("{rec_header}\n{{\"time_us\":\"soon\"}}\n").into_bytes(),
            &no_options,
            "DIR/frame.mcr:2: not a recording frame: invalid type: string \"soon\", expected i64 (column 17)",
        ),
        // Unknown extension
        (
            "motion.fbx",
            b"Kaydara FBX Binary".to_vec(),
            &no_options,
            "DIR/motion.fbx: unknown file type; expected .bvh (motion capture), .csv (Kinect v2 body frames) or .mcr (moodcast recording)",
        ),
    ];
    let mut failures = Vec::new();
    for (name, bytes, options, expected) in &cases {
        let message = error_of(name, bytes, options);
        if !message.starts_with(expected) {
            failures.push(format!(
                "{name}:\n  got      {message}\n  expected {expected}..."
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

#[test]
fn the_valid_inputs_of_the_table_do_read() {
    let (clip, _) = bvh::parse(BVH_OK, "ok.bvh", &ReadOptions::default()).unwrap();
    assert_eq!(clip.frames.len(), 2);
    let (clip, _) = kinect_csv::parse(&kinect_ok(), "ok.csv").unwrap();
    assert_eq!(clip.frames.len(), 3);
    let (_, clip, _) = recording::parse(&recording_ok(), "ok.mcr").unwrap();
    assert_eq!(clip.frames.len(), 3);
    assert_eq!(clip.skeleton, Skeleton::kinect_v2_arc());
}

/// Every reader on `bytes`: it may fail, but with a message naming the input, and never
/// panic.
fn read_all_ways(bytes: &[u8]) {
    let text = String::from_utf8_lossy(bytes);
    let checks: [(&str, Result<(), moodcast::formats::FormatError>); 4] = [
        (
            "fuzz.bvh",
            bvh::parse(&text, "fuzz.bvh", &ReadOptions::default()).map(|_| ()),
        ),
        ("fuzz.csv", kinect_csv::parse(&text, "fuzz.csv").map(|_| ())),
        (
            "export.csv",
            csv_export::parse(&text, "export.csv").map(|_| ()),
        ),
        ("fuzz.mcr", recording::parse(bytes, "fuzz.mcr").map(|_| ())),
    ];
    for (label, result) in checks {
        if let Err(e) = result {
            let m = e.to_string();
            assert!(m.starts_with(label), "{m}");
        }
    }
}

/// A small valid input for each reader, for mutation.
fn seeds() -> Vec<Vec<u8>> {
    let export = {
        let (clip, _) = kinect_csv::parse(&kinect_ok(), "k.csv").unwrap();
        let mut w = csv_export::CsvWriter::new(Vec::new(), &clip.skeleton, "mem").unwrap();
        for f in &clip.frames {
            w.write_frame(f).unwrap();
        }
        w.into_inner().unwrap()
    };
    vec![
        BVH_OK.as_bytes().to_vec(),
        kinect_ok().into_bytes(),
        export,
        recording_ok(),
    ]
}

#[derive(Debug, Clone)]
enum Mutation {
    Set(usize, u8),
    Insert(usize, u8),
    Delete(usize),
    Truncate(usize),
    Duplicate(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let b = prop_oneof![
        Just(b'\n'),
        Just(b' '),
        Just(b','),
        Just(b'{'),
        Just(b'}'),
        Just(b'-'),
        Just(b'e'),
        Just(b'0'),
        Just(b'9'),
        Just(b'"'),
        any::<u8>()
    ];
    prop_oneof![
        (any::<usize>(), b.clone()).prop_map(|(i, v)| Mutation::Set(i, v)),
        (any::<usize>(), b).prop_map(|(i, v)| Mutation::Insert(i, v)),
        any::<usize>().prop_map(Mutation::Delete),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), 1usize..200).prop_map(|(i, n)| Mutation::Duplicate(i, n)),
    ]
}

fn mutate(mut bytes: Vec<u8>, mutations: &[Mutation]) -> Vec<u8> {
    for m in mutations {
        let len = bytes.len().max(1);
        match *m {
            Mutation::Set(i, v) => {
                if let Some(b) = bytes.get_mut(i % len) {
                    *b = v;
                }
            }
            Mutation::Insert(i, v) => bytes.insert(i % (bytes.len() + 1), v),
            Mutation::Delete(i) => {
                if !bytes.is_empty() {
                    bytes.remove(i % len);
                }
            }
            Mutation::Truncate(i) => bytes.truncate(i % len),
            Mutation::Duplicate(i, n) => {
                let start = i % len;
                let end = (start + n).min(bytes.len());
                let piece = bytes.get(start..end).unwrap_or(&[]).to_vec();
                bytes.splice(start..start, piece);
            }
        }
    }
    bytes
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic_any_reader(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        read_all_ways(&bytes);
    }

    #[test]
    fn mutated_valid_files_never_panic_any_reader(
        seed in 0usize..4,
        mutations in proptest::collection::vec(mutation(), 1..8),
    ) {
        let bytes = mutate(seeds().swap_remove(seed), &mutations);
        read_all_ways(&bytes);
    }
}

#[test]
fn a_missing_file_names_its_path() {
    let e = formats::read_clip(Path::new("/nonexistent/x.bvh"), &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("/nonexistent/x.bvh: "), "{e}");
}
