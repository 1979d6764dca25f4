//! The period of an action and looping it to any length (thesis §4.7).
//!
//! # Finding the period
//!
//! The clip's first body is taken into its body-local frame ([`BodyFrame`]: origin on the
//! floor below the pelvis, heading from the hips), so a walk across the room becomes a
//! motion in place, and resampled onto a uniform time grid at the clip's rate (Kinect
//! recordings drop frames; the grid interpolates over the gaps). Every joint mapped onto a
//! Kinect v2 joint contributes its three body-local coordinates, each with its linear
//! trend removed. For every lag `l` (frames) the *repeat score* is
//!
//! ```text
//! score(l) = 1 - Σ_c Σ_t (x_c[t] - x_c[t+l])² / Σ_c Σ_t (x_c[t]² + x_c[t+l]²)
//! ```
//!
//! over the overlapping samples, a normalised (YIN-style) difference of the whole pose
//! with itself `l` frames later: 1 when the pose repeats exactly, 0 for unrelated poses.
//! The cross terms come from an FFT autocorrelation, so the cost is O(C·N log N) for C
//! channels of N samples. The period is the first local maximum of the score (after its
//! initial fall from lag 0) that is within [`PeriodOptions::multiple_tolerance`] of the
//! best one, so the fundamental wins over its multiples; a parabola through the peak
//! gives sub-frame precision. The reported joint is the one whose own track repeats best
//! at that period, among joints that move at least a fifth as much as the most mobile one.
//!
//! Why the whole pose and not the single most periodic joint, as the thesis does: a walk's
//! pelvis and head bounce once per *step*, twice per stride, so a single joint can report
//! half the cycle; looping at half a stride would swap the legs at every seam. The whole
//! pose only repeats after a full stride.
//!
//! Limits: the clip must hold at least two cycles (lags up to half the clip are searched),
//! periods shorter than [`PeriodOptions::min_period_s`] are not considered, and a best
//! score below [`PeriodOptions::min_score`] is reported as "no clear period"
//! ([`PeriodError::NoClearPeriod`]) rather than a guess; a pose that never comes back at
//! all is [`PeriodError::NoRepeat`] ([`PeriodError::is_not_periodic`] covers both).
//! The whole clip must be cyclic: a gesture between rest poses (raise the hand, wave
//! twice, lower it, as in the Kinect fixture `Ges01_wavehand.csv`) scores low, because
//! the raise and the lowering dominate the pose's variance; trim such a clip to its
//! cyclic part first.
//!
//! # Looping ([`extend`])
//!
//! The loop is `k` whole periods (as many as fit) starting at the frame where the pose
//! `k` periods later matches best. The output plays the clip up to the loop start, then
//! the loop over and over. The last `W` frames of each pass (a third of a period by
//! default) are cross-faded, in the body-local frame, into the frames just before the
//! loop start, so the pose arrives where the next pass begins and no joint jumps. The
//! root is integrated from the source's per-frame motion (step and turn, expressed in the
//! body's own heading), so a walk keeps walking and a turn keeps turning. Bone lengths are
//! then restored to the input's ([`crate::post::bones`]).

use crate::post::bones::{BoneError, BoneRestorer};
use crate::skeleton::{Body, BodyFrame, Clip, Frame, Joint, KinectJoint, Skeleton};
use crate::style::analysis::tracks::{LocalTracks, TrackError};
use glam::{DQuat, DVec3};
use realfft::RealFftPlanner;
use realfft::num_complex::Complex;
use serde::Serialize;
use std::str::FromStr;

/// The period of a clip's action.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Period {
    /// Length of one cycle, seconds.
    pub seconds: f64,
    /// Length of one cycle in frames at [`Period::rate_hz`] (sub-frame precision).
    pub frames: f64,
    /// The rate the period was measured at, Hz (the clip's nominal rate).
    pub rate_hz: f64,
    /// Index (in the clip's skeleton) of the joint whose track repeats best at the period.
    pub joint: usize,
    /// That joint's name in the skeleton's own vocabulary.
    pub joint_name: String,
    /// Repeat score of the whole pose at the period: 1 = repeats exactly, 0 = unrelated.
    pub score: f64,
    /// Repeat score of [`Period::joint`]'s own track at the period.
    pub joint_score: f64,
    /// How many cycles the clip holds (its duration over the period).
    pub cycles: f64,
}

/// Knobs of the period search.
#[derive(Debug, Clone, PartialEq)]
pub struct PeriodOptions {
    /// A best repeat score below this is "no clear period" (0..1).
    pub min_score: f64,
    /// Shortest period considered, seconds.
    pub min_period_s: f64,
    /// A later peak counts as a multiple of an earlier one when the earlier one scores
    /// within this much of it; the earliest such peak is the period.
    pub multiple_tolerance: f64,
}

impl Default for PeriodOptions {
    fn default() -> PeriodOptions {
        PeriodOptions {
            min_score: 0.5,
            min_period_s: 0.25,
            multiple_tolerance: 0.1,
        }
    }
}

