//! The change engine v2 applies, combined from the chosen pairs (DESIGN.md "Engine v2",
//! Dynamics, Posture, Tempo): log gains per bin on cadence-normalised frequencies,
//! posture deltas per segment in the body frame, a pelvis-height offset, a tempo and a
//! speed ratio. Every quantity is combined over the pairs with the same shrinkage
//! `m · m² / (m² + var)` (`m`, `var`: mean and variance over the pairs), so that a change
//! the pairs disagree on fades.

use crate::style::analysis::median::median_finite;
use crate::style::v2::model::{ClipDescriptor, RotationModel};
use crate::style::v2::pose::{exp, log};
use glam::{DQuat, DVec3};

/// The most a bin's amplitude may grow or shrink by: |ℓ| ≤ ln 4.
pub const MAX_LOG_GAIN: f64 = std::f64::consts::LN_2 * 2.0;
/// ε of the log gains for rotation channels, radians: amplitudes below it are noise.
pub const EPSILON_RAD: f64 = 0.004;
/// ε of the log gains for the pelvis height, metres.
pub const EPSILON_M: f64 = 0.002;
/// A posture delta larger than this many times the style's median over its other
/// actions is cut to that median (one action's quirk is not a style).
pub const POSTURE_OUTLIER_FACTOR: f64 = 3.0;
/// Cadence ratios between a pair's clip and the input are kept within [1/2, 2].
const MAX_CADENCE_RATIO: f64 = 2.0;
/// A pair's tempo ratio is kept within [0.7, 1.4].
const TEMPO_LIMITS: (f64, f64) = (0.7, 1.4);
/// A clip slower than this (m/s) is not walking: its travel is not scaled.
pub const WALKING_SPEED_M_S: f64 = 0.2;

/// Combines values over pairs: `m · m² / (m² + var)`; 0 when there are none.
pub fn shrink(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let n = values.len() as f64;
    let m = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
    let m2 = m * m;
    if m2 + var <= 0.0 {
        0.0
    } else {
        m * m2 / (m2 + var)
    }
}

/// Linear interpolation of `values` (on `frequencies_hz`) at `f` Hz; 0 beyond the last.
pub fn at_hz(values: &[f64], frequencies_hz: &[f64], f: f64) -> f64 {
    let n = frequencies_hz.len().min(values.len());
    if n == 0 || f < 0.0 || f > frequencies_hz[n - 1] {
        return 0.0;
    }
    let step = frequencies_hz[1.min(n - 1)].max(1e-12);
    let x = f / step;
    let i = (x.floor() as usize).min(n - 1);
    if i + 1 >= n {
        return values[n - 1];
    }
    let w = x - i as f64;
    values[i] * (1.0 - w) + values[i + 1] * w
}

/// One pair as the transfer uses it.
#[derive(Debug, Clone, Copy)]
pub struct Pair<'a> {
    /// The action.
    pub action: &'a str,
    pub styled: &'a ClipDescriptor,
    pub neutral: &'a ClipDescriptor,
}

/// The pairs of the chosen actions, in the model's order.
pub fn pairs_of<'a>(model: &'a RotationModel, actions: &[String]) -> Vec<Pair<'a>> {
    model
        .actions
        .iter()
        .filter(|a| actions.contains(&a.action))
        .flat_map(|a| {
            a.styled.iter().map(move |s| Pair {
                action: &a.action,
                styled: s,
                neutral: &a.neutral,
            })
        })
        .collect()
}

/// Per pair, the factors its clips' frequencies are read at: `(c_styled / c_input,
/// c_neutral / c_input)`, so that the input's step harmonics meet theirs; 1 where a
/// cadence is unknown.
pub fn cadence_factors(pair: &Pair, input_cadence_hz: Option<f64>) -> (f64, f64) {
    cadence_factor_values(
        input_cadence_hz,
        pair.styled.cadence_hz,
        pair.neutral.cadence_hz,
    )
}

