//! Style models for tests and benchmarks that must not depend on `../shared/data` or on
//! the shipped models: learned on the spot from the repository's `fixtures/` (the Bandai
//! Namco bow and walk-left clips, each styled and neutral); several performers from one
//! recording. Hidden from the docs.

use crate::formats::read_clip;
use crate::skeleton::{Clip, Frame};
use crate::style::learn::{LearnOptions, analyze_clip, analyze_pair, model_from_pairs};
use crate::style::model::{Provenance, StyleModel};

/// Why a fixture model cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum FixtureModelError {
    #[error("reading a fixture: {0}")]
    Read(#[from] crate::formats::FormatError),
    #[error("learning from the fixtures: {0}")]
    Learn(#[from] crate::style::learn::LearnError),
}

/// The style `emotion` (`angry`, `happy` or `sad`) learned from the fixtures' bow
/// (upper-body) and walk-left (whole-body) pairs with the default 2 s window at 30 Hz.
pub fn fixture_model(emotion: &str) -> Result<StyleModel, FixtureModelError> {
    let dir = crate::testdata::fixtures().join("bandai-namco");
    let options = LearnOptions::default();
    let mut pairs = Vec::new();
    for action in ["bow", "walk-left"] {
        let styled_name = format!("dataset-1_{action}_{emotion}_001.bvh");
        let neutral_name = format!("dataset-1_{action}_normal_001.bvh");
        let (styled, _) = read_clip(&dir.join(&styled_name), &Default::default())?;
        let (neutral, _) = read_clip(&dir.join(&neutral_name), &Default::default())?;
        let s = analyze_clip(&styled, &options)?;
        let n = analyze_clip(&neutral, &options)?;
        pairs.push(analyze_pair(action, &s, &n, &styled_name, &neutral_name));
    }
    Ok(model_from_pairs(
        emotion,
        "learned from the repository's Bandai Namco fixtures (tests and benchmarks)",
        &pairs,
        &options,
        Provenance::default(),
    )?)
}

/// `clip`'s frames looped to `count` frames on a monotonic clock at the clip's rate,
/// each holding `bodies` performers: body `b` (id `b + 1`) is the clip's first body
/// `23·b` frames later, moved `0.8·b` m along x. For tests and benchmarks of several
/// bodies at once from one real recording.
pub fn crowd(clip: &Clip, bodies: usize, count: usize) -> Vec<Frame> {
    let n = clip.frames.len().max(1);
    (0..count)
        .map(|i| {
            let mut f = clip.frames[i % n].clone();
            f.time_us = (i as f64 * 1e6 / clip.rate_hz).round() as i64;
            f.seq = i as u64;
            f.bodies = (0..bodies)
                .filter_map(|b| {
                    let mut body = clip.frames[(i + 23 * b) % n].bodies.first()?.clone();
                    body.id = b as u32 + 1;
                    for j in &mut body.joints {
                        j.position.x += 0.8 * b as f64;
                    }
                    Some(body)
                })
                .collect();
            f
        })
        .collect()
}
