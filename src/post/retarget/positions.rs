//! Joint positions of one body looked up by Kinect joint ([`KinectPositions`]).

use crate::skeleton::KinectJoint as K;
use crate::skeleton::{Body, KinectJoint, Skeleton, TrackingState};
use glam::DVec3;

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

    pub(super) fn tracked(&self, k: KinectJoint) -> bool {
        self.tracked[k.index()]
    }

    /// True when `k` is tracked, or derived from joints that are all tracked.
    pub fn is_reliable(&self, k: KinectJoint) -> bool {
        self.reliable[k.index()]
    }

    /// The vector from `a` to `b`, when both exist and are at least 5 mm apart.
    pub(super) fn segment(&self, a: KinectJoint, b: KinectJoint) -> Option<DVec3> {
        let d = self.get(b)? - self.get(a)?;
        (d.length() > 0.005).then_some(d)
    }
}
