//! Positions to rotations: one standard rig, driven by joint positions, shared by the VMC
//! and VRChat sinks and by BVH out.
//!
//! # The rig
//!
//! 32 joints named as in the CMU motion capture skeleton (so that Blender users and
//! moodcast's own BVH reader, through its `cmu` joint map, recognise them). Each joint
//! sits at a Kinect v2 joint, or is *virtual* (at its parent's place, no Kinect twin:
//! the hip joints, the clavicles, the neck base and the thumb bases), and aims its
//! segment at one Kinect joint:
//!
//! ```text
//! Hips (SpineBase) ─ LHipJoint* ─ LeftUpLeg (HipLeft) ─ LeftLeg (KneeLeft) ─ LeftFoot (AnkleLeft) ─ LeftToeBase (FootLeft)
//!                  ─ RHipJoint* ─ RightUpLeg ─ RightLeg ─ RightFoot ─ RightToeBase
//!                  ─ Spine (SpineMid) ─ Spine1 (SpineShoulder) ─ Neck* ─ Neck1 (Neck) ─ Head (Head)
//!                        Spine1 ─ LeftShoulder* ─ LeftArm (ShoulderLeft) ─ LeftForeArm (ElbowLeft) ─ LeftHand (WristLeft)
//!                                   LeftHand ─ LeftFingerBase (HandLeft) ─ LeftHandIndex1 (HandTipLeft)
//!                                   LeftHand ─ LThumbJoint* ─ LThumb (ThumbLeft)
//!                        Spine1 ─ RightShoulder* ─ ... (mirrored)
//! ```
//!
//! Because every Kinect bone starts its own rig segment (that is what the virtual joints
//! are for), forward kinematics of the rig reproduces every streamed bone *direction*
//! exactly; only bone *lengths* are the rig's (fixed) ones.
//!
//! # Rest pose
//!
//! The rest pose is a T-pose in moodcast's world axes facing the sensor (−Z forward, +X
//! the performer's right, +Y up), every joint's rest rotation the identity (as in VRM's
//! normalised humanoid): spine, neck and head straight up, legs straight down, arms out
//! sideways along ∓X, palms down. Segments whose neutral direction differs between
//! people (pelvis to hip, clavicle, ankle to foot, wrist to thumb) take their rest
//! direction from the performer: the median, over the measured frames, of the segment
//! expressed in its parent's frame. Segment lengths are the performer's: the median
//! length over the measured frames ([`RestEstimator`]: the whole clip offline, the first
//! seconds live).
//!
//! # Rotations
//!
//! Per frame and joint (parent first), the global rotation (relative to rest) turns the
//! rest direction of the joint's segment onto the measured one:
//! - with a *twist reference* (a second direction that fixes the roll about the segment)
//!   it is the rotation between the two orthonormal frames (segment, reference):
//!   pelvis ← hip line, chest ← shoulder line, upper arm ← forearm (elbow bend plane),
//!   hand ← thumb, thigh ← shin (knee bend plane), shin ← foot;
//! - without one, or when the reference is (nearly) parallel to the segment (a straight
//!   arm or leg), it is the smallest rotation (swing) from where the nearest non-virtual
//!   ancestor carries the rest direction; between the two, the rotations are blended by
//!   how far from parallel the reference is, which keeps the segment direction exact.
//!
//! Leaves (Head, toes, finger tips, thumbs) and joints without data keep their parent's
//! rotation. Local rotations are `parent⁻¹ · global`.

use crate::skeleton::glitch::turn_toward;
use crate::skeleton::{Body, KinectJoint, Skeleton, TrackingState};
use glam::{DMat3, DQuat, DVec3};

/// Number of rig joints.
pub const RIG_JOINT_COUNT: usize = 32;

/// How a rig joint's segment finds its rest direction.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rest {
    /// A fixed T-pose direction.
    Fixed(DVec3),
    /// Measured from the performer (this is the default before any measurement).
    Measured(DVec3),
}

/// One joint of the rig table.
#[derive(Debug, Clone, Copy)]
struct RigDef {
    name: &'static str,
    parent: Option<usize>,
    /// The Kinect joint it sits at; `None` for a virtual joint (at its parent's place).
    at: Option<KinectJoint>,
    /// The Kinect joint its segment aims at; `None` for a leaf.
    aim: Option<KinectJoint>,
    rest: Rest,
    /// A twist reference: the direction from the first to the second Kinect joint, and
    /// its rest direction (perpendicular to the segment's rest direction).
    twist: Option<(KinectJoint, KinectJoint, DVec3)>,
}

const fn v(x: f64, y: f64, z: f64) -> DVec3 {
    DVec3::new(x, y, z)
}

use KinectJoint as K;

const UP: DVec3 = v(0.0, 1.0, 0.0);
const DOWN: DVec3 = v(0.0, -1.0, 0.0);
/// Forward for a performer facing the sensor.
const FORWARD: DVec3 = v(0.0, 0.0, -1.0);
const BACKWARD: DVec3 = v(0.0, 0.0, 1.0);
const LEFT: DVec3 = v(-1.0, 0.0, 0.0);
const RIGHT: DVec3 = v(1.0, 0.0, 0.0);

const fn joint(
    name: &'static str,
    parent: Option<usize>,
    at: Option<KinectJoint>,
    aim: Option<KinectJoint>,
    rest: Rest,
    twist: Option<(KinectJoint, KinectJoint, DVec3)>,
) -> RigDef {
    RigDef {
        name,
        parent,
        at,
        aim,
        rest,
        twist,
    }
}

