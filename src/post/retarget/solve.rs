//! Rotations from positions: [`solve`], the pose it gives ([`RigPose`]) and [`swing_twist`].

use super::positions::KinectPositions;
use super::rig::{RIG, RIG_JOINT_COUNT, RestPose, RigJoint};
use crate::skeleton::KinectJoint as K;
use glam::{DMat3, DQuat, DVec3};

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
