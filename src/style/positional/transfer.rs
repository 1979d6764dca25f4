//! The offline spectral transfer of a whole clip (the thesis' Algorithm 1, DESIGN.md "The
//! spectral transfer").
//!
//! Per body: the clip is taken into the body-local frame and onto a uniform time grid
//! ([`LocalTracks`]); every channel (joint with a Kinect twin that the model has, axis
//! x/y/z) is transformed, its amplitudes changed by the style ([`apply_channel`]), and
//! transformed back; the change (styled − input) is brought back to every source frame
//! and added to its body-local positions, which go back to world space with that frame's
//! own body frame. The pelvis height is a styled channel; the pelvis' horizontal position
//! (the root trajectory) and the heading pass through unchanged. Finally bone lengths are
//! restored from the input frame, pelvis outward ([`BoneRestorer`]).
//!
//! Joints without a Kinect twin (BVH clavicles, the mid-spine, toe ends) or that the
//! model has no data for (Kinect hand tips and thumbs; the Bandai data has none) are not
//! transformed themselves: a joint between styled joints moves by the mean of the change
//! of its nearest styled ancestor and nearest styled descendants, a leaf follows its
//! nearest styled ancestor rigidly (same translation), and joints above the pelvis (a BVH
//! `joint_Root`) pass through. Orientations pass through from the input.
//!
//! Modes (per bin k ≥ 1 of amplitude R, phase A; α the intensity; s the body-size ratio):
//! - `default`: `R' = max(0, R + α·s·q·(R^s − R^r))`; DC: the mean moves by
//!   `α·s·(mean^s − mean^r)` (DC is posture, and it has a sign). `q` is the bin-density
//!   factor `min(1, sqrt(window/N))` ([`density_factor`]): 1 on a window of the model's
//!   analysis length (the streaming case), smaller on long clips whose finer bins each
//!   hold less of a spread-out spectrum.
//! - `thesis`: `R' = R + α·(R^s − R^r)` at every bin including DC (whose magnitude is
//!   `|mean|` and whose delta is `|mean^s| − |mean^r|`), unclamped, no body-size scaling:
//!   Deb 2017 as published. A negative R' flips that bin's phase.
//! - `ratio`: `R' = R·((R^s + ε)/(R^r + ε))^α`, which adds no energy where the input has
//!   none; DC as in `default`.

use crate::post::bones::BoneRestorer;
use crate::skeleton::{Clip, KinectJoint, StyleTag};
use crate::style::analysis::classes::{BodyClass, ClassThresholds, Classification};
use crate::style::analysis::follow::{Follow, follow_plan};
use crate::style::analysis::spectrum::{FftPlan, SpectrumError, amplitude_scale, polar_bin};
use crate::style::analysis::tracks::{LocalTracks, TrackError};
use crate::style::model::{Axis, ModelError, ResampledChannel, StyleModel, body_size_m};
use glam::DVec3;
use realfft::num_complex::Complex64;
use std::sync::Arc;

/// How a style is applied. `v2` is engine v2 (`style::v2`); the other three are
/// the positional transfer of this module.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum TransferMode {
    /// Engine v2: joint rotations, pairs like the input, shrunk log gains, capped
    /// posture, tempo, planted feet (`style::v2::transfer`).
    #[default]
    V2,
    /// Positions: clamped additive, signed DC posture offset, body-size scaled (the
    /// default before engine v2).
    Positions,
    /// Deb 2017's additive mode exactly: unclamped, DC by magnitude, unscaled.
    Thesis,
    /// Multiplicative on positions: `R·((R^s+ε)/(R^r+ε))^α`.
    Ratio,
}

impl TransferMode {
    /// Every mode, in the order `--help` lists them.
    pub const ALL: [TransferMode; 4] = [
        TransferMode::V2,
        TransferMode::Positions,
        TransferMode::Thesis,
        TransferMode::Ratio,
    ];

