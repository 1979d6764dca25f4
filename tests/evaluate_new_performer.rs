//! The new-performer protocol (issue 20, item 1) on the shared Bandai Namco data
//! (../shared/data; skipped when absent, a failure under CI=true): styles learned from
//! dataset-1 without walk-left and walk-right, dataset-2's neutral walks stylized with
//! each, the change each output makes ranked against dataset-1's real walk-left /
//! walk-right changes.
//!
//! The structure, and engine v2 ahead of positions and thesis offline: the library protocol on all 18 walks
//! (54 cases per mode over angry, happy and sad, 252 over the 14 styles; about 15 s in
//! release), the same as `moodcast evaluate --new-performer
//! ../shared/data/bandai-namco-dataset-2 --no-loao`; the CLI on a folder of one walk,
//! its JSON drawn by `moodcast plot confusion`; and the CLI's errors.

use moodcast::style::learn::PairsFile;
use moodcast::style::new_performer::{NewPerformerOptions, new_performer};
use moodcast::style::recognition::{NEUTRAL, NO_CHANGE};
use std::path::Path;
use std::process::Command;

/// Dataset-2's neutral walks, `walk_normal_007` … `024`.
const WALKS: usize = 18;

fn pairs_path() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/styles/bandai-pairs.toml")
}

#[test]
fn every_mode_ranks_every_walk_and_style() {
    let Some(data) = moodcast::testdata::shared_data() else {
        return;
    };
    let pairs = PairsFile::load(&pairs_path()).unwrap();
    let options = NewPerformerOptions::default();
    let mut last = (0, 0);
    let r = new_performer(
        &pairs,
        &data.join("bandai-namco-dataset-1"),
        &data.join("bandai-namco-dataset-2"),
        &options,
        &mut |done, total| last = (done, total),
    )
    .unwrap();
    assert_eq!(r.walks.len(), WALKS);
    assert!(
        r.walks.iter().all(|w| w.contains("walk_normal")),
        "{:?}",
        r.walks
    );
    assert_eq!(r.styles.len(), 14);
    assert_eq!(r.labels.len(), 15);
    assert_eq!(r.labels.last().map(String::as_str), Some(NEUTRAL));
    assert_eq!(r.real_changes.len(), 15);
    // Every run reported, offline and live.
    let modes = [
        NO_CHANGE,
        "v2",
        "positions",
        "thesis",
        "live-v2",
        "live-positions",
    ];
    assert_eq!(r.modes(), modes);
    assert_eq!(last, (WALKS * 14 * 5, WALKS * 14 * 5));
    for mode in modes {
        let all = r.row(mode, "all").unwrap();
        let emotions = r.row(mode, "emotions").unwrap();
        assert_eq!(all.cases, WALKS * 14, "{all:?}");
        assert_eq!(emotions.cases, WALKS * 3, "{emotions:?}");
        assert_eq!((all.cases, emotions.cases), (252, 54));
        assert!((1.0..=15.0).contains(&all.mean_rank), "{all:?}");
        for style in &r.styles {
            assert_eq!(r.row(mode, style).unwrap().cases, WALKS);
        }
        // The confusion matrix holds every case, a row per style, a column per label.
        let m = &r.confusion[mode];
        assert_eq!(m.len(), 14);
        assert!(m.iter().all(|row| row.len() == 15));
        assert_eq!(m.iter().flatten().sum::<usize>(), WALKS * 14);
    }
    for case in &r.cases {
        assert!((1..=15).contains(&case.rank), "{case:?}");
        assert!(r.labels.contains(&case.nearest), "{case:?}");
    }
    // The zero change is the neutral label's own: nearest to it, never recognised.
    for case in r.cases.iter().filter(|c| c.mode == NO_CHANGE) {
        assert_eq!(case.nearest, NEUTRAL, "{case:?}");
        assert!(case.rank >= 2, "{case:?}");
    }
    assert_eq!(r.row(NO_CHANGE, "all").unwrap().recognised, 0);
    // Engine v2 offline names the actions it chose, never a held-out one.
    for case in r.cases.iter().filter(|c| c.mode == "v2") {
        assert!(!case.used.is_empty(), "{case:?}");
        assert!(
            !case
                .used
                .split(", ")
                .any(|a| a == "walk-left" || a == "walk-right"),
            "{case:?}"
        );
    }
    // Engine v2 carries over to the new performers better than the positional transfer
    // and the thesis' (issue 20: one gain per segment for its three axes), on the
    // emotions and on the 14 styles.
    for styles in ["emotions", "all"] {
        let v2 = r.row("v2", styles).unwrap().recognised;
        for other in ["positions", "thesis"] {
            let o = r.row(other, styles).unwrap().recognised;
            assert!(v2 > o, "{styles}: v2 {v2} recognised, {other} {o}");
        }
    }
    // The table names every mode and style.
    let table = r.table();
    for word in modes
        .iter()
        .copied()
        .chain(["angry", "chimpira", "mean rank"])
    {
        assert!(table.contains(word), "{word}: {table}");
    }
}

