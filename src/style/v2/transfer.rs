//! Engine v2, offline (DESIGN.md "Engine v2"): a whole clip, body by body.
//!
//! 1. The body in rotations ([`BodyPose`]): heading removed from the pelvis, chordal mean
//!    posture, deviations on the body axes ([`Deviations`]).
//! 2. Its descriptor (the model's analysis window) ranks the model's actions; the `k`
//!    nearest are used ([`rank_actions`]).
//! 3. Dynamics: each deviation channel, on a uniform grid at the clip's rate, linear
//!    trend removed, is transformed whole; every bin but DC is multiplied by `e^{αℓ}`
//!    (phase kept), ℓ from the pairs' spectra read at cadence-normalised frequencies
//!    ([`change::log_gain`]). The change is brought back to the clip's own frames.
//! 4. Posture: mean orientations turned in the body frame by the pairs' deltas
//!    ([`change::combined_posture_delta`]), the pelvis height offset by theirs.
//! 5. Forward kinematics with the input's own offsets, heading and path.
//! 6. Tempo (unless `keep_timing`): resampled by 1/ρ, travel scaled so the speed changes
//!    as the pairs' did (a walking input whose chosen pairs do not walk: as the pairs of
//!    the walking action nearest its stride rate did, [`V2Options::walk_tempo`]); the
//!    action kept in the arms (each wrist within [`arms::ARM_SLACK_M`] of the input's,
//!    relative to its shoulder, [`arms`]); feet held during the input's contacts
//!    ([`feet`]).

use crate::skeleton::{Body, Clip, Frame, Joint, Skeleton, StyleTag};
use crate::style::analysis::spectrum::{FftPlan, SpectrumError};
use crate::style::model::{StyleModel, body_size_m};
use crate::style::v2::analysis::{Deviations, describe, grid_len, on_grid};
use crate::style::v2::arms;
use crate::style::v2::change::{self, Pair};
use crate::style::v2::feet::{self, Leg};
use crate::style::v2::model::RotationModel;
use crate::style::v2::pairs::{Candidate, rank_actions};
use crate::style::v2::pose::{BodyPose, PoseError};
use glam::{DQuat, DVec3};
use realfft::num_complex::Complex64;
use serde::Serialize;
use std::sync::Arc;

/// The number of nearest actions whose pairs are used, by default.
pub const DEFAULT_PAIRS_K: usize = 1;

/// Options of [`stylize_clip`].
#[derive(Debug, Clone, PartialEq)]
pub struct V2Options {
    /// Intensity α, 0..=2.
    pub intensity: f64,
    /// How many nearest actions to use (≥ 1).
    pub pairs_k: usize,
    /// Keep the input's timing and travel (no tempo change).
    pub keep_timing: bool,
    /// Hold the feet during the input's contacts.
    pub plant_feet: bool,
    /// Actions of the model not to use (leave-one-action-out evaluation).
    pub excluded_actions: Vec<String>,
    /// A walking input whose chosen pairs do not walk (a walk like a gesture) takes its
    /// tempo and speed change from the pairs of the `pairs_k` walking actions whose
    /// stride rate is nearest its own ([`change::walking_pairs`]); off, such a walk keeps
    /// its pace (issue 20: the new-performer protocol's 14 styles 72 → 88 of 252).
    pub walk_tempo: bool,
}

impl Default for V2Options {
    fn default() -> V2Options {
        V2Options {
            intensity: 1.0,
            pairs_k: DEFAULT_PAIRS_K,
            keep_timing: false,
            plant_feet: true,
            excluded_actions: Vec::new(),
            walk_tempo: true,
        }
    }
}

/// What engine v2 did to one body.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct V2Body {
    pub body_id: u32,
    /// Input frames.
    pub frames: usize,
    /// Output frames.
    pub output_frames: usize,
    /// The candidate actions, nearest first; the first `chosen` were used.
    pub ranking: Vec<Candidate>,
    /// How many of them were used.
    pub chosen: usize,
    /// The input's stride frequency, Hz.
    pub cadence_hz: Option<f64>,
    /// The tempo ratio applied (> 1 faster; 1 with `keep_timing`).
    pub tempo: f64,
    /// The factor the travel was scaled by.
    pub travel_scale: f64,
    /// Contacts held (both feet).
    pub contacts: usize,
    /// Segments whose posture changed, and segments styled in their dynamics.
    pub posture_segments: usize,
    pub dynamic_channels: usize,
}