/// The rig, parent-first. Default rest directions of measured segments are those of an
/// average adult (metres, before normalising).
const RIG: [RigDef; RIG_JOINT_COUNT] = [
    joint(
        "Hips",
        None,
        Some(K::SpineBase),
        Some(K::SpineMid),
        Rest::Fixed(UP),
        Some((K::HipLeft, K::HipRight, RIGHT)),
    ),
    joint(
        "LHipJoint",
        Some(0),
        None,
        Some(K::HipLeft),
        Rest::Measured(v(-0.08, -0.06, 0.0)),
        None,
    ),
    joint(
        "LeftUpLeg",
        Some(1),
        Some(K::HipLeft),
        Some(K::KneeLeft),
        Rest::Fixed(DOWN),
        Some((K::KneeLeft, K::AnkleLeft, BACKWARD)),
    ),
    joint(
        "LeftLeg",
        Some(2),
        Some(K::KneeLeft),
        Some(K::AnkleLeft),
        Rest::Fixed(DOWN),
        Some((K::AnkleLeft, K::FootLeft, FORWARD)),
    ),
    joint(
        "LeftFoot",
        Some(3),
        Some(K::AnkleLeft),
        Some(K::FootLeft),
        Rest::Measured(v(0.0, -0.04, -0.1)),
        None,
    ),
    joint(
        "LeftToeBase",
        Some(4),
        Some(K::FootLeft),
        None,
        Rest::Fixed(FORWARD),
        None,
    ),
    joint(
        "RHipJoint",
        Some(0),
        None,
        Some(K::HipRight),
        Rest::Measured(v(0.08, -0.06, 0.0)),
        None,
    ),
    joint(
        "RightUpLeg",
        Some(6),
        Some(K::HipRight),
        Some(K::KneeRight),
        Rest::Fixed(DOWN),
        Some((K::KneeRight, K::AnkleRight, BACKWARD)),
    ),
    joint(
        "RightLeg",
        Some(7),
        Some(K::KneeRight),
        Some(K::AnkleRight),
        Rest::Fixed(DOWN),
        Some((K::AnkleRight, K::FootRight, FORWARD)),
    ),
    joint(
        "RightFoot",
        Some(8),
        Some(K::AnkleRight),
        Some(K::FootRight),
        Rest::Measured(v(0.0, -0.04, -0.1)),
        None,
    ),
    joint(
        "RightToeBase",
        Some(9),
        Some(K::FootRight),
        None,
        Rest::Fixed(FORWARD),
        None,
    ),
    joint(
        "Spine",
        Some(0),
        Some(K::SpineMid),
        Some(K::SpineShoulder),
        Rest::Fixed(UP),
        Some((K::ShoulderLeft, K::ShoulderRight, RIGHT)),
    ),
    joint(
        "Spine1",
        Some(11),
        Some(K::SpineShoulder),
        None,
        Rest::Fixed(UP),
        None,
    ),
    joint("Neck", Some(12), None, Some(K::Neck), Rest::Fixed(UP), None),
    joint(
        "Neck1",
        Some(13),
        Some(K::Neck),
        Some(K::Head),
        Rest::Fixed(UP),
        None,
    ),
    joint("Head", Some(14), Some(K::Head), None, Rest::Fixed(UP), None),
    joint(
        "LeftShoulder",
        Some(12),
        None,
        Some(K::ShoulderLeft),
        Rest::Measured(v(-0.17, -0.04, 0.0)),
        None,
    ),
    joint(
        "LeftArm",
        Some(16),
        Some(K::ShoulderLeft),
        Some(K::ElbowLeft),
        Rest::Fixed(LEFT),
        Some((K::ElbowLeft, K::WristLeft, FORWARD)),
    ),
    joint(
        "LeftForeArm",
        Some(17),
        Some(K::ElbowLeft),
        Some(K::WristLeft),
        Rest::Fixed(LEFT),
        None,
    ),
    joint(
        "LeftHand",
        Some(18),
        Some(K::WristLeft),
        Some(K::HandLeft),
        Rest::Fixed(LEFT),
        Some((K::WristLeft, K::ThumbLeft, FORWARD)),
    ),
    joint(
        "LeftFingerBase",
        Some(19),
        Some(K::HandLeft),
        Some(K::HandTipLeft),
        Rest::Fixed(LEFT),
        None,
    ),
    joint(
        "LeftHandIndex1",
        Some(20),
        Some(K::HandTipLeft),
        None,
        Rest::Fixed(LEFT),
        None,
    ),
    joint(
        "LThumbJoint",
        Some(19),
        None,
        Some(K::ThumbLeft),
        Rest::Measured(v(-0.03, 0.0, -0.04)),
        None,
    ),
    joint(
        "LThumb",
        Some(22),
        Some(K::ThumbLeft),
        None,
        Rest::Fixed(FORWARD),
        None,
    ),
    joint(
        "RightShoulder",
        Some(12),
        None,
        Some(K::ShoulderRight),
        Rest::Measured(v(0.17, -0.04, 0.0)),
        None,
    ),
    joint(
        "RightArm",
        Some(24),
        Some(K::ShoulderRight),
        Some(K::ElbowRight),
        Rest::Fixed(RIGHT),
        Some((K::ElbowRight, K::WristRight, FORWARD)),
    ),
    joint(
        "RightForeArm",
        Some(25),
        Some(K::ElbowRight),
        Some(K::WristRight),
        Rest::Fixed(RIGHT),
        None,
    ),
    joint(
        "RightHand",
        Some(26),
        Some(K::WristRight),
        Some(K::HandRight),
        Rest::Fixed(RIGHT),
        Some((K::WristRight, K::ThumbRight, FORWARD)),
    ),
    joint(
        "RightFingerBase",
        Some(27),
        Some(K::HandRight),
        Some(K::HandTipRight),
        Rest::Fixed(RIGHT),
        None,
    ),
    joint(
        "RightHandIndex1",
        Some(28),
        Some(K::HandTipRight),
        None,
        Rest::Fixed(RIGHT),
        None,
    ),
    joint(
        "RThumbJoint",
        Some(27),
        None,
        Some(K::ThumbRight),
        Rest::Measured(v(0.03, 0.0, -0.04)),
        None,
    ),
    joint(
        "RThumb",
        Some(30),
        Some(K::ThumbRight),
        None,
        Rest::Fixed(FORWARD),
        None,
    ),
];

/// Segment lengths of an average adult (about 1.75 m tall), metres, used for segments
/// that were never measured: indexed like the rig, the length of each joint's segment.
const DEFAULT_LENGTHS: [f64; RIG_JOINT_COUNT] = [
    0.30, 0.10, 0.42, 0.40, 0.11, 0.0, 0.10, 0.42, 0.40, 0.11, 0.0, // hips, legs
    0.22, 0.0, 0.08, 0.12, 0.0, // spine, neck, head
    0.17, 0.27, 0.25, 0.07, 0.07, 0.0, 0.05, 0.0, // left arm
    0.17, 0.27, 0.25, 0.07, 0.07, 0.0, 0.05, 0.0, // right arm
];

/// Identifies one rig joint (index into the rig's tables, parent-first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RigJoint(pub usize);

impl RigJoint {
    /// All rig joints, parent-first.
    pub fn all() -> impl Iterator<Item = RigJoint> {
        (0..RIG_JOINT_COUNT).map(RigJoint)
    }

    /// The joint with this (CMU-style) name.
    pub fn from_name(name: &str) -> Option<RigJoint> {
        RIG.iter().position(|d| d.name == name).map(RigJoint)
    }

    /// Its CMU-style name (`Hips`, `LeftForeArm`, `LThumbJoint`, ...).
    pub fn name(self) -> &'static str {
        RIG[self.0].name
    }

    /// Its parent (`None` for `Hips`).
    pub fn parent(self) -> Option<RigJoint> {
        RIG[self.0].parent.map(RigJoint)
    }

    /// The Kinect joint it sits at (`None` for a virtual joint, which sits at its parent's).
    pub fn kinect(self) -> Option<KinectJoint> {
        RIG[self.0].at
    }

    /// True for a joint without a Kinect twin, at its parent's place.
    pub fn is_virtual(self) -> bool {
        RIG[self.0].at.is_none()
    }

    /// True for a joint without a segment of its own (its rotation is its parent's).
    pub fn is_leaf(self) -> bool {
        RIG[self.0].aim.is_none()
    }

    /// The Kinect joint its segment aims at.
    pub fn aim(self) -> Option<KinectJoint> {
        RIG[self.0].aim
    }

    /// The rig joint at the Kinect joint `k`.
    pub fn at_kinect(k: KinectJoint) -> Option<RigJoint> {
        RIG.iter().position(|d| d.at == Some(k)).map(RigJoint)
    }

    /// The Kinect joint its segment starts at: its own, or its parent's for a virtual
    /// joint.
    fn segment_start(self) -> Option<KinectJoint> {
        RIG[self.0]
            .at
            .or_else(|| self.parent().and_then(|p| RIG[p.0].at))
    }

    /// The nearest ancestor that is not virtual.
    fn reference(self) -> Option<RigJoint> {
        let mut p = self.parent();
        while let Some(j) = p {
            if !j.is_virtual() {
                return Some(j);
            }
            p = j.parent();
        }
        None
    }
}

