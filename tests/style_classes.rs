//! Body-part classes on real clips, with the default thresholds (`style::analysis::classes`).

use moodcast::formats::{ReadOptions, read_clip};
use moodcast::style::analysis::classes::{BodyClass, ClassThresholds};
use moodcast::style::analysis::tracks::LocalTracks;
use std::path::Path;

fn classify(path: &Path) -> (BodyClass, f64) {
    let (clip, _) = read_clip(path, &ReadOptions::default()).unwrap();
    let tracks = LocalTracks::from_clip(&clip, clip.body_ids()[0], None).unwrap();
    let c = tracks.classify(&ClassThresholds::default()).unwrap();
    (c.class, c.lower_fraction)
}

#[test]
fn fixture_gestures_are_upper_body_and_walks_whole_body() {
    let f = moodcast::testdata::fixtures();
    for (file, class) in [
        (
            "bandai-namco/dataset-1_bow_normal_001.bvh",
            BodyClass::UpperBody,
        ),
        (
            "bandai-namco/dataset-1_walk-left_normal_001.bvh",
            BodyClass::WholeBody,
        ),
        ("kinect-v2/Ges01_wavehand.csv", BodyClass::UpperBody),
    ] {
        let (got, fraction) = classify(&f.join(file));
        assert_eq!(got, class, "{file}: lower-body fraction {fraction:.3}");
    }
}

#[test]
fn every_neutral_bandai_clip_gets_the_class_its_motion_shows() {
    let Some(dir) = moodcast::testdata::bandai_dir() else {
        return;
    };
    use BodyClass::*;
    let expected = [
        ("bow_normal_001", UpperBody),
        ("bye_normal_001", UpperBody),
        ("byebye_normal_001", UpperBody),
        ("guide_normal_001", UpperBody),
        ("call_normal_001", UpperBody),
        ("call_normal_002", UpperBody),
        ("respond_normal_001", UpperBody),
        ("slash_normal_001", UpperBody),
        // The second slash steps into the cut.
        ("slash_normal_002", WholeBody),
        ("walk-left_normal_001", WholeBody),
        ("walk-right_normal_001", WholeBody),
        ("run_normal_001", WholeBody),
        ("dash_normal_001", WholeBody),
        ("kick_normal_001", WholeBody),
        ("punch_normal_001", WholeBody),
        ("punch_normal_002", WholeBody),
        ("dance-short_normal_001", WholeBody),
        // Walking backwards without swinging the arms.
        ("walk-back_normal_001", LowerBody),
    ];
    for (name, class) in expected {
        let (got, fraction) = classify(&dir.join(format!("dataset-1_{name}.bvh")));
        assert_eq!(got, class, "{name}: lower-body fraction {fraction:.3}");
    }
    let Some(kinect) = moodcast::testdata::kinect_dir() else {
        return;
    };
    for g in [
        "Ges01_wavehand",
        "Ges02_balancinghands",
        "Ges03_drawlines",
        "Ges04_comehere",
        "Ges05_demopoint",
        "Ges06_chickenwing",
    ] {
        let (got, fraction) = classify(&kinect.join(format!("{g}.csv")));
        assert_eq!(got, UpperBody, "{g}: {fraction:.3}");
    }
}
