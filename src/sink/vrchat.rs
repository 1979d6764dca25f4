//! VRChat's OSC trackers (VRChat listens on port 9000 once OSC is enabled in its Action
//! Menu): up to eight virtual trackers for its calibrated full-body IK.
//!
//! | address | arguments | meaning |
//! |---|---|---|
//! | `/tracking/trackers/N/position` | `f x, f y, f z` | world position, metres, Unity axes, floor at y = 0, scaled to the avatar |
//! | `/tracking/trackers/N/rotation` | `f x, f y, f z` | world rotation as Unity Euler angles in degrees (Z, then X, then Y) |
//!
//! Trackers (`trackers`, any subset, numbers fixed so that VRChat's calibration keeps
//! them apart): 1 `hip` (pelvis, Hips rotation), 2 `chest` (between SpineMid and
//! SpineShoulder, chest rotation), 3 `left_foot` / 4 `right_foot` (ankles, foot
//! rotation), 5 `left_knee` / 6 `right_knee` (knees, thigh rotation), 7 `left_elbow` /
//! 8 `right_elbow` (elbows, upper-arm rotation as VRChat asks), and `head`
//! (`/tracking/trackers/head/...`, at Kinect's Neck joint, the base of the skull, where
//! VRChat expects the head bone's root and where the VMC Head bone sits; head
//! rotation), which VRChat uses to align the tracking space.
//!
//! Positions: floor at y = 0; horizontally relative to where the pelvis was first seen
//! (`origin = "centred"`, the default) or in the sensor's space (`origin = "sensor"`,
//! the performer 2–3 m in front of the origin). VRChat still has to align its
//! tracking space with the player: press "Auto-center OSC Trackers" (OSC menu) or send
//! the `head` tracker. Legs (`legs`): knee and foot trackers are left out while Kinect
//! only infers the legs (a seated performer), see [`VrchatOptions::legs`]. Rotations come from [`crate::post::retarget`]
//! (T-pose = zero rotation).
//!
//! VRChat expects 1.0 = 1 m at the user's real height: with `avatar_height_m` set,
//! positions are scaled by `avatar_height_m` / the performer's measured stature (the
//! rest pose's head joint above the soles plus 10 cm to the crown).

use super::osc::{Arg, Message, Packets};
use super::vmc::Legs;
use super::{Coordinates, FrameView, SchemaEncoder};
use crate::post::calibration::PerformerControls;
use crate::post::retarget::{BodyRetargeter, RestPose, RigJoint, hold_legs, rest_hip_height};
use crate::settings::KeyError;
use crate::skeleton::KinectJoint as K;
use glam::{DQuat, DVec3, EulerRot};
use serde::{Deserialize, Serialize};

/// `[sink.vrchat]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VrchatOptions {
    /// Which trackers to send: `hip`, `chest`, `left_foot`, `right_foot`, `left_knee`,
    /// `right_knee`, `left_elbow`, `right_elbow`, `head`.
    pub trackers: Vec<String>,
    /// The user's height as set in VRChat, metres; 0 = send the performer's real size.
    pub avatar_height_m: f64,
    /// `centred` (default): horizontal positions relative to where the pelvis was first
    /// seen, so the trackers start around the origin; `sensor`: the sensor's own space
    /// (the performer is about 2–3 m from the origin). Either way, press "Auto-center OSC
    /// Trackers" in VRChat's OSC menu, or send the `head` tracker, which VRChat aligns
    /// with its own head.
    pub origin: String,
    /// `auto` (default): knee and foot trackers are sent while Kinect tracks the legs
    /// and left out while it only infers them (a seated performer); `follow`: always,
    /// a joint Kinect only infers placed by the rig's pose (whose guessed bones turn at
    /// most 10° a frame) rather than at the tracker's guess, which jumps; `rest`: always
    /// at the legs' rest pose under the pelvis; `omit`: never.
    pub legs: String,
}