/// Why no period (or loop) could be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PeriodError {
    /// Too few usable frames.
    #[error(
        "{clip}: {frames} usable frame(s) ({seconds:.2} s); {what} needs at least {needed} (two cycles of the action)"
    )]
    TooShort {
        clip: String,
        frames: usize,
        seconds: f64,
        needed: usize,
        what: &'static str,
    },
    /// No frame has a body.
    #[error("{clip}: no frame has a body")]
    NoBody { clip: String },
    /// The body cannot be followed in its body-local frame.
    #[error(transparent)]
    Tracks(#[from] TrackError),
    /// Bone restoration refused the looped pose (cannot happen: both come from one skeleton).
    #[error(transparent)]
    Bones(#[from] BoneError),
    /// The body stands still: there is nothing to repeat.
    #[error("{clip}: the body does not move (pose RMS {rms_m:.2e} m about its mean); no period")]
    Still { clip: String, rms_m: f64 },
    /// The pose never comes back within half the clip: the repeat score only falls.
    #[error(
        "{clip}: no period: the pose never comes back within half the clip ({half_s:.2} s); the action is not cyclic, or the clip holds fewer than two cycles"
    )]
    NoRepeat { clip: String, half_s: f64 },
    /// The pose never repeats clearly within half the clip.
    #[error(
        "{clip}: no clear period: the best repeat (at {best_s:.2} s) scores {best_score:.2}, below {min_score:.2}; the action may not be cyclic, or the clip holds fewer than two cycles"
    )]
    NoClearPeriod {
        clip: String,
        best_score: f64,
        best_s: f64,
        min_score: f64,
    },
}

impl PeriodError {
    /// True when the clip was read fine but its action has no period (not cyclic, too few
    /// cycles, or standing still), as opposed to a clip that cannot be analysed.
    pub fn is_not_periodic(&self) -> bool {
        matches!(
            self,
            PeriodError::NoRepeat { .. }
                | PeriodError::NoClearPeriod { .. }
                | PeriodError::Still { .. }
        )
    }
}

/// How long a looped clip should be: `30s`, `1.5m`, `900f`, `250ms`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClipLength {
    /// Seconds of playback.
    Seconds(f64),
    /// Frames.
    Frames(usize),
}

/// A duration that does not parse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "'{0}' is not a duration; expected a positive number with a unit: 30s (seconds), 250ms, 2m (minutes) or 900f (frames)"
)]
pub struct ClipLengthError(pub String);

impl FromStr for ClipLength {
    type Err = ClipLengthError;

    fn from_str(s: &str) -> Result<ClipLength, ClipLengthError> {
        let t = s.trim();
        let err = || ClipLengthError(s.to_string());
        let split = t.find(|c: char| c.is_ascii_alphabetic()).ok_or_else(err)?;
        let (number, unit) = t.split_at(split);
        let number = number.trim();
        if unit == "f" {
            let n: usize = number.parse().map_err(|_| err())?;
            return if n > 0 {
                Ok(ClipLength::Frames(n))
            } else {
                Err(err())
            };
        }
        let v: f64 = number.parse().map_err(|_| err())?;
        let seconds = match unit {
            "s" => v,
            "ms" => v * 1e-3,
            "m" | "min" => v * 60.0,
            "h" => v * 3600.0,
            _ => return Err(err()),
        };
        if seconds.is_finite() && seconds > 0.0 {
            Ok(ClipLength::Seconds(seconds))
        } else {
            Err(err())
        }
    }
}

impl ClipLength {
    /// The number of frames at `rate_hz` (at least 1): seconds × rate, rounded.
    pub fn frames(self, rate_hz: f64) -> usize {
        match self {
            ClipLength::Frames(n) => n.max(1),
            ClipLength::Seconds(s) => ((s * rate_hz).round() as usize).max(1),
        }
    }
}

/// Knobs of [`extend`].
#[derive(Debug, Clone, PartialEq)]
pub struct ExtendOptions {
    /// The period search.
    pub period: PeriodOptions,
    /// Length of the cross-faded seam as a fraction of the period (0..1).
    pub crossfade_periods: f64,
}

impl Default for ExtendOptions {
    fn default() -> ExtendOptions {
        ExtendOptions {
            period: PeriodOptions::default(),
            crossfade_periods: 1.0 / 3.0,
        }
    }
}

/// A looped clip and how it was made.
#[derive(Debug, Clone)]
pub struct Extended {
    /// The new clip: the first body only, at the input's nominal rate.
    pub clip: Clip,
    /// The period the loop was cut at.
    pub period: Period,
    /// First frame (on the uniform grid at the input's rate) of the looped segment.
    pub loop_start: usize,
    /// Length of the looped segment, frames.
    pub loop_frames: usize,
    /// Whole periods in the looped segment.
    pub loop_cycles: usize,
    /// Length of the cross-faded seam, frames.
    pub crossfade_frames: usize,
}