fn moodcast(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_moodcast"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn the_cli_prints_json_that_plot_confusion_draws() {
    let Some(data) = moodcast::testdata::shared_data() else {
        return;
    };
    let d1 = data.join("bandai-namco-dataset-1").display().to_string();
    let walk = data.join("bandai-namco-dataset-2/data/dataset-2_walk_normal_007.bvh");
    let dir = std::env::temp_dir().join(format!("moodcast-np-one-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(&walk, dir.join("dataset-2_walk_normal_007.bvh")).unwrap();
    let pairs = pairs_path().display().to_string();
    let dir_s = dir.display().to_string();
    let args = [
        "evaluate",
        "--pairs",
        &pairs,
        "--data",
        &d1,
        "--new-performer",
        &dir_s,
        "--no-loao",
        "--json",
    ];
    let out = moodcast(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        v["recognition"].is_null() && v["toward_away"].is_null(),
        "{v}"
    );
    let np = &v["new_performer"];
    assert_eq!(np["walks"].as_array().unwrap().len(), 1);
    assert_eq!(np["labels"].as_array().unwrap().len(), 15);
    assert_eq!(np["confusion"]["live-v2"].as_array().unwrap().len(), 14);
    let json = dir.join("np.json");
    std::fs::write(&json, &out.stdout).unwrap();
    let png = dir.join("np-live-v2.png");
    let plot = moodcast(&[
        "plot",
        "confusion",
        &json.display().to_string(),
        "--mode",
        "live-v2",
        "--out",
        &png.display().to_string(),
    ]);
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    // The text table names the live rows.
    let out = moodcast(&args[..args.len() - 1]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("live-positions"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_cli_says_what_it_expected() {
    let Some(data) = moodcast::testdata::shared_data() else {
        return;
    };
    let d1 = data.join("bandai-namco-dataset-1").display().to_string();
    let pairs = pairs_path().display().to_string();
    let run = |args: &[&str]| {
        let out = moodcast(args);
        assert!(!out.status.success(), "{args:?}");
        let e = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(!e.contains("panicked"), "{e}");
        e
    };
    // A folder without walks (dataset-1's own folder has no `walk_normal` file).
    let empty = std::env::temp_dir().join(format!("moodcast-np-cli-{}", std::process::id()));
    std::fs::create_dir_all(&empty).unwrap();
    let dir = empty.display().to_string();
    let e = run(&[
        "evaluate",
        "--pairs",
        &pairs,
        "--data",
        &d1,
        "--new-performer",
        &dir,
        "--no-loao",
    ]);
    assert!(e.contains(&dir) && e.contains("walk_normal"), "{e}");
    let _ = std::fs::remove_dir_all(&empty);
    // --no-loao alone leaves nothing to run.
    let e = run(&["evaluate", "--pairs", &pairs, "--data", &d1, "--no-loao"]);
    assert!(e.contains("--new-performer"), "{e}");
}