/// [`cadence_factors`] from the three cadences (input, styled clip, neutral clip), Hz.
pub fn cadence_factor_values(
    input_cadence_hz: Option<f64>,
    styled_cadence_hz: Option<f64>,
    neutral_cadence_hz: Option<f64>,
) -> (f64, f64) {
    match (input_cadence_hz, styled_cadence_hz, neutral_cadence_hz) {
        (Some(c), Some(s), Some(n)) if c > 0.0 => (
            (s / c).clamp(1.0 / MAX_CADENCE_RATIO, MAX_CADENCE_RATIO),
            (n / c).clamp(1.0 / MAX_CADENCE_RATIO, MAX_CADENCE_RATIO),
        ),
        _ => (1.0, 1.0),
    }
}

/// The spectra one channel's gain is read from, per pair: (styled, neutral, read
/// factors). `None` when a pair lacks the channel.
pub type ChannelSources = Vec<(Vec<f64>, Vec<f64>, (f64, f64))>;

/// The channel sources of segment `name` (one for its three axes: their
/// [`segment_amplitude`]), or the pelvis height (`name = None`).
pub fn channel_sources(
    pairs: &[Pair],
    name: Option<&str>,
    input_cadence_hz: Option<f64>,
) -> Option<ChannelSources> {
    pairs
        .iter()
        .map(|p| {
            let (s, n) = match name {
                Some(name) => (
                    segment_amplitude(p.styled.spectra.get(name)?),
                    segment_amplitude(p.neutral.spectra.get(name)?),
                ),
                None => (
                    p.styled.height_spectrum.clone(),
                    p.neutral.height_spectrum.clone(),
                ),
            };
            Some((s, n, cadence_factors(p, input_cadence_hz)))
        })
        .collect()
}

/// A segment's amplitude spectrum over its three deviation axes, per bin
/// `sqrt(A_x² + A_y² + A_z²)` (radians): the gains are read from it, one per segment and
/// bin for all three axes. Per-axis gains split the swing by how the training actor
/// carried the limb; a performer whose arm hangs or swings differently shares the same
/// swing differently among the axes and got another change (issue 20: the new-performer
/// protocol went from 18/54 to 36/54 on the emotions, leave-one-action-out 38 to 39/126).
pub fn segment_amplitude(axes: &[Vec<f64>]) -> Vec<f64> {
    let n = axes.iter().map(|a| a.len()).min().unwrap_or(0);
    (0..n)
        .map(|k| axes.iter().map(|a| a[k] * a[k]).sum::<f64>().sqrt())
        .collect()
}

/// The combined log gain ℓ at `f` Hz of the input: per pair
/// `ln((A_s(f·c_s/c) + ε) / (A_n(f·c_n/c) + ε))`, shrunk over the pairs, |ℓ| ≤ ln 4.
pub fn log_gain(
    sources: &ChannelSources,
    frequencies_hz: &[f64],
    f: f64,
    epsilon: f64,
    scratch: &mut Vec<f64>,
) -> f64 {
    scratch.clear();
    for (s, n, (fs, fn_)) in sources {
        let a_s = at_hz(s, frequencies_hz, f * fs);
        let a_n = at_hz(n, frequencies_hz, f * fn_);
        scratch.push(((a_s + epsilon) / (a_n + epsilon)).ln());
    }
    shrink(scratch).clamp(-MAX_LOG_GAIN, MAX_LOG_GAIN)
}

/// `log(G_s · G_nᵀ)` of segment `name` in one pair: the rotation (body frame) that
/// takes the neutral mean orientation to the styled one.
pub fn posture_delta(
    styled: &ClipDescriptor,
    neutral: &ClipDescriptor,
    name: &str,
) -> Option<DVec3> {
    let gs = exp(DVec3::from_array(*styled.posture.get(name)?));
    let gn = exp(DVec3::from_array(*neutral.posture.get(name)?));
    Some(log(gs * gn.inverse()))
}