/// The period of `clip`'s action with the default options.
pub fn find_period(clip: &Clip) -> Result<Period, PeriodError> {
    find_period_with(clip, &PeriodOptions::default())
}

/// The period of `clip`'s action (see the module documentation for the method).
pub fn find_period_with(clip: &Clip, options: &PeriodOptions) -> Result<Period, PeriodError> {
    let motion = LocalMotion::from_clip(clip)?;
    analyse(clip, &motion, options)
}

/// Loops `clip`'s action to `length` (see the module documentation).
pub fn extend(
    clip: &Clip,
    length: ClipLength,
    options: &ExtendOptions,
) -> Result<Extended, PeriodError> {
    let motion = LocalMotion::from_clip(clip)?;
    let period = analyse(clip, &motion, &options.period)?;
    let n = motion.len();
    let p = period.frames;
    // Seam length, then as many whole periods as fit with the seam and one spare frame
    // (the root's last step into the loop start).
    let mut seam = ((p * options.crossfade_periods.clamp(0.0, 1.0)).round() as usize).max(1);
    let mut cycles = (((n - seam - 1) as f64) / p).floor().max(1.0) as usize;
    let mut loop_frames = (cycles as f64 * p).round() as usize;
    while loop_frames + seam + 1 > n && cycles > 1 {
        cycles -= 1;
        loop_frames = (cycles as f64 * p).round() as usize;
    }
    while loop_frames + seam + 1 > n && seam > 1 {
        seam -= 1;
    }
    if loop_frames < 2 || loop_frames + seam + 1 > n {
        return Err(PeriodError::TooShort {
            clip: clip.source.clone(),
            frames: n,
            seconds: n as f64 / motion.rate_hz,
            needed: loop_frames.max(2) + seam + 1,
            what: "looping",
        });
    }
    // Loop start: where the frames blended across the seam match best.
    let joints = motion.joints;
    let mut best = (f64::INFINITY, seam);
    for a in seam..=(n - loop_frames - 1) {
        let mut cost = 0.0;
        for j in 0..seam {
            let tail = motion.pose(a + loop_frames - seam + j);
            let before = motion.pose(a - seam + j);
            cost += tail
                .iter()
                .zip(before)
                .map(|(x, y)| x.distance_squared(*y))
                .sum::<f64>();
        }
        if cost < best.0 {
            best = (cost, a);
        }
    }
    let start = best.1;
    let weight = |i: usize| -> f64 {
        if i + seam < loop_frames {
            0.0
        } else {
            let s = (i + seam + 1 - loop_frames) as f64 / (seam + 1) as f64;
            s * s * (3.0 - 2.0 * s)
        }
    };
    // Which source sample(s) play at output frame o: (sample, partner one loop earlier,
    // weight of the partner).
    let source_of = |o: usize| -> (usize, usize, f64) {
        if o < start {
            (o, o, 0.0)
        } else {
            let i = (o - start) % loop_frames;
            (start + i, start + i - loop_frames.min(start + i), weight(i))
        }
    };

    let total = length.frames(motion.rate_hz);
    let skeleton = clip.skeleton.clone();
    let above_pelvis = pelvis_ancestors(&skeleton);
    let t0 = motion.t0_us;
    let style = clip
        .frames
        .first()
        .map(|f| f.style.clone())
        .unwrap_or_default();
    let mut restorer = BoneRestorer::new(&skeleton);
    let mut frames = Vec::with_capacity(total);
    let mut root = motion.frames[0];
    for o in 0..total {
        if o > 0 {
            let (s, q, w) = source_of(o - 1);
            let (step_a, turn_a) = motion.step(s);
            let (step_b, turn_b) = motion.step(q);
            let step = step_a.lerp(step_b, w);
            let turn = turn_a + (turn_b - turn_a) * w;
            root = BodyFrame {
                origin: root.origin + root.rotation() * step,
                yaw: root.yaw + turn,
            };
        }
        let (s, q, w) = source_of(o);
        let (pose_s, pose_q) = (motion.pose(s), motion.pose(q));
        let meta = motion.source_joints(clip, s);
        let mut joints_out: Vec<Joint> = (0..joints)
            .map(|j| {
                let local = if above_pelvis[j] {
                    DVec3::ZERO
                } else {
                    pose_s[j].lerp(pose_q[j], w)
                };
                Joint {
                    position: root.to_world(local),
                    orientation: None,
                    confidence: meta[j].confidence,
                    state: meta[j].state,
                }
            })
            .collect();
        // Bone lengths back to the source frame's (blending shortens bones a little).
        restorer.restore(meta, &mut joints_out)?;
        frames.push(Frame {
            time_us: t0 + (o as f64 * 1e6 / motion.rate_hz).round() as i64,
            seq: o as u64,
            bodies: vec![Body {
                id: motion.body_id,
                joints: joints_out,
            }],
            captured: None,
            style: style.clone(),
        });
    }
    let out = Clip {
        skeleton,
        frames,
        rate_hz: motion.rate_hz,
        source: clip.source.clone(),
    };
    Ok(Extended {
        clip: out,
        period,
        loop_start: start,
        loop_frames,
        loop_cycles: cycles,
        crossfade_frames: seam,
    })
}

