//! What keeps the solved rotations humane: the forearm twist shared with the hand
//! ([`TwistShare`]) and the limits on guessed joints ([`GuessLimit`]).

use super::positions::KinectPositions;
use super::rig::{RIG, RIG_JOINT_COUNT, RestPose, RigJoint};
use super::solve::{RigPose, swing_twist};
use crate::skeleton::KinectJoint;
use crate::skeleton::glitch::turn_toward;
use glam::DQuat;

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
