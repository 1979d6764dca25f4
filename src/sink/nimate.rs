//! Delicode NI mate's skeleton format, for its Blender add-on ("Delicode NI mate Tools",
//! default port 7000), which moves (or creates) the Blender objects named after each
//! address.
//!
//! | address | arguments | meaning |
//! |---|---|---|
//! | `Head`, `Neck`, `Torso`, `Left_Shoulder`, `Left_Elbow`, `Left_Hand`, `Left_Hip`, `Left_Knee`, `Left_Foot`, `Right_...` | `f x, f y, f z` (+ `f qw, f qx, f qy, f qz` with `orientation = true`) | one joint |
//! | `/NI_mate_sync` | `i seq` | the frame is complete (the add-on applies it) |
//!
//! As NI mate sends them, joint addresses have no leading `/` (the add-on names objects
//! after the address as is); `slash = true` adds one for receivers that insist on OSC
//! 1.0 addresses (python-osc does). With `user_suffix = true` every address gets
//! `_<body id>` (NI mate's multi-user naming), otherwise one body is sent.
//!
//! Positions: metres × `scale` in the sensor's axes (Y up, Z away from the sensor), which
//! the add-on turns into Blender's Z-up as `(x, −z, y)` and multiplies by 10. Joints map
//! from Kinect v2 as NiTE's do (NiTE's foot is the ankle, its torso SpineMid).
//! Orientations are the rig's global rotations relative to the T-pose
//! ([`crate::post::retarget`]) of the bone leaving each joint; the add-on builds a
//! Blender quaternion from the four floats as `(−a, b, −d, c)`, so moodcast sends the
//! conjugate, `w, −x, −y, −z`, which it turns into the rotation's Blender form.
//!
//! The add-on reads one message per datagram and drops bundles, so this schema sends
//! plain messages unless `bundles = true`.

use super::osc::{Arg, Message, Packets};
use super::{FrameView, SchemaEncoder, joint_position};
use crate::post::retarget::{BodyRetargeter, RigJoint};
use crate::settings::KeyError;
use crate::skeleton::KinectJoint as K;
use serde::{Deserialize, Serialize};

/// `[sink.nimate]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NimateOptions {
    /// Prefix joint addresses with `/` (NI mate itself does not).
    pub slash: bool,
    /// Send location and orientation (7 floats) instead of location only (3 floats).
    pub orientation: bool,
    /// Append `_<body id>` to every joint address (and send every selected body).
    pub user_suffix: bool,
    /// Multiplier on positions (metres × scale).
    pub scale: f64,
}

impl Default for NimateOptions {
    fn default() -> NimateOptions {
        NimateOptions {
            slash: false,
            orientation: false,
            user_suffix: false,
            scale: 1.0,
        }
    }
}

impl NimateOptions {
    pub(crate) fn validate(&self, prefix: &str) -> Result<(), KeyError> {
        super::validate_scale(prefix, self.scale)
    }
}

/// NI mate's joint names, the Kinect v2 joint each stands at, and the rig joint whose
/// rotation it sends.
pub const JOINTS: [(&str, K, &str); 15] = [
    ("Head", K::Head, "Neck1"),
    ("Neck", K::Neck, "Neck"),
    ("Torso", K::SpineMid, "Spine"),
    ("Right_Shoulder", K::ShoulderRight, "RightArm"),
    ("Left_Shoulder", K::ShoulderLeft, "LeftArm"),
    ("Right_Elbow", K::ElbowRight, "RightForeArm"),
    ("Left_Elbow", K::ElbowLeft, "LeftForeArm"),
    ("Right_Hand", K::HandRight, "RightHand"),
    ("Left_Hand", K::HandLeft, "LeftHand"),
    ("Right_Hip", K::HipRight, "RightUpLeg"),
    ("Left_Hip", K::HipLeft, "LeftUpLeg"),
    ("Right_Knee", K::KneeRight, "RightLeg"),
    ("Left_Knee", K::KneeLeft, "LeftLeg"),
    ("Right_Foot", K::AnkleRight, "RightFoot"),
    ("Left_Foot", K::AnkleLeft, "LeftFoot"),
];

/// The messages of one body id.
struct BodyMessages {
    id: u32,
    joints: Vec<Message>,
    retarget: BodyRetargeter,
    last_seen_seq: u64,
}

/// Encoder of the NI mate schema.
pub struct NimateEncoder {
    options: NimateOptions,
    bodies: Vec<BodyMessages>,
    rig: [usize; 15],
    sync: Message,
}

/// At most this many body ids keep their messages (the oldest unseen is reused).
const MAX_BODIES: usize = 16;

impl NimateEncoder {
    /// The encoder for validated `options`.
    pub fn new(options: &NimateOptions) -> NimateEncoder {
        let mut rig = [0; 15];
        for (slot, (_, _, r)) in rig.iter_mut().zip(JOINTS.iter()) {
            *slot = RigJoint::from_name(r).map_or(0, |j| j.0);
        }
        NimateEncoder {
            options: options.clone(),
            bodies: Vec::with_capacity(MAX_BODIES),
            rig,
            sync: Message::new("/NI_mate_sync", &[Arg::Int(0)]).expect("ASCII"),
        }
    }