/// For every joint: true when it is a strict ancestor of the pelvis (a BVH's ground root),
/// which is not part of the body and is placed on the floor below the pelvis.
fn pelvis_ancestors(skeleton: &Skeleton) -> Vec<bool> {
    let mut marks = vec![false; skeleton.len()];
    let pelvis = skeleton
        .kinect_index(KinectJoint::SpineBase)
        .or_else(|| skeleton.kinect_index(KinectJoint::HipLeft));
    let mut cur = pelvis.and_then(|p| skeleton.joints()[p].parent);
    while let Some(c) = cur {
        marks[c] = true;
        cur = skeleton.joints()[c].parent;
    }
    marks
}

/// The clip's first body in its body-local frame on a uniform time grid
/// ([`LocalTracks`]), with the body frame (root trajectory) interpolated onto the same
/// grid for looping.
struct LocalMotion {
    tracks: LocalTracks,
    /// Grid rate, Hz.
    rate_hz: f64,
    /// Time of grid sample 0, µs.
    t0_us: i64,
    /// The body followed.
    body_id: u32,
    /// Joints per pose.
    joints: usize,
    /// Body frame per grid sample (yaw unwrapped: continuous across ±π).
    frames: Vec<BodyFrame>,
    /// Per grid sample, the nearest source frame: (frame index, body index) in the clip.
    nearest: Vec<(usize, usize)>,
}

impl LocalMotion {
    /// Follows the first body of `clip`.
    fn from_clip(clip: &Clip) -> Result<LocalMotion, PeriodError> {
        let body_id = clip
            .frames
            .iter()
            .find_map(|f| f.bodies.first().map(|b| b.id))
            .ok_or(PeriodError::NoBody {
                clip: clip.source.clone(),
            })?;
        let tracks = LocalTracks::from_clip(clip, body_id, None)?;
        // Unwrap the heading so that interpolation and steps never go the long way round.
        let mut source: Vec<(i64, BodyFrame)> = tracks.source_frames.clone();
        for i in 1..source.len() {
            let prev = source[i - 1].1.yaw;
            let y = &mut source[i].1.yaw;
            while *y - prev > std::f64::consts::PI {
                *y -= std::f64::consts::TAU;
            }
            while *y - prev < -std::f64::consts::PI {
                *y += std::f64::consts::TAU;
            }
        }
        let mut frames = Vec::with_capacity(tracks.len);
        let mut nearest = Vec::with_capacity(tracks.len);
        let mut k = 0;
        for g in 0..tracks.len {
            let t = tracks.t0_us as f64 + g as f64 * 1e6 / tracks.rate_hz;
            while k + 1 < source.len() && (source[k + 1].0 as f64) <= t {
                k += 1;
            }
            let (i0, i1, u) = if k + 1 < source.len() {
                let (a, b) = (source[k].0 as f64, source[k + 1].0 as f64);
                (k, k + 1, ((t - a) / (b - a)).clamp(0.0, 1.0))
            } else {
                (k, k, 0.0)
            };
            let (f0, f1) = (source[i0].1, source[i1].1);
            frames.push(BodyFrame {
                origin: f0.origin.lerp(f1.origin, u),
                yaw: f0.yaw + (f1.yaw - f0.yaw) * u,
            });
            nearest.push(tracks.source[if u < 0.5 { i0 } else { i1 }]);
        }
        Ok(LocalMotion {
            rate_hz: tracks.rate_hz,
            t0_us: tracks.t0_us,
            body_id,
            joints: tracks.joints(),
            frames,
            nearest,
            tracks,
        })
    }

    /// Number of samples.
    fn len(&self) -> usize {
        self.frames.len()
    }

    /// Body-local pose of sample `i`, metres.
    fn pose(&self, i: usize) -> &[DVec3] {
        &self.tracks.positions[i * self.joints..(i + 1) * self.joints]
    }

    /// The source joints nearest in time to sample `i` (for confidence and state).
    fn source_joints<'c>(&self, clip: &'c Clip, i: usize) -> &'c [Joint] {
        let (f, b) = self.nearest[i];
        &clip.frames[f].bodies[b].joints
    }

    /// The root's motion from sample `i` to `i + 1`: the step in the heading of sample `i`
    /// (metres) and the turn (radians). Zero at the last sample.
    fn step(&self, i: usize) -> (DVec3, f64) {
        match (self.frames.get(i), self.frames.get(i + 1)) {
            (Some(a), Some(b)) => (
                DQuat::from_rotation_y(-a.yaw) * (b.origin - a.origin),
                b.yaw - a.yaw,
            ),
            _ => (DVec3::ZERO, 0.0),
        }
    }
}

