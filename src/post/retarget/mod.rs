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

mod follow;
mod limits;
mod positions;
mod rest;
mod rig;
mod solve;

pub use follow::BodyRetargeter;
pub use limits::{
    GuessLimit, MAX_CATCH_UP_STEP_RAD, MAX_GUESSED_STEP_RAD, MAX_TRACKED_TWIST_STEP_RAD,
    MAX_TWIST_STEP_RAD, TwistShare,
};
pub use positions::KinectPositions;
pub use rest::{
    LEG_JOINTS, LEGS_TRACKED_FRAMES, RestEstimator, hold_legs, legs_tracked, pelvis_tracked,
    rest_hip_height, rest_of_clip,
};
pub use rig::{RIG_JOINT_COUNT, RestPose, RigJoint};
pub use solve::{RigPose, solve, swing_twist};

#[cfg(test)]
mod tests {
    use super::rig::RIG;
    use super::*;
    use crate::skeleton::{Body, KinectJoint, KinectJoint as K, Skeleton, TrackingState};
    use glam::{DQuat, DVec3};

    /// The rig's two sides are one table: every left joint has a right twin whose parent
    /// is its parent's twin, at and aiming at the twin Kinect joints, at rest mirrored
    /// (x negated), with the same default length.
    #[test]
    fn the_rig_is_symmetric_and_parent_first() {
        let twin = |name: &str| {
            let n = name
                .replacen("Left", "Right", 1)
                .replacen("LHip", "RHip", 1)
                .replacen("LThumb", "RThumb", 1);
            RigJoint::from_name(&n).unwrap()
        };
        let kinect_twin = |k: Option<KinectJoint>| {
            k.map(|k| {
                let n = format!("{k:?}").replacen("Left", "Right", 1);
                KinectJoint::ALL
                    .into_iter()
                    .find(|j| format!("{j:?}") == n)
                    .unwrap()
            })
        };
        let rest = RestPose::default();
        let mut lefts = 0;
        for (i, def) in RIG.iter().enumerate() {
            assert!(def.parent.is_none_or(|p| p < i), "{}", def.name);
            if !(def.name.starts_with("Left") || def.name.starts_with('L')) {
                continue;
            }
            lefts += 1;
            let r = twin(def.name);
            let rd = &RIG[r.0];
            let twin_or_self = |p: usize| {
                let n = RIG[p].name;
                if n.starts_with("Left") || n.starts_with('L') {
                    twin(n).0
                } else {
                    p
                }
            };
            assert_eq!(def.parent.map(twin_or_self), rd.parent, "{}", def.name);
            assert_eq!(kinect_twin(def.at), rd.at, "{}", def.name);
            assert_eq!(kinect_twin(def.aim), rd.aim, "{}", def.name);
            let (a, b) = (rest.directions[i], rest.directions[r.0]);
            assert!(
                (a - DVec3::new(-b.x, b.y, b.z)).length() < 1e-12,
                "{}",
                def.name
            );
            assert_eq!(rest.lengths[i], rest.lengths[r.0], "{}", def.name);
        }
        assert_eq!(lefts, 13);
    }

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
