//! Stand-ins for the joints a source does not track, derived from the joints it does, so
//! that every live source gets the style (issue 21): OSCeleton and NiTE send 15 joints and
//! no pelvis, no spine top, no wrists and no feet, and a body without a tracked pelvis
//! would pass through unstyled in every frame.
//!
//! Each stand-in is made only while the source lacks the joint (not tracked, or not
//! finite: a tracker's own guess, an inferred joint, keeps its rating, so that a seated
//! performer's inferred legs stay inferred) and every joint it is made from is reliable;
//! it is then as reliable as they are: tracked, with the least of their confidences. What a stand-in is made from follows the layouts the trackers imply:
//! - the pelvis (SpineBase) midway between the hips, as OSCeleton's `waist` and NiTE's
//!   hip joints place it;
//! - the spine top (SpineShoulder) midway between the shoulders;
//! - a wrist [`WRIST_TO_HAND_M`] back from the hand along the forearm (OpenNI's hand is
//!   the palm);
//! - a foot [`ANKLE_TO_FOOT_M`] ahead of the ankle in the direction the hips face, and
//!   [`ANKLE_ABOVE_FOOT_M`] below it.

use crate::skeleton::{Joint, KinectJoint, Skeleton, TrackingState};
use glam::DVec3;

/// Wrist to the middle of the hand, metres (Kinect v2's median on the bundled recordings
/// is 0.07–0.09 m).
pub const WRIST_TO_HAND_M: f64 = 0.08;

/// Ankle to the foot joint, horizontally, metres (Kinect v2's foot joint sits at the
/// ball of the foot).
pub const ANKLE_TO_FOOT_M: f64 = 0.12;

/// How far the foot joint is below the ankle, metres.
pub const ANKLE_ABOVE_FOOT_M: f64 = 0.05;

/// How one joint's stand-in is made (skeleton joint indices).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rule {
    /// Midway between `a` and `b`.
    Midway { a: usize, b: usize },
    /// [`WRIST_TO_HAND_M`] back from `hand` toward `elbow`.
    Wrist { elbow: usize, hand: usize },
    /// Ahead of `ankle` as the hips `left` → `right` face.
    Foot {
        ankle: usize,
        left: usize,
        right: usize,
    },
}

impl Rule {
    fn sources(self) -> [usize; 3] {
        match self {
            Rule::Midway { a, b } => [a, b, b],
            Rule::Wrist { elbow, hand } => [elbow, hand, hand],
            Rule::Foot { ankle, left, right } => [ankle, left, right],
        }
    }

    fn position(self, joints: &[Joint]) -> Option<DVec3> {
        let p = |j: usize| joints[j].position;
        match self {
            Rule::Midway { a, b } => Some((p(a) + p(b)) * 0.5),
            Rule::Wrist { elbow, hand } => {
                let forearm = p(hand) - p(elbow);
                let len = forearm.length();
                (len > 2.0 * WRIST_TO_HAND_M).then(|| p(hand) - forearm * (WRIST_TO_HAND_M / len))
            }
            Rule::Foot { ankle, left, right } => {
                let across = p(right) - p(left);
                let right_dir = DVec3::new(across.x, 0.0, across.z).try_normalize()?;
                // Right-handed, Y up: up × right is the way the body faces.
                let forward = DVec3::Y.cross(right_dir);
                Some(p(ankle) + forward * ANKLE_TO_FOOT_M - DVec3::Y * ANKLE_ABOVE_FOOT_M)
            }
        }
    }
}

/// The stand-ins a skeleton can get, made once per stage.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Derivations {
    /// (joint, rule), parents before children (the pelvis and spine before the limbs).
    rules: Vec<(usize, Rule)>,
}

impl Derivations {
    /// The stand-ins `skeleton` can get: every rule whose joints it maps.
    pub fn of(skeleton: &Skeleton) -> Derivations {
        use KinectJoint as K;
        let at = |k: K| skeleton.kinect_index(k);
        let mut rules = Vec::new();
        let mut push = |joint: Option<usize>, rule: Option<Rule>| {
            if let (Some(j), Some(r)) = (joint, rule) {
                rules.push((j, r));
            }
        };
        let midway = |a: K, b: K| {
            Some(Rule::Midway {
                a: at(a)?,
                b: at(b)?,
            })
        };
        push(at(K::SpineBase), midway(K::HipLeft, K::HipRight));
        push(
            at(K::SpineShoulder),
            midway(K::ShoulderLeft, K::ShoulderRight),
        );
        for (wrist, elbow, hand) in [
            (K::WristLeft, K::ElbowLeft, K::HandLeft),
            (K::WristRight, K::ElbowRight, K::HandRight),
        ] {
            let rule = (|| {
                Some(Rule::Wrist {
                    elbow: at(elbow)?,
                    hand: at(hand)?,
                })
            })();
            push(at(wrist), rule);
        }
        for (foot, ankle) in [(K::FootLeft, K::AnkleLeft), (K::FootRight, K::AnkleRight)] {
            let rule = (|| {
                Some(Rule::Foot {
                    ankle: at(ankle)?,
                    left: at(K::HipLeft)?,
                    right: at(K::HipRight)?,
                })
            })();
            push(at(foot), rule);
        }
        Derivations { rules }
    }

