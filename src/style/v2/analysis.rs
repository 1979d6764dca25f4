//! What engine v2 measures on a body: the mean posture and the deviations from it
//! (DESIGN.md "Engine v2"), and from those a clip's descriptor: Welch amplitude spectra
//! of the deviations, the mean posture in the body frame, cadence, walking speed, body
//! size and pelvis height. A model keeps one descriptor per training clip; the transfer
//! computes the input's the same way to find the training actions most like it.
//!
//! Per segment `s` and frame `t`: `M_s` is the chordal mean of its local rotations
//! `R_s(t)` (the pelvis' relative to the heading), `B̄_s = B̄_parent · M_s` the mean
//! orientation in the body frame (heading removed), and the deviation
//! `r_s(t) = log(M_sᵀ R_s(t))`, a rotation vector whose three axes are the channels.
//! Every skeleton's segment frames are built by the same rules from the same T-pose
//! (`pose::rest_direction`), so the axes mean the same for a BVH clip and a Kinect body
//! and a model learned on one speaks to the other. The pelvis height (metres) is one
//! more channel.

use crate::skeleton::KinectJoint;
use crate::style::analysis::spectrum::{SpectrumError, WelchAnalyzer};
use crate::style::v2::model::ClipDescriptor;
use crate::style::v2::pose::{BodyPose, FrameRule, chordal_mean, exp, log};
use glam::{DQuat, DVec3};
use std::collections::BTreeMap;

/// The posture and deviations of one body.
#[derive(Debug, Clone)]
pub struct Deviations {
    /// Per segment: the mean local rotation `M_s`.
    pub local_mean: Vec<DQuat>,
    /// Per segment: the mean orientation in the body frame `B̄_s`.
    pub body_mean: Vec<DQuat>,
    /// Per frame and segment: the deviation `log(M_sᵀ R_s(t))`, a rotation vector in the
    /// segment's mean local frame, radians, `[f * S + s]`.
    pub deviation: Vec<DVec3>,
    /// Per frame: the pelvis height, metres.
    pub height: Vec<f64>,
}

impl Deviations {
    /// The deviations of `pose`.
    pub fn of(pose: &BodyPose) -> Deviations {
        let segs = pose.segments();
        let frames = pose.frames();
        let local_mean: Vec<DQuat> = (0..segs)
            .map(|s| chordal_mean((0..frames).map(|f| pose.local(f, s))))
            .collect();
        let body_mean = body_means(pose, &local_mean);
        let mut deviation = Vec::with_capacity(frames * segs);
        for f in 0..frames {
            for (s, m) in local_mean.iter().enumerate() {
                deviation.push(log(m.inverse() * pose.local(f, s)));
            }
        }
        Deviations {
            local_mean,
            body_mean,
            deviation,
            height: pose.pelvis.iter().map(|p| p.y).collect(),
        }
    }

    /// The local rotation of segment `s` that deviation `v` means around its mean
    /// `local_mean`: `M_s · exp(v)`.
    pub fn rotation(local_mean: DQuat, v: DVec3) -> DQuat {
        local_mean * exp(v)
    }
}

/// `B̄_s = B̄_parent · M_s`, parent first.
pub fn body_means(pose: &BodyPose, local_mean: &[DQuat]) -> Vec<DQuat> {
    let mut out = vec![DQuat::IDENTITY; local_mean.len()];
    for (s, seg) in pose.tree.segments.iter().enumerate() {
        out[s] = match seg.parent {
            Some(p) => out[p] * local_mean[s],
            None => local_mean[s],
        };
    }
    out
}

/// Samples `value(f)` (given at times `times_us`) at `t0 + i / rate_hz` for `len`
/// samples, linearly between frames.
pub fn on_grid(
    times_us: &[i64],
    rate_hz: f64,
    len: usize,
    value: impl Fn(usize) -> f64,
) -> Vec<f64> {
    let mut out = Vec::with_capacity(len);
    let t0 = times_us[0] as f64;
    let mut f = 0usize;
    for i in 0..len {
        let t = t0 + i as f64 * 1e6 / rate_hz;
        while f + 2 < times_us.len() && (times_us[f + 1] as f64) <= t {
            f += 1;
        }
        if times_us.len() == 1 {
            out.push(value(0));
            continue;
        }
        let (ta, tb) = (times_us[f] as f64, times_us[f + 1] as f64);
        let w = ((t - ta) / (tb - ta)).clamp(0.0, 1.0);
        out.push(value(f) * (1.0 - w) + value(f + 1) * w);
    }
    out
}

/// Grid samples of a body whose frames span `times_us` at `rate_hz`.
pub fn grid_len(times_us: &[i64], rate_hz: f64) -> usize {
    let duration_s = (times_us[times_us.len() - 1] - times_us[0]) as f64 * 1e-6;
    ((duration_s * rate_hz + 1e-3).floor() as usize + 1).max(1)
}

/// The deviation channels of a body on a grid at `rate_hz`: per segment three axes, then
/// the pelvis height; `channels[c][i]`, `c = 3 s + axis` and `3 S` for the height.
pub fn grid_channels(pose: &BodyPose, dev: &Deviations, rate_hz: f64) -> Vec<Vec<f64>> {
    let segs = pose.segments();
    let len = grid_len(&pose.times_us, rate_hz);
    let mut out = Vec::with_capacity(segs * 3 + 1);
    for s in 0..segs {
        for axis in 0..3 {
            out.push(on_grid(&pose.times_us, rate_hz, len, |f| {
                dev.deviation[f * segs + s][axis]
            }));
        }
    }
    out.push(on_grid(&pose.times_us, rate_hz, len, |f| dev.height[f]));
    out
}

