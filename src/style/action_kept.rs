//! Does a style keep the performer's action? (DESIGN.md: "A style changes how an action is
//! done, never which action".)
//!
//! Per arm that moves in the input, the wrist's height above its own shoulder (world Y,
//! metres) in the output is compared with the input's over the same instants: the Pearson
//! correlation `r` of the two series, and the 95th percentile of the distance between the
//! output's wrist and the input's, each relative to its own shoulder (metres: where the
//! arm is, whatever the trunk does). An arm is *broken* when `r <`
//! [`MIN_CORRELATION`] or the p95 distance is over [`MAX_P95_M`]: the style put the arm
//! somewhere the performer's is not (raised while the performer's hangs, folded while it
//! waves). A style may make a wave sharper, higher or slacker, within those bounds.
//!
//! An arm *moves* when its input wrist height varies by at least [`MOVING_SD_M`] (standard
//! deviation): an arm that hangs still gives a correlation of noise.

use crate::skeleton::{Body, Clip, KinectJoint, Skeleton, TrackingState};
use crate::style::analysis::features::moving_joint;
use glam::DVec3;
use serde::Serialize;

/// The least wrist-height correlation of a kept arm.
pub const MIN_CORRELATION: f64 = 0.9;
/// The most the wrist may be from the input's, 95th percentile, metres.
pub const MAX_P95_M: f64 = 0.3;
/// The least standard deviation of the input's wrist height (above the shoulder) of an arm
/// that moves, metres.
pub const MOVING_SD_M: f64 = 0.03;

/// Left or right.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Left,
    Right,
}

impl Side {
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// The check of one arm of one body.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmCheck {
    pub body_id: u32,
    pub side: Side,
    /// Instants compared.
    pub samples: usize,
    /// Standard deviation of the input's wrist height above the shoulder, metres.
    pub input_sd_m: f64,
    /// Whether the arm moves (`input_sd_m ≥ MOVING_SD_M`); only moving arms are judged.
    pub moving: bool,
    /// Correlation of the output's wrist height with the input's.
    pub correlation: f64,
    /// 95th percentile of the wrist's distance from the input's, each relative to its
    /// shoulder, metres.
    pub p95_m: f64,
}

impl ArmCheck {
    /// A moving arm whose wrist left the input's path.
    pub fn broken(&self) -> bool {
        self.moving && !(self.correlation >= MIN_CORRELATION && self.p95_m <= MAX_P95_M)
    }
}

/// Why two clips cannot be compared.
#[derive(Debug, thiserror::Error)]
pub enum ActionKeptError {
    #[error(
        "{input} and {output}: skeletons differ ({found} joints in the output, {expected} expected): compare a clip with its own stylized output"
    )]
    Skeleton {
        input: String,
        output: String,
        found: usize,
        expected: usize,
    },
    #[error("{0}: the skeleton has no shoulder and wrist (or hand) joints to check")]
    NoArms(String),
}

/// The joints of one arm.
#[derive(Clone, Copy)]
struct ArmJoints {
    side: Side,
    shoulder: usize,
    wrist: usize,
}

fn arm_joints(sk: &Skeleton) -> Vec<ArmJoints> {
    use KinectJoint::*;
    let mut arms = Vec::new();
    for (side, shoulder, wrist, hand) in [
        (Side::Left, ShoulderLeft, WristLeft, HandLeft),
        (Side::Right, ShoulderRight, WristRight, HandRight),
    ] {
        let shoulder = moving_joint(sk, shoulder);
        let wrist = moving_joint(sk, wrist).or_else(|| moving_joint(sk, hand));
        if let (Some(shoulder), Some(wrist)) = (shoulder, wrist) {
            arms.push(ArmJoints {
                side,
                shoulder,
                wrist,
            });
        }
    }
    arms
}

/// The shoulder and wrist of `arm` in `body`, world metres, when both are tracked or
/// inferred and finite.
fn arm_points(body: &Body, arm: ArmJoints) -> Option<(DVec3, DVec3)> {
    let get = |j: usize| {
        let jt = body.joints.get(j)?;
        (jt.state != TrackingState::NotTracked && jt.position.is_finite()).then_some(jt.position)
    };
    Some((get(arm.shoulder)?, get(arm.wrist)?))
}

/// Pearson correlation of two equally long series; 1 when both are constant and equal, 0
/// when only one is constant.
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    if n < 2 {
        return 1.0;
    }
    let mean = |x: &[f64]| x[..n].iter().sum::<f64>() / n as f64;
    let (ma, mb) = (mean(a), mean(b));
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (da, db) = (a[i] - ma, b[i] - mb);
        sab += da * db;
        saa += da * da;
        sbb += db * db;
    }
    if saa <= 1e-18 || sbb <= 1e-18 {
        return if saa <= 1e-18 && sbb <= 1e-18 {
            1.0
        } else {
            0.0
        };
    }
    sab / (saa * sbb).sqrt()
}