    fn messages_for(&self, id: u32) -> BodyMessages {
        let floats = if self.options.orientation { 7 } else { 3 };
        let args = vec![Arg::Float(0.0); floats];
        let joints = JOINTS
            .iter()
            .map(|(name, _, _)| {
                let slash = if self.options.slash { "/" } else { "" };
                let address = if self.options.user_suffix {
                    format!("{slash}{name}_{id}")
                } else {
                    format!("{slash}{name}")
                };
                Message::new(&address, &args).expect("ASCII address")
            })
            .collect();
        BodyMessages {
            id,
            joints,
            retarget: BodyRetargeter::new(super::vmc::CALIBRATION_FRAMES),
            last_seen_seq: 0,
        }
    }

    /// The slot of body `id`, made (or recycled from the longest unseen body) if new.
    fn slot(&mut self, id: u32, seq: u64) -> usize {
        let key = if self.options.user_suffix { id } else { 0 };
        if let Some(i) = self.bodies.iter().position(|b| b.id == key) {
            self.bodies[i].last_seen_seq = seq;
            return i;
        }
        let fresh = self.messages_for(key);
        if self.bodies.len() < MAX_BODIES {
            self.bodies.push(fresh);
            let i = self.bodies.len() - 1;
            self.bodies[i].last_seen_seq = seq;
            return i;
        }
        let oldest = (0..self.bodies.len())
            .min_by_key(|&i| self.bodies[i].last_seen_seq)
            .unwrap_or(0);
        self.bodies[oldest] = fresh;
        self.bodies[oldest].last_seen_seq = seq;
        oldest
    }
}

impl SchemaEncoder for NimateEncoder {
    fn encode(&mut self, view: &FrameView<'_>, out: &mut Packets) {
        if view.end {
            return; // NI mate has no lost event.
        }
        let count = if self.options.user_suffix {
            view.bodies.len()
        } else {
            view.bodies.len().min(1)
        };
        for &b in &view.bodies[..count] {
            let body = &view.frame.bodies[b];
            let slot = self.slot(body.id, view.frame.seq);
            let scale = self.options.scale;
            let orientation = self.options.orientation;
            let entry = &mut self.bodies[slot];
            let global = if orientation {
                entry.retarget.update(view.skeleton, body).global
            } else {
                [glam::DQuat::IDENTITY; crate::post::retarget::RIG_JOINT_COUNT]
            };
            for (k, (_, kinect, _)) in JOINTS.iter().enumerate() {
                let p = match view.skeleton.kinect_index(*kinect) {
                    Some(j) => joint_position(view, b, j),
                    // No head-top joint (Bandai BVH): derived beyond the neck.
                    None if *kinect == K::Head => super::derived_head(view, b),
                    None => None,
                };
                let Some(p) = p else {
                    continue;
                };
                let msg = &mut entry.joints[k];
                let p = p * scale;
                msg.set_f32s(0, &[p.x as f32, p.y as f32, p.z as f32]);
                if orientation {
                    let q = view.coordinates.apply_rotation(global[self.rig[k]]);
                    msg.set_f32s(3, &[q.w as f32, -q.x as f32, -q.y as f32, -q.z as f32]);
                }
                out.push(msg);
            }
        }
        self.sync.set_i32(0, (view.frame.seq & 0x7fff_ffff) as i32);
        out.push(&self.sync);
    }
}

#[cfg(test)]
mod tests {
    use glam::{DQuat, DVec3};

    /// What the NI mate Blender add-on does with the seven floats: location
    /// `(x, -z, y)`, quaternion `(-a, b, -d, c)` as (w, x, y, z).
    fn addon(floats: [f64; 7]) -> (DVec3, DQuat) {
        let [x, y, z, a, b, c, d] = floats;
        (DVec3::new(x, -z, y), DQuat::from_xyzw(b, -d, c, -a))
    }

    #[test]
    fn the_addon_turns_what_is_sent_into_the_blender_rotation() {
        // The Blender-space rotation of a sensor-space rotation: axes (x, y, z) -> (x, -z, y).
        let to_blender = |v: DVec3| DVec3::new(v.x, -v.z, v.y);
        for (axis, angle) in [
            (DVec3::X, 0.5),
            (DVec3::new(0.3, 0.9, -0.2).normalize(), 2.0),
            (DVec3::Z, -1.0),
        ] {
            let q = DQuat::from_axis_angle(axis, angle);
            let sent = [0.0, 0.0, 0.0, q.w, -q.x, -q.y, -q.z];
            let (_, blender) = addon(sent);
            let v = DVec3::new(0.2, -0.4, 0.9);
            assert!(
                (blender * to_blender(v) - to_blender(q * v)).length() < 1e-12,
                "{axis} {angle}"
            );
        }
    }
}