/// The rest pose: the direction and length of every joint's segment, and the floor.
#[derive(Debug, Clone, PartialEq)]
pub struct RestPose {
    /// Unit rest direction of each joint's segment (moodcast's world axes, facing −Z).
    pub directions: [DVec3; RIG_JOINT_COUNT],
    /// Length of each joint's segment, metres (0 for leaves).
    pub lengths: [f64; RIG_JOINT_COUNT],
    /// Height of the floor in the input's world, metres (the median lowest foot height);
    /// `None` when no foot was seen.
    pub floor_y: Option<f64>,
}

impl Default for RestPose {
    /// An average adult in T-pose.
    fn default() -> RestPose {
        let mut directions = [DVec3::ZERO; RIG_JOINT_COUNT];
        for (d, def) in directions.iter_mut().zip(RIG.iter()) {
            *d = match def.rest {
                Rest::Fixed(x) | Rest::Measured(x) => x.normalize(),
            };
        }
        RestPose {
            directions,
            lengths: DEFAULT_LENGTHS,
            floor_y: None,
        }
    }
}

impl RestPose {
    /// Offset of each joint from its parent in the rest pose, metres (zero for the root
    /// and for virtual joints).
    pub fn offsets(&self) -> [DVec3; RIG_JOINT_COUNT] {
        let mut out = [DVec3::ZERO; RIG_JOINT_COUNT];
        for j in RigJoint::all() {
            if let (Some(p), false) = (j.parent(), j.is_virtual()) {
                out[j.0] = self.directions[p.0] * self.lengths[p.0];
            }
        }
        out
    }

    /// Rest positions of every joint with the root at the origin, metres.
    pub fn positions(&self) -> [DVec3; RIG_JOINT_COUNT] {
        let offsets = self.offsets();
        let mut out = [DVec3::ZERO; RIG_JOINT_COUNT];
        for j in RigJoint::all() {
            if let Some(p) = j.parent() {
                out[j.0] = out[p.0] + offsets[j.0];
            }
        }
        out
    }
}

/// Joint positions of one body looked up by Kinect joint, with the fallbacks a skeleton
/// without some Kinect joints needs (NiTE2 has no SpineBase, SpineShoulder or wrists).
#[derive(Debug, Clone, Copy)]
pub struct KinectPositions {
    p: [Option<DVec3>; 25],
    tracked: [bool; 25],
    /// Tracked, or derived from joints that are all tracked (SpineBase from the hips).
    reliable: [bool; 25],
}

impl KinectPositions {
    /// The usable (mapped, finite, not "not tracked") joints of `body`.
    pub fn of(skeleton: &Skeleton, body: &Body) -> KinectPositions {
        let mut p = [None; 25];
        let mut tracked = [false; 25];
        for k in KinectJoint::ALL {
            if let Some(j) = skeleton.kinect_index(k).and_then(|i| body.joints.get(i))
                && j.position.is_finite()
                && j.state != TrackingState::NotTracked
            {
                p[k.index()] = Some(j.position);
                tracked[k.index()] = j.state == TrackingState::Tracked;
            }
        }
        let mid = |a: Option<DVec3>, b: Option<DVec3>| Some((a? + b?) * 0.5);
        let i = KinectJoint::index;
        let mut reliable = tracked;
        for (k, a, b) in [
            (K::SpineBase, K::HipLeft, K::HipRight),
            (K::SpineShoulder, K::ShoulderLeft, K::ShoulderRight),
            (K::SpineMid, K::SpineBase, K::SpineShoulder),
            (K::WristLeft, K::HandLeft, K::HandLeft),
            (K::WristRight, K::HandRight, K::HandRight),
        ] {
            if p[i(k)].is_none() {
                p[i(k)] = if a == b {
                    p[i(a)]
                } else {
                    mid(p[i(a)], p[i(b)])
                };
                reliable[i(k)] = reliable[i(a)] && reliable[i(b)];
            }
        }
        KinectPositions {
            p,
            tracked,
            reliable,
        }
    }

    /// Positions given directly (tests, synthetic poses): every `Some` counts as tracked.
    pub fn from_array(p: [Option<DVec3>; 25]) -> KinectPositions {
        KinectPositions {
            tracked: p.map(|x| x.is_some()),
            reliable: p.map(|x| x.is_some()),
            p,
        }
    }

    /// The position of `k`, metres.
    pub fn get(&self, k: KinectJoint) -> Option<DVec3> {
        self.p[k.index()]
    }

    fn tracked(&self, k: KinectJoint) -> bool {
        self.tracked[k.index()]
    }

    /// True when `k` is tracked, or derived from joints that are all tracked.
    pub fn is_reliable(&self, k: KinectJoint) -> bool {
        self.reliable[k.index()]
    }

    /// The vector from `a` to `b`, when both exist and are at least 5 mm apart.
    fn segment(&self, a: KinectJoint, b: KinectJoint) -> Option<DVec3> {
        let d = self.get(b)? - self.get(a)?;
        (d.length() > 0.005).then_some(d)
    }
}

/// The rig's rotations for one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigPose {
    /// Global rotation of each joint relative to its rest orientation (moodcast's world).
    pub global: [DQuat; RIG_JOINT_COUNT],
    /// Local rotation of each joint: `global[parent]⁻¹ · global[joint]`.
    pub local: [DQuat; RIG_JOINT_COUNT],
    /// World position of the root (the pelvis), metres.
    pub root: DVec3,
    /// True for joints whose segment had data this frame.
    pub driven: [bool; RIG_JOINT_COUNT],
}

impl Default for RigPose {
    fn default() -> RigPose {
        RigPose {
            global: [DQuat::IDENTITY; RIG_JOINT_COUNT],
            local: [DQuat::IDENTITY; RIG_JOINT_COUNT],
            root: DVec3::ZERO,
            driven: [false; RIG_JOINT_COUNT],
        }
    }
}

impl RigPose {
    /// Rewrites every local rotation from the global ones (`parent⁻¹ · global`).
    pub fn recompute_locals(&mut self) {
        for j in RigJoint::all() {
            let parent = j.parent().map_or(DQuat::IDENTITY, |p| self.global[p.0]);
            self.local[j.0] = (parent.inverse() * self.global[j.0]).normalize();
        }
    }

    /// World positions of every joint by forward kinematics on `rest`, metres.
    pub fn positions(&self, rest: &RestPose) -> [DVec3; RIG_JOINT_COUNT] {
        let offsets = rest.offsets();
        let mut out = [DVec3::ZERO; RIG_JOINT_COUNT];
        for j in RigJoint::all() {
            out[j.0] = match j.parent() {
                None => self.root,
                Some(p) => out[p.0] + self.global[p.0] * offsets[j.0],
            };
        }
        out
    }
}

/// Below this sine of the angle between a segment and its twist reference the twist is
/// not trusted at all; above `TWIST_FULL` fully.
const TWIST_NONE: f64 = 0.15;
const TWIST_FULL: f64 = 0.35;

/// The rotation taking orthonormal frame (a0, b0) onto (a, b) (columns a, b, a×b).
fn frame_rotation(a0: DVec3, b0: DVec3, a: DVec3, b: DVec3) -> DQuat {
    let rest = DMat3::from_cols(a0, b0, a0.cross(b0));
    let now = DMat3::from_cols(a, b, a.cross(b));
    DQuat::from_mat3(&(now * rest.transpose())).normalize()
}

