//! Nothing changes for a user when the code moves: the outputs of `moodcast stylize` and of
//! `moodcast stream --speed 0 --out FILE.csv` (the frames as sent) for every mode (v2,
//! positions, thesis, ratio) and a few styles on three fixtures (the Kinect v2 wave and
//! recording, a Bandai Namco walk) match the stored ones in `tests/snapshots/outputs/`.
//!
//! Each stored output is its CSV with every value as an integer of 0.1 µm (1e-7 m; times in
//! 1e-7 s), each column a difference from the row before, gzipped: 30 outputs in well under
//! 1 MB. A value matches within 1e-6 (1 µm, 1 µs), far below anything a user could see and
//! far above what rustfft's run-time choice of SIMD code changes (~1e-12): a bit-exact hash
//! would fail on a CI machine with other vector units. The header and the shape (rows,
//! columns) must match exactly.
//!
//! `MOODCAST_BLESS=1 cargo test --test snapshot_outputs` writes the snapshots afresh from
//! the current build (only when an output is meant to change; say why in the commit).

mod cli_support;

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use cli_support::{fixture, moodcast, succeeds};

/// Stored values are integers of this unit (m for positions, s for times).
const UNIT: f64 = 1e-7;
/// The largest difference a value may have from its stored one (m, s).
const TOLERANCE: f64 = 1e-6;

/// The (mode, style) pairs every fixture runs: each mode once, v2 (the default) twice.
const MODES: [(&str, &str); 5] = [
    ("v2", "angry"),
    ("v2", "sad"),
    ("positions", "happy"),
    ("thesis", "angry"),
    ("ratio", "sad"),
];

fn snapshot_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots/outputs")
}

/// The values of a CSV output: its header, and each row's fields as numbers.
struct Table {
    header: String,
    rows: Vec<Vec<f64>>,
}

fn parse(text: &str, what: &str) -> Table {
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().to_owned();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| {
                    v.parse::<f64>()
                        .unwrap_or_else(|_| panic!("{what}: {v:?} is not a number"))
                })
                .collect()
        })
        .collect();
    Table { header, rows }
}

/// `table` as stored: header, then per row each column's change in `UNIT`s; gzipped.
fn encode(table: &Table) -> Vec<u8> {
    let mut text = table.header.clone();
    text.push('\n');
    let mut prev: Vec<i64> = Vec::new();
    for row in &table.rows {
        let q: Vec<i64> = row.iter().map(|v| (v / UNIT).round() as i64).collect();
        let deltas: Vec<String> = q
            .iter()
            .enumerate()
            .map(|(i, v)| (v - prev.get(i).copied().unwrap_or(0)).to_string())
            .collect();
        text.push_str(&deltas.join(","));
        text.push('\n');
        prev = q;
    }
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    gz.write_all(text.as_bytes()).unwrap();
    gz.finish().unwrap()
}

/// The inverse of [`encode`] (values within `UNIT / 2` of the encoded ones).
fn decode(bytes: &[u8]) -> Table {
    let mut text = String::new();
    flate2::read::GzDecoder::new(bytes)
        .read_to_string(&mut text)
        .unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().to_owned();
    let mut prev: Vec<i64> = Vec::new();
    let rows = lines
        .map(|l| {
            let q: Vec<i64> = l
                .split(',')
                .enumerate()
                .map(|(i, d)| d.parse::<i64>().unwrap() + prev.get(i).copied().unwrap_or(0))
                .collect();
            let row = q.iter().map(|&v| v as f64 * UNIT).collect();
            prev = q;
            row
        })
        .collect();
    Table { header, rows }
}

/// Checks `got` against the stored `name`, or stores it under `MOODCAST_BLESS=1`.
fn check(name: &str, got: &Table) {
    let path = snapshot_dir().join(format!("{name}.csv.gz"));
    if std::env::var_os("MOODCAST_BLESS").is_some_and(|v| v == "1") {
        std::fs::create_dir_all(snapshot_dir()).unwrap();
        std::fs::write(&path, encode(got)).unwrap();
        return;
    }
    let bytes = std::fs::read(&path).unwrap_or_else(|e| {
        panic!(
            "{name}: no snapshot at {} ({e}); MOODCAST_BLESS=1 writes it",
            path.display()
        )
    });
    let want = decode(&bytes);
    assert_eq!(got.header, want.header, "{name}: the header changed");
    assert_eq!(
        got.rows.len(),
        want.rows.len(),
        "{name}: the row count changed"
    );
    for (r, (g, w)) in got.rows.iter().zip(&want.rows).enumerate() {
        assert_eq!(g.len(), w.len(), "{name}: row {r} has another column count");
        let columns: Vec<&str> = got.header.split(',').collect();
        for (c, (a, b)) in g.iter().zip(w).enumerate() {
            assert!(
                (a - b).abs() <= TOLERANCE,
                "{name}: row {r}, column {}: {a} now, {b} stored",
                columns.get(c).unwrap_or(&"?")
            );
        }
    }
}

/// Runs `stylize` and `stream --speed 0` of fixture `rel` (short name `key`) in every
/// (mode, style) of [`MODES`] and checks each output.
fn snapshot_fixture(key: &str, rel: &str) {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture(rel);
    for (mode, style) in MODES {
        let stylized = dir.path().join(format!("stylize-{mode}-{style}.csv"));
        succeeds(
            moodcast()
                .args([
                    "stylize",
                    &input,
                    "--emotion",
                    style,
                    "--mode",
                    mode,
                    "--out",
                ])
                .arg(&stylized),
        );
        let streamed = dir.path().join(format!("stream-{mode}-{style}.csv"));
        succeeds(
            moodcast()
                .args(["stream", "--source", &input, "--speed", "0", "--no-status"])
                .args(["--emotion", style, "--mode", mode, "--out"])
                .arg(&streamed),
        );
        for (cmd, path) in [("stylize", &stylized), ("stream", &streamed)] {
            let name = format!("{cmd}-{key}-{mode}-{style}");
            let text = std::fs::read_to_string(path).unwrap();
            check(&name, &parse(&text, &name));
        }
    }
}

#[test]
fn kinect_wave_outputs_unchanged() {
    snapshot_fixture("wave", "kinect-v2/Ges01_wavehand.csv");
}

#[test]
fn kinect_recording_outputs_unchanged() {
    snapshot_fixture("rec01", "kinect-v2/Rec01_joints.csv");
}

#[test]
fn bandai_walk_outputs_unchanged() {
    snapshot_fixture("walk", "bandai-namco/dataset-1_walk-left_normal_001.bvh");
}

#[test]
fn encoding_keeps_values_within_half_a_unit() {
    let t = Table {
        header: "a,b".into(),
        rows: vec![
            vec![0.123456789, -2.5],
            vec![0.0, 1e-9],
            vec![-0.33333333, 7.0],
        ],
    };
    let back = decode(&encode(&t));
    assert_eq!(back.header, t.header);
    for (g, w) in back.rows.iter().zip(&t.rows) {
        for (a, b) in g.iter().zip(w) {
            assert!((a - b).abs() <= UNIT / 2.0 + 1e-15, "{a} vs {b}");
        }
    }
}
