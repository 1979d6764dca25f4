//! The Kinect v2 body joint set: 25 joints in the SDK's `JointType` order, with the SDK's
//! names and the parent of each joint in the SDK's bone hierarchy (SpineBase is the root).

use super::BodyPart;

/// One of the 25 Kinect v2 joints, numbered as the SDK's `JointType`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[repr(u8)]
pub enum KinectJoint {
    SpineBase = 0,
    SpineMid = 1,
    Neck = 2,
    Head = 3,
    ShoulderLeft = 4,
    ElbowLeft = 5,
    WristLeft = 6,
    HandLeft = 7,
    ShoulderRight = 8,
    ElbowRight = 9,
    WristRight = 10,
    HandRight = 11,
    HipLeft = 12,
    KneeLeft = 13,
    AnkleLeft = 14,
    FootLeft = 15,
    HipRight = 16,
    KneeRight = 17,
    AnkleRight = 18,
    FootRight = 19,
    SpineShoulder = 20,
    HandTipLeft = 21,
    ThumbLeft = 22,
    HandTipRight = 23,
    ThumbRight = 24,
}

/// Number of Kinect v2 joints.
pub const KINECT_JOINT_COUNT: usize = 25;

impl KinectJoint {
    /// All joints in SDK order (index = `JointType` value).
    pub const ALL: [KinectJoint; KINECT_JOINT_COUNT] = [
        KinectJoint::SpineBase,
        KinectJoint::SpineMid,
        KinectJoint::Neck,
        KinectJoint::Head,
        KinectJoint::ShoulderLeft,
        KinectJoint::ElbowLeft,
        KinectJoint::WristLeft,
        KinectJoint::HandLeft,
        KinectJoint::ShoulderRight,
        KinectJoint::ElbowRight,
        KinectJoint::WristRight,
        KinectJoint::HandRight,
        KinectJoint::HipLeft,
        KinectJoint::KneeLeft,
        KinectJoint::AnkleLeft,
        KinectJoint::FootLeft,
        KinectJoint::HipRight,
        KinectJoint::KneeRight,
        KinectJoint::AnkleRight,
        KinectJoint::FootRight,
        KinectJoint::SpineShoulder,
        KinectJoint::HandTipLeft,
        KinectJoint::ThumbLeft,
        KinectJoint::HandTipRight,
        KinectJoint::ThumbRight,
    ];

    /// Index in SDK order (0..25).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The joint with SDK index `i`, if `i < 25`.
    pub fn from_index(i: usize) -> Option<KinectJoint> {
        Self::ALL.get(i).copied()
    }