    /// Gives each joint of `joints` that the source lacks (not tracked or not finite)
    /// and that has a rule its stand-in, when the joints it is made from are reliable
    /// (see the module doc). Returns how many it made. Allocates nothing.
    pub fn apply(&self, joints: &mut [Joint]) -> usize {
        let mut made = 0;
        for &(joint, rule) in &self.rules {
            let j = joints[joint];
            if j.state != TrackingState::NotTracked && j.position.is_finite() {
                continue;
            }
            let sources = rule.sources();
            if !sources.iter().all(|&s| joints[s].is_reliable()) {
                continue;
            }
            let Some(position) = rule.position(joints) else {
                continue;
            };
            let confidence = sources
                .iter()
                .map(|&s| joints[s].confidence)
                .fold(1.0f32, f32::min);
            joints[joint] = Joint {
                position,
                orientation: None,
                confidence,
                state: TrackingState::Tracked,
            };
            made += 1;
        }
        made
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An OSCeleton-like body: the 15 joints OSCeleton sends tracked, the rest not
    /// tracked at the origin, facing the camera (−z).
    fn osceleton_body(sk: &Skeleton) -> Vec<Joint> {
        use KinectJoint as K;
        let mut j = vec![Joint::default(); sk.len()];
        let mut set = |k: K, p: DVec3| j[sk.kinect_index(k).unwrap()] = Joint::tracked(p);
        set(K::Head, DVec3::new(0.0, 1.7, 2.0));
        set(K::Neck, DVec3::new(0.0, 1.5, 2.0));
        set(K::SpineMid, DVec3::new(0.0, 1.2, 2.0));
        set(K::ShoulderLeft, DVec3::new(-0.2, 1.45, 2.0));
        set(K::ShoulderRight, DVec3::new(0.2, 1.45, 2.0));
        set(K::ElbowLeft, DVec3::new(-0.25, 1.15, 2.0));
        set(K::ElbowRight, DVec3::new(0.25, 1.15, 2.0));
        set(K::HandLeft, DVec3::new(-0.27, 0.85, 2.0));
        set(K::HandRight, DVec3::new(0.27, 0.85, 2.0));
        set(K::HipLeft, DVec3::new(-0.1, 0.95, 2.0));
        set(K::HipRight, DVec3::new(0.1, 0.95, 2.0));
        set(K::KneeLeft, DVec3::new(-0.1, 0.5, 2.0));
        set(K::KneeRight, DVec3::new(0.1, 0.5, 2.0));
        set(K::AnkleLeft, DVec3::new(-0.1, 0.08, 2.0));
        set(K::AnkleRight, DVec3::new(0.1, 0.08, 2.0));
        j
    }

    #[test]
    fn an_osceleton_body_gets_a_tracked_pelvis_spine_top_wrists_and_feet() {
        use KinectJoint as K;
        let sk = Skeleton::kinect_v2();
        let d = Derivations::of(&sk);
        let mut j = osceleton_body(&sk);
        assert_eq!(d.apply(&mut j), 6);
        let at = |j: &[Joint], k: K| j[sk.kinect_index(k).unwrap()];
        let pelvis = at(&j, K::SpineBase);
        assert_eq!(pelvis.state, TrackingState::Tracked);
        assert!(pelvis.position.distance(DVec3::new(0.0, 0.95, 2.0)) < 1e-12);
        assert!(
            at(&j, K::SpineShoulder)
                .position
                .distance(DVec3::new(0.0, 1.45, 2.0))
                < 1e-12
        );
        let wrist = at(&j, K::WristRight).position;
        let hand = at(&j, K::HandRight).position;
        assert!((wrist.distance(hand) - WRIST_TO_HAND_M).abs() < 1e-12);
        assert!(wrist.y > hand.y, "the wrist is above the hanging hand");
        // Facing the camera: the feet are ahead of the ankles, toward it (−z), lower.
        let foot = at(&j, K::FootLeft).position;
        let ankle = at(&j, K::AnkleLeft).position;
        assert!(
            (ankle.z - foot.z - ANKLE_TO_FOOT_M).abs() < 1e-12,
            "{foot} {ankle}"
        );
        assert!((ankle.y - foot.y - ANKLE_ABOVE_FOOT_M).abs() < 1e-12);
        // Made again: nothing left to make.
        assert_eq!(d.apply(&mut j), 0);
    }

    #[test]
    fn a_stand_in_needs_reliable_sources_and_never_replaces_a_reliable_joint() {
        use KinectJoint as K;
        let sk = Skeleton::kinect_v2();
        let d = Derivations::of(&sk);
        let mut j = osceleton_body(&sk);
        let hip = sk.kinect_index(K::HipLeft).unwrap();
        j[hip].state = TrackingState::Inferred;
        // A tracker's own guess of a joint is kept.
        let wrist = sk.kinect_index(K::WristLeft).unwrap();
        j[wrist] = Joint {
            state: TrackingState::Inferred,
            confidence: 0.5,
            ..Joint::tracked(DVec3::new(-0.3, 0.9, 2.0))
        };
        let guess = j[wrist];
        let spine_base = sk.kinect_index(K::SpineBase).unwrap();
        let own = Joint::tracked(DVec3::new(0.0, 0.9, 2.0));
        d.apply(&mut j);
        // Without the left hip: no pelvis and no feet.
        assert_eq!(j[spine_base].state, TrackingState::NotTracked);
        assert_eq!(
            j[sk.kinect_index(K::FootLeft).unwrap()].state,
            TrackingState::NotTracked
        );
        assert_eq!(j[wrist], guess);
        let mut k = osceleton_body(&sk);
        k[spine_base] = own;
        d.apply(&mut k);
        assert_eq!(k[spine_base], own);
    }
}