/// Per body joint: the cross term Σ x[t]x[t+l] (over lags l, metres²) and the energy
/// prefix sums of its detrended channels, summed over the three axes.
struct Correlations {
    /// Number of samples.
    n: usize,
    /// `cross[slot][l]`: Σ x[t]x[t+l] of the joint in `slot`.
    cross: Vec<Vec<f64>>,
    /// `prefix[slot][t]`: Σ x² over the first t samples of the joint in `slot`.
    prefix: Vec<Vec<f64>>,
}

impl Correlations {
    /// The correlations of the joints `body_joints` of `motion` (through the FFT).
    fn of(motion: &LocalMotion, body_joints: &[usize]) -> Correlations {
        let n = motion.len();
        let fft_len = 2 * n;
        let mut planner = RealFftPlanner::<f64>::new();
        let forward = planner.plan_fft_forward(fft_len);
        let inverse = planner.plan_fft_inverse(fft_len);
        let mut time_buf = forward.make_input_vec();
        let mut spec = forward.make_output_vec();
        let mut scratch_f = forward.make_scratch_vec();
        let mut scratch_i = inverse.make_scratch_vec();
        let mut channel = vec![0.0; n];
        let mut cross = vec![vec![0.0; n]; body_joints.len()];
        let mut prefix = vec![vec![0.0; n + 1]; body_joints.len()];
        for (slot, &j) in body_joints.iter().enumerate() {
            for axis in 0..3 {
                for (t, c) in channel.iter_mut().enumerate() {
                    *c = motion.pose(t)[j][axis];
                }
                detrend(&mut channel);
                for t in 0..n {
                    prefix[slot][t + 1] += channel[t] * channel[t];
                }
                time_buf[..n].copy_from_slice(&channel);
                time_buf[n..].fill(0.0);
                // Lengths come from the plans themselves, so these cannot fail.
                if forward
                    .process_with_scratch(&mut time_buf, &mut spec, &mut scratch_f)
                    .is_err()
                {
                    continue;
                }
                for c in spec.iter_mut() {
                    *c = Complex::new(c.norm_sqr(), 0.0);
                }
                if inverse
                    .process_with_scratch(&mut spec, &mut time_buf, &mut scratch_i)
                    .is_err()
                {
                    continue;
                }
                for (l, x) in cross[slot].iter_mut().enumerate() {
                    *x += time_buf[l] / fft_len as f64;
                }
            }
            for t in 0..n {
                prefix[slot][t + 1] += prefix[slot][t];
            }
        }
        Correlations { n, cross, prefix }
    }

    /// The energy of the joint in `slot` over the samples that overlap at lag `l`.
    fn energy(&self, slot: usize, l: usize) -> f64 {
        let (p, n) = (&self.prefix[slot], self.n);
        p[n - l] + (p[n] - p[l])
    }
}

/// The period search on an already sampled motion.
fn analyse(
    clip: &Clip,
    motion: &LocalMotion,
    options: &PeriodOptions,
) -> Result<Period, PeriodError> {
    let n = motion.len();
    let rate = motion.rate_hz;
    let min_lag = ((options.min_period_s * rate).ceil() as usize).max(2);
    let max_lag = n / 2;
    if max_lag < min_lag + 1 {
        return Err(PeriodError::TooShort {
            clip: clip.source.clone(),
            frames: n,
            seconds: n as f64 / rate,
            needed: 2 * (min_lag + 1),
            what: "finding a period",
        });
    }
    let sk = &clip.skeleton;
    let body_joints: Vec<usize> = (0..sk.len())
        .filter(|&j| sk.joints()[j].kinect.is_some())
        .collect();
    if body_joints.is_empty() {
        return Err(PeriodError::NoBody {
            clip: clip.source.clone(),
        });
    }
    // Per joint: the cross term Σ x[t]x[t+l] and the energy prefix sums of its detrended
    // channels, summed over the three axes.
    let corr = Correlations::of(motion, &body_joints);
    let (cross, prefix) = (&corr.cross, &corr.prefix);
    let energy = |slot: usize, l: usize| corr.energy(slot, l);
    let total_energy: f64 = (0..body_joints.len()).map(|s| prefix[s][n]).sum();
    let rms = (total_energy / (n * body_joints.len()) as f64).sqrt();
    if rms.is_nan() || rms <= 1e-6 {
        return Err(PeriodError::Still {
            clip: clip.source.clone(),
            rms_m: rms,
        });
    }
    let last_lag = (n - 2).max(max_lag + 1);
    let score: Vec<f64> = (0..=last_lag.min(n - 1))
        .map(|l| {
            let (mut c, mut e) = (0.0, 0.0);
            for (slot, cross) in cross.iter().enumerate() {
                c += cross[l];
                e += energy(slot, l);
            }
            if e > 0.0 { 2.0 * c / e } else { 0.0 }
        })
        .collect();
    // Local maxima after the first local minimum, within the two-cycle limit.
    let first_min = (1..score.len() - 1)
        .find(|&l| score[l] <= score[l - 1] && score[l] <= score[l + 1])
        .unwrap_or(score.len() - 1);
    let peaks: Vec<usize> = (min_lag.max(first_min + 1)..=max_lag.min(score.len() - 2))
        .filter(|&l| score[l] >= score[l - 1] && score[l] > score[l + 1])
        .collect();
    let best = peaks
        .iter()
        .copied()
        .max_by(|&a, &b| score[a].total_cmp(&score[b]));
    let Some(best) = best else {
        return Err(PeriodError::NoRepeat {
            clip: clip.source.clone(),
            half_s: max_lag as f64 / rate,
        });
    };
    if score[best] < options.min_score {
        return Err(PeriodError::NoClearPeriod {
            clip: clip.source.clone(),
            best_score: score[best],
            best_s: best as f64 / rate,
            min_score: options.min_score,
        });
    }
    // The fundamental: the first peak nearly as good as the best (and clear itself).
    let floor = (score[best] - options.multiple_tolerance).max(options.min_score);
    let lag = peaks
        .iter()
        .copied()
        .find(|&l| score[l] >= floor)
        .unwrap_or(best);
    let (s1, offset) = (score[lag], peak_offset(&score, lag));
    let frames = lag as f64 + offset;
    // The joint that repeats best at the period, among those that move.
    let (slot, joint_score) = best_joint(&corr, lag);
    let joint = body_joints[slot];
    Ok(Period {
        seconds: frames / rate,
        frames,
        rate_hz: rate,
        joint,
        joint_name: sk.joints()[joint].name.clone(),
        score: s1,
        joint_score,
        cycles: n as f64 / frames,
    })
}

