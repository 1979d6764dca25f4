//! The rig: its joints (one table, each side written once), [`RigJoint`], and the rest pose.

use crate::skeleton::KinectJoint;
use glam::DVec3;

/// Number of rig joints.
pub const RIG_JOINT_COUNT: usize = 32;

/// How a rig joint's segment finds its rest direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Rest {
    /// A fixed T-pose direction.
    Fixed(DVec3),
    /// Measured from the performer (this is the default before any measurement).
    Measured(DVec3),
}

/// One joint of the rig table.
#[derive(Debug, Clone, Copy)]
pub(super) struct RigDef {
    pub(super) name: &'static str,
    pub(super) parent: Option<usize>,
    /// The Kinect joint it sits at; `None` for a virtual joint (at its parent's place).
    pub(super) at: Option<KinectJoint>,
    /// The Kinect joint its segment aims at; `None` for a leaf.
    pub(super) aim: Option<KinectJoint>,
    pub(super) rest: Rest,
    /// A twist reference: the direction from the first to the second Kinect joint, and
    /// its rest direction (perpendicular to the segment's rest direction).
    pub(super) twist: Option<(KinectJoint, KinectJoint, DVec3)>,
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
const RIGHT: DVec3 = v(1.0, 0.0, 0.0);

/// A joint at `at` (`None`: virtual) whose segment aims at `aim`, without a twist reference.
const fn seg(
    name: &'static str,
    parent: usize,
    at: Option<KinectJoint>,
    aim: Option<KinectJoint>,
    rest: Rest,
) -> RigDef {
    RigDef {
        name,
        parent: Some(parent),
        at,
        aim,
        rest,
        twist: None,
    }
}

impl RigDef {
    /// The same joint with the twist reference `from` → `to`, at rest along `rest`.
    const fn twist(mut self, from: KinectJoint, to: KinectJoint, rest: DVec3) -> RigDef {
        self.twist = Some((from, to, rest));
        self
    }
}

/// What differs between the performer's left and right side: the joint names, the Kinect
/// joints, and which way +X points (−1 on the left: the rest pose faces −Z with the
/// performer's right along +X).
struct Side {
    /// Outward along X: −1 left, +1 right.
    out: f64,
    /// Hip joint, thigh, shin, foot, toes.
    leg: [&'static str; 5],
    /// Clavicle, upper arm, forearm, hand, finger base, finger tip, thumb base, thumb.
    arm: [&'static str; 8],
    hip: KinectJoint,
    knee: KinectJoint,
    ankle: KinectJoint,
    foot: KinectJoint,
    shoulder: KinectJoint,
    elbow: KinectJoint,
    wrist: KinectJoint,
    hand: KinectJoint,
    tip: KinectJoint,
    thumb: KinectJoint,
}

const SIDES: [Side; 2] = [
    Side {
        out: -1.0,
        leg: [
            "LHipJoint",
            "LeftUpLeg",
            "LeftLeg",
            "LeftFoot",
            "LeftToeBase",
        ],
        arm: [
            "LeftShoulder",
            "LeftArm",
            "LeftForeArm",
            "LeftHand",
            "LeftFingerBase",
            "LeftHandIndex1",
            "LThumbJoint",
            "LThumb",
        ],
        hip: K::HipLeft,
        knee: K::KneeLeft,
        ankle: K::AnkleLeft,
        foot: K::FootLeft,
        shoulder: K::ShoulderLeft,
        elbow: K::ElbowLeft,
        wrist: K::WristLeft,
        hand: K::HandLeft,
        tip: K::HandTipLeft,
        thumb: K::ThumbLeft,
    },
    Side {
        out: 1.0,
        leg: [
            "RHipJoint",
            "RightUpLeg",
            "RightLeg",
            "RightFoot",
            "RightToeBase",
        ],
        arm: [
            "RightShoulder",
            "RightArm",
            "RightForeArm",
            "RightHand",
            "RightFingerBase",
            "RightHandIndex1",
            "RThumbJoint",
            "RThumb",
        ],
        hip: K::HipRight,
        knee: K::KneeRight,
        ankle: K::AnkleRight,
        foot: K::FootRight,
        shoulder: K::ShoulderRight,
        elbow: K::ElbowRight,
        wrist: K::WristRight,
        hand: K::HandRight,
        tip: K::HandTipRight,
        thumb: K::ThumbRight,
    },
];

/// One leg, its hip joint's parent being the Hips (index 0) and its first joint at `at`.
const fn leg(s: &Side, at: usize) -> [RigDef; 5] {
    let (n, fixed) = (&s.leg, Rest::Fixed(DOWN));
    let hip = Rest::Measured(v(0.08 * s.out, -0.06, 0.0));
    [
        seg(n[0], 0, None, Some(s.hip), hip),
        seg(n[1], at, Some(s.hip), Some(s.knee), fixed).twist(s.knee, s.ankle, BACKWARD),
        seg(n[2], at + 1, Some(s.knee), Some(s.ankle), fixed).twist(s.ankle, s.foot, FORWARD),
        seg(
            n[3],
            at + 2,
            Some(s.ankle),
            Some(s.foot),
            Rest::Measured(v(0.0, -0.04, -0.1)),
        ),
        seg(n[4], at + 3, Some(s.foot), None, Rest::Fixed(FORWARD)),
    ]
}

/// One arm to the wrist, its clavicle's parent being Spine1 (index 12) and its first
/// joint at `at`.
const fn arm(s: &Side, at: usize) -> [RigDef; 3] {
    let (n, out) = (&s.arm, Rest::Fixed(v(s.out, 0.0, 0.0)));
    let clavicle = Rest::Measured(v(0.17 * s.out, -0.04, 0.0));
    [
        seg(n[0], 12, None, Some(s.shoulder), clavicle),
        seg(n[1], at, Some(s.shoulder), Some(s.elbow), out).twist(s.elbow, s.wrist, FORWARD),
        seg(n[2], at + 1, Some(s.elbow), Some(s.wrist), out),
    ]
}

/// One hand (wrist, fingers, thumb), the wrist joint at `at` (its parent, the forearm, at
/// `at - 1`).
const fn hand(s: &Side, at: usize) -> [RigDef; 5] {
    let (n, out) = (&s.arm, Rest::Fixed(v(s.out, 0.0, 0.0)));
    let thumb_base = Rest::Measured(v(0.03 * s.out, 0.0, -0.04));
    [
        seg(n[3], at - 1, Some(s.wrist), Some(s.hand), out).twist(s.wrist, s.thumb, FORWARD),
        seg(n[4], at, Some(s.hand), Some(s.tip), out),
        seg(n[5], at + 1, Some(s.tip), None, out),
        seg(n[6], at, None, Some(s.thumb), thumb_base),
        seg(n[7], at + 3, Some(s.thumb), None, Rest::Fixed(FORWARD)),
    ]
}

/// The trunk: Hips (0), then Spine (11), Spine1, Neck, Neck1, Head (15).
const HIPS: RigDef = RigDef {
    name: "Hips",
    parent: None,
    at: Some(K::SpineBase),
    aim: Some(K::SpineMid),
    rest: Rest::Fixed(UP),
    twist: Some((K::HipLeft, K::HipRight, RIGHT)),
};
const TRUNK: [RigDef; 5] = {
    let up = Rest::Fixed(UP);
    let spine = seg("Spine", 0, Some(K::SpineMid), Some(K::SpineShoulder), up);
    [
        spine.twist(K::ShoulderLeft, K::ShoulderRight, RIGHT),
        seg("Spine1", 11, Some(K::SpineShoulder), None, up),
        seg("Neck", 12, None, Some(K::Neck), up),
        seg("Neck1", 13, Some(K::Neck), Some(K::Head), up),
        seg("Head", 14, Some(K::Head), None, up),
    ]
};

/// Copies `part` into `rig` from index `at`.
const fn put<const N: usize>(
    mut rig: [RigDef; RIG_JOINT_COUNT],
    at: usize,
    part: [RigDef; N],
) -> [RigDef; RIG_JOINT_COUNT] {
    let mut i = 0;
    while i < N {
        rig[at + i] = part[i];
        i += 1;
    }
    rig
}

/// The rig, parent-first: Hips, the left leg (1–5), the right leg (6–10), the trunk
/// (11–15), the left arm (16–23), the right arm (24–31). Default rest directions of
/// measured segments are those of an average adult (metres, before normalising).
pub(super) const RIG: [RigDef; RIG_JOINT_COUNT] = {
    let rig = [HIPS; RIG_JOINT_COUNT];
    let rig = put(rig, 1, leg(&SIDES[0], 1));
    let rig = put(rig, 6, leg(&SIDES[1], 6));
    let rig = put(rig, 11, TRUNK);
    let rig = put(rig, 16, arm(&SIDES[0], 16));
    let rig = put(rig, 19, hand(&SIDES[0], 19));
    let rig = put(rig, 24, arm(&SIDES[1], 24));
    put(rig, 27, hand(&SIDES[1], 27))
};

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
    pub(super) fn segment_start(self) -> Option<KinectJoint> {
        RIG[self.0]
            .at
            .or_else(|| self.parent().and_then(|p| RIG[p.0].at))
    }

    /// The nearest ancestor that is not virtual.
    pub(super) fn reference(self) -> Option<RigJoint> {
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
