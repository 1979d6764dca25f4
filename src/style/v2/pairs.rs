//! Pairs like the input (DESIGN.md "Engine v2"): every training action's neutral clip is
//! compared with the input by the RMS difference of the deviations' amplitude spectra
//! (0.2–6 Hz) and the RMS angle between mean postures, each divided by its median over
//! the actions and summed; the `k` nearest actions are used, equally weighted. Actions
//! whose neutral clip is shorter than the analysis window are no candidates: their
//! spectra describe less than one window.

use crate::style::analysis::median::median_finite;
use crate::style::v2::model::{ActionData, ClipDescriptor, RotationModel};
use crate::style::v2::pose::{exp, log};
use glam::DVec3;
use serde::Serialize;

/// The band the spectra are compared over, Hz.
pub const COMPARE_BAND_HZ: (f64, f64) = (0.2, 6.0);

/// One candidate action and how far its neutral clip is from the input.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    /// The action.
    pub action: String,
    /// RMS difference of the amplitude spectra, radians.
    pub spectral_rad: f64,
    /// RMS angle between the mean postures, radians.
    pub posture_rad: f64,
    /// The sum of both, each over its median across the candidates.
    pub distance: f64,
}

/// RMS difference of two descriptors' deviation spectra over [`COMPARE_BAND_HZ`], on the
/// segments both have.
pub fn spectral_distance(a: &ClipDescriptor, b: &ClipDescriptor, frequencies_hz: &[f64]) -> f64 {
    let (lo, hi) = COMPARE_BAND_HZ;
    let mut sum = 0.0;
    let mut count = 0usize;
    for (name, axes_a) in &a.spectra {
        let Some(axes_b) = b.spectra.get(name) else {
            continue;
        };
        for (va, vb) in axes_a.iter().zip(axes_b) {
            for ((x, y), f) in va.iter().zip(vb).zip(frequencies_hz) {
                if *f >= lo && *f <= hi {
                    sum += (x - y).powi(2);
                    count += 1;
                }
            }
        }
    }
    if count == 0 {
        f64::INFINITY
    } else {
        (sum / count as f64).sqrt()
    }
}

/// RMS angle between two descriptors' mean segment orientations (body frame), radians.
pub fn posture_distance(a: &ClipDescriptor, b: &ClipDescriptor) -> f64 {
    let mut sum = 0.0;
    let mut count = 0usize;
    for (name, va) in &a.posture {
        let Some(vb) = b.posture.get(name) else {
            continue;
        };
        let qa = exp(DVec3::from_array(*va));
        let qb = exp(DVec3::from_array(*vb));
        sum += log(qa.inverse() * qb).length_squared();
        count += 1;
    }
    if count == 0 {
        f64::INFINITY
    } else {
        (sum / count as f64).sqrt()
    }
}

/// The median of `v`'s finite values (NaN when none).
fn median(mut v: Vec<f64>) -> f64 {
    median_finite(&mut v).unwrap_or(f64::NAN)
}

/// Every candidate action of `model` ranked by distance to `input`, nearest first.
/// Actions in `excluded`, and those whose neutral clip has fewer than `window_frames`
/// frames, are left out.
pub fn rank_actions(
    input: &ClipDescriptor,
    model: &RotationModel,
    frequencies_hz: &[f64],
    window_frames: usize,
    excluded: &[String],
) -> Vec<Candidate> {
    let candidates: Vec<&ActionData> = model
        .actions
        .iter()
        .filter(|a| !excluded.contains(&a.action) && a.neutral.frames >= window_frames)
        .collect();
    let spectral: Vec<f64> = candidates
        .iter()
        .map(|a| spectral_distance(input, &a.neutral, frequencies_hz))
        .collect();
    let posture: Vec<f64> = candidates
        .iter()
        .map(|a| posture_distance(input, &a.neutral))
        .collect();
    let (ms, mp) = (median(spectral.clone()), median(posture.clone()));
    let norm = |v: f64, m: f64| if m > 1e-12 { v / m } else { v };
    let mut out: Vec<Candidate> = candidates
        .iter()
        .enumerate()
        .map(|(i, a)| Candidate {
            action: a.action.clone(),
            spectral_rad: spectral[i],
            posture_rad: posture[i],
            distance: norm(spectral[i], ms) + norm(posture[i], mp),
        })
        .filter(|c| c.distance.is_finite())
        .collect();
    out.sort_by(|a, b| a.distance.total_cmp(&b.distance));
    out
}
