//! A style model's engine v2 data laid out for the live stage: per training action its
//! neutral clip's descriptor on the stage's channels (to choose pairs like the input),
//! and per pair the spectra (to compute log gains at the body's cadence) and the posture
//! deltas with the outlier cap already applied. Made once when a style is prepared (off
//! the process thread), so that choosing pairs and computing gains allocate nothing.

use crate::skeleton::KinectJoint;
use crate::style::model::StyleModel;
use crate::style::v2::change::{self, Pair};
use crate::style::v2::model::ClipDescriptor;
use crate::style::v2::pairs::COMPARE_BAND_HZ;
use crate::style::v2::pose::exp;
use glam::{DQuat, DVec3};
use std::ops::Range;
use std::sync::Arc;

/// The most pairs one body's gains are combined from (the chosen actions' styled clips).
pub const MAX_PAIRS: usize = 8;

/// The most actions a style may offer the live stage (more are ignored, with a warning
/// when the style is prepared).
pub const MAX_ACTIONS: usize = 32;

/// One training action of a style, as the live stage compares bodies with it.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveAction {
    /// The action ("walk-left").
    pub name: Arc<str>,
    /// Whether its neutral clip is at least the model's analysis window long (shorter
    /// clips are no candidates, as offline).
    pub candidate: bool,
    /// Its neutral clip's deviation spectra at the compare band's frequencies, per stage
    /// segment channel: `band[c * band_len + b]`; NaN where the clip lacks the segment.
    pub band: Vec<f64>,
    /// Its neutral clip's mean orientation per stage segment (body frame); `None` where
    /// the clip lacks the segment.
    pub posture: Vec<Option<DQuat>>,
    /// Its pairs in [`LiveStyle::pairs`].
    pub pairs: Range<usize>,
}

/// One training pair (a styled clip and its action's neutral clip).
#[derive(Debug, Clone, PartialEq)]
pub struct LivePair {
    pub styled_cadence_hz: Option<f64>,
    pub neutral_cadence_hz: Option<f64>,
    /// Per stage channel (segment axes, then the pelvis height), the styled and neutral
    /// amplitude spectra on the model's frequencies: `styled[c * model_bins + k]`.
    pub styled: Vec<f64>,
    pub neutral: Vec<f64>,
    /// Per stage channel: whether both clips have it.
    pub has: Vec<bool>,
    /// Per stage segment: the posture delta in the body frame, radians, cut to the
    /// style's median over its other actions when an outlier (as offline).
    pub posture_delta: Vec<Option<DVec3>>,
    /// Styled minus neutral mean pelvis height, metres, and the neutral actor's body
    /// size, metres (the delta is scaled by the performer's size over it).
    pub height_delta_m: f64,
    pub neutral_body_size_m: f64,
}

/// A style's engine v2 data on the stage's channels.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveStyle {
    pub actions: Vec<LiveAction>,
    pub pairs: Vec<LivePair>,
    /// The model's frequency axis, Hz.
    pub frequencies_hz: Vec<f64>,
    /// The compare band's frequencies (those of the model's axis within
    /// [`COMPARE_BAND_HZ`]), Hz.
    pub band_hz: Vec<f64>,
    /// Per stage channel: whether any pair has it.
    pub has_channel: Vec<bool>,
}