/// Solves rotations from positions (allocation-free; one per body you follow).
pub fn solve(positions: &KinectPositions, rest: &RestPose) -> RigPose {
    let mut pose = RigPose {
        root: positions.get(K::SpineBase).unwrap_or(DVec3::ZERO),
        ..RigPose::default()
    };
    for j in RigJoint::all() {
        let def = &RIG[j.0];
        let parent_global = j.parent().map_or(DQuat::IDENTITY, |p| pose.global[p.0]);
        let reference = j.reference().map_or(DQuat::IDENTITY, |r| pose.global[r.0]);
        let segment = match (j.segment_start(), def.aim) {
            (Some(a), Some(b)) => positions.segment(a, b),
            _ => None,
        };
        let global = match segment {
            None => parent_global,
            Some(seg) => {
                pose.driven[j.0] = true;
                let d = seg.normalize();
                let d0 = rest.directions[j.0];
                let carried = reference * d0;
                let swing = (DQuat::from_rotation_arc(carried, d) * reference).normalize();
                match def
                    .twist
                    .and_then(|(a, b, s0)| positions.segment(a, b).map(|s| (s, s0)))
                {
                    None => swing,
                    Some((s, s0)) => {
                        let perp = s - d * s.dot(d);
                        let sine = perp.length() / s.length();
                        let w = ((sine - TWIST_NONE) / (TWIST_FULL - TWIST_NONE)).clamp(0.0, 1.0);
                        if w <= 0.0 {
                            swing
                        } else {
                            let s0_perp = (s0 - d0 * s0.dot(d0)).normalize();
                            let twisted = frame_rotation(d0, s0_perp, d, perp.normalize());
                            swing.slerp(twisted, w).normalize()
                        }
                    }
                }
            }
        };
        pose.global[j.0] = global;
        pose.local[j.0] = (parent_global.inverse() * global).normalize();
    }
    pose
}

/// The twist of `q` about the unit `axis` (radians, in (−π, π]) and the swing left
/// (`q = swing · twist(axis, angle)`).
pub fn swing_twist(q: DQuat, axis: DVec3) -> (DQuat, f64) {
    let along = DVec3::new(q.x, q.y, q.z).dot(axis);
    let mut angle = 2.0 * along.atan2(q.w);
    if angle > std::f64::consts::PI {
        angle -= std::f64::consts::TAU;
    } else if angle <= -std::f64::consts::PI {
        angle += std::f64::consts::TAU;
    }
    let twist = DQuat::from_axis_angle(axis, angle);
    ((q * twist.inverse()).normalize(), angle)
}

/// Largest change per frame of the forearm-to-hand twist, radians (15°; the hand gets
/// half of it): Kinect's thumb, which gives the twist, is its noisiest joint.
pub const MAX_TWIST_STEP_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;

/// Shares the forearm's twist between forearm and hand, as a skinned humanoid rig
/// expects (its wrist cannot wring): the hand's twist about its own axis relative to
/// the forearm, θ (from the thumb), is followed continuously from frame to frame (no wrap
/// at ±180°, at most [`MAX_TWIST_STEP_RAD`] a frame, within ±180°), then the forearm turns
/// by θ/2 about its own axis and the hand keeps θ/2: the hand's twist stays within ±90°.
/// Bone directions are unchanged. One per body followed, fed its frames in order.
#[derive(Debug, Clone, Copy, Default)]
pub struct TwistShare {
    last: [Option<f64>; 2],
}

/// (forearm, hand) rig indices of the left and right arm.
const FOREARM_HAND: [(usize, usize); 2] = [(18, 19), (26, 27)];

impl TwistShare {
    /// Forgets the previous frame (a new body).
    pub fn reset(&mut self) {
        self.last = [None; 2];
    }

    /// Rewrites the forearms' and hands' rotations of `pose` (and the locals below them).
    pub fn apply(&mut self, pose: &mut RigPose, rest: &RestPose) {
        use std::f64::consts::{PI, TAU};
        for (side, &(fore, hand)) in FOREARM_HAND.iter().enumerate() {
            if !pose.driven[hand] || !pose.driven[fore] {
                continue;
            }
            let axis = rest.directions[hand];
            let fore_axis = rest.directions[fore];
            let (swing, raw) = swing_twist(pose.local[hand], axis);
            let theta = match self.last[side] {
                Some(prev) => {
                    let unwrapped = raw + TAU * ((prev - raw) / TAU).round();
                    let step = (unwrapped - prev).clamp(-MAX_TWIST_STEP_RAD, MAX_TWIST_STEP_RAD);
                    (prev + step).clamp(-PI, PI)
                }
                None => raw,
            };
            self.last[side] = Some(theta);
            let f = pose.global[fore];
            pose.global[fore] = (f * DQuat::from_axis_angle(fore_axis, 0.5 * theta)).normalize();
            pose.global[hand] = (f * swing * DQuat::from_axis_angle(axis, theta)).normalize();
        }
        pose.recompute_locals();
    }
}

/// Largest turn per frame of a joint whose rotation comes from joints the tracker only
/// guesses (inferred), radians (10°, 300°/s at 30 Hz: with the forearm twist's own
/// step, [`MAX_TWIST_STEP_RAD`], a guessed hand turns at most about 25° a frame).
pub const MAX_GUESSED_STEP_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;

/// Largest turn per frame, beyond the tracked rotation's own, of a joint catching up with
/// its tracked rotation after a guess, radians (15°: Ges01's right hand, 78° off after
/// Kinect guessed it for two frames, is back within 2.4° four frames later).
pub const MAX_CATCH_UP_STEP_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;

/// Largest change per frame of a bone's twist about its own axis where the tracked
/// joints give it, radians (8°, 240°/s at 30 Hz): the twist comes from a limb's bend
/// (the elbow or knee plane), which turns over when the limb straightens, and from
/// Kinect's thumb; a real twist faster than this lags a few frames, a flip never shows.
pub const MAX_TRACKED_TWIST_STEP_RAD: f64 = 8.0 * std::f64::consts::PI / 180.0;

/// Keeps guesses from flipping bones: a joint whose rotation this frame comes from a
/// Kinect joint that is only inferred (its segment's ends or its twist reference) turns
/// at most [`MAX_GUESSED_STEP_RAD`] a frame from where it was, and a joint catching up
/// with its tracked rotation after a guess at most [`MAX_CATCH_UP_STEP_RAD`] plus the
/// tracked rotation's own turn that frame, so that a bone moves fast only where the
/// tracked joints move it fast; a tracked twist changes at most
/// [`MAX_TRACKED_TWIST_STEP_RAD`] a frame. One per body followed, fed its frames in order
/// (allocation-free).
#[derive(Debug, Clone, Copy, Default)]
pub struct GuessLimit {
    /// Last frame's limited global rotations, with its solved (target) ones.
    last: Option<([DQuat; RIG_JOINT_COUNT], [DQuat; RIG_JOINT_COUNT])>,
    /// Per joint, for its direction and its twist: last frame they came from reliable
    /// joints only.
    was_sure: [[bool; 2]; RIG_JOINT_COUNT],
    /// Per joint, for its direction and its twist: last frame they were sure and the
    /// output had caught up with the target.
    steady: [[bool; 2]; RIG_JOINT_COUNT],
}