impl Default for VrchatOptions {
    fn default() -> VrchatOptions {
        VrchatOptions {
            trackers: TRACKERS[..8].iter().map(|t| t.name.to_string()).collect(),
            avatar_height_m: 0.0,
            origin: "centred".into(),
            legs: "auto".into(),
        }
    }
}

impl VrchatOptions {
    pub(crate) fn validate(&self, prefix: &str) -> Result<(), KeyError> {
        for (i, t) in self.trackers.iter().enumerate() {
            if !TRACKERS.iter().any(|d| d.name == t) {
                let names = TRACKERS
                    .iter()
                    .map(|d| d.name)
                    .collect::<Vec<_>>()
                    .join(", ");
                return Err(KeyError::new(
                    format!("{prefix}.trackers[{i}]"),
                    format!("{t:?}"),
                    format!("one of {names}"),
                ));
            }
        }
        if !(self.avatar_height_m.is_finite()
            && (self.avatar_height_m == 0.0 || (0.3..=5.0).contains(&self.avatar_height_m)))
        {
            return Err(KeyError::new(
                format!("{prefix}.avatar_height_m"),
                self.avatar_height_m,
                "0 (real size) or a height of 0.3..5 m",
            ));
        }
        if !matches!(self.origin.as_str(), "centred" | "centered" | "sensor") {
            return Err(KeyError::new(
                format!("{prefix}.origin"),
                format!("{:?}", self.origin),
                "centred or sensor",
            ));
        }
        Legs::validate(prefix, &self.legs).map(drop)
    }
}

/// One VRChat tracker: its name, address number, where it sits, whose rotation it takes.
#[derive(Debug, Clone, Copy)]
pub struct TrackerDef {
    /// Name in `trackers`.
    pub name: &'static str,
    /// Address segment (`1`..`8`, `head`).
    pub address: &'static str,
    /// Its position: the midpoint of these two Kinect joints (the same twice for a joint).
    pub at: (K, K),
    /// The rig joint whose global rotation it takes.
    pub rotation_of: &'static str,
}

/// Every tracker moodcast can send.
pub const TRACKERS: [TrackerDef; 9] = [
    TrackerDef {
        name: "hip",
        address: "1",
        at: (K::SpineBase, K::SpineBase),
        rotation_of: "Hips",
    },
    TrackerDef {
        name: "chest",
        address: "2",
        at: (K::SpineMid, K::SpineShoulder),
        rotation_of: "Spine",
    },
    TrackerDef {
        name: "left_foot",
        address: "3",
        at: (K::AnkleLeft, K::AnkleLeft),
        rotation_of: "LeftFoot",
    },
    TrackerDef {
        name: "right_foot",
        address: "4",
        at: (K::AnkleRight, K::AnkleRight),
        rotation_of: "RightFoot",
    },
    TrackerDef {
        name: "left_knee",
        address: "5",
        at: (K::KneeLeft, K::KneeLeft),
        rotation_of: "LeftUpLeg",
    },
    TrackerDef {
        name: "right_knee",
        address: "6",
        at: (K::KneeRight, K::KneeRight),
        rotation_of: "RightUpLeg",
    },
    TrackerDef {
        name: "left_elbow",
        address: "7",
        at: (K::ElbowLeft, K::ElbowLeft),
        rotation_of: "LeftArm",
    },
    TrackerDef {
        name: "right_elbow",
        address: "8",
        at: (K::ElbowRight, K::ElbowRight),
        rotation_of: "RightArm",
    },
    TrackerDef {
        name: "head",
        address: "head",
        at: (K::Neck, K::Neck),
        rotation_of: "Neck1",
    },
];

/// Unity Euler angles (degrees; Unity applies Z, then X, then Y) of a Unity-space
/// rotation.
pub fn unity_euler_deg(q: DQuat) -> DVec3 {
    let (y, x, z) = q.to_euler(EulerRot::YXZ);
    DVec3::new(x.to_degrees(), y.to_degrees(), z.to_degrees())
}

