//! Keeping the performer's action in the arms (DESIGN.md: "posture and gains learned on
//! one action may only bend the input's own path"): after the transfer, each wrist is
//! kept within a slack of where the input's wrist is relative to its shoulder, by
//! two-bone IK (shoulder fixed, the elbow bending as it did), the hand turned with the
//! forearm.

use crate::skeleton::{KinectJoint, Skeleton};
use crate::style::v2::feet::{Leg, two_bone_ik};
use glam::{DQuat, DVec3};

/// How far the styled wrist may be from the input's, relative to its shoulder, metres.
/// Chosen by the three protocols of issue 20 (action kept, leave one action out, a new
/// performer): 0.20 m cost leave-one-action-out 1 of 38 and the new performer 13 of 72;
/// 0.25 m costs neither; 0.28 m breaks more arms. A spread-relative slack (k × the arm's
/// own motion) kept more arms but cost up to 15 of 38 and 36 of 72.
pub const ARM_SLACK_M: f64 = 0.25;

/// How far the slot's turn limit may leave a styled wrist from the input's, relative to
/// its shoulder, metres: beyond, the live stage keeps the arm again after the limit
/// (`BodyEngine::after_turn_limit`). The arms are kept at [`ARM_SLACK_M`] before it;
/// 0.28 m stays under the action-kept judge's 0.3 m and leaves the IK's slowed elbow
/// alone in all but the largest lags (keeping them only before the limit let wrists lag
/// to p95 0.304 m; only after it, the IK swung Rec01's elbow 33° in a frame).
pub const LIMITED_ARM_SLACK_M: f64 = 0.28;

/// The two-bone chains shoulder → elbow → wrist of `skeleton` (a [`Leg`]: its `hip` is
/// the shoulder, `knee` the elbow, `ankle` the wrist, `below_ankle` the hand's joints).
pub fn arms_of(skeleton: &Skeleton) -> Vec<Leg> {
    use KinectJoint as K;
    [
        (K::ShoulderLeft, K::ElbowLeft, K::WristLeft),
        (K::ShoulderRight, K::ElbowRight, K::WristRight),
    ]
    .iter()
    .filter_map(|&(s, e, w)| Leg::chain(skeleton, s, e, w))
    .collect()
}

/// Pulls the wrist of `arm` in the styled positions `p` back to within `slack_m` metres
/// of `input_reach` (the input's wrist minus its shoulder, world metres), measured from
/// the styled shoulder; the hand's joints turn with the forearm. Returns true when it
/// moved.
pub fn keep_arm(p: &mut [DVec3], arm: &Leg, input_reach: DVec3, slack_m: f64) -> bool {
    if !input_reach.is_finite() {
        return false;
    }
    let reach = p[arm.ankle] - p[arm.hip];
    let d = reach - input_reach;
    let len = d.length();
    if !len.is_finite() || len <= slack_m {
        return false;
    }
    let target = p[arm.hip] + input_reach + d * (slack_m / len);
    let (elbow, wrist) = two_bone_ik(p[arm.hip], p[arm.knee], p[arm.ankle], target);
    // The hand rides on the forearm, as on a skinned rig: its joints turn with the
    // forearm's turn (not only its shift), so the hand keeps its pose on the forearm.
    let turn = match (
        (p[arm.ankle] - p[arm.knee]).try_normalize(),
        (wrist - elbow).try_normalize(),
    ) {
        (Some(a), Some(b)) => DQuat::from_rotation_arc(a, b),
        _ => DQuat::IDENTITY,
    };
    let old_wrist = p[arm.ankle];
    for &u in &arm.below_ankle {
        p[u] = wrist + turn * (p[u] - old_wrist);
    }
    p[arm.knee] = elbow;
    p[arm.ankle] = wrist;
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinect_arm_positions() -> (Skeleton, Vec<DVec3>) {
        let sk = Skeleton::kinect_v2();
        let mut p = vec![DVec3::new(0.0, 1.0, 2.0); sk.len()];
        let at = |k: KinectJoint| sk.kinect_index(k).unwrap();
        p[at(KinectJoint::ShoulderRight)] = DVec3::new(-0.2, 1.4, 2.0);
        p[at(KinectJoint::ElbowRight)] = DVec3::new(-0.25, 1.12, 2.0);
        p[at(KinectJoint::WristRight)] = DVec3::new(-0.27, 0.87, 2.0);
        p[at(KinectJoint::HandRight)] = DVec3::new(-0.28, 0.8, 2.0);
        (sk, p)
    }

    #[test]
    fn both_kinect_arms_are_found_with_the_hand_below_the_wrist() {
        let sk = Skeleton::kinect_v2();
        let arms = arms_of(&sk);
        assert_eq!(arms.len(), 2);
        let right = &arms[1];
        assert_eq!(
            right.ankle,
            sk.kinect_index(KinectJoint::WristRight).unwrap()
        );
        assert!(
            right
                .below_ankle
                .contains(&sk.kinect_index(KinectJoint::HandRight).unwrap())
        );
    }

    #[test]
    fn a_wrist_raised_past_the_slack_comes_back_to_it_with_its_bones_kept() {
        let (sk, input) = kinect_arm_positions();
        let arm = arms_of(&sk).remove(1);
        let reach = input[arm.ankle] - input[arm.hip];
        // Styled: the forearm lifted to the head, 0.5 m from the input's wrist.
        let mut p = input.clone();
        p[arm.ankle] = DVec3::new(-0.05, 1.3, 2.0);
        p[arm.knee] = DVec3::new(-0.25, 1.12, 2.0);
        let (upper, fore) = (
            p[arm.hip].distance(p[arm.knee]),
            p[arm.knee].distance(p[arm.ankle]),
        );
        assert!(keep_arm(&mut p, &arm, reach, ARM_SLACK_M));
        let d = (p[arm.ankle] - p[arm.hip]).distance(reach);
        assert!((d - ARM_SLACK_M).abs() < 1e-6, "{d}");
        assert!((p[arm.hip].distance(p[arm.knee]) - upper).abs() < 1e-9);
        assert!((p[arm.knee].distance(p[arm.ankle]) - fore).abs() < 1e-6);
        // Within the slack: untouched.
        let mut q = input.clone();
        q[arm.ankle] += DVec3::new(0.05, 0.05, 0.0);
        let before = q.clone();
        assert!(!keep_arm(&mut q, &arm, reach, ARM_SLACK_M));
        assert_eq!(q, before);
        // A reach that is not finite changes nothing.
        assert!(!keep_arm(&mut p, &arm, DVec3::NAN, ARM_SLACK_M));
    }
}