/// Where the true peak lies around the integer lag `lag` of `score`, in lags (-0.5..0.5):
/// the vertex of the parabola through its neighbours, 0 when they do not curve down.
fn peak_offset(score: &[f64], lag: usize) -> f64 {
    let (s0, s1, s2) = (score[lag - 1], score[lag], score[lag + 1]);
    let curvature = s0 - 2.0 * s1 + s2;
    if curvature < 0.0 {
        (0.5 * (s0 - s2) / curvature).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

/// The joint that repeats best at `lag`, among those that move (energy at least 4 % of
/// the most moving joint's): its slot and its score.
fn best_joint(corr: &Correlations, lag: usize) -> (usize, f64) {
    let (cross, prefix, n) = (&corr.cross, &corr.prefix, corr.n);
    let joint_rms: Vec<f64> = (0..cross.len()).map(|s| prefix[s][n]).collect();
    let most = joint_rms.iter().copied().fold(0.0, f64::max);
    (0..cross.len())
        .filter(|&s| joint_rms[s] >= 0.04 * most)
        .map(|s| {
            let e = corr.energy(s, lag);
            (
                s,
                if e > 0.0 {
                    2.0 * cross[s][lag] / e
                } else {
                    0.0
                },
            )
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, 0.0))
}

/// Removes the least-squares line from `x` in place.
fn detrend(x: &mut [f64]) {
    let n = x.len() as f64;
    if x.len() < 2 {
        return;
    }
    let mean_t = (n - 1.0) / 2.0;
    let mean_x = x.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (t, v) in x.iter().enumerate() {
        let dt = t as f64 - mean_t;
        sxy += dt * (v - mean_x);
        sxx += dt * dt;
    }
    let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    for (t, v) in x.iter_mut().enumerate() {
        *v -= mean_x + slope * (t as f64 - mean_t);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use std::sync::Arc;

    /// A Kinect v2 body walking in place (or along +X when `speed` > 0): every joint at
    /// its rest offset plus a sinusoid of `period_s` (legs and arms in antiphase, the
    /// pelvis bouncing at twice the frequency).
    fn synthetic(period_s: f64, seconds: f64, rate: f64, speed: f64) -> Clip {
        let sk = Skeleton::kinect_v2_arc();
        let n = (seconds * rate).round() as usize;
        let rest = |j: KinectJoint| -> DVec3 {
            use KinectJoint::*;
            match j {
                SpineBase => DVec3::new(0.0, 1.0, 0.0),
                SpineMid => DVec3::new(0.0, 1.25, 0.0),
                SpineShoulder => DVec3::new(0.0, 1.45, 0.0),
                Neck => DVec3::new(0.0, 1.5, 0.0),
                Head => DVec3::new(0.0, 1.65, 0.0),
                ShoulderLeft => DVec3::new(-0.2, 1.45, 0.0),
                ElbowLeft => DVec3::new(-0.22, 1.18, 0.0),
                WristLeft | HandLeft | HandTipLeft | ThumbLeft => DVec3::new(-0.24, 0.95, 0.0),
                ShoulderRight => DVec3::new(0.2, 1.45, 0.0),
                ElbowRight => DVec3::new(0.22, 1.18, 0.0),
                WristRight | HandRight | HandTipRight | ThumbRight => DVec3::new(0.24, 0.95, 0.0),
                HipLeft => DVec3::new(-0.1, 0.95, 0.0),
                KneeLeft => DVec3::new(-0.1, 0.5, 0.0),
                AnkleLeft | FootLeft => DVec3::new(-0.1, 0.08, 0.0),
                HipRight => DVec3::new(0.1, 0.95, 0.0),
                KneeRight => DVec3::new(0.1, 0.5, 0.0),
                AnkleRight | FootRight => DVec3::new(0.1, 0.08, 0.0),
            }
        };
        let frames: Vec<(i64, Vec<Joint>)> = (0..n)
            .map(|i| {
                let t = i as f64 / rate;
                let ph = std::f64::consts::TAU * t / period_s;
                let joints = KinectJoint::ALL
                    .iter()
                    .map(|&j| {
                        let side = match j.part() {
                            crate::skeleton::BodyPart::LegLeft
                            | crate::skeleton::BodyPart::ArmRight => 1.0,
                            crate::skeleton::BodyPart::LegRight
                            | crate::skeleton::BodyPart::ArmLeft => -1.0,
                            _ => 0.0,
                        };
                        // Limbs swing as rigid pendulums about the hip or shoulder, so
                        // bone lengths stay constant as in real motion capture.
                        use crate::skeleton::BodyPart::*;
                        let pivot = match j.part() {
                            LegLeft => Some(rest(KinectJoint::HipLeft)),
                            LegRight => Some(rest(KinectJoint::HipRight)),
                            ArmLeft => Some(rest(KinectJoint::ShoulderLeft)),
                            ArmRight => Some(rest(KinectJoint::ShoulderRight)),
                            _ => None,
                        };
                        let swung = pivot.map_or(rest(j), |pv| {
                            pv + DQuat::from_rotation_x(side * 0.4 * ph.sin()) * (rest(j) - pv)
                        });
                        let bounce = DVec3::new(0.0, 0.02 * (2.0 * ph).cos(), 0.0);
                        Joint::tracked(swung + bounce + DVec3::X * speed * t)
                    })
                    .collect();
                ((t * 1e6).round() as i64, joints)
            })
            .collect();
        Clip::single_body(sk, rate, 1, "synthetic", frames)
    }

    #[test]
    fn finds_the_stride_not_the_step() {
        for (period, rate) in [(1.1, 30.0), (0.8, 30.0), (1.37, 60.0), (2.0, 25.0)] {
            let clip = synthetic(period, 5.0 * period, rate, 0.0);
            let p = find_period(&clip).unwrap();
            assert!(
                (p.seconds - period).abs() < 0.02 * period,
                "{period} s at {rate} Hz: found {p:?}"
            );
            assert!(p.score > 0.95, "{p:?}");
            assert!((p.cycles - 5.0).abs() < 0.3, "{p:?}");
        }
    }

    #[test]
    fn walking_forward_does_not_change_the_period() {
        let clip = synthetic(1.2, 6.0, 30.0, 1.3);
        let p = find_period(&clip).unwrap();
        assert!((p.seconds - 1.2).abs() < 0.03, "{p:?}");
    }

    #[test]
    fn fewer_than_two_cycles_or_noise_has_no_clear_period() {
        let clip = synthetic(3.0, 4.0, 30.0, 0.0);
        let e = find_period(&clip).unwrap_err();
        assert!(e.is_not_periodic(), "{e}");
        // Deterministic pseudo-random motion: nothing repeats.
        let mut clip = synthetic(1.0, 6.0, 30.0, 0.0);
        let mut seed = 12345u64;
        for f in &mut clip.frames {
            for j in &mut f.bodies[0].joints {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let r = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                if j.position.y > 0.9 {
                    j.position.z = r * 0.4;
                }
            }
        }
        let e = find_period(&clip).unwrap_err();
        assert!(e.is_not_periodic(), "{e}");
    }

    #[test]
    fn bad_clips_are_errors() {
        let mut clip = synthetic(1.0, 4.0, 30.0, 0.0);
        clip.frames[10].bodies[0].joints[5].position.y = f64::NAN;
        let e = find_period(&clip).unwrap_err();
        assert!(e.to_string().contains("frame 10"), "{e}");
        assert!(e.to_string().contains("ElbowLeft"), "{e}");

        let mut clip = synthetic(1.0, 4.0, 30.0, 0.0);
        clip.frames.truncate(1);
        assert!(matches!(
            find_period(&clip),
            Err(PeriodError::Tracks(TrackError::TooShort { frames: 1, .. }))
        ));
        let mut short = synthetic(1.0, 4.0, 30.0, 0.0);
        short.frames.truncate(12);
        let e = find_period(&short).unwrap_err();
        assert!(matches!(e, PeriodError::TooShort { frames: 12, .. }), "{e}");
        clip.frames.clear();
        assert!(matches!(
            find_period(&clip),
            Err(PeriodError::NoBody { .. })
        ));

        let clip = synthetic(1.0, 4.0, 30.0, 0.0);
        let still = Clip {
            frames: vec![clip.frames[0].clone(); 120]
                .into_iter()
                .enumerate()
                .map(|(i, mut f)| {
                    f.time_us = i as i64 * 33_333;
                    f
                })
                .collect(),
            ..clip
        };
        assert!(matches!(
            find_period(&still),
            Err(PeriodError::Still { .. })
        ));
    }

    #[test]
    fn dropped_frames_are_interpolated_over() {
        let mut clip = synthetic(1.0, 5.0, 30.0, 0.0);
        let mut i = 0;
        clip.frames.retain(|_| {
            i += 1;
            i % 7 != 0
        });
        let p = find_period(&clip).unwrap();
        assert!((p.seconds - 1.0).abs() < 0.02, "{p:?}");
    }

    #[test]
    fn durations_parse_with_units() {
        assert_eq!("30s".parse(), Ok(ClipLength::Seconds(30.0)));
        assert_eq!("2m".parse(), Ok(ClipLength::Seconds(120.0)));
        assert_eq!("1.5min".parse(), Ok(ClipLength::Seconds(90.0)));
        assert_eq!("250ms".parse(), Ok(ClipLength::Seconds(0.25)));
        assert_eq!("900f".parse(), Ok(ClipLength::Frames(900)));
        for bad in ["", "30", "s", "-3s", "0f", "1.5f", "nans", "infs", "3x"] {
            assert!(bad.parse::<ClipLength>().is_err(), "{bad}");
        }
        assert_eq!(ClipLength::Seconds(30.0).frames(30.0), 900);
        assert_eq!(ClipLength::Frames(7).frames(30.0), 7);
    }

    #[test]
    fn extend_loops_to_the_length_without_jumps_and_keeps_walking() {
        let clip = synthetic(1.1, 4.0, 30.0, 1.2);
        let out = extend(&clip, ClipLength::Seconds(20.0), &ExtendOptions::default()).unwrap();
        assert_eq!(out.clip.frames.len(), 600);
        let max_step = |c: &Clip| -> f64 {
            c.frames
                .windows(2)
                .flat_map(|w| {
                    w[0].bodies[0]
                        .joints
                        .iter()
                        .zip(&w[1].bodies[0].joints)
                        .map(|(a, b)| a.position.distance(b.position))
                        .collect::<Vec<_>>()
                })
                .fold(0.0, f64::max)
        };
        assert!(
            max_step(&out.clip) <= max_step(&clip) * 1.02,
            "{} vs {}",
            max_step(&out.clip),
            max_step(&clip)
        );
        // Keeps walking at the input's speed along +X.
        let pelvis = |c: &Clip, i: usize| c.frames[i].bodies[0].joints[0].position;
        let travelled = pelvis(&out.clip, 599).x - pelvis(&out.clip, 0).x;
        assert!(
            (travelled / (599.0 / 30.0) - 1.2).abs() < 0.05,
            "{travelled}"
        );
        // Bone lengths equal the input's.
        let sk = Arc::clone(&clip.skeleton);
        let first = &clip.frames[0].bodies[0].joints;
        for f in &out.clip.frames {
            for (p, c) in sk.bones() {
                let a = &f.bodies[0].joints;
                let l = a[p].position.distance(a[c].position);
                let l0 = first[p].position.distance(first[c].position);
                assert!((l - l0).abs() < 1e-9 * l0.max(1e-3), "{l} vs {l0}");
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]

        #[test]
        fn any_text_parses_or_is_an_error(text in ".{0,12}") {
            if let Ok(length) = text.parse::<ClipLength>() {
                proptest::prop_assert!(length.frames(30.0) >= 1);
            }
        }

        #[test]
        fn frames_and_seconds_round_trip(n in 1usize..1_000_000, ms in 1u32..100_000_000) {
            proptest::prop_assert_eq!(format!("{n}f").parse(), Ok(ClipLength::Frames(n)));
            let seconds = f64::from(ms) / 1000.0;
            match format!("{seconds}s").parse() {
                Ok(ClipLength::Seconds(x)) => proptest::prop_assert!((x - seconds).abs() < 1e-9),
                other => proptest::prop_assert!(false, "{other:?}"),
            }
        }

        #[test]
        fn finds_any_stride_with_three_or_more_cycles(
            period in 0.5f64..2.0,
            cycles in 3.0f64..6.0,
            rate in proptest::sample::select(vec![25.0, 30.0, 60.0]),
        ) {
            let clip = synthetic(period, cycles * period, rate, 0.0);
            let p = find_period(&clip).unwrap();
            proptest::prop_assert!((p.seconds - period).abs() < 0.02 * period, "{:?}", p);
        }
    }
}
