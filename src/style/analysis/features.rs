//! Kinematic emotion cues of a clip, after the thesis' Table 4.2 and the gait literature
//! (Roether et al. 2009; Gross, Crane & Fredrickson 2012; Montepare et al. 1987): sad
//! walkers are slow, with a lowered head, little arm swing and a flexed trunk; angry and
//! happy ones are fast, with large, quick elbow motion and a strong bounce.
//!
//! Every cue is measured on one body (the clip's first, or one chosen by id) and found
//! through [`Skeleton::kinect_index`], so Kinect v2, NiTE2 and BVH clips (with a joint
//! map) are measured the same way. A cue whose joints the skeleton lacks is `None`, not
//! an error. Joints a tracker reports as not tracked are left out of that frame.
//!
//! Conventions: *world* is the clip's world space (metres, Y up). *Body-local* is the
//! [`BodyFrame`] of each frame (origin on the floor below the pelvis, X along the hip line
//! to the right hip, Y up, so the body faces local −Z). The *pelvis* is SpineBase, or
//! the midpoint of the hips when there is none ([`BodyFrame::pelvis`]). The *wrist* is
//! WristLeft/WristRight, or HandLeft/HandRight when the skeleton has no wrist (NiTE2);
//! the hand cues (spread, reach, height) are measured at the wrist too, because every
//! tracker has it and a BVH hand is often only an End Site ([`moving_joint`]). Per-arm
//! values are averaged over the arms the skeleton has. Speeds use the real time between consecutive frames
//! (gaps over 0.25 s, where the body was lost, are not differenced).

use crate::skeleton::{Body, BodyFrame, Clip, KinectJoint, Skeleton, SkeletonKind, TrackingState};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The cues of one clip. Each is `None` when the skeleton lacks its joints (or no frame
/// had them tracked).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Features {
    /// Where the clip came from.
    pub source: String,
    /// Frames in which the measured body appears.
    pub frames: usize,
    /// From the first to the last of those frames, seconds.
    pub duration_s: f64,
    /// Walking speed, m/s: mean horizontal (X–Z) speed of the pelvis in world space.
    pub walking_speed_m_s: Option<f64>,
    /// Elbow angle, degrees: the mean over frames of the angle at the elbow between the
    /// upper arm (elbow→shoulder) and the forearm (elbow→wrist); 180 = straight arm.
    pub elbow_angle_mean_deg: Option<f64>,
    /// Elbow angle range, degrees: max − min of that angle over the clip, per arm.
    pub elbow_angle_range_deg: Option<f64>,
    /// Elbow extension velocity, deg/s: mean rate of increase of the elbow angle over
    /// the frame intervals in which it increases (the arm straightening).
    pub elbow_extension_velocity_deg_s: Option<f64>,
    /// Wrist speed, m/s: mean speed of the wrist in the body-local frame (arm motion
    /// relative to the body, not the walk).
    pub wrist_speed_m_s: Option<f64>,
    /// Head inclination, degrees: mean forward tilt from vertical of the head segment in
    /// the body-local sagittal (Y–Z) plane; positive = head bowed forward, negative =
    /// tilted back. The segment is the first of Neck→Head, SpineShoulder→Head,
    /// SpineShoulder→Neck whose joints exist (BVH End Sites do not count, see
    /// [`moving_joint`]) and are at least 1 cm apart. For the Bandai skeleton this is its
    /// Neck→Head bone (Kinect SpineShoulder→Neck).
    pub head_inclination_deg: Option<f64>,
    /// Trunk inclination, degrees: mean forward tilt from vertical of pelvis→SpineShoulder
    /// (pelvis→Neck without a SpineShoulder) in the body-local sagittal plane; positive =
    /// leaning forward.
    pub trunk_inclination_deg: Option<f64>,
    /// Hand spread sideways, m: mean over frames of the wrist's distance from the body's
    /// midline along the body-local hip line (|local X|).
    pub hand_spread_m: Option<f64>,
    /// Forward reach, m: mean over frames of how far the wrist is in front of the pelvis
    /// (body-local −Z); negative = behind.
    pub hand_reach_m: Option<f64>,
    /// Hand height, m: mean over frames of the wrist's height above the pelvis.
    pub hand_height_m: Option<f64>,
    /// Pelvis bounce, m: RMS of the pelvis height (world Y) about its centred 1 s moving
    /// mean, so posture changes slower than a second do not count (a sinusoidal bounce of
    /// amplitude A gives A/√2).
    pub pelvis_bounce_m: Option<f64>,
}

/// One cue of [`Features`], for tables, comparisons and plots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cue {
    WalkingSpeed,
    ElbowAngleMean,
    ElbowAngleRange,
    ElbowExtensionVelocity,
    WristSpeed,
    HeadInclination,
    TrunkInclination,
    HandSpread,
    HandReach,
    HandHeight,
    PelvisBounce,
}

