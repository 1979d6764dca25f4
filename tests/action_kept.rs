//! A style keeps the performer's action (issue 20, item 0; DESIGN.md "A style changes how
//! an action is done, never which action"): per moving arm, the styled wrist's height
//! above its shoulder follows the input's (r ≥ 0.9) and the wrist stays within 0.3 m of
//! the input's, relative to the shoulder (p95).
//!
//! - The bundled wave (fixtures/kinect-v2/Ges01_wavehand.csv, real Kinect v2 data in the
//!   repo) with every shipped style, engine v2 (the default) offline and live: at most 1
//!   of the 14 styles breaks the wave.
//! - The seven real Kinect recordings of ../shared/data × angry, happy, sad (skipped
//!   when the folder is absent, a failure under CI=true): engine v2 never moves a wrist
//!   more than 0.3 m from the performer's, and breaks at most the few arms it does today
//!   (4 of 36 offline, 6 of 36 live, each by its correlation).
//! - The Bandai clips under leave one action out (9 actions × angry, happy, sad, models
//!   learned without the action; ../shared/data): no wrist more than 0.3 m from the
//!   input's, and no more broken arms than today (19 of 39 offline and live, mostly the
//!   walks, whose wrists move 3–6 cm in height).
//! - The command: `moodcast evaluate --no-loao --action-kept FILE` prints the table.

use moodcast::style::action_check::{
    ActionCheckOptions, Run, check_leave_one_action_out, check_recordings, recordings,
};
use moodcast::style::action_kept::MAX_P95_M;
use moodcast::style::learn::{LearnOptions, PairsFile};
use moodcast::style::model::StyleModel;
use moodcast::style::positional::transfer::TransferMode;
use std::path::Path;
use std::process::Command;

fn v2_runs() -> ActionCheckOptions {
    ActionCheckOptions {
        runs: vec![
            Run {
                mode: TransferMode::V2,
                live: false,
            },
            Run {
                mode: TransferMode::V2,
                live: true,
            },
        ],
        ..ActionCheckOptions::default()
    }
}

#[test]
fn every_shipped_style_keeps_the_bundled_wave_offline_and_live() {
    let wave = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/kinect-v2/Ges01_wavehand.csv");
    let styles: Vec<String> = StyleModel::builtin_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(styles.len(), 14);
    let r = check_recordings(&[wave], &styles, &v2_runs(), &mut |_, _| {}).unwrap();
    for run in ["v2", "live v2"] {
        let (broken, cases) = r.cases_broken(run);
        assert_eq!(cases, 14, "{run}");
        // The right arm waves; every style is judged on it.
        let s = r.summary(run, &[]);
        assert_eq!(s.moving, 14, "{run}: {}", r.table(run));
        assert!(
            broken <= 1,
            "{run}: {broken} of 14 styles break the wave\n{}\n{:#?}",
            r.table(run),
            r.broken_lines()
        );
        assert!(s.max_p95_m <= MAX_P95_M, "{run}: {s:?}");
    }
}

#[test]
fn the_kinect_recordings_keep_their_arms_with_the_emotions() {
    let Some(data) = moodcast::testdata::shared_data() else {
        return;
    };
    let files = recordings(&data.join("kinect-v2-labanotation")).unwrap();
    assert_eq!(files.len(), 7, "{files:?}");
    let styles: Vec<String> = ["angry", "happy", "sad"].map(String::from).to_vec();
    let r = check_recordings(&files, &styles, &v2_runs(), &mut |_, _| {}).unwrap();
    for (run, most) in [("v2", 4), ("live v2", 6)] {
        let s = r.summary(run, &[]);
        assert_eq!(s.moving, 36, "{run}: {}", r.table(run));
        assert!(s.max_p95_m <= MAX_P95_M, "{run}: {s:?}");
        assert!(
            s.broken <= most,
            "{run}: {} of 36 arms broken (at most {most})\n{}\n{:#?}",
            s.broken,
            r.table(run),
            r.broken_lines()
        );
        assert!(s.median_correlation >= 0.95, "{run}: {s:?}");
    }
}

#[test]
fn the_bandai_actions_left_out_keep_their_wrists_near_the_input() {
    let Some(data) = moodcast::testdata::shared_data() else {
        return;
    };
    let pairs = PairsFile::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("config/styles/bandai-pairs.toml"),
    )
    .unwrap();
    let styles: Vec<String> = ["angry", "happy", "sad"].map(String::from).to_vec();
    let r = check_leave_one_action_out(
        &pairs,
        &data.join("bandai-namco-dataset-1"),
        &styles,
        &LearnOptions::default(),
        &v2_runs(),
        &mut |_, _| {},
    )
    .unwrap();
    for run in ["v2", "live v2"] {
        let (_, cases) = r.cases_broken(run);
        assert_eq!(cases, 27, "{run}");
        let s = r.summary(run, &[]);
        assert_eq!(s.moving, 39, "{run}: {}", r.table(run));
        assert!(s.max_p95_m <= MAX_P95_M, "{run}: {s:?}");
        assert!(
            s.broken <= 19,
            "{run}: {} of 39 arms broken\n{}",
            s.broken,
            r.table(run)
        );
    }
}

#[test]
fn evaluate_prints_the_action_table() {
    let wave = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/kinect-v2/Ges01_wavehand.csv");
    let out = Command::new(env!("CARGO_BIN_EXE_moodcast"))
        .args(["evaluate", "--no-loao", "--action-kept"])
        .arg(&wave)
        .args(["--style", "angry", "--mode", "v2", "--mode", "positions"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for word in [
        "action kept",
        "live v2",
        "positions",
        "live positions",
        "median p95",
    ] {
        assert!(text.contains(word), "{word}: {text}");
    }
    // A folder with no recording says so.
    let empty = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_moodcast"))
        .args(["evaluate", "--no-loao", "--action-kept"])
        .arg(empty.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no .csv, .bvh or .mcr recording"), "{err}");
}
