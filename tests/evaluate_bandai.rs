//! The README's claims, on the shared Bandai Namco data (../shared/data; skipped when
//! absent, a failure under CI=true), every model learned without the action it is tested
//! on (leave one action out):
//! - recognition: engine v2's output comes out nearest to the real clip of its own style
//!   more often, and at a better mean rank, than the positional and thesis modes', over
//!   all 14 styles (126 cases) and over angry, happy and sad (27);
//! - toward/away: the positional mode moves most cues toward the real style and beats the
//!   thesis mode, for angry, happy and sad.
//!
//! The whole evaluation takes a few seconds.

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
fn v2_is_recognised_best_and_positions_beat_thesis() {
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
    let n = |r: &serde_json::Value, k: &str| r[k].as_f64().unwrap();
    // Recognition.
    let recognition = &v["recognition"];
    assert_eq!(recognition["labels"].as_array().unwrap().len(), 15);
    assert_eq!(recognition["actions"].as_array().unwrap().len(), 9);
    let rec = |mode: &str, styles: &str| {
        recognition["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["mode"] == mode && r["styles"] == styles)
            .unwrap_or_else(|| panic!("no recognition row {mode} {styles}"))
            .clone()
    };
    for styles in ["all", "emotions"] {
        let v2 = rec("v2", styles);
        assert_eq!(n(&v2, "cases"), if styles == "all" { 126.0 } else { 27.0 });
        for other in ["positions", "thesis", "none"] {
            let o = rec(other, styles);
            assert!(
                n(&v2, "recognised") > n(&o, "recognised"),
                "{styles}: v2 {v2} vs {other} {o}"
            );
            assert!(
                n(&v2, "mean_rank") < n(&o, "mean_rank"),
                "{styles}: v2 {v2} vs {other} {o}"
            );
        }
    }
    // The unchanged input is never its style's nearest clip: the neutral one is.
    assert_eq!(n(&rec("none", "all"), "recognised"), 0.0);
    // Every v2 case names the actions it used, never the held-out one.
    for case in recognition["cases"].as_array().unwrap() {
        if case["mode"] == "v2" {
            let used = case["used"].as_str().unwrap();
            let action = case["action"].as_str().unwrap();
            assert!(
                !used.is_empty() && !used.split(", ").any(|a| a == action),
                "{case}"
            );
        }
    }
    // Toward/away.
    let t = &v["toward_away"];
    let row = |style: &str, mode: &str| {
        t["summary"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["style"] == style && r["mode"] == mode)
            .unwrap_or_else(|| panic!("no row {style} {mode}"))
            .clone()
    };
    for style in ["angry", "happy", "sad", "all"] {
        let (thesis, positions) = (row(style, "thesis"), row(style, "positions"));
        // Nine held-out actions per style (27 in all), every cue compared somewhere.
        let cases = if style == "all" { 27.0 } else { 9.0 };
        assert_eq!(n(&positions, "cases"), cases, "{positions}");
        assert!(n(&positions, "cues") >= 8.0 * cases, "{positions}");
        assert!(
            n(&positions, "toward") > n(&positions, "away"),
            "{style}: most cues the positional mode moves must move toward the real style: {positions}"
        );
        assert!(
            n(&positions, "toward") > n(&thesis, "toward"),
            "{style}: positions {positions} vs thesis {thesis}"
        );
        assert!(
            n(&positions, "mean_progress") > n(&thesis, "mean_progress"),
            "{style}: positions {positions} vs thesis {thesis}"
        );
    }
    // Every case names the held-out action and a model that never saw it.
    for case in t["cases"].as_array().unwrap() {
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
    // The tables name every style and mode.
    let table = moodcast(&[
        "evaluate",
        "--pairs",
        &pairs(),
        "--data",
        &data,
        "--cues",
        "--confusion",
    ]);
    let text = String::from_utf8_lossy(&table.stdout);
    assert!(table.status.success());
    for word in [
        "angry",
        "happy",
        "sad",
        "all",
        "thesis",
        "positions",
        "v2",
        "toward",
        "walking speed",
        "recognition",
        "confusion, mode v2",
        "mean rank",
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
    let e = err(&[
        "evaluate",
        "--pairs",
        &pairs(),
        "--data",
        &data,
        "--mode",
        "default",
    ]);
    assert!(
        e.contains("'default'") && e.contains("positions") && e.contains("v2"),
        "{e}"
    );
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
        "positions",
        "--no-recognition",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("sad") && !text.contains("thesis"), "{text}");
}