impl Cue {
    /// Every cue, in table order.
    pub const ALL: [Cue; 11] = [
        Cue::WalkingSpeed,
        Cue::ElbowAngleMean,
        Cue::ElbowAngleRange,
        Cue::ElbowExtensionVelocity,
        Cue::WristSpeed,
        Cue::HeadInclination,
        Cue::TrunkInclination,
        Cue::HandSpread,
        Cue::HandReach,
        Cue::HandHeight,
        Cue::PelvisBounce,
    ];

    /// A short human-readable name.
    pub fn name(self) -> &'static str {
        match self {
            Cue::WalkingSpeed => "walking speed",
            Cue::ElbowAngleMean => "elbow angle mean",
            Cue::ElbowAngleRange => "elbow angle range",
            Cue::ElbowExtensionVelocity => "elbow extension velocity",
            Cue::WristSpeed => "wrist speed",
            Cue::HeadInclination => "head inclination",
            Cue::TrunkInclination => "trunk inclination",
            Cue::HandSpread => "hand spread sideways",
            Cue::HandReach => "hand forward reach",
            Cue::HandHeight => "hand height above pelvis",
            Cue::PelvisBounce => "pelvis bounce",
        }
    }

    /// The unit of the value.
    pub fn unit(self) -> &'static str {
        match self {
            Cue::WalkingSpeed | Cue::WristSpeed => "m/s",
            Cue::ElbowAngleMean | Cue::ElbowAngleRange => "deg",
            Cue::HeadInclination | Cue::TrunkInclination => "deg",
            Cue::ElbowExtensionVelocity => "deg/s",
            Cue::HandSpread | Cue::HandReach | Cue::HandHeight | Cue::PelvisBounce => "m",
        }
    }
}

impl Features {
    /// The value of `cue`.
    pub fn get(&self, cue: Cue) -> Option<f64> {
        match cue {
            Cue::WalkingSpeed => self.walking_speed_m_s,
            Cue::ElbowAngleMean => self.elbow_angle_mean_deg,
            Cue::ElbowAngleRange => self.elbow_angle_range_deg,
            Cue::ElbowExtensionVelocity => self.elbow_extension_velocity_deg_s,
            Cue::WristSpeed => self.wrist_speed_m_s,
            Cue::HeadInclination => self.head_inclination_deg,
            Cue::TrunkInclination => self.trunk_inclination_deg,
            Cue::HandSpread => self.hand_spread_m,
            Cue::HandReach => self.hand_reach_m,
            Cue::HandHeight => self.hand_height_m,
            Cue::PelvisBounce => self.pelvis_bounce_m,
        }
    }

    /// A plain-text table: one line per cue with its value and unit (`-` when absent).
    pub fn table(&self) -> String {
        let mut s = format!(
            "{}: {} frames, {:.2} s\n",
            self.source, self.frames, self.duration_s
        );
        for cue in Cue::ALL {
            s.push_str(&format!(
                "  {:<26} {:>10} {}\n",
                cue.name(),
                fmt_value(self.get(cue)),
                cue.unit()
            ));
        }
        s
    }
}

/// How one cue differs between two clips.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CueChange {
    pub cue: Cue,
    pub unit: String,
    /// The first clip's value.
    pub a: Option<f64>,
    /// The second clip's value.
    pub b: Option<f64>,
    /// b − a, in the cue's unit.
    pub change: Option<f64>,
    /// 100·(b − a)/|a|; `None` when a is 0 or either is absent.
    pub change_percent: Option<f64>,
}

/// Cue by cue, how `b` differs from `a`.
pub fn compare(a: &Features, b: &Features) -> Vec<CueChange> {
    Cue::ALL
        .iter()
        .map(|&cue| {
            let (x, y) = (a.get(cue), b.get(cue));
            let change = x.zip(y).map(|(x, y)| y - x);
            let change_percent = x
                .zip(change)
                .filter(|(x, _)| x.abs() > 1e-12)
                .map(|(x, d)| 100.0 * d / x.abs());
            CueChange {
                cue,
                unit: cue.unit().to_string(),
                a: x,
                b: y,
                change,
                change_percent,
            }
        })
        .collect()
}

/// A plain-text table of [`compare`]: both values, the change and the change in percent.
pub fn comparison_table(a: &Features, b: &Features) -> String {
    let mut s = format!(
        "A: {} ({} frames, {:.2} s)\nB: {} ({} frames, {:.2} s)\n",
        a.source, a.frames, a.duration_s, b.source, b.frames, b.duration_s
    );
    s.push_str(&format!(
        "  {:<26} {:>10} {:>10} {:>10} {:>8}  unit\n",
        "cue", "A", "B", "B-A", "%"
    ));
    for c in compare(a, b) {
        let pct = c
            .change_percent
            .map(|p| format!("{p:+.1}%"))
            .unwrap_or_else(|| "-".into());
        s.push_str(&format!(
            "  {:<26} {:>10} {:>10} {:>10} {:>8}  {}\n",
            c.cue.name(),
            fmt_value(c.a),
            fmt_value(c.b),
            c.change
                .map(|d| format!("{d:+.3}"))
                .unwrap_or_else(|| "-".into()),
            pct,
            c.unit
        ));
    }
    s
}