impl GuessLimit {
    /// Forgets the previous frame (a new body).
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// Whether the Kinect joints that set `j`'s direction (its segment's ends) and its
    /// twist (its twist reference) are reliable this frame.
    fn sure(j: RigJoint, positions: &KinectPositions) -> [bool; 2] {
        let def = &RIG[j.0];
        let ok = |k: KinectJoint| positions.is_reliable(k);
        [
            j.segment_start().is_none_or(ok) && def.aim.is_none_or(ok),
            def.twist.is_none_or(|(a, b, _)| ok(a) && ok(b)),
        ]
    }

    /// Limits the global rotations of `pose` (and rewrites its locals): each joint's
    /// segment direction, then its twist about it. A joint without a twist reference
    /// keeps no twist of its own: its direction is swung from its (limited) reference
    /// joint, as [`solve`] does.
    pub fn apply(&mut self, pose: &mut RigPose, positions: &KinectPositions, rest: &RestPose) {
        let target = pose.global;
        let Some((last_out, last_target)) = self.last else {
            for j in RigJoint::all() {
                let sure = Self::sure(j, positions);
                self.was_sure[j.0] = sure;
                self.steady[j.0] = sure.map(|s| s && pose.driven[j.0]);
            }
            self.last = Some((target, target));
            return;
        };
        for j in RigJoint::all() {
            let sure = Self::sure(j, positions);
            if !pose.driven[j.0] {
                // No segment this frame: it turns with its parent, as solved.
                pose.global[j.0] = j.parent().map_or(target[j.0], |p| pose.global[p.0]);
                self.steady[j.0] = [false; 2];
                self.was_sure[j.0] = sure;
                continue;
            }
            // The tracked rotation's own turn, when both frames were tracked.
            let own = |k: usize| {
                if sure[k] && self.was_sure[j.0][k] {
                    last_target[j.0].angle_between(target[j.0])
                } else {
                    0.0
                }
            };
            let limit = |k: usize| !(sure[k] && self.steady[j.0][k]);
            // Turning toward a guess, or catching up with the tracked rotation after one.
            let step = |k: usize| {
                if sure[k] {
                    MAX_CATCH_UP_STEP_RAD + own(k)
                } else {
                    MAX_GUESSED_STEP_RAD
                }
            };
            let (from, to) = (last_out[j.0], target[j.0]);
            let d0 = rest.directions[j.0];
            let (d, dir_done) = if limit(0) {
                turn_toward(from * d0, to * d0, step(0))
            } else {
                (to * d0, true)
            };
            let mut twist_done = true;
            pose.global[j.0] = if RIG[j.0].twist.is_none() {
                // Swung from its reference joint, as solved; but the swing of a segment
                // folded back toward its reference (a tightly bent elbow) twists it by
                // far more than either turns, so its twist may change at most
                // MAX_TRACKED_TWIST_STEP_RAD beyond its reference's own turn a frame.
                let (reference, reference_turn) =
                    j.reference().map_or((DQuat::IDENTITY, 0.0), |r| {
                        (
                            pose.global[r.0],
                            last_out[r.0].angle_between(pose.global[r.0]),
                        )
                    });
                let g = (DQuat::from_rotation_arc(reference * d0, d) * reference).normalize();
                let swung = (DQuat::from_rotation_arc(from * d0, d) * from).normalize();
                let (_, phi) = swing_twist(g * swung.inverse(), d);
                let allowed = MAX_TRACKED_TWIST_STEP_RAD + reference_turn;
                if phi.abs() <= allowed {
                    g
                } else {
                    twist_done = false;
                    (DQuat::from_axis_angle(d, phi.clamp(-allowed, allowed)) * swung).normalize()
                }
            } else {
                // The previous output swung onto `d`: the target differs from it by a
                // twist about `d` alone, which is limited: to a guess's step, or for a
                // tracked twist to MAX_TRACKED_TWIST_STEP_RAD (a twist read from a
                // nearly straight limb's bend flips by up to 180° in a frame).
                let g = (DQuat::from_rotation_arc(to * d0, d) * to).normalize();
                let swung = (DQuat::from_rotation_arc(from * d0, d) * from).normalize();
                let (_, phi) = swing_twist(g * swung.inverse(), d);
                let allowed = if sure[1] {
                    MAX_TRACKED_TWIST_STEP_RAD
                } else {
                    MAX_GUESSED_STEP_RAD
                };
                twist_done = phi.abs() <= allowed;
                let phi = phi.clamp(-allowed, allowed);
                (DQuat::from_axis_angle(d, phi) * swung).normalize()
            };
            self.steady[j.0] = [sure[0] && dir_done, sure[1] && twist_done];
            self.was_sure[j.0] = sure;
        }
        self.last = Some((pose.global, target));
        pose.recompute_locals();
    }
}

/// Leg joints of the rig (thighs, shins, feet, toes), left then right.
pub const LEG_JOINTS: [usize; 8] = [2, 3, 4, 5, 7, 8, 9, 10];

/// True when at least 3 of the 4 knees and ankles are tracked (not inferred) this frame.
pub fn legs_tracked(positions: &KinectPositions) -> bool {
    [K::KneeLeft, K::KneeRight, K::AnkleLeft, K::AnkleRight]
        .iter()
        .filter(|&&k| positions.tracked(k))
        .count()
        >= 3
}

/// True when the pelvis is tracked (not inferred) this frame: SpineBase, or both hips
/// (a skeleton without SpineBase derives it from them).
pub fn pelvis_tracked(positions: &KinectPositions) -> bool {
    positions.is_reliable(K::SpineBase)
}

/// Frames the legs must be tracked in a row before a held rest pose lets go of them
/// (0.5 s of Kinect v2).
pub const LEGS_TRACKED_FRAMES: u32 = 15;

/// Puts the legs of `pose` in their rest pose below the pelvis: straight down, turned
/// with the pelvis' heading (its yaw alone, so that a performer leaning forward does not
/// swing the legs back).
pub fn hold_legs(pose: &mut RigPose) {
    let right = pose.global[0] * DVec3::X;
    let yaw = if right.x.abs() + right.z.abs() > 1e-9 {
        // The heading that takes +X (the hip line at rest) onto the hip line's horizontal part.
        DQuat::from_rotation_y((-right.z).atan2(right.x))
    } else {
        DQuat::IDENTITY
    };
    for j in LEG_JOINTS {
        pose.global[j] = yaw;
    }
    pose.recompute_locals();
}

/// Height of the pelvis above the soles in the rest pose (legs straight), metres.
pub fn rest_hip_height(rest: &RestPose) -> f64 {
    -rest.positions().iter().map(|q| q.y).fold(0.0, f64::min)
}

/// Collects bone lengths, measured rest directions and the floor over frames, and gives
/// their medians ([`RestEstimator::estimate`]).
#[derive(Debug, Clone)]
pub struct RestEstimator {
    capacity: usize,
    /// Per joint: segment length samples (tracked endpoints only).
    lengths: Vec<Vec<f64>>,
    /// Same, with inferred endpoints (used when a segment was never seen tracked).
    lengths_any: Vec<Vec<f64>>,
    /// Per measured joint: the segment in its parent's frame, x/y/z samples.
    directions: Vec<[Vec<f64>; 3]>,
    floor: Vec<f64>,
    frames: usize,
    scratch: Vec<f64>,
}