    /// `v2`, `positions`, `thesis`, `ratio`.
    pub fn name(self) -> &'static str {
        match self {
            TransferMode::V2 => "v2",
            TransferMode::Positions => "positions",
            TransferMode::Thesis => "thesis",
            TransferMode::Ratio => "ratio",
        }
    }

    /// The positional mode that stands in for this one where only positions are
    /// transferred (the live stage, until it runs engine v2): `v2` becomes `positions`.
    pub fn positional(self) -> TransferMode {
        match self {
            TransferMode::V2 => TransferMode::Positions,
            m => m,
        }
    }
}

impl std::fmt::Display for TransferMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for TransferMode {
    type Err = String;
    fn from_str(s: &str) -> Result<TransferMode, String> {
        match s {
            "v2" => Ok(TransferMode::V2),
            "positions" => Ok(TransferMode::Positions),
            "thesis" => Ok(TransferMode::Thesis),
            "ratio" => Ok(TransferMode::Ratio),
            "default" => Err(
                "'default' is no longer a mode: the positional transfer that was the default is now 'positions', and the default is 'v2'".into(),
            ),
            _ => Err(format!(
                "'{s}' is not a transfer mode; expected v2, positions, thesis or ratio"
            )),
        }
    }
}

/// The per-channel parameters of [`apply_channel`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectralParams {
    /// The mode.
    pub mode: TransferMode,
    /// Intensity α, 0..=2.
    pub intensity: f64,
    /// Body-size ratio s (performer / training actors); ignored in thesis mode.
    pub scale: f64,
    /// ε of the ratio mode, metres.
    pub ratio_epsilon_m: f64,
    /// Bin-density factor of the default mode's spectral deltas (see [`density_factor`]);
    /// 1 when the window has the model's analysis length.
    pub density: f64,
}

/// The factor by which the default mode scales the model's per-bin deltas on a window of
/// `n` samples when the model was analysed on windows of `model_window` samples (at the
/// input's rate): `sqrt(model_window / n)`, at most 1.
///
/// Why: a model's amplitudes are read on its analysis window's bins. Motion that is not a
/// pure line spectrum (gestures, and any real gait over a long clip) spreads its energy
/// over every bin, so a window with `n/model_window` times finer bins reads each bin
/// `sqrt(model_window/n)` times smaller; adding the unscaled delta to each of its many
/// bins would add `n/model_window` times the energy the style holds, making the result
/// depend on the clip's length. Clips shorter than the window are not amplified.
pub fn density_factor(model_window: f64, n: usize) -> f64 {
    if n == 0 || !(model_window.is_finite() && model_window > 0.0) {
        return 1.0;
    }
    (model_window / n as f64).sqrt().min(1.0)
}

/// Default ε of the ratio mode: 1 mm, below which an amplitude is treated as noise.
pub const DEFAULT_RATIO_EPSILON_M: f64 = 1e-3;

/// The ratio mode's gain of one bin at α = 1, `(R^s + ε)/(R^r + ε)`, from the style's
/// neutral amplitude `R^r` and delta (`R^s = R^r + delta`), both clamped at 0.
pub fn style_ratio(neutral: f64, delta: f64, epsilon_m: f64) -> f64 {
    let neutral = neutral.max(0.0);
    let styled = (neutral + delta).max(0.0);
    (styled + epsilon_m) / (neutral + epsilon_m)
}

/// True for the pelvis' horizontal axes: the root trajectory, which passes through
/// unchanged (offline and streaming alike).
pub fn is_root_trajectory(joint: KinectJoint, axis: Axis) -> bool {
    joint == KinectJoint::SpineBase && axis != Axis::Y
}