fn fmt_value(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into())
}

/// Why a clip's cues could not be measured.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    /// Fewer than two frames with the body.
    #[error("{clip}: {frames} frame(s) with body {body}; measuring motion needs at least 2")]
    TooShort {
        clip: String,
        body: u32,
        frames: usize,
    },
    /// No frame has any body.
    #[error("{clip}: no frame has a body")]
    NoBody { clip: String },
    /// A body does not have one joint per skeleton joint.
    #[error("{clip}: frame {frame}: body has {found} joints, the skeleton has {expected}")]
    BadBody {
        clip: String,
        frame: usize,
        found: usize,
        expected: usize,
    },
    /// A joint position is NaN or infinite.
    #[error(
        "{clip}: frame {frame}: joint '{joint}' has a non-finite position ({value}); expected metres"
    )]
    NonFinite {
        clip: String,
        frame: usize,
        joint: String,
        value: String,
    },
}

/// The cues of the clip's first body.
pub fn compute(clip: &Clip) -> Result<Features, FeatureError> {
    let id = clip
        .frames
        .iter()
        .find_map(|f| f.bodies.first().map(|b| b.id))
        .ok_or(FeatureError::NoBody {
            clip: clip.source.clone(),
        })?;
    compute_body(clip, id)
}

/// Shortest head or trunk segment that has a direction, metres (shorter: coincident
/// joints, such as a BVH End Site with a zero offset).
const MIN_SEGMENT_M: f64 = 0.01;

/// Longest frame interval that is differenced for speeds, seconds.
const MAX_GAP_S: f64 = 0.25;

/// The joints of one arm.
struct Arm {
    shoulder: Option<usize>,
    elbow: Option<usize>,
    /// The wrist, or the hand when the skeleton has no wrist.
    wrist: Option<usize>,
}

impl Arm {
    fn of(sk: &Skeleton, left: bool) -> Arm {
        use KinectJoint::*;
        let k = |l, r| moving_joint(sk, if left { l } else { r });
        Arm {
            shoulder: k(ShoulderLeft, ShoulderRight),
            elbow: k(ElbowLeft, ElbowRight),
            wrist: k(WristLeft, WristRight).or_else(|| k(HandLeft, HandRight)),
        }
    }
}

/// The joint that stands for Kinect joint `k`, unless it is a BVH End Site (named
/// `<parent>_End...` by the reader, a leaf). An End Site has no motion of its own, only
/// a fixed offset from its parent, and in the Bandai data that offset is 10 cm (head) or
/// 5 cm (hands) in most neutral clips and 0 in the styled ones, so a cue measured on it
/// would compare file layouts rather than motion.
pub fn moving_joint(sk: &Skeleton, k: KinectJoint) -> Option<usize> {
    let j = sk.kinect_index(k)?;
    if sk.kind() != SkeletonKind::Bvh {
        return Some(j);
    }
    let info = &sk.joints()[j];
    let has_children = sk.joints().iter().any(|c| c.parent == Some(j));
    let end_site = !has_children
        && info.parent.is_some_and(|p| {
            info.name
                .strip_prefix(sk.joints()[p].name.as_str())
                .is_some_and(|rest| rest.starts_with("_End"))
        });
    (!end_site).then_some(j)
}

/// Running mean of optional samples.
#[derive(Default, Clone, Copy)]
struct Mean {
    sum: f64,
    n: usize,
}

impl Mean {
    fn add(&mut self, v: f64) {
        self.sum += v;
        self.n += 1;
    }
    fn get(self) -> Option<f64> {
        (self.n > 0).then(|| self.sum / self.n as f64)
    }
}

/// Mean of the per-arm values that exist.
fn mean_of(values: &[Option<f64>]) -> Option<f64> {
    let present: Vec<f64> = values.iter().flatten().copied().collect();
    (!present.is_empty()).then(|| present.iter().sum::<f64>() / present.len() as f64)
}

/// The usable frames of one body of a clip, with what every cue reads of them.
struct Track<'a> {
    sk: &'a Skeleton,
    /// (time s, body) of each usable frame, in clip order.
    samples: Vec<(f64, &'a Body)>,
    /// The body-local frame of each sample (`None` when it cannot be built).
    frames: Vec<Option<BodyFrame>>,
    /// The pelvis of each sample, world metres.
    pelvis: Vec<Option<DVec3>>,
}

