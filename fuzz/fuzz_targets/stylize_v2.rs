//! Engine v2 on whatever a reader accepts: any bytes that parse as a BVH or a Kinect v2
//! CSV are stylized with a shipped style; the transfer gives a clip or an error, never a
//! panic or an abort, and a clip whose input joints are all finite comes out finite.
#![no_main]

use libfuzzer_sys::fuzz_target;
use moodcast::formats::{ReadOptions, bvh, kinect_csv};
use moodcast::skeleton::Clip;
use moodcast::style::model::StyleModel;
use moodcast::style::v2::transfer::{V2Options, stylize_clip};
use std::sync::OnceLock;

fn model() -> &'static StyleModel {
    static MODEL: OnceLock<StyleModel> = OnceLock::new();
    MODEL.get_or_init(|| StyleModel::builtin("sad").expect("the shipped sad model loads"))
}

fn all_finite(clip: &Clip) -> bool {
    clip.frames
        .iter()
        .flat_map(|f| &f.bodies)
        .flat_map(|b| &b.joints)
        .all(|j| j.position.is_finite())
}

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let clip = match bvh::parse(&text, "fuzz.bvh", &ReadOptions::default()) {
        Ok((clip, _)) => clip,
        Err(_) => match kinect_csv::parse(&text, "fuzz.csv") {
            Ok((clip, _)) => clip,
            Err(_) => return,
        },
    };
    match stylize_clip(&clip, model(), &V2Options::default()) {
        Ok((out, _, _)) => {
            if all_finite(&clip) {
                assert!(all_finite(&out), "non-finite output from finite input");
            }
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
});