/// The performer's stature from a rest pose: head joint above the soles plus 10 cm.
pub fn stature_m(rest: &RestPose) -> f64 {
    let p = rest.positions();
    let head = RigJoint::from_name("Head").map_or(0.0, |j| p[j.0].y);
    let sole = p.iter().map(|q| q.y).fold(f64::INFINITY, f64::min);
    head - sole + 0.10
}

struct Tracker {
    def: TrackerDef,
    rig: usize,
    position: Message,
    rotation: Message,
}

/// Encoder of the VRChat trackers (one body).
pub struct VrchatEncoder {
    avatar_height_m: f64,
    trackers: Vec<Tracker>,
    retarget: BodyRetargeter,
    centred: bool,
    legs: Legs,
    origin: Option<(u32, DVec3)>,
    /// The performer's calibrations and recentres, when followed.
    performer: Option<std::sync::Arc<PerformerControls>>,
}

impl VrchatEncoder {
    /// The encoder for validated `options`.
    pub fn new(options: &VrchatOptions) -> VrchatEncoder {
        let zero = [Arg::Float(0.0); 3];
        let trackers = TRACKERS
            .iter()
            .filter(|d| options.trackers.iter().any(|t| t == d.name))
            .map(|d| Tracker {
                def: *d,
                rig: RigJoint::from_name(d.rotation_of).map_or(0, |j| j.0),
                position: Message::new(
                    &format!("/tracking/trackers/{}/position", d.address),
                    &zero,
                )
                .expect("ASCII"),
                rotation: Message::new(
                    &format!("/tracking/trackers/{}/rotation", d.address),
                    &zero,
                )
                .expect("ASCII"),
            })
            .collect();
        VrchatEncoder {
            avatar_height_m: options.avatar_height_m,
            trackers,
            retarget: BodyRetargeter::new(super::vmc::CALIBRATION_FRAMES),
            centred: options.origin != "sensor",
            legs: Legs::from_name(&options.legs).unwrap_or(Legs::Auto),
            origin: None,
            performer: None,
        }
    }
}

/// True for the knee and foot trackers.
fn is_leg(def: &TrackerDef) -> bool {
    matches!(
        def.at.0,
        K::KneeLeft | K::KneeRight | K::AnkleLeft | K::AnkleRight
    )
}

impl SchemaEncoder for VrchatEncoder {
    fn attach_performer(&mut self, controls: std::sync::Arc<PerformerControls>) {
        self.performer = Some(controls);
    }