impl<'a> Track<'a> {
    /// The frames of `clip` that hold body `body_id`; an error for a body of the wrong
    /// joint count or with a non-finite position, or with fewer than 2 such frames.
    fn new(clip: &'a Clip, body_id: u32) -> Result<Track<'a>, FeatureError> {
        let sk = &clip.skeleton;
        let name = || clip.source.clone();
        let mut samples: Vec<(f64, &Body)> = Vec::new();
        for (fi, frame) in clip.frames.iter().enumerate() {
            let Some(body) = frame.body(body_id) else {
                continue;
            };
            if body.joints.len() != sk.len() {
                return Err(FeatureError::BadBody {
                    clip: name(),
                    frame: fi,
                    found: body.joints.len(),
                    expected: sk.len(),
                });
            }
            if let Some((j, jt)) = body
                .joints
                .iter()
                .enumerate()
                .find(|(_, jt)| !jt.position.is_finite())
            {
                return Err(FeatureError::NonFinite {
                    clip: name(),
                    frame: fi,
                    joint: sk.joints()[j].name.clone(),
                    value: format!("{}", jt.position),
                });
            }
            samples.push((frame.time_s(), body));
        }
        if samples.len() < 2 {
            return Err(FeatureError::TooShort {
                clip: name(),
                body: body_id,
                frames: samples.len(),
            });
        }
        let frames = samples
            .iter()
            .map(|(_, b)| BodyFrame::from_body(sk, b))
            .collect();
        let pelvis = samples
            .iter()
            .map(|(_, b)| BodyFrame::pelvis(sk, b))
            .collect();
        Ok(Track {
            sk,
            samples,
            frames,
            pelvis,
        })
    }

    /// Joint `j` of `body`, world metres, unless absent or not tracked.
    fn tracked(body: &Body, j: Option<usize>) -> Option<DVec3> {
        let jt = body.joints.get(j?)?;
        (jt.state != TrackingState::NotTracked).then_some(jt.position)
    }

    /// Joint `j` of sample `i` in the body-local frame, metres.
    fn local(&self, i: usize, j: Option<usize>) -> Option<DVec3> {
        Some(self.frames[i]?.to_local(Self::tracked(self.samples[i].1, j)?))
    }

    /// Seconds from sample `i` to the next, unless not positive or a gap (> MAX_GAP_S).
    fn dt(&self, i: usize) -> Option<f64> {
        let d = self.samples[i + 1].0 - self.samples[i].0;
        (d > 0.0 && d <= MAX_GAP_S).then_some(d)
    }
}

/// The cues of body `body_id` of `clip`.
pub fn compute_body(clip: &Clip, body_id: u32) -> Result<Features, FeatureError> {
    let track = Track::new(clip, body_id)?;
    let samples = &track.samples;
    let arms = [Arm::of(track.sk, true), Arm::of(track.sk, false)];
    let mut hands = HandMeans::default();
    let [left, right] = arms.map(|arm| arm_cues(&track, &arm, &mut hands));
    let both = |cue: fn(&ArmCues) -> Option<f64>| mean_of(&[cue(&left), cue(&right)]);
    let (head_tilt, trunk_tilt) = head_and_trunk(&track);
    Ok(Features {
        source: clip.source.clone(),
        frames: samples.len(),
        duration_s: samples[samples.len() - 1].0 - samples[0].0,
        walking_speed_m_s: walking_speed(&track),
        elbow_angle_mean_deg: both(|a| a.angle_mean),
        elbow_angle_range_deg: both(|a| a.angle_range),
        elbow_extension_velocity_deg_s: both(|a| a.extension_velocity),
        wrist_speed_m_s: both(|a| a.wrist_speed),
        head_inclination_deg: head_tilt,
        trunk_inclination_deg: trunk_tilt,
        hand_spread_m: hands.spread.get(),
        hand_reach_m: hands.reach.get(),
        hand_height_m: hands.height.get(),
        pelvis_bounce_m: pelvis_bounce(&track),
    })
}

/// Walking speed: the mean horizontal speed of the pelvis, m/s.
fn walking_speed(track: &Track<'_>) -> Option<f64> {
    let pelvis = &track.pelvis;
    let mut speed = Mean::default();
    for i in 0..track.samples.len() - 1 {
        if let (Some(a), Some(b), Some(d)) = (pelvis[i], pelvis[i + 1], track.dt(i)) {
            let v = b - a;
            speed.add((v.x * v.x + v.z * v.z).sqrt() / d);
        }
    }
    speed.get()
}

/// The cues of one arm (each `None` when the arm's joints are missing).
struct ArmCues {
    /// Mean elbow angle, degrees.
    angle_mean: Option<f64>,
    /// Range of the elbow angle, degrees.
    angle_range: Option<f64>,
    /// Mean elbow extension velocity, degrees/s (0 when it only bends).
    extension_velocity: Option<f64>,
    /// Mean wrist speed in the body-local frame, m/s.
    wrist_speed: Option<f64>,
}

/// The hand cues, over both arms' samples: sideways spread, forward reach, height above
/// the pelvis, body-local metres.
#[derive(Default)]
struct HandMeans {
    spread: Mean,
    reach: Mean,
    height: Mean,
}

/// The cues of `arm`; adds its hand's samples to `hands`.
fn arm_cues(track: &Track<'_>, arm: &Arm, hands: &mut HandMeans) -> ArmCues {
    let samples = &track.samples;
    let angles: Vec<Option<f64>> = samples
        .iter()
        .map(|(_, b)| {
            let s = Track::tracked(b, arm.shoulder)?;
            let e = Track::tracked(b, arm.elbow)?;
            let w = Track::tracked(b, arm.wrist)?;
            let (u, f) = (s - e, w - e);
            (u.length() > 1e-9 && f.length() > 1e-9).then(|| u.angle_between(f).to_degrees())
        })
        .collect();
    let mut m = Mean::default();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for a in angles.iter().flatten() {
        m.add(*a);
        lo = lo.min(*a);
        hi = hi.max(*a);
    }
    let mut ext = Mean::default();
    let mut any_rate = false;
    for i in 0..samples.len() - 1 {
        if let (Some(a), Some(b), Some(d)) = (angles[i], angles[i + 1], track.dt(i)) {
            any_rate = true;
            if b > a {
                ext.add((b - a) / d);
            }
        }
    }
    let mut ws = Mean::default();
    for i in 0..samples.len() - 1 {
        if let (Some(a), Some(b), Some(d)) = (
            track.local(i, arm.wrist),
            track.local(i + 1, arm.wrist),
            track.dt(i),
        ) {
            ws.add(a.distance(b) / d);
        }
    }
    for i in 0..samples.len() {
        if let Some(h) = track.local(i, arm.wrist) {
            hands.spread.add(h.x.abs());
            hands.reach.add(-h.z);
            if let (Some(p), Some(bf)) = (track.pelvis[i], track.frames[i]) {
                hands.height.add(h.y - bf.to_local(p).y);
            }
        }
    }
    ArmCues {
        angle_mean: m.get(),
        angle_range: m.get().map(|_| hi - lo),
        extension_velocity: ext.get().or(any_rate.then_some(0.0)),
        wrist_speed: ws.get(),
    }
}

/// Head and trunk inclination, degrees (forward positive): the mean tilt of the head
/// segment and of pelvis to shoulders in the body-local frame.
fn head_and_trunk(track: &Track<'_>) -> (Option<f64>, Option<f64>) {
    use KinectJoint::*;
    // The head segment: the first of these with both joints and a length.
    let k = |j| moving_joint(track.sk, j);
    let head_segments = [
        (k(Neck), k(Head)),
        (k(SpineShoulder), k(Head)),
        (k(SpineShoulder), k(Neck)),
    ];
    let shoulders = k(SpineShoulder).or_else(|| k(Neck));
    let tilt = |v: DVec3| (-v.z).atan2(v.y).to_degrees();
    let (mut head_tilt, mut trunk_tilt) = (Mean::default(), Mean::default());
    for i in 0..track.samples.len() {
        if let Some(v) = head_segments.iter().find_map(|&(from, to)| {
            let v = track.local(i, to)? - track.local(i, from)?;
            (v.length() > MIN_SEGMENT_M).then_some(v)
        }) {
            head_tilt.add(tilt(v));
        }
        if let (Some(p), Some(bf), Some(s)) =
            (track.pelvis[i], track.frames[i], track.local(i, shoulders))
        {
            let v = s - bf.to_local(p);
            if v.length() > MIN_SEGMENT_M {
                trunk_tilt.add(tilt(v));
            }
        }
    }
    (head_tilt.get(), trunk_tilt.get())
}

/// Pelvis bounce: the RMS of the pelvis height about its centred 1 s moving mean, metres.
fn pelvis_bounce(track: &Track<'_>) -> Option<f64> {
    let heights: Vec<(f64, f64)> = track
        .samples
        .iter()
        .zip(&track.pelvis)
        .filter_map(|((t, _), p)| p.map(|p| (*t, p.y)))
        .collect();
    (heights.len() >= 2).then(|| {
        let mut sum_sq = 0.0;
        let (mut lo, mut hi, mut acc) = (0usize, 0usize, 0.0);
        for &(t, y) in &heights {
            while hi < heights.len() && heights[hi].0 <= t + 0.5 {
                acc += heights[hi].1;
                hi += 1;
            }
            while heights[lo].0 < t - 0.5 {
                acc -= heights[lo].1;
                lo += 1;
            }
            let mean = acc / (hi - lo) as f64;
            sum_sq += (y - mean) * (y - mean);
        }
        (sum_sq / heights.len() as f64).sqrt()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Frame, Joint, JointInfo, SkeletonKind, StyleTag};
    use std::f64::consts::{PI, TAU};
    use std::sync::Arc;

    /// A Kinect v2 body facing the sensor (−Z), pelvis at 1 m, arms hanging, moved by `f`
    /// (frame index, time s, joint, rest position) -> position.
    fn clip_of(n: usize, rate: f64, f: impl Fn(usize, f64, KinectJoint, DVec3) -> DVec3) -> Clip {
        use KinectJoint::*;
        let rest = |j: KinectJoint| -> DVec3 {
            match j {
                SpineBase => DVec3::new(0.0, 1.0, 0.0),
                SpineMid => DVec3::new(0.0, 1.25, 0.0),
                SpineShoulder => DVec3::new(0.0, 1.45, 0.0),
                Neck => DVec3::new(0.0, 1.5, 0.0),
                Head => DVec3::new(0.0, 1.65, 0.0),
                ShoulderLeft => DVec3::new(-0.2, 1.45, 0.0),
                ElbowLeft => DVec3::new(-0.2, 1.15, 0.0),
                WristLeft => DVec3::new(-0.2, 0.9, 0.0),
                HandLeft | HandTipLeft | ThumbLeft => DVec3::new(-0.2, 0.85, 0.0),
                ShoulderRight => DVec3::new(0.2, 1.45, 0.0),
                ElbowRight => DVec3::new(0.2, 1.15, 0.0),
                WristRight => DVec3::new(0.2, 0.9, 0.0),
                HandRight | HandTipRight | ThumbRight => DVec3::new(0.2, 0.85, 0.0),
                HipLeft => DVec3::new(-0.1, 0.95, 0.0),
                KneeLeft => DVec3::new(-0.1, 0.5, 0.0),
                AnkleLeft | FootLeft => DVec3::new(-0.1, 0.08, 0.0),
                HipRight => DVec3::new(0.1, 0.95, 0.0),
                KneeRight => DVec3::new(0.1, 0.5, 0.0),
                AnkleRight | FootRight => DVec3::new(0.1, 0.08, 0.0),
            }
        };
        Clip::single_body(
            Skeleton::kinect_v2_arc(),
            rate,
            4,
            "synthetic",
            (0..n).map(|i| {
                let t = i as f64 / rate;
                let joints = KinectJoint::ALL
                    .iter()
                    .map(|&j| Joint::tracked(f(i, t, j, rest(j))))
                    .collect();
                ((t * 1e6).round() as i64, joints)
            }),
        )
    }

    fn close(a: Option<f64>, b: f64, tol: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() <= tol)
    }

    #[test]
    fn standing_still_has_known_posture_cues() {
        let c = clip_of(30, 30.0, |_, _, _, p| p);
        let f = compute(&c).unwrap();
        assert!(close(f.walking_speed_m_s, 0.0, 1e-12), "{f:?}");
        assert!(close(f.elbow_angle_mean_deg, 180.0, 1e-9), "{f:?}");
        assert!(close(f.elbow_angle_range_deg, 0.0, 1e-9));
        assert!(close(f.elbow_extension_velocity_deg_s, 0.0, 1e-12));
        assert!(close(f.wrist_speed_m_s, 0.0, 1e-12));
        assert!(close(f.head_inclination_deg, 0.0, 1e-9));
        assert!(close(f.trunk_inclination_deg, 0.0, 1e-9));
        assert!(close(f.hand_spread_m, 0.2, 1e-9));
        assert!(close(f.hand_reach_m, 0.0, 1e-9));
        assert!(close(f.hand_height_m, -0.1, 1e-9));
        assert!(close(f.pelvis_bounce_m, 0.0, 1e-12));
        assert_eq!(f.frames, 30);
        assert!((f.duration_s - 29.0 / 30.0).abs() < 1e-6);
    }

    #[test]
    fn walking_at_a_known_speed_in_any_direction() {
        // 1.3 m/s along a 30° heading, the body turned to face it; the cues measured in
        // the body-local frame must not change.
        let yaw = PI / 6.0;
        let rot = glam::DQuat::from_rotation_y(yaw);
        let dir = rot * DVec3::NEG_Z;
        let c = clip_of(60, 30.0, |_, t, _, p| rot * p + dir * 1.3 * t);
        let f = compute(&c).unwrap();
        assert!(close(f.walking_speed_m_s, 1.3, 1e-6), "{f:?}");
        assert!(close(f.hand_spread_m, 0.2, 1e-9), "{f:?}");
        assert!(close(f.hand_reach_m, 0.0, 1e-9), "{f:?}");
        assert!(close(f.wrist_speed_m_s, 0.0, 1e-6), "{f:?}");
    }

    #[test]
    fn elbow_bending_at_a_known_rate() {
        // The forearm swings forward about the elbow: interior angle 180 − 90·(1−cos)/2,
        // i.e. from 180° to 90° and back, once a second; both arms alike.
        use KinectJoint::*;
        let rate = 100.0;
        let c = clip_of(201, rate, |_, t, j, p| {
            let bend = (PI / 2.0) * (1.0 - (TAU * t).cos()) / 2.0;
            let elbow_y = 1.15;
            match j {
                WristLeft | WristRight | HandLeft | HandRight | HandTipLeft | HandTipRight
                | ThumbLeft | ThumbRight => {
                    let r = elbow_y - p.y;
                    DVec3::new(p.x, elbow_y - r * bend.cos(), -r * bend.sin())
                }
                _ => p,
            }
        });
        let f = compute(&c).unwrap();
        // Mean of 180 − 45(1 − cos) over whole cycles = 135.
        assert!(close(f.elbow_angle_mean_deg, 135.0, 0.3), "{f:?}");
        assert!(close(f.elbow_angle_range_deg, 90.0, 1e-6), "{f:?}");
        // Extending half of each cycle through 90°: mean rate 90 / 0.5 s = 180 deg/s.
        assert!(close(f.elbow_extension_velocity_deg_s, 180.0, 1.0), "{f:?}");
        // The wrist (0.25 m from the elbow) travels 2 × 0.25 × π/2 m per second.
        assert!(close(f.wrist_speed_m_s, 0.25 * PI, 0.01), "{f:?}");
        // The hands reach forward on average: 0.3 m × mean(sin bend) > 0.
        assert!(f.hand_reach_m.unwrap() > 0.05, "{f:?}");
    }

    #[test]
    fn head_and_trunk_tilt_and_the_pelvis_bounces() {
        use KinectJoint::*;
        // The trunk leans forward 20° about the pelvis, the head a further 30° about the
        // neck; the whole body bounces 3 cm at 2 Hz.
        let lean = |p: DVec3, pivot: DVec3, deg: f64| -> DVec3 {
            // Forward is −Z: rotate about +X by −deg so that up tips toward −Z.
            pivot + glam::DQuat::from_rotation_x(-deg.to_radians()) * (p - pivot)
        };
        let c = clip_of(90, 30.0, |_, t, j, p| {
            let bounce = DVec3::Y * 0.03 * (TAU * 2.0 * t).sin();
            let pelvis = DVec3::new(0.0, 1.0, 0.0);
            let q = match j {
                SpineBase | HipLeft | HipRight | KneeLeft | KneeRight | AnkleLeft | AnkleRight
                | FootLeft | FootRight => p,
                Head => {
                    let neck = lean(DVec3::new(0.0, 1.5, 0.0), pelvis, 20.0);
                    lean(lean(p, pelvis, 20.0), neck, 30.0)
                }
                _ => lean(p, pelvis, 20.0),
            };
            q + bounce
        });
        let f = compute(&c).unwrap();
        assert!(close(f.trunk_inclination_deg, 20.0, 1e-6), "{f:?}");
        assert!(close(f.head_inclination_deg, 50.0, 1e-6), "{f:?}");
        assert!(close(f.pelvis_bounce_m, 0.03 / 2f64.sqrt(), 0.002), "{f:?}");
    }

    #[test]
    fn a_skeleton_without_arms_gives_partial_cues() {
        let joints = [
            (KinectJoint::SpineBase, None),
            (KinectJoint::HipLeft, Some(0)),
            (KinectJoint::HipRight, Some(0)),
            (KinectJoint::SpineShoulder, Some(0)),
            (KinectJoint::Neck, Some(3)),
            (KinectJoint::Head, Some(4)),
        ];
        let sk = Skeleton::new(
            SkeletonKind::Other,
            "legless-armless",
            joints
                .iter()
                .map(|&(k, p)| JointInfo {
                    name: k.name().into(),
                    parent: p,
                    kinect: Some(k),
                })
                .collect(),
        )
        .unwrap();
        let full = clip_of(30, 30.0, |_, t, _, p| p + DVec3::NEG_Z * t);
        let frames = full
            .frames
            .iter()
            .map(|f| {
                let mut f = f.clone();
                f.bodies[0].joints = joints
                    .iter()
                    .map(|&(k, _)| f.bodies[0].joints[k.index()])
                    .collect();
                f
            })
            .collect();
        let c = Clip {
            skeleton: Arc::new(sk),
            frames,
            rate_hz: 30.0,
            source: "no-arms".into(),
        };
        let f = compute(&c).unwrap();
        assert!(close(f.walking_speed_m_s, 1.0, 1e-6), "{f:?}");
        assert!(f.head_inclination_deg.is_some() && f.trunk_inclination_deg.is_some());
        for cue in [
            Cue::ElbowAngleMean,
            Cue::ElbowAngleRange,
            Cue::ElbowExtensionVelocity,
            Cue::WristSpeed,
            Cue::HandSpread,
            Cue::HandReach,
            Cue::HandHeight,
        ] {
            assert_eq!(f.get(cue), None, "{cue:?}");
        }
        assert!(f.table().contains("elbow angle mean"));
    }

    #[test]
    fn bvh_end_sites_are_not_measured() {
        // A BVH-like chain Hips > Neck > Head > Head_End where the End Site is mapped to
        // Kinect Head: the head segment falls back to SpineShoulder -> Neck.
        let joint = |name: &str, parent: Option<usize>, k: Option<KinectJoint>| JointInfo {
            name: name.into(),
            parent,
            kinect: k,
        };
        let sk = Skeleton::new(
            SkeletonKind::Bvh,
            "bvh",
            vec![
                joint("Hips", None, Some(KinectJoint::SpineBase)),
                joint("Neck", Some(0), Some(KinectJoint::SpineShoulder)),
                joint("Head", Some(1), Some(KinectJoint::Neck)),
                joint("Head_End", Some(2), Some(KinectJoint::Head)),
                joint("UpperLeg_L", Some(0), Some(KinectJoint::HipLeft)),
                joint("UpperLeg_R", Some(0), Some(KinectJoint::HipRight)),
            ],
        )
        .unwrap();
        assert_eq!(moving_joint(&sk, KinectJoint::Head), None);
        assert_eq!(moving_joint(&sk, KinectJoint::Neck), Some(2));
        let pose = [
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.0, 1.45, 0.0),
            // The neck bone tilts 30° forward (−Z).
            DVec3::new(
                0.0,
                1.45 + 0.1 * 30f64.to_radians().cos(),
                -0.1 * 30f64.to_radians().sin(),
            ),
            // The End Site points somewhere else entirely.
            DVec3::new(0.0, 1.6, 0.2),
            DVec3::new(-0.1, 0.95, 0.0),
            DVec3::new(0.1, 0.95, 0.0),
        ];
        let frames = (0..5)
            .map(|i| Frame {
                time_us: i * 33_333,
                seq: i as u64,
                bodies: vec![Body {
                    id: 0,
                    joints: pose.iter().map(|&p| Joint::tracked(p)).collect(),
                }],
                captured: None,
                style: StyleTag::default(),
            })
            .collect();
        let clip = Clip {
            skeleton: Arc::new(sk),
            frames,
            rate_hz: 30.0,
            source: "bvh".into(),
        };
        let f = compute(&clip).unwrap();
        assert!(close(f.head_inclination_deg, 30.0, 1e-6), "{f:?}");
    }