/// The combined posture delta of segment `name`: per pair `log(G_s G_nᵀ)`, each cut to
/// the median |δ| over the model's *other* actions when longer than
/// [`POSTURE_OUTLIER_FACTOR`] times it, then shrunk per component. `None` when no pair
/// has the segment.
pub fn combined_posture_delta(pairs: &[Pair], model: &RotationModel, name: &str) -> Option<DVec3> {
    let mut deltas = Vec::with_capacity(pairs.len());
    for p in pairs {
        let Some(mut d) = posture_delta(p.styled, p.neutral, name) else {
            continue;
        };
        let others: Vec<f64> = model
            .actions
            .iter()
            .filter(|a| a.action != p.action)
            .flat_map(|a| {
                a.styled
                    .iter()
                    .filter_map(|s| posture_delta(s, &a.neutral, name).map(|d| d.length()))
            })
            .collect();
        if let Some(m) = median(others) {
            let len = d.length();
            if len > POSTURE_OUTLIER_FACTOR * m && len > 0.0 {
                d *= m / len;
            }
        }
        deltas.push(d);
    }
    if deltas.is_empty() {
        return None;
    }
    let comp = |i: usize| shrink(&deltas.iter().map(|d| d[i]).collect::<Vec<_>>());
    Some(DVec3::new(comp(0), comp(1), comp(2)))
}

/// The combined pelvis-height offset, metres, each pair's scaled by the input's body
/// size over the pair's.
pub fn height_offset_m(pairs: &[Pair], input_body_size_m: f64) -> f64 {
    let v: Vec<f64> = pairs
        .iter()
        .map(|p| {
            let scale = if p.neutral.body_size_m > 0.0 && input_body_size_m > 0.0 {
                input_body_size_m / p.neutral.body_size_m
            } else {
                1.0
            };
            (p.styled.pelvis_height_m - p.neutral.pelvis_height_m) * scale
        })
        .collect();
    shrink(&v)
}

/// Whether a pair walks: both its clips have a cadence (their feet alternate) and move
/// faster than [`WALKING_SPEED_M_S`].
pub fn walks(pair: &Pair) -> bool {
    [pair.styled, pair.neutral]
        .iter()
        .all(|c| c.cadence_hz.is_some() && c.speed_m_s > WALKING_SPEED_M_S)
}

/// Whether any of `pairs` walks ([`walks`]).
pub fn any_walks(pairs: &[Pair]) -> bool {
    pairs.iter().any(walks)
}

/// The walking pairs ([`walks`]) of the `k` walking actions whose neutral stride rate is
/// nearest the input's (`|ln(c_n / c_input)|`), of the actions not in `excluded`, short
/// clips included: where a walking input's nearest actions are gestures (they are the
/// only candidates whose neutral clip fills the analysis window once the walks are left
/// out), these still say how the style changes a walker's pace and speed. Only the tempo
/// and the speed are read from them: their gains and postures, from clips of 20–31
/// frames, made the new-performer protocol worse (issue 20). Empty without a cadence.
pub fn walking_pairs<'a>(
    model: &'a RotationModel,
    excluded: &[String],
    input_cadence_hz: Option<f64>,
    k: usize,
) -> Vec<Pair<'a>> {
    let Some(c) = input_cadence_hz.filter(|c| *c > 0.0) else {
        return Vec::new();
    };
    let mut actions: Vec<(f64, &str)> = model
        .actions
        .iter()
        .filter(|a| {
            !excluded.contains(&a.action)
                && a.styled.iter().any(|s| {
                    walks(&Pair {
                        action: &a.action,
                        styled: s,
                        neutral: &a.neutral,
                    })
                })
        })
        .filter_map(|a| Some(((a.neutral.cadence_hz? / c).ln().abs(), a.action.as_str())))
        .collect();
    actions.sort_by(|a, b| a.0.total_cmp(&b.0));
    let nearest: Vec<String> = actions.iter().take(k).map(|a| a.1.to_string()).collect();
    pairs_of(model, &nearest)
        .into_iter()
        .filter(walks)
        .collect()
}

