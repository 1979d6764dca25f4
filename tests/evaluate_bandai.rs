//! The README's claim, on the shared Bandai Namco data (../shared/data; skipped when absent,
//! a failure under CI=true): stylizing each neutral clip with a model learned without its
//! action (leave one action out) moves the kinematic cues toward that action's real
//! styled clip on most cues, and the default mode beats the thesis mode, for angry, happy
//! and sad. The whole evaluation (27 held-out clips, two modes) takes about a second.

use std::path::Path;
use std::process::{Command, Output};

fn moodcast(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_moodcast"))
        .args(args)
        .output()
        .unwrap()
}

fn pairs() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("config/styles/bandai-pairs.toml")
        .display()
        .to_string()
}

#[test]
fn default_beats_thesis_and_most_cues_move_toward_the_real_style() {
    let Some(data) = moodcast::testdata::shared_data() else {
        return;
    };
    let data = data.join("bandai-namco-dataset-1").display().to_string();
    let out = moodcast(&["evaluate", "--pairs", &pairs(), "--data", &data, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let row = |style: &str, mode: &str| {
        v["summary"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["style"] == style && r["mode"] == mode)
            .unwrap_or_else(|| panic!("no row {style} {mode}"))
            .clone()
    };
    let n = |r: &serde_json::Value, k: &str| r[k].as_f64().unwrap();
    for style in ["angry", "happy", "sad", "all"] {
        let (thesis, default) = (row(style, "thesis"), row(style, "default"));
        // Nine held-out actions per style (27 in all), every cue compared somewhere.
        let cases = if style == "all" { 27.0 } else { 9.0 };
        assert_eq!(n(&default, "cases"), cases, "{default}");
        assert!(n(&default, "cues") >= 8.0 * cases, "{default}");
        assert!(
            n(&default, "toward") > n(&default, "away"),
            "{style}: most cues the default mode moves must move toward the real style: {default}"
        );
        assert!(
            n(&default, "toward") > n(&thesis, "toward"),
            "{style}: default {default} vs thesis {thesis}"
        );
        assert!(
            n(&default, "mean_progress") > n(&thesis, "mean_progress"),
            "{style}: default {default} vs thesis {thesis}"
        );
    }
    // Every case names the held-out action and a model that never saw it.
    for case in v["cases"].as_array().unwrap() {
        let action = case["action"].as_str().unwrap();
        let learned: Vec<&str> = case["learned_from"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_str().unwrap())
            .collect();
        assert!(!learned.contains(&action), "{case}");
        assert_eq!(learned.len(), 8, "{case}");
    }
    // The table names every style and mode.
    let table = moodcast(&["evaluate", "--pairs", &pairs(), "--data", &data, "--cues"]);
    let text = String::from_utf8_lossy(&table.stdout);
    assert!(table.status.success());
    for word in [
        "angry",
        "happy",
        "sad",
        "all",
        "thesis",
        "default",
        "toward",
        "walking speed",
    ] {
        assert!(text.contains(word), "{word}: {text}");
    }
}

#[test]
fn bad_requests_are_clear_errors() {
    let Some(data) = moodcast::testdata::shared_data() else {
        return;
    };
    let data = data.join("bandai-namco-dataset-1").display().to_string();
    let err = |args: &[&str]| {
        let out = moodcast(args);
        assert!(!out.status.success(), "{args:?}");
        let e = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(!e.contains("panicked"), "{e}");
        e
    };
    let e = err(&[
        "evaluate",
        "--pairs",
        &pairs(),
        "--data",
        &data,
        "--style",
        "fear",
    ]);
    assert!(
        e.contains("'fear'") && e.contains("angry") && e.contains("tired"),
        "{e}"
    );
    let e = err(&[
        "evaluate",
        "--pairs",
        &pairs(),
        "--data",
        &data,
        "--action",
        "moonwalk",
    ]);
    assert!(e.contains("moonwalk") && e.contains("walk-left"), "{e}");
    let e = err(&["evaluate", "--pairs", &pairs(), "--data", "/nonexistent"]);
    assert!(e.contains("/nonexistent"), "{e}");
    let e = err(&["evaluate", "--pairs", "/nonexistent/pairs.toml"]);
    assert!(e.contains("/nonexistent/pairs.toml"), "{e}");
    // A reduced run: one held-out action, one mode.
    let out = moodcast(&[
        "evaluate",
        "--pairs",
        &pairs(),
        "--data",
        &data,
        "--style",
        "sad",
        "--action",
        "walk-left",
        "--mode",
        "default",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("sad") && !text.contains("thesis"), "{text}");
}