impl V2Body {
    /// The chosen actions' names.
    pub fn chosen_actions(&self) -> Vec<&str> {
        self.ranking[..self.chosen]
            .iter()
            .map(|c| c.action.as_str())
            .collect()
    }
}

/// Why engine v2 cannot stylize a clip.
#[derive(Debug, thiserror::Error)]
pub enum V2Error {
    #[error("intensity {0} is out of range; expected a number in 0..=2")]
    Intensity(f64),
    #[error("--pairs-k {0}: expected at least 1 action")]
    PairsK(usize),
    #[error(
        "style '{model}' has no engine v2 data (a model learned by an older moodcast?); regenerate it with `moodcast learn`"
    )]
    NoRotations { model: String },
    #[error("{source_name}: the clip has no frames with bodies")]
    NoBodies { source_name: String },
    #[error("{source_name}: body {body_id}: {detail}")]
    Gap {
        source_name: String,
        body_id: u32,
        detail: String,
    },
    #[error(transparent)]
    Pose(#[from] PoseError),
    #[error("spectral step: {0}")]
    Spectrum(#[from] SpectrumError),
}

/// The styled body: per output frame its joints, and its times.
struct BodyOutput {
    times_us: Vec<i64>,
    joints: Vec<Vec<Joint>>,
    report: V2Body,
}

/// Stylizes every body of `clip` with engine v2. A single-body clip may change length
/// (tempo); with several bodies the timing is kept (one timeline cannot carry two
/// tempos) and a warning says so. Returns the clip, per-body reports and warnings.
pub fn stylize_clip(
    clip: &Clip,
    model: &StyleModel,
    options: &V2Options,
) -> Result<(Clip, Vec<V2Body>, Vec<String>), V2Error> {
    let alpha = options.intensity;
    if !(alpha.is_finite() && (0.0..=2.0).contains(&alpha)) {
        return Err(V2Error::Intensity(alpha));
    }
    if options.pairs_k == 0 {
        return Err(V2Error::PairsK(0));
    }
    let rotations = &model.rotations;
    if rotations.actions.is_empty() {
        return Err(V2Error::NoRotations {
            model: model.name.clone(),
        });
    }
    let ids = clip.body_ids();
    if ids.is_empty() {
        return Err(V2Error::NoBodies {
            source_name: clip.source.clone(),
        });
    }
    for &body_id in &ids {
        if let Some(detail) = clip.gap_problem(body_id, clip.effective_rate_hz()) {
            let source_name = clip.source.clone();
            return Err(V2Error::Gap {
                source_name,
                body_id,
                detail,
            });
        }
    }
    let mut warnings = Vec::new();
    let mut options = options.clone();
    if ids.len() > 1 && !options.keep_timing {
        warnings.push(format!(
            "{}: {} bodies; their timing is kept (a tempo change needs one body)",
            clip.source,
            ids.len()
        ));
        options.keep_timing = true;
    }
    let mut outputs = Vec::with_capacity(ids.len());
    for &id in &ids {
        outputs.push(stylize_body(
            clip,
            id,
            model,
            rotations,
            &options,
            &mut warnings,
        )?);
    }
    let reports = outputs.iter().map(|o| o.report.clone()).collect();
    let tag = StyleTag {
        emotion: (alpha > 0.0).then(|| Arc::from(model.name.as_str())),
        intensity: alpha as f32,
        fading: None,
    };
    let out = if ids.len() == 1 && outputs[0].report.output_frames != outputs[0].report.frames {
        retimed_clip(clip, &outputs[0], ids[0], tag)
    } else {
        same_timing_clip(clip, &ids, &outputs, tag)
    };
    Ok((out, reports, warnings))
}

/// The output of one body on a new timeline.
fn retimed_clip(clip: &Clip, out: &BodyOutput, id: u32, style: StyleTag) -> Clip {
    let frames = out
        .times_us
        .iter()
        .zip(&out.joints)
        .enumerate()
        .map(|(k, (&t, joints))| Frame {
            time_us: t,
            seq: k as u64,
            bodies: vec![Body {
                id,
                joints: joints.clone(),
            }],
            captured: None,
            style: style.clone(),
        })
        .collect();
    Clip {
        skeleton: clip.skeleton.clone(),
        frames,
        rate_hz: clip.effective_rate_hz(),
        source: clip.source.clone(),
    }
}

/// The input's frames with each body's joints replaced.
fn same_timing_clip(clip: &Clip, ids: &[u32], outputs: &[BodyOutput], style: StyleTag) -> Clip {
    let mut out = clip.clone();
    for (id, o) in ids.iter().zip(outputs) {
        let mut k = 0;
        for f in out.frames.iter_mut() {
            if let Some(b) = f.bodies.iter_mut().find(|b| b.id == *id) {
                b.joints.clone_from(&o.joints[k]);
                k += 1;
            }
        }
    }
    for f in &mut out.frames {
        f.style = style.clone();
    }
    out
}

fn stylize_body(
    clip: &Clip,
    body_id: u32,
    model: &StyleModel,
    rotations: &RotationModel,
    options: &V2Options,
    warnings: &mut Vec<String>,
) -> Result<BodyOutput, V2Error> {
    let alpha = options.intensity;
    let pose = BodyPose::from_clip(clip, body_id)?;
    let dev = Deviations::of(&pose);
    let bodies = pose
        .source
        .iter()
        .map(|&(fi, bi)| &clip.frames[fi].bodies[bi]);
    let size = body_size_m(&clip.skeleton, bodies).unwrap_or(0.0);
    let window = model.analysis.window_frames;
    let input = describe(
        &pose,
        &dev,
        &clip.source,
        size,
        model.analysis.rate_hz,
        window,
    )?;
    if input.frames < window {
        warnings.push(format!(
            "{}: body {body_id} has {} frames, fewer than the style's {window}-frame analysis window: its spectra, and so the choice of pairs, are rough",
            clip.source, input.frames
        ));
    }
    let ranking = rank_actions(
        &input,
        rotations,
        &model.frequencies_hz,
        window,
        &options.excluded_actions,
    );
    let chosen = options.pairs_k.min(ranking.len());
    if chosen == 0 {
        warnings.push(format!(
            "{}: style '{}' has no action with a neutral clip of at least {window} frames to compare with; body {body_id} is left unchanged",
            clip.source, model.name
        ));
    }
    let actions: Vec<String> = ranking[..chosen].iter().map(|c| c.action.clone()).collect();
    let pairs = change::pairs_of(rotations, &actions);
    let rate = clip.effective_rate_hz();
    let (deltas, dynamic_channels) =
        dynamics(&pose, &dev, &pairs, model, input.cadence_hz, rate, alpha)?;
    let segment_deltas: Vec<Option<DVec3>> = pose
        .tree
        .segments
        .iter()
        .map(|s| change::combined_posture_delta(&pairs, rotations, s.kinect.name()))
        .collect();
    let parents: Vec<Option<usize>> = pose.tree.segments.iter().map(|s| s.parent).collect();
    let (local_mean, _) = change::turned_means(
        &parents,
        &dev.local_mean,
        &dev.body_mean,
        &segment_deltas,
        alpha,
    );
    let height_offset = alpha * change::height_offset_m(&pairs, size);
    let styled = styled_globals(&pose, &dev, &deltas, &local_mean, height_offset);
    let walking = input.speed_m_s > change::WALKING_SPEED_M_S;
    let walk_pairs;
    let tempo_pairs = if options.walk_tempo && walking && !change::any_walks(&pairs) {
        walk_pairs = change::walking_pairs(
            rotations,
            &options.excluded_actions,
            input.cadence_hz,
            options.pairs_k,
        );
        &walk_pairs
    } else {
        &pairs
    };
    let (tempo, travel_scale) = if options.keep_timing || pairs.is_empty() {
        (1.0, 1.0)
    } else {
        let rho = change::tempo_ratio(tempo_pairs).powf(alpha);
        let speed = if walking {
            change::speed_ratio(tempo_pairs).powf(alpha)
        } else {
            1.0
        };
        (rho, if walking { speed / rho } else { 1.0 })
    };
    let mut output = render(&pose, &styled, tempo, travel_scale, rate);
    if !pairs.is_empty() && alpha > 0.0 {
        keep_arms(&pose, &clip.skeleton, &mut output);
    }
    let mut contacts = 0;
    if options.plant_feet && !pairs.is_empty() && alpha > 0.0 {
        let legs = Leg::of(&clip.skeleton);
        for leg in &legs {
            let ankle: Vec<DVec3> = (0..pose.frames())
                .map(|f| pose.positions[f * pose.joints() + leg.ankle])
                .collect();
            let on = feet::contacts(&ankle, &pose.times_us);
            let on_out: Vec<bool> = output
                .source_index
                .iter()
                .map(|&x| on[(x.round() as usize).min(on.len() - 1)])
                .collect();
            contacts += feet::hold_contacts(&mut output.positions, leg, &on_out);
        }
    }
    let joints = output
        .positions
        .iter()
        .zip(&output.source_index)
        .map(|(pos, &x)| {
            let (fi, bi) = pose.source[(x.round() as usize).min(pose.frames() - 1)];
            clip.frames[fi].bodies[bi]
                .joints
                .iter()
                .zip(pos)
                .map(|(j, p)| Joint {
                    position: if j.position.is_finite() {
                        *p
                    } else {
                        j.position
                    },
                    orientation: None,
                    ..*j
                })
                .collect()
        })
        .collect();
    Ok(BodyOutput {
        report: V2Body {
            body_id,
            frames: pose.frames(),
            output_frames: output.times_us.len(),
            ranking,
            chosen,
            cadence_hz: input.cadence_hz,
            tempo,
            travel_scale,
            contacts,
            posture_segments: segment_deltas.iter().filter(|d| d.is_some()).count(),
            dynamic_channels,
        },
        times_us: output.times_us,
        joints,
    })
}

/// Keeps each styled wrist within [`arms::ARM_SLACK_M`] of where the input's is relative
/// to its shoulder, at the input frame each output frame shows.
fn keep_arms(pose: &BodyPose, skeleton: &Skeleton, output: &mut Rendered) {
    let arms = arms::arms_of(skeleton);
    let joints = pose.joints();
    for (pos, &x) in output.positions.iter_mut().zip(&output.source_index) {
        let f = (x.round() as usize).min(pose.frames() - 1);
        let input = &pose.positions[f * joints..(f + 1) * joints];
        for arm in &arms {
            arms::keep_arm(
                pos,
                arm,
                input[arm.ankle] - input[arm.hip],
                arms::ARM_SLACK_M,
            );
        }
    }
}

/// Per frame and channel, the change of the deviation channels (segment axes, then the
/// pelvis height) that the pairs' log gains make, at the body's own frames; and how many
/// channels had gains.
fn dynamics(
    pose: &BodyPose,
    dev: &Deviations,
    pairs: &[Pair],
    model: &StyleModel,
    input_cadence_hz: Option<f64>,
    rate_hz: f64,
    alpha: f64,
) -> Result<(Vec<Vec<f64>>, usize), V2Error> {
    let segs = pose.segments();
    let frames = pose.frames();
    let mut out = vec![vec![0.0; frames]; segs * 3 + 1];
    if pairs.is_empty() || alpha == 0.0 {
        return Ok((out, 0));
    }
    let len = grid_len(&pose.times_us, rate_hz);
    if len < 4 {
        return Ok((out, 0));
    }
    let plan = FftPlan::new(len)?;
    let mut scratch = plan.make_scratch();
    let mut spectrum: Vec<Complex64> = plan.make_spectrum();
    let mut signal = vec![0.0; len];
    let mut styled = vec![0.0; len];
    let mut gains = Vec::new();
    // One gain per segment and bin for its three axes: the factors `e^{αℓ}` per bin of
    // the segment (or the height channel) they were last made for.
    let mut factors: Vec<f64> = Vec::with_capacity(spectrum.len());
    let mut factors_of: Option<Option<&str>> = None;
    let mut styled_channels = 0;
    for (c, channel_out) in out.iter_mut().enumerate() {
        let (name, axis, epsilon) = if c < segs * 3 {
            (
                Some(pose.tree.segments[c / 3].kinect.name()),
                c % 3,
                change::EPSILON_RAD,
            )
        } else {
            (None, 0, change::EPSILON_M)
        };
        if factors_of != Some(name) {
            factors_of = Some(name);
            factors.clear();
            if let Some(sources) = change::channel_sources(pairs, name, input_cadence_hz) {
                factors.extend((0..spectrum.len()).map(|k| {
                    let f = k as f64 * rate_hz / len as f64;
                    let l =
                        change::log_gain(&sources, &model.frequencies_hz, f, epsilon, &mut gains);
                    (alpha * l).exp()
                }));
            }
        }
        if factors.is_empty() {
            continue;
        }
        let value = |f: usize| {
            if c < segs * 3 {
                dev.deviation[f * segs + c / 3][axis]
            } else {
                dev.height[f]
            }
        };
        let grid = on_grid(&pose.times_us, rate_hz, len, value);
        // The line through the ends, removed so the transform sees no wrap-around jump.
        let (a, b) = (grid[0], grid[len - 1]);
        let line = |i: usize| a + (b - a) * i as f64 / (len - 1) as f64;
        for (i, s) in signal.iter_mut().enumerate() {
            *s = grid[i] - line(i);
        }
        plan.forward(&signal, &mut spectrum, &mut scratch)?;
        for (bin, g) in spectrum.iter_mut().zip(&factors).skip(1) {
            *bin *= g;
        }
        plan.inverse(&spectrum, &mut styled, &mut scratch)?;
        styled_channels += 1;
        // The change on the grid, then at the body's frames.
        for (i, s) in styled.iter_mut().enumerate() {
            *s -= signal[i];
        }
        let t0 = pose.times_us[0] as f64;
        for (o, &t) in channel_out.iter_mut().zip(&pose.times_us) {
            let x = (t as f64 - t0) * 1e-6 * rate_hz;
            let i = (x.floor() as usize).min(len - 1);
            let w = (x - i as f64).clamp(0.0, 1.0);
            *o = if i + 1 < len {
                styled[i] * (1.0 - w) + styled[i + 1] * w
            } else {
                styled[i]
            };
        }
    }
    Ok((out, styled_channels))
}

/// The largest distance (metres) between the input's joints and the forward kinematics
/// of its own rotation representation with no style (means and deviations put back
/// together, heading and offsets kept), over every body and frame: the representation's
/// round trip.
pub fn round_trip_error_m(clip: &Clip) -> Result<f64, PoseError> {
    let mut worst = 0.0f64;
    for id in clip.body_ids() {
        let pose = BodyPose::from_clip(clip, id)?;
        let dev = Deviations::of(&pose);
        let zero = vec![vec![0.0; pose.frames()]; pose.segments() * 3 + 1];
        let styled = styled_globals(&pose, &dev, &zero, &dev.local_mean, 0.0);
        let out = render(&pose, &styled, 1.0, 1.0, clip.effective_rate_hz());
        for (f, pos) in out.positions.iter().enumerate() {
            let (fi, bi) = pose.source[f];
            for (p, j) in pos.iter().zip(&clip.frames[fi].bodies[bi].joints) {
                if j.position.is_finite() {
                    worst = worst.max(p.distance(j.position));
                }
            }
        }
    }
    Ok(worst)
}

/// The styled body at its own frames: per frame the segments' globals and the pelvis.
struct Styled {
    global: Vec<DQuat>,
    pelvis: Vec<DVec3>,
}

fn styled_globals(
    pose: &BodyPose,
    dev: &Deviations,
    deltas: &[Vec<f64>],
    local_mean: &[DQuat],
    height_offset_m: f64,
) -> Styled {
    let segs = pose.segments();
    let frames = pose.frames();
    let mut global = vec![DQuat::IDENTITY; frames * segs];
    let mut local = vec![DQuat::IDENTITY; segs];
    let mut pelvis = Vec::with_capacity(frames);
    for f in 0..frames {
        for s in 0..segs {
            let v = dev.deviation[f * segs + s]
                + DVec3::new(deltas[3 * s][f], deltas[3 * s + 1][f], deltas[3 * s + 2][f]);
            local[s] = Deviations::rotation(local_mean[s], v);
        }
        for (s, seg) in pose.tree.segments.iter().enumerate() {
            global[f * segs + s] = match seg.parent {
                Some(p) => global[f * segs + p] * local[s],
                None => pose.heading_rotation(f) * local[s],
            };
        }
        let p = pose.pelvis[f];
        pelvis.push(DVec3::new(
            p.x,
            p.y + deltas[3 * segs][f] + height_offset_m,
            p.z,
        ));
    }
    Styled { global, pelvis }
}

/// The rendered output: per output frame its time, the (fractional) input frame it
/// shows, and joint positions.
struct Rendered {
    times_us: Vec<i64>,
    source_index: Vec<f64>,
    positions: Vec<Vec<DVec3>>,
}

/// Forward kinematics at every output frame. With `tempo` 1 and `travel_scale` 1 the
/// output frames are the input's; otherwise a uniform timeline at `rate_hz` shows the
/// input at `ρ` times its speed (segment orientations slerped, offsets and pelvis
/// interpolated between input frames) with the horizontal travel from the first frame
/// scaled.
fn render(
    pose: &BodyPose,
    styled: &Styled,
    tempo: f64,
    travel_scale: f64,
    rate_hz: f64,
) -> Rendered {
    let segs = pose.segments();
    let joints = pose.joints();
    let frames = pose.frames();
    let mut out = Rendered {
        times_us: Vec::new(),
        source_index: Vec::new(),
        positions: Vec::new(),
    };
    let t0 = pose.times_us[0];
    let start = pose.pelvis[0];
    let travel = |p: DVec3, styled_p: DVec3| {
        DVec3::new(
            start.x + (p.x - start.x) * travel_scale,
            styled_p.y,
            start.z + (p.z - start.z) * travel_scale,
        )
    };
    if tempo == 1.0 && travel_scale == 1.0 {
        for f in 0..frames {
            let mut pos = vec![DVec3::ZERO; joints];
            pose.place(
                &pose.offsets[f * joints..(f + 1) * joints],
                styled.pelvis[f],
                &styled.global[f * segs..(f + 1) * segs],
                &mut pos,
            );
            out.times_us.push(pose.times_us[f]);
            out.source_index.push(f as f64);
            out.positions.push(pos);
        }
        return out;
    }
    let duration_s = (pose.times_us[frames - 1] - t0) as f64 * 1e-6;
    let out_len = ((duration_s / tempo * rate_hz + 1e-3).floor() as usize + 1).max(1);
    let mut global = vec![DQuat::IDENTITY; segs];
    let mut offsets = vec![DVec3::ZERO; joints];
    let mut f = 0usize;
    for k in 0..out_len {
        let t_src = t0 as f64 + k as f64 * tempo * 1e6 / rate_hz;
        while f + 2 < frames && (pose.times_us[f + 1] as f64) <= t_src {
            f += 1;
        }
        let (a, b) = (f, (f + 1).min(frames - 1));
        let w = if a == b {
            0.0
        } else {
            ((t_src - pose.times_us[a] as f64) / (pose.times_us[b] - pose.times_us[a]) as f64)
                .clamp(0.0, 1.0)
        };
        for (s, g) in global.iter_mut().enumerate() {
            *g = styled.global[a * segs + s].slerp(styled.global[b * segs + s], w);
        }
        for (u, o) in offsets.iter_mut().enumerate() {
            *o = pose.offsets[a * joints + u].lerp(pose.offsets[b * joints + u], w);
        }
        let raw_pelvis = pose.pelvis[a].lerp(pose.pelvis[b], w);
        let pelvis = travel(raw_pelvis, styled.pelvis[a].lerp(styled.pelvis[b], w));
        let mut pos = vec![DVec3::ZERO; joints];
        pose.place(&offsets, pelvis, &global, &mut pos);
        // Joints that pass through move with the travel too.
        for u in 0..joints {
            if pose.tree.carriers[u].is_none() && pose.tree.segment_at[u] != Some(0) {
                pos[u] = travel(offsets[u], offsets[u]);
            }
        }
        out.times_us
            .push(t0 + (k as f64 * 1e6 / rate_hz).round() as i64);
        out.source_index.push(a as f64 + w);
        out.positions.push(pos);
    }
    out
}
