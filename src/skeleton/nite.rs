//! The NiTE2 skeleton: 15 joints in `nite::JointType` order (NiTE 2.2 `NiteEnums.h`).

use super::KinectJoint;

/// One of the 15 NiTE2 joints, numbered as `NiteJointType`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum NiteJoint {
    Head = 0,
    Neck = 1,
    LeftShoulder = 2,
    RightShoulder = 3,
    LeftElbow = 4,
    RightElbow = 5,
    LeftHand = 6,
    RightHand = 7,
    Torso = 8,
    LeftHip = 9,
    RightHip = 10,
    LeftKnee = 11,
    RightKnee = 12,
    LeftFoot = 13,
    RightFoot = 14,
}

/// Number of NiTE2 joints.
pub const NITE_JOINT_COUNT: usize = 15;

impl NiteJoint {
    /// All joints in `NiteJointType` order.
    pub const ALL: [NiteJoint; NITE_JOINT_COUNT] = [
        NiteJoint::Head,
        NiteJoint::Neck,
        NiteJoint::LeftShoulder,
        NiteJoint::RightShoulder,
        NiteJoint::LeftElbow,
        NiteJoint::RightElbow,
        NiteJoint::LeftHand,
        NiteJoint::RightHand,
        NiteJoint::Torso,
        NiteJoint::LeftHip,
        NiteJoint::RightHip,
        NiteJoint::LeftKnee,
        NiteJoint::RightKnee,
        NiteJoint::LeftFoot,
        NiteJoint::RightFoot,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn from_index(i: usize) -> Option<NiteJoint> {
        Self::ALL.get(i).copied()
    }

    /// NiTE's name without the `JOINT_` prefix, in CamelCase (`"LeftShoulder"`).
    pub fn name(self) -> &'static str {
        use NiteJoint::*;
        match self {
            Head => "Head",
            Neck => "Neck",
            LeftShoulder => "LeftShoulder",
            RightShoulder => "RightShoulder",
            LeftElbow => "LeftElbow",
            RightElbow => "RightElbow",
            LeftHand => "LeftHand",
            RightHand => "RightHand",
            Torso => "Torso",
            LeftHip => "LeftHip",
            RightHip => "RightHip",
            LeftKnee => "LeftKnee",
            RightKnee => "RightKnee",
            LeftFoot => "LeftFoot",
            RightFoot => "RightFoot",
        }
    }

    /// Parent joint (Torso is the root), as OpenNI/NiTE sample code draws the skeleton.
    /// Joints are listed in an order where some parents come later (Torso is 8), so the
    /// NiTE skeleton is built without the parent-first check.
    pub fn parent(self) -> Option<NiteJoint> {
        use NiteJoint::*;
        Some(match self {
            Torso => return None,
            Neck => Torso,
            Head => Neck,
            LeftShoulder | RightShoulder => Neck,
            LeftElbow => LeftShoulder,
            RightElbow => RightShoulder,
            LeftHand => LeftElbow,
            RightHand => RightElbow,
            LeftHip | RightHip => Torso,
            LeftKnee => LeftHip,
            RightKnee => RightHip,
            LeftFoot => LeftKnee,
            RightFoot => RightKnee,
        })
    }

    /// The Kinect v2 joint at the same place on the body. NiTE's neck sits between the
    /// shoulders (Kinect's SpineShoulder is close; we keep Neck for OSCeleton parity),
    /// its torso is mid-spine, its hand is the palm and its foot is the ankle.
    pub fn kinect(self) -> KinectJoint {
        use NiteJoint::*;
        match self {
            Head => KinectJoint::Head,
            Neck => KinectJoint::Neck,
            LeftShoulder => KinectJoint::ShoulderLeft,
            RightShoulder => KinectJoint::ShoulderRight,
            LeftElbow => KinectJoint::ElbowLeft,
            RightElbow => KinectJoint::ElbowRight,
            LeftHand => KinectJoint::HandLeft,
            RightHand => KinectJoint::HandRight,
            Torso => KinectJoint::SpineMid,
            LeftHip => KinectJoint::HipLeft,
            RightHip => KinectJoint::HipRight,
            LeftKnee => KinectJoint::KneeLeft,
            RightKnee => KinectJoint::KneeRight,
            LeftFoot => KinectJoint::AnkleLeft,
            RightFoot => KinectJoint::AnkleRight,
        }
    }
}