impl RestEstimator {
    /// An estimator that keeps at most `max_frames` frames of samples (later frames are
    /// ignored, so live streams settle after their first seconds).
    pub fn new(max_frames: usize) -> RestEstimator {
        let cap = max_frames.clamp(1, 1 << 20);
        let pre = cap.min(512);
        let mk = || Vec::with_capacity(pre);
        RestEstimator {
            capacity: cap,
            lengths: (0..RIG_JOINT_COUNT).map(|_| mk()).collect(),
            lengths_any: (0..RIG_JOINT_COUNT).map(|_| mk()).collect(),
            directions: (0..RIG_JOINT_COUNT).map(|_| [mk(), mk(), mk()]).collect(),
            floor: mk(),
            frames: 0,
            scratch: Vec::with_capacity(pre),
        }
    }

    /// Forgets every sample (keeping the buffers: no allocation).
    pub fn clear(&mut self) {
        for v in self.lengths.iter_mut().chain(self.lengths_any.iter_mut()) {
            v.clear();
        }
        for d in self.directions.iter_mut() {
            for v in d.iter_mut() {
                v.clear();
            }
        }
        self.floor.clear();
        self.frames = 0;
    }

    /// Frames taken so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// True once `max_frames` frames have been taken.
    pub fn is_full(&self) -> bool {
        self.frames >= self.capacity
    }

    /// Takes one frame's measurements (ignored once full).
    pub fn add(&mut self, positions: &KinectPositions) {
        if self.is_full() {
            return;
        }
        self.frames += 1;
        let pose = solve(positions, &RestPose::default());
        for j in RigJoint::all() {
            let def = &RIG[j.0];
            let (Some(a), Some(b)) = (j.segment_start(), def.aim) else {
                continue;
            };
            let Some(seg) = positions.segment(a, b) else {
                continue;
            };
            let tracked = positions.tracked(a) && positions.tracked(b);
            self.lengths_any[j.0].push(seg.length());
            if tracked {
                self.lengths[j.0].push(seg.length());
                if let (Rest::Measured(_), Some(p)) = (def.rest, j.parent()) {
                    let local = pose.global[p.0].inverse() * seg.normalize();
                    for (axis, samples) in self.directions[j.0].iter_mut().enumerate() {
                        samples.push(local[axis]);
                    }
                }
            }
        }
        let feet = [K::FootLeft, K::FootRight, K::AnkleLeft, K::AnkleRight];
        let lowest = feet
            .iter()
            .filter_map(|&k| {
                positions
                    .get(k)
                    .filter(|_| positions.tracked(k))
                    .map(|p| p.y)
            })
            .fold(f64::INFINITY, f64::min);
        if lowest.is_finite() {
            self.floor.push(lowest);
        }
    }

    fn median(scratch: &mut Vec<f64>, samples: &[f64]) -> Option<f64> {
        if samples.is_empty() {
            return None;
        }
        scratch.clear();
        scratch.extend_from_slice(samples);
        let mid = scratch.len() / 2;
        let (_, m, _) = scratch.select_nth_unstable_by(mid, f64::total_cmp);
        Some(*m)
    }

    /// The rest pose from the medians so far (defaults where nothing was measured).
    pub fn estimate(&mut self) -> RestPose {
        let mut rest = RestPose::default();
        let scratch = &mut self.scratch;
        for (j, def) in RIG.iter().enumerate() {
            let tracked = &self.lengths[j];
            let samples = if tracked.len() >= 5 {
                tracked
            } else {
                &self.lengths_any[j]
            };
            if let Some(l) = Self::median(scratch, samples) {
                rest.lengths[j] = l;
            }
            if let Rest::Measured(_) = def.rest {
                let [x, y, z] = &self.directions[j];
                if let (Some(x), Some(y), Some(z)) = (
                    Self::median(scratch, x),
                    Self::median(scratch, y),
                    Self::median(scratch, z),
                ) {
                    let d = DVec3::new(x, y, z);
                    if d.length() > 1e-6 {
                        rest.directions[j] = d.normalize();
                    }
                }
            }
        }
        rest.floor_y = Self::median(scratch, &self.floor);
        rest
    }
}

/// Rest pose of the first body of a whole clip: medians over every frame.
pub fn rest_of_clip(clip: &crate::skeleton::Clip) -> RestPose {
    let mut est = RestEstimator::new(clip.frames.len().max(1));
    for f in &clip.frames {
        if let Some(b) = f.bodies.first() {
            est.add(&KinectPositions::of(&clip.skeleton, b));
        }
    }
    est.estimate()
}

/// Follows one body of a live stream: measures its rest pose over its first frames (the
/// estimate is refreshed every frame until then, then frozen), solves every frame, and
/// starts over when another body id takes its place.
#[derive(Debug, Clone)]
pub struct BodyRetargeter {
    estimator: RestEstimator,
    rest: RestPose,
    body_id: Option<u32>,
    pose: RigPose,
    twist: TwistShare,
    guess: GuessLimit,
    /// Whether the legs are followed (tracked), with the run of frames so far.
    legs: Option<bool>,
    legs_run: u32,
}

impl BodyRetargeter {
    /// Measures the rest pose over the first `calibration_frames` frames of each body
    /// (60 frames: 2 s of Kinect v2).
    pub fn new(calibration_frames: usize) -> BodyRetargeter {
        BodyRetargeter {
            estimator: RestEstimator::new(calibration_frames),
            rest: RestPose::default(),
            body_id: None,
            pose: RigPose::default(),
            twist: TwistShare::default(),
            guess: GuessLimit::default(),
            legs: None,
            legs_run: 0,
        }
    }

    /// Solves `body` (of `skeleton`), updating the rest pose while it is being measured.
    pub fn update(&mut self, skeleton: &Skeleton, body: &Body) -> &RigPose {
        if self.body_id != Some(body.id) {
            self.body_id = Some(body.id);
            self.estimator.clear();
            self.twist.reset();
            self.guess.reset();
            self.legs = None;
        }
        let positions = KinectPositions::of(skeleton, body);
        if !self.estimator.is_full() {
            self.estimator.add(&positions);
            self.rest = self.estimator.estimate();
        }
        self.pose = solve(&positions, &self.rest);
        // Guesses limited first, so that the forearm's twist is shared out of what is sent.
        self.guess.apply(&mut self.pose, &positions, &self.rest);
        self.twist.apply(&mut self.pose, &self.rest);
        self.follow_legs(legs_tracked(&positions), pelvis_tracked(&positions));
        &self.pose
    }

    /// Legs inferred this frame are not followed from that frame on; tracked again, they
    /// are followed after [`LEGS_TRACKED_FRAMES`] tracked frames in a row. Following
    /// starts only from a tracked pelvis: legs that hang off a pelvis Kinect only guesses
    /// (a seated performer's first frame: `Rec01_joints` infers SpineBase 9 cm low but
    /// tracks the knees) would put the hips through the floor, then flip when held.
    fn follow_legs(&mut self, legs: bool, pelvis: bool) {
        let was = self.legs;
        let counts = legs && (pelvis || was == Some(true));
        self.legs_run = if counts { self.legs_run + 1 } else { 0 };
        self.legs = Some(match was {
            None => counts,
            Some(_) if !legs => false,
            Some(was) => was || self.legs_run >= LEGS_TRACKED_FRAMES,
        });
    }