    /// The SDK name (`"SpineBase"`, `"HandTipLeft"`, ...).
    pub fn name(self) -> &'static str {
        use KinectJoint::*;
        match self {
            SpineBase => "SpineBase",
            SpineMid => "SpineMid",
            Neck => "Neck",
            Head => "Head",
            ShoulderLeft => "ShoulderLeft",
            ElbowLeft => "ElbowLeft",
            WristLeft => "WristLeft",
            HandLeft => "HandLeft",
            ShoulderRight => "ShoulderRight",
            ElbowRight => "ElbowRight",
            WristRight => "WristRight",
            HandRight => "HandRight",
            HipLeft => "HipLeft",
            KneeLeft => "KneeLeft",
            AnkleLeft => "AnkleLeft",
            FootLeft => "FootLeft",
            HipRight => "HipRight",
            KneeRight => "KneeRight",
            AnkleRight => "AnkleRight",
            FootRight => "FootRight",
            SpineShoulder => "SpineShoulder",
            HandTipLeft => "HandTipLeft",
            ThumbLeft => "ThumbLeft",
            HandTipRight => "HandTipRight",
            ThumbRight => "ThumbRight",
        }
    }

    /// Looks a joint up by its SDK name (exact, case-sensitive).
    pub fn from_name(name: &str) -> Option<KinectJoint> {
        Self::ALL.iter().copied().find(|j| j.name() == name)
    }

    /// Parent in the SDK's bone hierarchy; `None` for the root, SpineBase.
    pub fn parent(self) -> Option<KinectJoint> {
        use KinectJoint::*;
        Some(match self {
            SpineBase => return None,
            SpineMid => SpineBase,
            SpineShoulder => SpineMid,
            Neck => SpineShoulder,
            Head => Neck,
            ShoulderLeft => SpineShoulder,
            ElbowLeft => ShoulderLeft,
            WristLeft => ElbowLeft,
            HandLeft => WristLeft,
            HandTipLeft => HandLeft,
            ThumbLeft => WristLeft,
            ShoulderRight => SpineShoulder,
            ElbowRight => ShoulderRight,
            WristRight => ElbowRight,
            HandRight => WristRight,
            HandTipRight => HandRight,
            ThumbRight => WristRight,
            HipLeft => SpineBase,
            KneeLeft => HipLeft,
            AnkleLeft => KneeLeft,
            FootLeft => AnkleLeft,
            HipRight => SpineBase,
            KneeRight => HipRight,
            AnkleRight => KneeRight,
            FootRight => AnkleRight,
        })
    }

    /// Which part of the body the joint belongs to.
    pub fn part(self) -> BodyPart {
        use KinectJoint::*;
        match self {
            SpineBase | SpineMid | SpineShoulder => BodyPart::Trunk,
            Neck | Head => BodyPart::Head,
            ShoulderLeft | ElbowLeft | WristLeft | HandLeft | HandTipLeft | ThumbLeft => {
                BodyPart::ArmLeft
            }
            ShoulderRight | ElbowRight | WristRight | HandRight | HandTipRight | ThumbRight => {
                BodyPart::ArmRight
            }
            HipLeft | KneeLeft | AnkleLeft | FootLeft => BodyPart::LegLeft,
            HipRight | KneeRight | AnkleRight | FootRight => BodyPart::LegRight,
        }
    }

    /// The mirror-image joint (left <-> right); centre joints map to themselves.
    pub fn mirror(self) -> KinectJoint {
        use KinectJoint::*;
        match self {
            ShoulderLeft => ShoulderRight,
            ElbowLeft => ElbowRight,
            WristLeft => WristRight,
            HandLeft => HandRight,
            HandTipLeft => HandTipRight,
            ThumbLeft => ThumbRight,
            HipLeft => HipRight,
            KneeLeft => KneeRight,
            AnkleLeft => AnkleRight,
            FootLeft => FootRight,
            ShoulderRight => ShoulderLeft,
            ElbowRight => ElbowLeft,
            WristRight => WristLeft,
            HandRight => HandLeft,
            HandTipRight => HandTipLeft,
            ThumbRight => ThumbLeft,
            HipRight => HipLeft,
            KneeRight => KneeLeft,
            AnkleRight => AnkleLeft,
            FootRight => FootLeft,
            centre => centre,
        }
    }
}

impl std::fmt::Display for KinectJoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_and_names_round_trip() {
        for (i, j) in KinectJoint::ALL.iter().enumerate() {
            assert_eq!(j.index(), i);
            assert_eq!(KinectJoint::from_name(j.name()), Some(*j));
            assert_eq!(KinectJoint::from_index(i), Some(*j));
        }
        assert_eq!(KinectJoint::from_index(25), None);
    }

    #[test]
    fn every_joint_reaches_the_root() {
        for j in KinectJoint::ALL {
            let mut cur = j;
            let mut steps = 0;
            while let Some(p) = cur.parent() {
                cur = p;
                steps += 1;
                assert!(steps < 25);
            }
            assert_eq!(cur, KinectJoint::SpineBase);
        }
    }

    #[test]
    fn mirror_is_an_involution_and_keeps_the_parent_structure() {
        for j in KinectJoint::ALL {
            assert_eq!(j.mirror().mirror(), j);
            assert_eq!(j.parent().map(KinectJoint::mirror), j.mirror().parent());
        }
    }
}