/// Changes the spectrum of one channel (`n` samples, `n/2 + 1` bins) by the style
/// `channel` (resampled onto the same bins), between [`FftPlan::forward`] and
/// [`FftPlan::inverse`]. Allocates nothing. (The streaming stage applies the same modes
/// through per-bin tables made once per style mixture: `style::stream::effects`.)
pub fn apply_channel(
    spectrum: &mut [Complex64],
    n: usize,
    channel: &ResampledChannel,
    p: &SpectralParams,
) -> Result<(), SpectrumError> {
    let bins = n / 2 + 1;
    for (what, len) in [
        ("spectrum", spectrum.len()),
        ("style delta", channel.delta.len()),
        ("style neutral", channel.neutral.len()),
    ] {
        if len != bins {
            return Err(SpectrumError::Length {
                what,
                expected: bins,
                found: len,
            });
        }
    }
    let alpha = p.intensity;
    match p.mode {
        TransferMode::Thesis => {
            for (k, bin) in spectrum.iter_mut().enumerate() {
                let f = *bin;
                let r = f.norm() * amplitude_scale(k, n);
                let delta = if k == 0 {
                    channel.dc_magnitude_delta_m
                } else {
                    channel.delta[k]
                };
                // The phase of a real DC bin is 0 or π: keep its sign.
                *bin = polar_bin(r + alpha * delta, f.arg(), k, n);
            }
        }
        TransferMode::V2 | TransferMode::Positions | TransferMode::Ratio => {
            let scaled = alpha * p.scale;
            let per_bin = scaled * p.density;
            for (k, bin) in spectrum.iter_mut().enumerate().skip(1) {
                let f = *bin;
                let r = f.norm() * amplitude_scale(k, n);
                let r_new = if p.mode == TransferMode::Positions {
                    (r + per_bin * channel.delta[k]).max(0.0)
                } else {
                    r * style_ratio(channel.neutral[k], channel.delta[k], p.ratio_epsilon_m)
                        .powf(alpha)
                };
                *bin = polar_bin(r_new, f.arg(), k, n);
            }
            // F[0] = N · mean.
            spectrum[0] = Complex64::new(
                spectrum[0].re + n as f64 * scaled * channel.mean_offset_m,
                0.0,
            );
        }
    }
    Ok(())
}

/// How deltas are scaled by body size.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum BodyScale {
    /// Performer's body size (measured on the clip) / the model's training actors'.
    #[default]
    Auto,
    /// No scaling (s = 1).
    Off,
    /// This ratio.
    Fixed(f64),
}

/// Options of [`stylize_clip`].
#[derive(Debug, Clone, PartialEq)]
pub struct TransferOptions {
    /// The mode.
    pub mode: TransferMode,
    /// Intensity α, 0..=2 (0 returns the input unchanged).
    pub intensity: f64,
    /// Use this class's pairs instead of the class detected on the input.
    pub class: Option<BodyClass>,
    /// Thresholds for detecting the input's class.
    pub thresholds: ClassThresholds,
    /// Body-size scaling (thesis mode never scales).
    pub body_scale: BodyScale,
    /// ε of the ratio mode, metres.
    pub ratio_epsilon_m: f64,
}

impl Default for TransferOptions {
    fn default() -> TransferOptions {
        TransferOptions {
            mode: TransferMode::Positions,
            intensity: 1.0,
            class: None,
            thresholds: ClassThresholds::default(),
            body_scale: BodyScale::Auto,
            ratio_epsilon_m: DEFAULT_RATIO_EPSILON_M,
        }
    }
}

/// What the transfer did to one body.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyTransfer {
    /// The body.
    pub body_id: u32,
    /// Source frames holding it.
    pub frames: usize,
    /// Samples of the uniform grid the spectra were taken on.
    pub grid_samples: usize,
    /// Grid rate, Hz.
    pub rate_hz: f64,
    /// The class detected on the input.
    pub detected: Option<Classification>,
    /// The class whose pairs were used.
    pub class: BodyClass,
    /// The body-size ratio applied.
    pub scale: f64,
    /// Channels (joint, axis) transformed.
    pub styled_channels: usize,
    /// Joints that were not transformed themselves (no Kinect twin, or no model data).
    pub following_joints: Vec<String>,
}

/// What the transfer did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TransferReport {
    /// Per body.
    pub bodies: Vec<BodyTransfer>,
    /// Things worth telling the user (a missing class, an unmeasurable body size).
    pub warnings: Vec<String>,
}

