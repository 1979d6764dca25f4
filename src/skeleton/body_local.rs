//! The body-local frame in which styles are applied (DESIGN.md, "Coordinates"):
//! origin below the pelvis on the world's horizontal plane (so the pelvis height stays a
//! channel of its own), X along the hip line from the left hip to the right hip, Y world
//! up, heading (yaw only) taken from the hips. A performer facing the sensor has the
//! same axes as the world (X to the sensor's left, Z away from the sensor).

use super::{Body, KinectJoint, Skeleton};
use glam::{DQuat, DVec3};

/// The position of the joint of `body` that stands for `k`, if mapped and finite.
fn finite_position(skeleton: &Skeleton, body: &Body, k: KinectJoint) -> Option<DVec3> {
    skeleton
        .kinect_index(k)
        .and_then(|i| body.joints.get(i))
        .map(|j| j.position)
        .filter(|p| p.is_finite())
}

/// A rigid yaw-plus-translation transform from body-local to world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyFrame {
    /// World position of the local origin: the pelvis' horizontal position at height 0, m.
    pub origin: DVec3,
    /// Heading: rotation about world Y from local to world, radians.
    pub yaw: f64,
}

impl BodyFrame {
    /// The identity frame (local = world).
    pub const IDENTITY: BodyFrame = BodyFrame {
        origin: DVec3::ZERO,
        yaw: 0.0,
    };

    /// The pelvis position of `body`: the skeleton's SpineBase, or the midpoint of the
    /// hips when the skeleton has no SpineBase (NiTE2). `None` when those joints are
    /// missing or non-finite.
    pub fn pelvis(skeleton: &Skeleton, body: &Body) -> Option<DVec3> {
        let pos = |k| finite_position(skeleton, body, k);
        pos(KinectJoint::SpineBase).or_else(|| {
            let (l, r) = (pos(KinectJoint::HipLeft)?, pos(KinectJoint::HipRight)?);
            Some((l + r) * 0.5)
        })
    }

    /// The frame of `body` from its pelvis and hips. `None` when the hips are missing,
    /// non-finite, or (nearly) vertical above each other so that no heading exists.
    pub fn from_body(skeleton: &Skeleton, body: &Body) -> Option<BodyFrame> {
        let left = finite_position(skeleton, body, KinectJoint::HipLeft)?;
        let right = finite_position(skeleton, body, KinectJoint::HipRight)?;
        let pelvis = Self::pelvis(skeleton, body)?;
        Self::from_hips(pelvis, left, right)
    }

    /// The frame from a pelvis and two hip positions (world, metres).
    pub fn from_hips(pelvis: DVec3, hip_left: DVec3, hip_right: DVec3) -> Option<BodyFrame> {
        let d = hip_right - hip_left;
        let horizontal = (d.x * d.x + d.z * d.z).sqrt();
        // NaN fails this test too.
        if horizontal.is_nan() || horizontal <= 1e-6 {
            return None;
        }
        // R_y(yaw) * (1, 0, 0) = (cos, 0, -sin) must point along the hip line.
        let yaw = (-d.z).atan2(d.x);
        Some(BodyFrame {
            origin: DVec3::new(pelvis.x, 0.0, pelvis.z),
            yaw,
        })
    }

    /// Rotation from local to world.
    pub fn rotation(&self) -> DQuat {
        DQuat::from_rotation_y(self.yaw)
    }

    /// World point -> body-local point.
    pub fn to_local(&self, world: DVec3) -> DVec3 {
        DQuat::from_rotation_y(-self.yaw) * (world - self.origin)
    }

    /// Body-local point -> world point.
    pub fn to_world(&self, local: DVec3) -> DVec3 {
        self.rotation() * local + self.origin
    }

    /// The same mapping with both rotations made once, for loops over a body's joints
    /// (each [`BodyFrame::to_local`] / [`BodyFrame::to_world`] call builds its rotation
    /// from the yaw: a sine and a cosine).
    pub fn transform(&self) -> BodyTransform {
        BodyTransform {
            origin: self.origin,
            to_world: self.rotation(),
            to_local: DQuat::from_rotation_y(-self.yaw),
        }
    }
}

/// A [`BodyFrame`] with its rotations precomputed ([`BodyFrame::transform`]); the same
/// results as the frame's own methods.
#[derive(Debug, Clone, Copy)]
pub struct BodyTransform {
    origin: DVec3,
    to_world: DQuat,
    to_local: DQuat,
}

impl BodyTransform {
    /// World point -> body-local point.
    pub fn to_local(&self, world: DVec3) -> DVec3 {
        self.to_local * (world - self.origin)
    }

    /// Body-local point -> world point.
    pub fn to_world(&self, local: DVec3) -> DVec3 {
        self.to_world * local + self.origin
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    #[test]
    fn a_performer_facing_the_sensor_has_world_axes() {
        // Facing the sensor (-Z): the left hip is at the sensor's right, -X.
        let f = BodyFrame::from_hips(
            DVec3::new(0.3, 0.9, 2.0),
            DVec3::new(0.2, 0.9, 2.0),
            DVec3::new(0.4, 0.9, 2.0),
        )
        .unwrap();
        assert!(f.yaw.abs() < 1e-12);
        let p = f.to_local(DVec3::new(0.3, 1.5, 2.1));
        assert!((p - DVec3::new(0.0, 1.5, 0.1)).length() < 1e-12);
    }

    #[test]
    fn local_and_world_are_inverse_for_any_heading() {
        for k in 0..16 {
            let a = k as f64 * 0.4 - 3.0;
            let (l, r) = (
                DVec3::new(1.0 - 0.1 * a.cos(), 0.95, -2.0 + 0.1 * a.sin()),
                DVec3::new(1.0 + 0.1 * a.cos(), 0.95, -2.0 - 0.1 * a.sin()),
            );
            let f = BodyFrame::from_hips((l + r) * 0.5, l, r).unwrap();
            // The hip line is local +X.
            let lr = f.to_local(r) - f.to_local(l);
            assert!((lr.normalize() - DVec3::X).length() < 1e-9, "{lr}");
            let p = DVec3::new(0.3, -1.2, 7.0);
            assert!((f.to_world(f.to_local(p)) - p).length() < 1e-12);
            assert!((f.to_local(f.to_world(p)) - p).length() < 1e-12);
        }
    }

    #[test]
    fn missing_or_degenerate_hips_give_no_frame() {
        let sk = Skeleton::kinect_v2();
        let mut body = Body {
            id: 0,
            joints: vec![Joint::default(); 25],
        };
        body.joints[KinectJoint::HipLeft.index()].position = DVec3::new(0.0, 1.0, 0.0);
        body.joints[KinectJoint::HipRight.index()].position = DVec3::new(0.0, 0.5, 0.0);
        assert!(BodyFrame::from_body(&sk, &body).is_none());
        body.joints[KinectJoint::HipRight.index()].position = DVec3::new(f64::NAN, 0.5, 0.0);
        assert!(BodyFrame::from_body(&sk, &body).is_none());
        body.joints.truncate(3);
        assert!(BodyFrame::from_body(&sk, &body).is_none());
    }
}