impl LiveStyle {
    /// The live data of `model` for stage segments `segments` (channels: three per
    /// segment, then the pelvis height). `None` when the model has no engine v2 data.
    pub fn of(model: &StyleModel, segments: &[KinectJoint]) -> Option<LiveStyle> {
        let rotations = &model.rotations;
        if rotations.actions.is_empty() {
            return None;
        }
        let freqs = &model.frequencies_hz;
        let (lo, hi) = COMPARE_BAND_HZ;
        let band: Vec<usize> = (0..freqs.len())
            .filter(|&k| freqs[k] >= lo && freqs[k] <= hi)
            .collect();
        let channels = segments.len() * 3 + 1;
        let mut actions = Vec::new();
        let mut pairs = Vec::new();
        let mut has_channel = vec![false; channels];
        for a in rotations.actions.iter().take(MAX_ACTIONS) {
            let start = pairs.len();
            for s in a.styled.iter().take(MAX_PAIRS) {
                let pair = Pair {
                    action: &a.action,
                    styled: s,
                    neutral: &a.neutral,
                };
                let live = live_pair(&pair, rotations, segments, freqs.len());
                for (h, &x) in has_channel.iter_mut().zip(&live.has) {
                    *h |= x;
                }
                pairs.push(live);
            }
            actions.push(LiveAction {
                name: Arc::from(a.action.as_str()),
                candidate: a.neutral.frames >= model.analysis.window_frames,
                band: neutral_band(&a.neutral, segments, &band),
                posture: segments
                    .iter()
                    .map(|k| {
                        a.neutral
                            .posture
                            .get(k.name())
                            .map(|v| exp(DVec3::from_array(*v)))
                    })
                    .collect(),
                pairs: start..pairs.len(),
            });
        }
        Some(LiveStyle {
            actions,
            pairs,
            frequencies_hz: freqs.clone(),
            band_hz: band.iter().map(|&k| freqs[k]).collect(),
            has_channel,
        })
    }

    /// Bins of the model's frequency axis.
    pub fn model_bins(&self) -> usize {
        self.frequencies_hz.len()
    }
}

/// The neutral clip's spectra at the band bins, per stage segment channel.
fn neutral_band(neutral: &ClipDescriptor, segments: &[KinectJoint], band: &[usize]) -> Vec<f64> {
    let mut out = Vec::with_capacity(segments.len() * 3 * band.len());
    for k in segments {
        let axes = neutral.spectra.get(k.name());
        for axis in 0..3 {
            for &b in band {
                out.push(
                    axes.and_then(|a| a[axis].get(b).copied())
                        .unwrap_or(f64::NAN),
                );
            }
        }
    }
    out
}

/// One pair on the stage's channels.
fn live_pair(
    pair: &Pair,
    rotations: &crate::style::v2::model::RotationModel,
    segments: &[KinectJoint],
    model_bins: usize,
) -> LivePair {
    let channels = segments.len() * 3 + 1;
    let mut styled = vec![0.0; channels * model_bins];
    let mut neutral = vec![0.0; channels * model_bins];
    let mut has = vec![false; channels];
    let mut put = |c: usize, s: &[f64], n: &[f64]| {
        if s.len() >= model_bins && n.len() >= model_bins {
            styled[c * model_bins..(c + 1) * model_bins].copy_from_slice(&s[..model_bins]);
            neutral[c * model_bins..(c + 1) * model_bins].copy_from_slice(&n[..model_bins]);
            has[c] = true;
        }
    };
    for (i, k) in segments.iter().enumerate() {
        if let (Some(s), Some(n)) = (
            pair.styled.spectra.get(k.name()),
            pair.neutral.spectra.get(k.name()),
        ) {
            // One gain per segment for its three axes (`change::segment_amplitude`).
            let (s, n) = (change::segment_amplitude(s), change::segment_amplitude(n));
            for axis in 0..3 {
                put(i * 3 + axis, &s, &n);
            }
        }
    }
    put(
        segments.len() * 3,
        &pair.styled.height_spectrum,
        &pair.neutral.height_spectrum,
    );
    let posture_delta = segments
        .iter()
        .map(|k| change::combined_posture_delta(std::slice::from_ref(pair), rotations, k.name()))
        .collect();
    LivePair {
        styled_cadence_hz: pair.styled.cadence_hz,
        neutral_cadence_hz: pair.neutral.cadence_hz,
        styled,
        neutral,
        has,
        posture_delta,
        height_delta_m: pair.styled.pelvis_height_m - pair.neutral.pelvis_height_m,
        neutral_body_size_m: pair.neutral.body_size_m,
    }
}