/// Why a clip cannot be stylized.
#[derive(Debug, thiserror::Error)]
pub enum TransferError {
    #[error("intensity {0} is out of range; expected a number in 0..=2")]
    Intensity(f64),
    #[error("body-size ratio {0} is out of range; expected a number > 0")]
    Scale(f64),
    #[error("{source_name}: the clip has no frames")]
    Empty { source_name: String },
    #[error("{source_name}: no frame holds a body")]
    NoBodies { source_name: String },
    #[error(
        "{source_name}: none of skeleton '{skeleton}''s joints is a Kinect v2 joint that style '{model}' has data for; give a joint map (--joint-map) for this skeleton"
    )]
    NoChannels {
        source_name: String,
        skeleton: String,
        model: String,
    },
    #[error(transparent)]
    Track(#[from] TrackError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("spectral step: {0}")]
    Spectrum(#[from] SpectrumError),
    #[error("bone restoration: {0}")]
    Bones(#[from] crate::post::bones::BoneError),
}

/// Stylizes every body of `clip` with `model`. The output keeps the input's skeleton,
/// joint names, frames and times; only joint positions change (and each frame's
/// [`StyleTag`]). Intensity 0 returns the input exactly.
pub fn stylize_clip(
    clip: &Clip,
    model: &StyleModel,
    options: &TransferOptions,
) -> Result<(Clip, TransferReport), TransferError> {
    let alpha = options.intensity;
    if !(alpha.is_finite() && (0.0..=2.0).contains(&alpha)) {
        return Err(TransferError::Intensity(alpha));
    }
    if let BodyScale::Fixed(s) = options.body_scale
        && !(s.is_finite() && s > 0.0)
    {
        return Err(TransferError::Scale(s));
    }
    if clip.frames.is_empty() {
        return Err(TransferError::Empty {
            source_name: clip.source.clone(),
        });
    }
    let ids = clip.body_ids();
    if ids.is_empty() {
        return Err(TransferError::NoBodies {
            source_name: clip.source.clone(),
        });
    }
    let mut tracks = Vec::with_capacity(ids.len());
    for &id in &ids {
        tracks.push(LocalTracks::from_clip(clip, id, None)?);
    }
    let sk = clip.skeleton.clone();
    let has_data = |k: KinectJoint| {
        model
            .classes
            .iter()
            .flatten()
            .any(|c| c.joints[k.index()].is_some())
    };
    if !KinectJoint::ALL
        .iter()
        .any(|&k| sk.kinect_index(k).is_some() && has_data(k))
    {
        return Err(TransferError::NoChannels {
            source_name: clip.source.clone(),
            skeleton: sk.name().to_string(),
            model: model.name.clone(),
        });
    }
    let mut out = clip.clone();
    let mut report = TransferReport::default();
    if alpha == 0.0 {
        return Ok((out, report));
    }
    let tag = StyleTag {
        emotion: Some(Arc::from(model.name.as_str())),
        intensity: alpha as f32,
        fading: None,
    };
    let mut restorer = BoneRestorer::new(&sk);
    for t in &tracks {
        let body = stylize_body(clip, t, model, options, &mut report.warnings)?;
        // Bring the grid displacement back to every source frame.
        for (s, &(fi, bi)) in t.source.iter().enumerate() {
            let frame = t.source_frames[s].1.transform();
            let input = &clip.frames[fi].bodies[bi].joints;
            let output = &mut out.frames[fi].bodies[bi].joints;
            for (j, (o, i)) in output.iter_mut().zip(input).enumerate() {
                let d = t.displacement_at(&body.displacement, s, j);
                // Pass-through joints keep their input position exactly.
                if d != DVec3::ZERO {
                    o.position = frame.to_world(frame.to_local(i.position) + d);
                }
            }
            restorer.restore(input, output)?;
            out.frames[fi].style = tag.clone();
        }
        report.bodies.push(body.report);
    }
    out.source = format!(
        "{} (stylized: {}, intensity {alpha}, mode {})",
        clip.source, model.name, options.mode
    );
    Ok((out, report))
}

struct BodyResult {
    displacement: Vec<DVec3>,
    report: BodyTransfer,
}

fn stylize_body(
    clip: &Clip,
    t: &LocalTracks,
    model: &StyleModel,
    options: &TransferOptions,
    warnings: &mut Vec<String>,
) -> Result<BodyResult, TransferError> {
    let sk = &t.skeleton;
    let detected = t.classify(&options.thresholds);
    let wanted = options
        .class
        .or(detected.map(|c| c.class))
        .unwrap_or(BodyClass::WholeBody);
    let Some((class, _)) = model.pick_class(wanted) else {
        return Err(ModelError::NoClasses {
            model: model.name.clone(),
        }
        .into());
    };
    if class != wanted {
        warnings.push(format!(
            "body {}: style '{}' has no {wanted} pairs; using its {class} pairs",
            t.body_id, model.name
        ));
    }
    let scale = match (options.mode, options.body_scale) {
        (TransferMode::Thesis, _) | (_, BodyScale::Off) => 1.0,
        (_, BodyScale::Fixed(s)) => s,
        (_, BodyScale::Auto) => {
            let bodies = t.source.iter().map(|&(fi, bi)| &clip.frames[fi].bodies[bi]);
            match body_size_m(sk, bodies) {
                Some(size) => size / model.body_size_m,
                None => {
                    warnings.push(format!(
                        "body {}: cannot measure the body size (needs hips, knees, ankles and neck); deltas are not scaled",
                        t.body_id
                    ));
                    1.0
                }
            }
        }
    };
    let n = t.len;
    let resampled = model.resample(class, n, t.rate_hz)?;
    let plan = FftPlan::new(n)?;
    let mut scratch = plan.make_scratch();
    let mut spectrum = plan.make_spectrum();
    let mut signal = vec![0.0; n];
    let mut styled_signal = vec![0.0; n];
    let joints = sk.len();
    let mut displacement = vec![DVec3::ZERO; n * joints];
    let mut styled = vec![false; joints];
    let params = SpectralParams {
        mode: options.mode.positional(),
        intensity: options.intensity,
        scale,
        ratio_epsilon_m: options.ratio_epsilon_m,
        density: density_factor(model.analysis.window_s * t.rate_hz, n),
    };
    let mut styled_channels = 0;
    for k in KinectJoint::ALL {
        let Some(j) = sk.kinect_index(k) else {
            continue;
        };
        for axis in Axis::ALL {
            if is_root_trajectory(k, axis) {
                styled[j] = true;
                continue;
            }
            let Some(channel) = resampled.channel(k, axis) else {
                continue;
            };
            styled[j] = true;
            styled_channels += 1;
            t.channel_into(j, axis.index(), &mut signal);
            plan.forward(&signal, &mut spectrum, &mut scratch)?;
            apply_channel(&mut spectrum, n, channel, &params)?;
            plan.inverse(&spectrum, &mut styled_signal, &mut scratch)?;
            for i in 0..n {
                displacement[i * joints + j][axis.index()] = styled_signal[i] - signal[i];
            }
        }
    }
    let plan_follow = follow_plan(sk, &styled);
    let mut following = Vec::new();
    for (j, f) in plan_follow.iter().enumerate() {
        if let Follow::Mean(from) = f {
            following.push(sk.joints()[j].name.clone());
            let w = 1.0 / from.len() as f64;
            for i in 0..n {
                let d = from
                    .iter()
                    .map(|&a| displacement[i * joints + a])
                    .sum::<DVec3>()
                    * w;
                displacement[i * joints + j] = d;
            }
        } else if *f == Follow::Still {
            following.push(sk.joints()[j].name.clone());
        }
    }
    Ok(BodyResult {
        displacement,
        report: BodyTransfer {
            body_id: t.body_id,
            frames: t.source.len(),
            grid_samples: n,
            rate_hz: t.rate_hz,
            detected,
            class,
            scale,
            styled_channels,
            following_joints: following,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(bins: usize, delta: f64, at: usize) -> ResampledChannel {
        let mut d = vec![0.0; bins];
        d[at] = delta;
        ResampledChannel {
            delta: d,
            neutral: vec![0.02; bins],
            mean_offset_m: 0.05,
            dc_magnitude_delta_m: -0.05,
        }
    }

    fn spectrum_of(x: &[f64]) -> (FftPlan, Vec<Complex64>) {
        let plan = FftPlan::new(x.len()).unwrap();
        let mut s = plan.make_spectrum();
        let mut scratch = plan.make_scratch();
        plan.forward(x, &mut s, &mut scratch).unwrap();
        (plan, s)
    }

    #[test]
    fn default_mode_clamps_and_moves_the_mean_by_the_signed_offset() {
        let n = 32;
        let x: Vec<f64> = (0..n)
            .map(|t| 1.0 + 0.1 * (2.0 * std::f64::consts::PI * 4.0 * t as f64 / n as f64).cos())
            .collect();
        let (_, mut s) = spectrum_of(&x);
        let p = SpectralParams {
            mode: TransferMode::Positions,
            intensity: 1.0,
            scale: 1.0,
            ratio_epsilon_m: DEFAULT_RATIO_EPSILON_M,
            density: 1.0,
        };
        apply_channel(&mut s, n, &channel(17, -0.3, 4), &p).unwrap();
        assert!(s[4].norm() < 1e-12, "clamped at 0, not flipped");
        assert!((s[0].re / n as f64 - 1.05).abs() < 1e-12);
        // Thesis: unclamped, the bin flips; DC by magnitude.
        let (_, mut s) = spectrum_of(&x);
        let p = SpectralParams {
            mode: TransferMode::Thesis,
            ..p
        };
        apply_channel(&mut s, n, &channel(17, -0.3, 4), &p).unwrap();
        assert!((s[4].re * 2.0 / n as f64 + 0.2).abs() < 1e-12, "{}", s[4]);
        assert!((s[0].re / n as f64 - 0.95).abs() < 1e-12);
        // Ratio: no energy where the input has none.
        let (_, mut s) = spectrum_of(&x);
        let p = SpectralParams {
            mode: TransferMode::Ratio,
            ..p
        };
        apply_channel(&mut s, n, &channel(17, 0.5, 5), &p).unwrap();
        assert!(s[5].norm() < 1e-9);
        assert!(apply_channel(&mut s[..3], n, &channel(17, 0.5, 5), &p).is_err());
    }

    proptest::proptest! {
        #[test]
        fn clamping_keeps_magnitudes_non_negative_and_phases(
            x in proptest::collection::vec(-1.0f64..1.0, 8..64),
            delta in proptest::collection::vec(-2.0f64..2.0, 33),
            alpha in 0.0f64..2.0,
        ) {
            let n = x.len();
            let bins = n / 2 + 1;
            let (_, original) = spectrum_of(&x);
            let ch = ResampledChannel {
                delta: delta[..bins].to_vec(),
                neutral: vec![0.1; bins],
                mean_offset_m: 0.0,
                dc_magnitude_delta_m: 0.0,
            };
            for mode in [TransferMode::Positions, TransferMode::Ratio] {
                let mut s = original.clone();
                let p = SpectralParams { mode, intensity: alpha, scale: 1.0, ratio_epsilon_m: 1e-3, density: 1.0 };
                apply_channel(&mut s, n, &ch, &p).unwrap();
                for k in 1..bins {
                    let r0 = original[k].norm() * amplitude_scale(k, n);
                    let r1 = s[k].norm() * amplitude_scale(k, n);
                    if mode == TransferMode::Positions {
                        proptest::prop_assert!((r1 - (r0 + alpha * ch.delta[k]).max(0.0)).abs() < 1e-9);
                    }
                    proptest::prop_assert!(r1 >= 0.0 && r1.is_finite());
                    // Where a magnitude survives, the phase is the input's.
                    if r1 > 1e-9 && r0 > 1e-9 {
                        let turn = (s[k] / original[k]).arg();
                        proptest::prop_assert!(turn.abs() < 1e-6, "bin {} turned by {}", k, turn);
                    }
                }
            }
        }
    }

    #[test]
    fn modes_parse() {
        for m in [
            TransferMode::Positions,
            TransferMode::Thesis,
            TransferMode::Ratio,
        ] {
            assert_eq!(m.name().parse::<TransferMode>(), Ok(m));
        }
        assert!(
            "fast"
                .parse::<TransferMode>()
                .unwrap_err()
                .contains("thesis")
        );
    }
}
