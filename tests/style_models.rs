//! The shipped style models: embedded, credited, and reproducible from the shared data
//! by the one documented command.

use moodcast::skeleton::KinectJoint;
use moodcast::style::analysis::classes::BodyClass;
use moodcast::style::model::{Axis, StyleModel};
use std::path::Path;
use std::process::Command;

const STYLES: [&str; 14] = [
    "active",
    "angry",
    "childish",
    "chimpira",
    "feminine",
    "giant",
    "happy",
    "masculinity",
    "musical",
    "not-confident",
    "old",
    "proud",
    "sad",
    "tired",
];

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn every_shipped_style_is_embedded_credited_and_small() {
    assert_eq!(StyleModel::builtin_names(), STYLES.to_vec());
    for name in STYLES {
        let m = StyleModel::builtin(name).unwrap();
        assert_eq!(m.name, name);
        let p = &m.provenance;
        assert!(p.licence.contains("CC BY-NC 4.0"), "{name}: {}", p.licence);
        assert_eq!(p.credit, "Bandai Namco Research Inc.");
        assert!(p.citation.contains("Kobayashi") && p.citation.contains("arXiv:2306.08861"));
        assert!(p.note.to_lowercase().contains("non-commercial"));
        assert_eq!(p.pairs.len(), 9, "{name}");
        assert!(m.description.contains("non-commercial"));
        // Gestures and locomotion both have pairs; the arms and legs are in each.
        for class in [BodyClass::UpperBody, BodyClass::WholeBody] {
            let c = m
                .class_model(class)
                .unwrap_or_else(|| panic!("{name}: no {class}"));
            for k in [
                KinectJoint::WristLeft,
                KinectJoint::KneeRight,
                KinectJoint::SpineBase,
            ] {
                assert!(c.channel(k, Axis::Y).is_some(), "{name} {class} {k}");
            }
        }
        assert_eq!(m.analysis.window_frames, 60);
        assert_eq!(m.analysis.rate_hz, 30.0);
        let size = std::fs::metadata(repo().join(format!("config/styles/{name}.json")))
            .unwrap()
            .len();
        // About 155 KB of positional spectra and 255 KB of engine v2 descriptors (18 clips).
        assert!(size < 450_000, "{name}.json is {size} bytes");
        // The files on disk are the embedded ones.
        let disk = StyleModel::load(&repo().join(format!("config/styles/{name}.json"))).unwrap();
        assert_eq!(disk, m);
    }
    // A name or a path.
    let angry = StyleModel::resolve("angry").unwrap();
    let by_path =
        StyleModel::resolve(repo().join("config/styles/angry.json").to_str().unwrap()).unwrap();
    assert_eq!(angry, by_path);
    let e = StyleModel::resolve("fear").unwrap_err().to_string();
    assert!(
        e.contains("angry, childish") && e.contains("moodcast learn"),
        "{e}"
    );
}

#[test]
fn regenerating_the_shipped_models_reproduces_them_byte_for_byte() {
    let Some(shared) = moodcast::testdata::shared_data() else {
        return;
    };
    let out = tempfile::tempdir().unwrap();
    let status = Command::new(env!("CARGO_BIN_EXE_moodcast"))
        .current_dir(repo())
        .args([
            "learn",
            "--pairs",
            "config/styles/bandai-pairs.toml",
            "--data",
        ])
        .arg(shared.join("bandai-namco-dataset-1"))
        .args(["--all-styles", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    for name in STYLES {
        let committed = std::fs::read(repo().join(format!("config/styles/{name}.json"))).unwrap();
        let fresh = std::fs::read(out.path().join(format!("{name}.json"))).unwrap();
        assert!(
            committed == fresh,
            "config/styles/{name}.json differs from what the documented command makes now"
        );
    }
    // The documented command is the one in the pairs file and in every model.
    let pairs = std::fs::read_to_string(repo().join("config/styles/bandai-pairs.toml")).unwrap();
    let command = "moodcast learn --pairs config/styles/bandai-pairs.toml --data ../shared/data/bandai-namco-dataset-1 --all-styles --out config/styles/";
    assert!(pairs.contains(command));
    assert_eq!(
        StyleModel::builtin("sad").unwrap().provenance.command,
        command
    );
}

#[test]
fn shipped_models_are_engine_v2_and_old_versions_are_refused_with_the_way_out() {
    for name in STYLES {
        let m = StyleModel::builtin(name).unwrap();
        let actions: Vec<&str> = m
            .rotations
            .actions
            .iter()
            .map(|a| a.action.as_str())
            .collect();
        assert_eq!(actions.len(), 9, "{name}: {actions:?}");
        for a in &m.rotations.actions {
            assert_eq!(a.styled.len(), 1, "{name} {}", a.action);
            assert!(a.neutral.clip.contains("_normal_"), "{}", a.neutral.clip);
            assert!(a.styled[0].clip.contains(&format!("_{name}_")));
            assert!(a.neutral.spectra.contains_key("ElbowLeft"));
            assert!(a.neutral.posture.contains_key("SpineBase"));
        }
    }
    // A version-1 file (what moodcast wrote before engine v2): refused, naming the
    // version and the command that regenerates it.
    let text = std::fs::read_to_string(repo().join("config/styles/angry.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["version"] = 1.into();
    v.as_object_mut().unwrap().remove("rotations");
    let e = StyleModel::from_json(&v.to_string(), "old-angry.json")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("old-angry.json")
            && e.contains("version 1")
            && e.contains("moodcast learn --pairs config/styles/bandai-pairs.toml"),
        "{e}"
    );
    // Through the command line too.
    let dir = tempfile::tempdir().unwrap();
    let old = dir.path().join("old.json");
    std::fs::write(&old, v.to_string()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_moodcast"))
        .args(["stylize"])
        .arg(repo().join("fixtures/bandai-namco/dataset-1_walk-left_normal_001.bvh"))
        .arg("--emotion")
        .arg(&old)
        .arg("--out")
        .arg(dir.path().join("o.mcr"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("version 1") && e.contains("Regenerate"),
        "{e}"
    );
}