    fn encode(&mut self, view: &FrameView<'_>, out: &mut Packets) {
        let Some(&b) = view.bodies.first() else {
            return;
        };
        let body = &view.frame.bodies[b];
        let calibration = self.performer.as_ref().and_then(|p| p.body(body.id));
        let t = view.frame.time_us;
        let mut pose =
            *self
                .retarget
                .update_calibrated(view.skeleton, body, calibration.as_ref(), t);
        let (send_legs, held) = match self.legs {
            Legs::Auto => (self.retarget.legs_followed(), false),
            Legs::Follow => (true, false),
            Legs::Rest => (true, true),
            Legs::Omit => (false, false),
        };
        if held {
            hold_legs(&mut pose);
        }
        let rest = self.retarget.rest();
        let calibrated = self.performer.as_ref().and_then(|p| p.body(body.id));
        // After a calibration (a recentre) the world's floor is at 0 (its origin under the
        // performer): this sink's own fade out as the world's fade in.
        let floor = match (rest.floor_y, calibrated) {
            (Some(f), None) if !held => f,
            (Some(f), Some(c)) if !held => f * c.own_floor_weight(t),
            (_, None) => pose.root.y - rest_hip_height(rest),
            (_, Some(c)) => pose.root.y - c.hip_height(rest_hip_height(rest), t),
        };
        let origin = match self.origin {
            Some((id, o)) if id == body.id => o,
            _ => {
                self.origin = Some((body.id, pose.root));
                pose.root
            }
        };
        let origin = match calibrated {
            Some(c) => origin * c.own_origin_weight(t),
            None => origin,
        };
        let shift = if self.centred {
            DVec3::new(origin.x, floor, origin.z)
        } else {
            DVec3::new(0.0, floor, 0.0)
        };
        let scale = if self.avatar_height_m > 0.0 {
            self.avatar_height_m / stature_m(rest).max(0.5)
        } else {
            1.0
        };
        let positions = crate::post::retarget::KinectPositions::of(view.skeleton, body);
        // The rig's own leg joints (the pose through the rest pose's bones): every leg
        // joint where the legs are held, and where followed each leg joint the tracker
        // only guesses. The retarget turns a guessed bone at most
        // `MAX_GUESSED_STEP_RAD` a frame; the guess itself jumps (Rec01's inferred knees
        // and feet moved up to 0.48 m in a frame as the tracker sent them).
        let fk = send_legs.then(|| pose.positions(rest));
        let unity = Coordinates::Unity;
        for t in &mut self.trackers {
            if is_leg(&t.def) && !send_legs {
                continue;
            }
            let (a, c) = t.def.at;
            let at = |k: K| match (&fk, RigJoint::at_kinect(k)) {
                (Some(fk), Some(j)) if is_leg(&t.def) && (held || !positions.is_reliable(k)) => {
                    Some(fk[j.0])
                }
                _ => positions.get(k),
            };
            let (Some(pa), Some(pc)) = (at(a), at(c)) else {
                continue;
            };
            let p = unity.apply((pa + pc) * 0.5 - shift) * scale;
            t.position
                .set_f32s(0, &[p.x as f32, p.y as f32, p.z as f32]);
            out.push(&t.position);
            let e = unity_euler_deg(unity.apply_rotation(pose.global[t.rig]));
            t.rotation
                .set_f32s(0, &[e.x as f32, e.y as f32, e.z as f32]);
            out.push(&t.rotation);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_toml_shows_the_default_trackers() {
        let text = include_str!("../../config/default.toml");
        let line = text
            .lines()
            .find_map(|l| l.trim().strip_prefix("# trackers = "))
            .expect("default.toml shows the vrchat trackers");
        let list = &line[..=line.find(']').unwrap()];
        let shown: Vec<String> =
            toml::from_str::<toml::Table>(&format!("t = {list}")).unwrap()["t"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap().to_string())
                .collect();
        assert_eq!(shown, VrchatOptions::default().trackers);
    }

    /// Unity's `Quaternion.Euler(x, y, z)`: z about Z, then x about X, then y about Y.
    fn unity_quaternion_euler(d: DVec3) -> DQuat {
        let r = |axis: DVec3, deg: f64| DQuat::from_axis_angle(axis, deg.to_radians());
        r(DVec3::Y, d.y) * r(DVec3::X, d.x) * r(DVec3::Z, d.z)
    }

    #[test]
    fn euler_angles_follow_unitys_order() {
        for d in [
            DVec3::new(10.0, 20.0, 30.0),
            DVec3::new(-45.0, 170.0, -5.0),
            DVec3::new(80.0, -90.0, 60.0),
        ] {
            let q = unity_quaternion_euler(d);
            let back = unity_quaternion_euler(unity_euler_deg(q));
            assert!(q.angle_between(back) < 1e-6, "{d}");
        }
    }

    #[test]
    fn unknown_trackers_and_heights_are_rejected_with_their_key() {
        let o = VrchatOptions {
            trackers: vec!["hip".into(), "tail".into()],
            ..VrchatOptions::default()
        };
        let e = o.validate("sink[2].vrchat").unwrap_err();
        assert_eq!(e.key, "sink[2].vrchat.trackers[1]");
        let o = VrchatOptions {
            avatar_height_m: 17.0,
            ..VrchatOptions::default()
        };
        assert_eq!(o.validate("s").unwrap_err().key, "s.avatar_height_m");
        assert!(
            (stature_m(&RestPose::default()) - 1.75).abs() < 0.15,
            "{}",
            stature_m(&RestPose::default())
        );
    }
}