/// The stride frequency of a body, Hz: the strongest peak in 0.3–3 Hz of the spectrum of
/// the ankles' fore-and-aft separation in the body frame (one period per stride), zero
/// padded and interpolated. `None` when the body has no ankles or its feet do not
/// alternate (their separation varies by less than 4 cm RMS: standing, waving, bowing).
pub fn cadence_hz(pose: &BodyPose, rate_hz: f64) -> Option<f64> {
    let sk_left = pose.tree.segment_of(KinectJoint::AnkleLeft)?;
    let sk_right = pose.tree.segment_of(KinectJoint::AnkleRight)?;
    let (jl, jr) = (
        pose.tree.segments[sk_left].joint?,
        pose.tree.segments[sk_right].joint?,
    );
    let joints = pose.joints();
    let len = grid_len(&pose.times_us, rate_hz);
    if len < 8 {
        return None;
    }
    let local = |f: usize| {
        let d = pose.positions[f * joints + jl] - pose.positions[f * joints + jr];
        pose.heading_rotation(f).inverse() * d
    };
    let xs = on_grid(&pose.times_us, rate_hz, len, |f| local(f).x);
    let zs = on_grid(&pose.times_us, rate_hz, len, |f| local(f).z);
    // Along the separation's principal horizontal direction: forward for a walk,
    // sideways for a side step.
    let mx = xs.iter().sum::<f64>() / len as f64;
    let mz = zs.iter().sum::<f64>() / len as f64;
    let (mut cxx, mut cxz, mut czz) = (0.0, 0.0, 0.0);
    for (x, z) in xs.iter().zip(&zs) {
        cxx += (x - mx) * (x - mx);
        cxz += (x - mx) * (z - mz);
        czz += (z - mz) * (z - mz);
    }
    let angle = 0.5 * (2.0 * cxz).atan2(cxx - czz);
    let (dx, dz) = (angle.cos(), angle.sin());
    let separation: Vec<f64> = xs.iter().zip(&zs).map(|(x, z)| x * dx + z * dz).collect();
    let mean = separation.iter().sum::<f64>() / len as f64;
    let rms = (separation.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / len as f64).sqrt();
    if rms < 0.04 {
        return None;
    }
    let n = (len * 8).next_power_of_two().max(512);
    let mut planner = realfft::RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(n);
    let mut buf = vec![0.0; n];
    let hann = crate::style::analysis::spectrum::hann(len);
    for (i, v) in separation.iter().enumerate() {
        buf[i] = (v - mean) * hann[i];
    }
    let mut spec = fft.make_output_vec();
    fft.process(&mut buf, &mut spec).ok()?;
    let power: Vec<f64> = spec.iter().map(|c| c.norm_sqr()).collect();
    let hz = |k: f64| k * rate_hz / n as f64;
    let lo = (0.3 * n as f64 / rate_hz).ceil() as usize;
    let hi = ((3.0 * n as f64 / rate_hz).floor() as usize).min(power.len() - 2);
    let k = (lo.max(1)..=hi).max_by(|&a, &b| power[a].total_cmp(&power[b]))?;
    // Parabolic interpolation of the peak.
    let (a, b, c) = (power[k - 1], power[k], power[k + 1]);
    let den = a - 2.0 * b + c;
    let shift = if den.abs() > 1e-300 {
        (0.5 * (a - c) / den).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    Some(hz(k as f64 + shift))
}

/// Mean horizontal speed of the pelvis, m/s (its path over the clip's duration).
pub fn speed_m_s(pose: &BodyPose) -> f64 {
    let duration_s = (pose.times_us[pose.frames() - 1] - pose.times_us[0]) as f64 * 1e-6;
    if duration_s <= 0.0 {
        return 0.0;
    }
    let path: f64 = pose
        .pelvis
        .windows(2)
        .map(|w| {
            let d = w[1] - w[0];
            (d.x * d.x + d.z * d.z).sqrt()
        })
        .sum();
    path / duration_s
}

/// The descriptor of one body: what a model keeps of a training clip.
pub fn describe(
    pose: &BodyPose,
    dev: &Deviations,
    clip_name: &str,
    body_size_m: f64,
    rate_hz: f64,
    window_frames: usize,
) -> Result<ClipDescriptor, SpectrumError> {
    let segs = pose.segments();
    let channels = grid_channels(pose, dev, rate_hz);
    let mut welch = WelchAnalyzer::new(window_frames)?;
    let mut spectra = BTreeMap::new();
    let mut posture = BTreeMap::new();
    let mut amplitude = |signal: &[f64]| -> Result<Vec<f64>, SpectrumError> {
        let mut out = vec![0.0; welch.bins()];
        if signal.len() >= 2 {
            welch.amplitude(signal, &mut out)?;
        }
        Ok(out)
    };
    for s in 0..segs {
        // A leaf has no rotation of its own: nothing to describe.
        if pose.tree.segments[s].rule == FrameRule::Leaf {
            continue;
        }
        let name = pose.tree.segments[s].kinect.name().to_string();
        let axes = [
            amplitude(&channels[3 * s])?,
            amplitude(&channels[3 * s + 1])?,
            amplitude(&channels[3 * s + 2])?,
        ];
        spectra.insert(name.clone(), axes);
        posture.insert(name, log(dev.body_mean[s]).to_array());
    }
    let height = &channels[3 * segs];
    Ok(ClipDescriptor {
        clip: clip_name.to_string(),
        frames: pose.frames(),
        rate_hz,
        cadence_hz: cadence_hz(pose, rate_hz),
        speed_m_s: speed_m_s(pose),
        body_size_m,
        pelvis_height_m: height.iter().sum::<f64>() / height.len() as f64,
        posture,
        spectra,
        height_spectrum: amplitude(height)?,
    })
}