/// The `q` quantile (0..=1) of `values` (sorted in place), nearest rank; 0 when empty.
fn quantile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    let i = ((q * values.len() as f64).ceil() as usize).clamp(1, values.len()) - 1;
    values[i]
}

fn sd(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let m = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
}

/// The output frame shown at input frame time `t_us`: the output's timeline is mapped onto
/// the input's by their spans (the identity when the timing is kept; a tempo change
/// stretches it), shifted by `delay_us` (a stream's output of an instant leaves `d` frames
/// later), nearest frame.
struct Timeline {
    in_start: f64,
    out_start: f64,
    scale: f64,
    delay_us: f64,
}

impl Timeline {
    fn new(input: &Clip, output: &Clip, delay_us: f64) -> Option<Timeline> {
        let (a0, a1) = (input.frames.first()?.time_us, input.frames.last()?.time_us);
        let (b0, b1) = (
            output.frames.first()?.time_us,
            output.frames.last()?.time_us,
        );
        let span_in = (a1 - a0) as f64;
        let span_out = (b1 - b0) as f64 - delay_us;
        let scale = if span_in > 0.0 && span_out > 0.0 {
            span_out / span_in
        } else {
            1.0
        };
        Some(Timeline {
            in_start: a0 as f64,
            out_start: b0 as f64,
            scale,
            delay_us,
        })
    }

    fn out_time(&self, t_us: i64) -> f64 {
        self.out_start + (t_us as f64 - self.in_start) * self.scale + self.delay_us
    }
}

/// Checks every arm of every body of `input` against `output` (the same skeleton and
/// bodies, stylized: offline with or without a tempo change, or streamed with a delay of
/// `delay_us` microseconds).
pub fn check_clip(
    input: &Clip,
    output: &Clip,
    delay_us: f64,
) -> Result<Vec<ArmCheck>, ActionKeptError> {
    if input.skeleton.len() != output.skeleton.len() {
        return Err(ActionKeptError::Skeleton {
            input: input.source.clone(),
            output: output.source.clone(),
            found: output.skeleton.len(),
            expected: input.skeleton.len(),
        });
    }
    let arms = arm_joints(&input.skeleton);
    if arms.is_empty() {
        return Err(ActionKeptError::NoArms(input.source.clone()));
    }
    let Some(timeline) = Timeline::new(input, output, delay_us) else {
        return Ok(Vec::new());
    };
    let mut checks = Vec::new();
    for id in input.body_ids() {
        for &arm in &arms {
            checks.push(check_arm(input, output, &timeline, id, arm));
        }
    }
    Ok(checks)
}

fn check_arm(
    input: &Clip,
    output: &Clip,
    timeline: &Timeline,
    id: u32,
    arm: ArmJoints,
) -> ArmCheck {
    let mut h_in = Vec::new();
    let mut h_out = Vec::new();
    let mut dist = Vec::new();
    let mut cursor = 0usize;
    for frame in &input.frames {
        let Some((s_in, w_in)) = frame.body(id).and_then(|b| arm_points(b, arm)) else {
            continue;
        };
        let want = timeline.out_time(frame.time_us);
        while cursor + 1 < output.frames.len()
            && ((output.frames[cursor + 1].time_us as f64) - want).abs()
                <= ((output.frames[cursor].time_us as f64) - want).abs()
        {
            cursor += 1;
        }
        let Some(out_frame) = output.frames.get(cursor) else {
            break;
        };
        let Some((s_out, w_out)) = out_frame.body(id).and_then(|b| arm_points(b, arm)) else {
            continue;
        };
        h_in.push(w_in.y - s_in.y);
        h_out.push(w_out.y - s_out.y);
        dist.push((w_in - s_in).distance(w_out - s_out));
    }
    let input_sd_m = sd(&h_in);
    ArmCheck {
        body_id: id,
        side: arm.side,
        samples: h_in.len(),
        input_sd_m,
        moving: input_sd_m >= MOVING_SD_M && h_in.len() >= 2,
        correlation: correlation(&h_in, &h_out),
        p95_m: quantile(&mut dist, 0.95),
    }
}

/// A summary over many checks: moving arms, broken ones, the worst and median correlation
/// and the median and largest p95 distance (metres), over the moving arms.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActionKeptSummary {
    pub moving: usize,
    pub broken: usize,
    pub worst_correlation: f64,
    pub median_correlation: f64,
    pub median_p95_m: f64,
    pub max_p95_m: f64,
}