    #[test]
    fn bad_clips_are_clear_errors() {
        let mut c = clip_of(10, 30.0, |_, _, _, p| p);
        c.frames[3].bodies[0].joints[KinectJoint::HandRight.index()]
            .position
            .x = f64::INFINITY;
        let e = compute(&c).unwrap_err();
        assert!(
            e.to_string().contains("frame 3") && e.to_string().contains("HandRight"),
            "{e}"
        );
        c.frames.truncate(1);
        assert!(matches!(
            compute(&c),
            Err(FeatureError::TooShort { frames: 1, .. })
        ));
        c.frames.clear();
        assert!(matches!(compute(&c), Err(FeatureError::NoBody { .. })));
        let mut c = clip_of(10, 30.0, |_, _, _, p| p);
        c.frames[2].bodies[0].joints.pop();
        assert!(matches!(
            compute(&c),
            Err(FeatureError::BadBody { frame: 2, .. })
        ));
    }

    #[test]
    fn untracked_joints_are_left_out() {
        let mut c = clip_of(20, 30.0, |_, _, _, p| p);
        for f in &mut c.frames[..10] {
            let j = &mut f.bodies[0].joints[KinectJoint::WristLeft.index()];
            j.state = TrackingState::NotTracked;
            j.position = DVec3::ZERO;
        }
        let f = compute(&c).unwrap();
        assert!(close(f.hand_height_m, -0.1, 1e-9), "{f:?}");
    }