/// The tempo ratio ρ (> 1: faster): the geometric mean over the pairs that walk (both
/// clips have a cadence) of `c_s / c_n`, each within [0.7, 1.4], combined in the log
/// domain with the shrinkage; 1 when no pair walks (a bow's styled take may simply hold
/// longer, which says nothing of its pace).
pub fn tempo_ratio(pairs: &[Pair]) -> f64 {
    let logs: Vec<f64> = pairs
        .iter()
        .filter_map(|p| match (p.styled.cadence_hz, p.neutral.cadence_hz) {
            (Some(s), Some(n)) if n > 0.0 => {
                Some((s / n).clamp(TEMPO_LIMITS.0, TEMPO_LIMITS.1).ln())
            }
            _ => None,
        })
        .collect();
    shrink(&logs).exp()
}

/// The walking-speed ratio (styled over neutral) over the pairs that walk, in the log
/// domain with the shrinkage; 1 when none does.
pub fn speed_ratio(pairs: &[Pair]) -> f64 {
    let logs: Vec<f64> = pairs
        .iter()
        .filter(|p| {
            p.styled.speed_m_s > WALKING_SPEED_M_S && p.neutral.speed_m_s > WALKING_SPEED_M_S
        })
        .map(|p| (p.styled.speed_m_s / p.neutral.speed_m_s).ln())
        .collect();
    shrink(&logs).exp()
}

/// The median of `v`'s finite values (`None` when none).
fn median(mut v: Vec<f64>) -> Option<f64> {
    median_finite(&mut v)
}

/// New mean orientations after the posture change: segments with a delta turn in the
/// body frame by `exp(α δ)`, the others keep their local mean under their (possibly
/// turned) parent. Returns (local means, body-frame means).
pub fn turned_means(
    parents: &[Option<usize>],
    local_mean: &[DQuat],
    body_mean: &[DQuat],
    deltas: &[Option<DVec3>],
    alpha: f64,
) -> (Vec<DQuat>, Vec<DQuat>) {
    let n = local_mean.len();
    let mut local = vec![DQuat::IDENTITY; n];
    let mut body = vec![DQuat::IDENTITY; n];
    for s in 0..n {
        let parent_body = parents[s].map(|p| body[p]);
        match deltas[s] {
            Some(d) => {
                body[s] = (exp(d * alpha) * body_mean[s]).normalize();
                local[s] = match parent_body {
                    Some(pb) => (pb.inverse() * body[s]).normalize(),
                    None => body[s],
                };
            }
            None => {
                local[s] = local_mean[s];
                body[s] = match parent_body {
                    Some(pb) => (pb * local_mean[s]).normalize(),
                    None => local_mean[s],
                };
            }
        }
    }
    (local, body)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shrinkage_keeps_agreement_and_fades_disagreement() {
        assert_eq!(shrink(&[]), 0.0);
        assert!((shrink(&[0.5, 0.5]) - 0.5).abs() < 1e-12);
        // Opposite signs: the mean is 0.
        assert_eq!(shrink(&[0.5, -0.5]), 0.0);
        // Disagreeing magnitudes fade below the mean.
        let s = shrink(&[0.1, 0.9]);
        assert!(s > 0.0 && s < 0.5, "{s}");
    }

    #[test]
    fn interpolation_reads_between_bins_and_zero_beyond() {
        let f = [0.0, 0.5, 1.0, 1.5];
        let v = [0.0, 1.0, 3.0, 2.0];
        assert!((at_hz(&v, &f, 0.75) - 2.0).abs() < 1e-12);
        assert_eq!(at_hz(&v, &f, 1.5), 2.0);
        assert_eq!(at_hz(&v, &f, 1.6), 0.0);
        assert_eq!(at_hz(&v, &f, -1.0), 0.0);
    }
}
