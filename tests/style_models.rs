//! The shipped style models: embedded, credited, and reproducible from the shared data
//! by the one documented command.

use moodcast::skeleton::KinectJoint;
use moodcast::style::classes::BodyClass;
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
        assert!(size < 300_000, "{name}.json is {size} bytes");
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