    /// True while the legs are tracked well enough to follow (see
    /// [`BodyRetargeter::update`]); false while they are inferred (a seated or
    /// upper-body performer, legs out of view).
    pub fn legs_followed(&self) -> bool {
        self.legs.unwrap_or(true)
    }

    /// The rest pose in use.
    pub fn rest(&self) -> &RestPose {
        &self.rest
    }

    /// The last solved pose.
    pub fn pose(&self) -> &RigPose {
        &self.pose
    }

    /// True once the rest pose is frozen.
    pub fn is_calibrated(&self) -> bool {
        self.estimator.is_full()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A standing performer facing the sensor (−Z), in T-pose-ish posture with bent
    /// elbows and knees, turned by `yaw` about Y and placed 2.5 m away.
    pub(crate) fn pose(yaw: f64, elbow_bend: f64) -> KinectPositions {
        let mut p = [None; 25];
        let mut set =
            |k: KinectJoint, x: f64, y: f64, z: f64| p[k.index()] = Some(DVec3::new(x, y, z));
        set(K::SpineBase, 0.0, 0.0, 0.0);
        set(K::SpineMid, 0.0, 0.3, 0.02);
        set(K::SpineShoulder, 0.0, 0.52, 0.03);
        set(K::Neck, 0.0, 0.6, 0.02);
        set(K::Head, 0.0, 0.75, 0.0);
        for (s, side) in [(-1.0, 0), (1.0, 1)] {
            let (sh, el, wr, ha, tip, th, hip, kn, an, ft) = if side == 0 {
                (
                    K::ShoulderLeft,
                    K::ElbowLeft,
                    K::WristLeft,
                    K::HandLeft,
                    K::HandTipLeft,
                    K::ThumbLeft,
                    K::HipLeft,
                    K::KneeLeft,
                    K::AnkleLeft,
                    K::FootLeft,
                )
            } else {
                (
                    K::ShoulderRight,
                    K::ElbowRight,
                    K::WristRight,
                    K::HandRight,
                    K::HandTipRight,
                    K::ThumbRight,
                    K::HipRight,
                    K::KneeRight,
                    K::AnkleRight,
                    K::FootRight,
                )
            };
            set(sh, s * 0.18, 0.48, 0.03);
            set(el, s * 0.44, 0.46, 0.03);
            let (c, sn) = (elbow_bend.cos(), elbow_bend.sin());
            set(wr, s * (0.44 + 0.25 * c), 0.46, 0.03 - 0.25 * sn);
            set(ha, s * (0.44 + 0.31 * c), 0.45, 0.03 - 0.31 * sn);
            set(tip, s * (0.44 + 0.38 * c), 0.45, 0.03 - 0.38 * sn);
            set(th, s * (0.44 + 0.28 * c), 0.47, 0.0 - 0.28 * sn);
            set(hip, s * 0.08, -0.05, 0.0);
            set(kn, s * 0.09, -0.47, -0.04);
            set(an, s * 0.09, -0.88, 0.0);
            set(ft, s * 0.09, -0.93, -0.1);
        }
        let r = DQuat::from_rotation_y(yaw);
        KinectPositions::from_array(p.map(|x| x.map(|q| r * q + DVec3::new(0.2, 0.0, 2.5))))
    }

    fn bone_errors_deg(positions: &KinectPositions, rest: &RestPose) -> Vec<(String, f64)> {
        let pose = solve(positions, rest);
        let fk = pose.positions(rest);
        let mut out = Vec::new();
        for j in RigJoint::all() {
            let (Some(p), false) = (j.parent(), j.is_virtual()) else {
                continue;
            };
            let Some(k) = j.kinect() else { continue };
            let Some(a) = p.segment_start() else { continue };
            let measured = positions.get(k).unwrap() - positions.get(a).unwrap();
            if measured.length() <= 0.005 {
                continue; // too short to give a direction: not driven, by design
            }
            let rig = fk[j.0] - fk[p.0];
            out.push((
                j.name().to_string(),
                rig.angle_between(measured).to_degrees(),
            ));
        }
        out
    }

    #[test]
    fn forward_kinematics_reproduces_every_bone_direction() {
        for (yaw, bend) in [(0.0, 0.0), (0.7, 1.2), (-2.5, 0.4), (3.0, 1.5)] {
            let p = pose(yaw, bend);
            let mut est = RestEstimator::new(10);
            est.add(&p);
            let rest = est.estimate();
            for (name, err) in bone_errors_deg(&p, &rest) {
                assert!(
                    err < 1e-4,
                    "yaw {yaw} bend {bend}: {name} off by {err} degrees"
                );
            }
        }
    }

    #[test]
    fn the_measured_rest_makes_the_measured_pose_neutral() {
        // Measuring the pose itself, then solving it: the girdle and foot segments are at
        // rest, so their local rotations are the identity.
        let p = pose(0.0, 0.0);
        let mut est = RestEstimator::new(10);
        est.add(&p);
        let rest = est.estimate();
        let arm = p.get(K::ElbowLeft).unwrap() - p.get(K::ShoulderLeft).unwrap();
        assert!(
            (rest.lengths[RigJoint::from_name("LeftArm").unwrap().0] - arm.length()).abs() < 1e-9
        );
        let pose = solve(&p, &rest);
        for name in ["LHipJoint", "LeftShoulder", "RightShoulder", "LeftFoot"] {
            let j = RigJoint::from_name(name).unwrap();
            assert!(
                pose.local[j.0].angle_between(DQuat::IDENTITY) < 1e-6,
                "{name}"
            );
        }
        // Straight arms along ∓X: the upper arms hardly rotate from rest.
        let arm = RigJoint::from_name("LeftArm").unwrap();
        assert!(
            pose.global[arm.0]
                .angle_between(DQuat::IDENTITY)
                .to_degrees()
                < 6.0
        );
    }

    #[test]
    fn the_elbow_is_a_hinge_about_the_upper_arms_vertical_axis() {
        // Forearm bent forward by 90°: in the upper arm's frame the forearm rotated
        // about the (rest) vertical axis.
        let p = pose(0.0, std::f64::consts::FRAC_PI_2);
        let mut est = RestEstimator::new(1);
        est.add(&pose(0.0, 0.0));
        let rest = est.estimate();
        let s = solve(&p, &rest);
        let fore = RigJoint::from_name("LeftForeArm").unwrap();
        let (axis, angle) = s.local[fore.0].to_axis_angle();
        assert!(
            (angle.to_degrees() - 90.0).abs() < 1.0,
            "{}",
            angle.to_degrees()
        );
        assert!(axis.y.abs() > 0.99, "{axis}");
    }

    #[test]
    fn missing_joints_keep_the_parents_rotation_and_nite_fallbacks_work() {
        let mut arr = [None; 25];
        let full = pose(0.3, 0.5);
        for k in KinectJoint::ALL {
            arr[k.index()] = full.get(k);
        }
        arr[K::WristLeft.index()] = None;
        arr[K::HandTipLeft.index()] = None;
        arr[K::SpineBase.index()] = None;
        let p = KinectPositions::from_array(arr);
        let s = solve(&p, &RestPose::default());
        assert!(
            s.global
                .iter()
                .all(|q| q.is_finite() && (q.length() - 1.0).abs() < 1e-9)
        );
        let fb = RigJoint::from_name("LeftFingerBase").unwrap();
        assert!(!s.driven[fb.0]);
        assert!(s.local[fb.0].angle_between(DQuat::IDENTITY) < 1e-9);
        // SpineBase falls back to the middle of the hips.
        assert!(p.get(K::SpineBase).is_none());
        let sk = Skeleton::nite2();
        let body = Body {
            id: 1,
            joints: (0..sk.len())
                .map(|_| crate::skeleton::Joint::tracked(DVec3::new(0.1, 0.2, 2.0)))
                .collect(),
        };
        let kp = KinectPositions::of(&sk, &body);
        assert!(kp.get(K::SpineBase).is_some() && kp.get(K::WristLeft).is_some());
        let s = solve(&kp, &RestPose::default());
        assert!(s.global.iter().all(|q| q.is_finite()));
    }

    proptest::proptest! {
        /// Any pose (each joint moved up to 15 cm, turned any way): every rotation is a
        /// finite unit quaternion and forward kinematics points every bone where the
        /// positions do.
        #[test]
        fn any_pose_gives_unit_rotations_and_exact_directions(
            yaw in -3.2f64..3.2,
            bend in 0.0f64..2.5,
            jitter in proptest::collection::vec((-0.15f64..0.15, -0.15f64..0.15, -0.15f64..0.15), 25),
        ) {
            let base = pose(yaw, bend);
            let mut arr = [None; 25];
            for k in KinectJoint::ALL {
                let (x, y, z) = jitter[k.index()];
                arr[k.index()] = base.get(k).map(|p| p + DVec3::new(x, y, z));
            }
            let p = KinectPositions::from_array(arr);
            let mut est = RestEstimator::new(4);
            est.add(&pose(0.0, 0.0));
            let rest = est.estimate();
            let s = solve(&p, &rest);
            for q in s.global.iter().chain(s.local.iter()) {
                proptest::prop_assert!(q.is_finite() && (q.length() - 1.0).abs() < 1e-9);
            }
            for (name, err) in bone_errors_deg(&p, &rest) {
                proptest::prop_assert!(err < 1e-3, "{} off by {} degrees", name, err);
            }
        }
    }

    #[test]
    fn the_forearm_twist_is_shared_and_followed_through_a_half_turn() {
        // The left thumb turns about the forearm from forward through 180° and back to
        // 20°: the twist the hand gets is half of it, never wrapping to the other side.
        let rest = RestPose::default();
        let mut share = TwistShare::default();
        let (fore, hand) = (18, 19);
        let mut last: Option<f64> = None;
        for k in 0..=60 {
            let angle = (k as f64 * 6.0).min(190.0).to_radians();
            let mut arr = [None; 25];
            let base = pose(0.0, 0.0);
            for kj in KinectJoint::ALL {
                arr[kj.index()] = base.get(kj);
            }
            let wrist = arr[K::WristLeft.index()].unwrap();
            let thumb = DQuat::from_rotation_x(angle) * DVec3::new(0.0, 0.0, -0.04);
            arr[K::ThumbLeft.index()] = Some(wrist + thumb);
            let mut p = solve(&KinectPositions::from_array(arr), &rest);
            share.apply(&mut p, &rest);
            let (_, hand_twist) = swing_twist(p.local[hand], rest.directions[hand]);
            let (_, fore_twist) = swing_twist(p.local[fore], rest.directions[fore]);
            assert!(
                hand_twist.abs() <= std::f64::consts::FRAC_PI_2 + 1e-9,
                "{k}"
            );
            assert!((hand_twist - fore_twist).abs() < 1e-6, "{k}: shared evenly");
            if let Some(l) = last {
                assert!(
                    (hand_twist - l).abs() <= MAX_TWIST_STEP_RAD / 2.0 + 1e-9,
                    "{k}: no flip"
                );
            }
            last = Some(hand_twist);
        }
    }

    #[test]
    fn a_guessed_joint_turns_its_bone_slowly_and_a_guessed_pelvis_holds_the_legs() {
        let sk = Skeleton::kinect_v2();
        let body = |elbow: Option<DVec3>, pelvis_inferred: bool| {
            let p = pose(0.0, 0.5);
            let mut joints: Vec<crate::skeleton::Joint> = KinectJoint::ALL
                .iter()
                .map(|&k| crate::skeleton::Joint::tracked(p.get(k).unwrap()))
                .collect();
            if let Some(e) = elbow {
                let j = &mut joints[K::ElbowRight.index()];
                j.position = e;
                j.state = TrackingState::Inferred;
            }
            if pelvis_inferred {
                for k in [K::SpineBase, K::HipLeft, K::HipRight] {
                    joints[k.index()].state = TrackingState::Inferred;
                }
            }
            Body { id: 3, joints }
        };
        let arm = RigJoint::from_name("RightArm").unwrap().0;
        let mut r = BodyRetargeter::new(1);
        let first = r.update(&sk, &body(None, false)).global[arm];
        let dir = |r: &BodyRetargeter, q: DQuat| q * r.rest().directions[arm];
        // The inferred elbow jumps above the shoulder: the upper arm turns 10° toward it
        // (its twist, from the inferred elbow too, at most 10° more).
        let shoulder = pose(0.0, 0.5).get(K::ShoulderRight).unwrap();
        let guessed = Some(shoulder + DVec3::new(0.0, 0.3, 0.0));
        let second = r.update(&sk, &body(guessed, false)).global[arm];
        let step = dir(&r, first).angle_between(dir(&r, second));
        assert!(
            (step - MAX_GUESSED_STEP_RAD).abs() < 1e-6,
            "{}",
            step.to_degrees()
        );
        assert!(first.angle_between(second) < 2.0 * MAX_GUESSED_STEP_RAD);
        // Tracked again where it was: back at most 10° a frame, then exactly solved.
        let mut last = second;
        let mut frames = 0;
        loop {
            let now = r.update(&sk, &body(None, false)).global[arm];
            assert!(dir(&r, last).angle_between(dir(&r, now)) <= MAX_GUESSED_STEP_RAD + 1e-6);
            frames += 1;
            if now.angle_between(first) < 1e-9 {
                break;
            }
            last = now;
            assert!(frames < 10, "it catches up");
        }
        assert!(frames <= 2, "{frames} frames back to where it was");
        // A body whose first frame has tracked legs below an inferred pelvis: the legs
        // are not followed until they and the pelvis are tracked for 15 frames.
        let mut r = BodyRetargeter::new(1);
        r.update(&sk, &body(None, true));
        assert!(!r.legs_followed());
        for _ in 0..LEGS_TRACKED_FRAMES - 1 {
            r.update(&sk, &body(None, false));
        }
        assert!(!r.legs_followed());
        r.update(&sk, &body(None, false));
        assert!(r.legs_followed());
    }

    #[test]
    fn rig_names_cover_the_cmu_joint_map() {
        let map = crate::skeleton::JointMap::builtin_named("cmu").unwrap();
        for (name, k) in &map.joints {
            let j =
                RigJoint::from_name(name).unwrap_or_else(|| panic!("{name} missing from the rig"));
            assert_eq!(j.kinect(), Some(*k), "{name}");
        }
        // Every Kinect joint has a rig joint.
        for k in KinectJoint::ALL {
            assert!(RigJoint::at_kinect(k).is_some(), "{k}");
        }
    }
}