impl ActionKeptSummary {
    pub fn of<'a>(checks: impl IntoIterator<Item = &'a ArmCheck>) -> ActionKeptSummary {
        let moving: Vec<&ArmCheck> = checks.into_iter().filter(|c| c.moving).collect();
        let mut r: Vec<f64> = moving.iter().map(|c| c.correlation).collect();
        let mut p: Vec<f64> = moving.iter().map(|c| c.p95_m).collect();
        ActionKeptSummary {
            moving: moving.len(),
            broken: moving.iter().filter(|c| c.broken()).count(),
            worst_correlation: r.iter().copied().fold(f64::INFINITY, f64::min).min(1.0),
            median_correlation: quantile(&mut r, 0.5),
            median_p95_m: quantile(&mut p, 0.5),
            max_p95_m: p.iter().copied().fold(0.0, f64::max),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Frame, Joint, KINECT_JOINT_COUNT};
    use std::sync::Arc;

    /// A Kinect body whose right wrist goes up and down (a wave), the left one still.
    fn waving(frames: usize, lift: impl Fn(f64) -> f64) -> Clip {
        let sk = Arc::new(Skeleton::kinect_v2());
        let shoulder_r = sk.kinect_index(KinectJoint::ShoulderRight).unwrap();
        let wrist_r = sk.kinect_index(KinectJoint::WristRight).unwrap();
        let shoulder_l = sk.kinect_index(KinectJoint::ShoulderLeft).unwrap();
        let wrist_l = sk.kinect_index(KinectJoint::WristLeft).unwrap();
        let frames = (0..frames)
            .map(|f| {
                let t = f as f64 / 30.0;
                let mut joints =
                    vec![Joint::tracked(DVec3::new(0.0, 1.0, 2.0)); KINECT_JOINT_COUNT];
                joints[shoulder_r].position = DVec3::new(-0.2, 1.4, 2.0);
                joints[wrist_r].position = DVec3::new(-0.3, 1.4 + lift(t), 2.0);
                joints[shoulder_l].position = DVec3::new(0.2, 1.4, 2.0);
                joints[wrist_l].position = DVec3::new(0.25, 0.9, 2.0);
                Frame {
                    time_us: (t * 1e6) as i64,
                    seq: f as u64,
                    bodies: vec![Body { id: 1, joints }],
                    captured: None,
                    style: Default::default(),
                }
            })
            .collect();
        Clip {
            skeleton: sk,
            frames,
            rate_hz: 30.0,
            source: "wave".into(),
        }
    }

    #[test]
    fn a_clip_keeps_its_own_action_and_a_raised_arm_breaks_it() {
        let input = waving(90, |t| -0.5 + 0.3 * (t * 6.0).sin());
        let same = check_clip(&input, &input, 0.0).unwrap();
        let right = same.iter().find(|c| c.side == Side::Right).unwrap();
        let left = same.iter().find(|c| c.side == Side::Left).unwrap();
        assert!(right.moving && !left.moving, "{same:?}");
        assert!((right.correlation - 1.0).abs() < 1e-12 && right.p95_m < 1e-12);
        assert!(!right.broken() && !left.broken());
        // Sharper and higher, on the same path: kept.
        let sharper = waving(90, |t| -0.45 + 0.4 * (t * 6.0).sin());
        let c = check_clip(&input, &sharper, 0.0).unwrap();
        assert!(c.iter().all(|c| !c.broken()), "{c:?}");
        // The arm held up by the head while the performer's waves low: broken.
        let raised = waving(90, |t| 0.3 + 0.02 * (t * 6.0).sin());
        let c = check_clip(&input, &raised, 0.0).unwrap();
        assert!(c.iter().any(|c| c.broken()), "{c:?}");
        // Upside down (r = -1): broken.
        let flipped = waving(90, |t| -0.5 - 0.3 * (t * 6.0).sin());
        let c = check_clip(&input, &flipped, 0.0).unwrap();
        let r = c.iter().find(|c| c.side == Side::Right).unwrap();
        assert!(r.broken() && r.correlation < -0.99, "{r:?}");
        let s = ActionKeptSummary::of(&c);
        assert_eq!((s.moving, s.broken), (1, 1));
    }

    #[test]
    fn a_retimed_output_is_compared_at_the_same_point_of_the_action() {
        let input = waving(91, |t| -0.5 + 0.3 * (t * 2.0).sin());
        // The same motion at 1.25x the speed: 73 frames over the same path.
        let faster = waving(73, |t| -0.5 + 0.3 * (t * 2.5).sin());
        let c = check_clip(&input, &faster, 0.0).unwrap();
        let r = c.iter().find(|c| c.side == Side::Right).unwrap();
        assert!(r.correlation > 0.99 && r.p95_m < 0.03, "{r:?}");
    }

    #[test]
    fn correlation_of_constant_series() {
        assert_eq!(correlation(&[1.0, 1.0], &[1.0, 1.0]), 1.0);
        assert_eq!(correlation(&[1.0, 2.0], &[1.0, 1.0]), 0.0);
        assert!((correlation(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]) - 1.0).abs() < 1e-12);
    }
}