    #[test]
    fn comparison_gives_absolute_and_relative_change() {
        let a = compute(&clip_of(30, 30.0, |_, t, _, p| p + DVec3::NEG_Z * t)).unwrap();
        let b = compute(&clip_of(30, 30.0, |_, t, _, p| p + DVec3::NEG_Z * 1.5 * t)).unwrap();
        let ch = compare(&a, &b);
        let speed = ch.iter().find(|c| c.cue == Cue::WalkingSpeed).unwrap();
        assert!((speed.change.unwrap() - 0.5).abs() < 1e-6);
        assert!((speed.change_percent.unwrap() - 50.0).abs() < 1e-4);
        let text = comparison_table(&a, &b);
        assert!(text.contains("+50.0%"), "{text}");
        let json = serde_json::to_string(&b).unwrap();
        let back: Features = serde_json::from_str(&json).unwrap();
        for cue in Cue::ALL {
            assert!(close(back.get(cue), b.get(cue).unwrap(), 1e-12), "{cue:?}");
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(32))]

        /// Any finite jitter of any size gives finite cues (or none), never a panic.
        #[test]
        fn jittered_poses_give_finite_cues(seed in 0u64..u64::MAX, scale in 0.0f64..2.0, n in 2usize..40) {
            let c = clip_of(n, 30.0, |i, _, j, p| {
                let h = seed
                    .wrapping_add((i * 31 + j.index()) as u64)
                    .wrapping_mul(6364136223846793005)
                    .rotate_left(17);
                let r = |k: u32| ((h.rotate_left(k) >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * scale;
                p + DVec3::new(r(0), r(21), r(42))
            });
            let f = compute(&c).unwrap();
            for cue in Cue::ALL {
                if let Some(v) = f.get(cue) {
                    proptest::prop_assert!(v.is_finite(), "{:?} = {}", cue, v);
                }
            }
        }
    }
}
