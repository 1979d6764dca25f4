//! A VMC protocol Performer (Virtual Motion Capture Protocol, Performer → Marionette,
//! receivers usually on port 39539): VSeeFace, Warudo, VNyan, Blender's VMC4B, Unity's
//! EVMC4U and Unreal's VMC4UE animate a VRM or humanoid avatar from it.
//!
//! Every sent frame, in one bundle (split over two datagrams: a full frame is about
//! 2 KB), in the order VirtualMotionCapture sends them:
//!
//! | address | arguments | meaning |
//! |---|---|---|
//! | `/VMC/Ext/OK` | `i loaded, i calibration state, i calibration mode, i tracking status` | the Marionette spec's availability (v2.7): 1 (a model is loaded); 0 uncalibrated (no body seen yet), 2 calibrating (the rest pose is being measured, [`CALIBRATION_FRAMES`]) or 3 calibrated; 0 normal mode; 1 tracking (a body in this frame) or 0 lost |
//! | `/VMC/Ext/T` | `f time` | seconds since the session start |
//! | `/VMC/Ext/Root/Pos` | `s "root", f px py pz, f qx qy qz qw` | the avatar root: the performer's floor position relative to where the body was first seen (`root_motion`), no rotation |
//! | `/VMC/Ext/Bone/Pos` | `s bone, f px py pz, f qx qy qz qw` | for each of the 22 Unity HumanBodyBones below: local position (the performer's rest offset from the parent bone; Hips: height above the floor) and local rotation relative to the T-pose |
//! | `/VMC/Ext/Blend/Val` | `s name, f value` | `Joy`, `Angry`, `Sorrow`: the one matching the emotion (happy, angry, sad) at the current intensity (clamped to 0..1); through a change of emotion both cross-fade with the style (each at its coefficient in the stage's mix, which the frame names), otherwise the others are 0 |
//! | `/VMC/Ext/Blend/Apply` | | apply the blendshapes |
//!
//! Bones: Hips, Spine, Chest, UpperChest, Neck, Head, Left/RightShoulder,
//! Left/RightUpperArm, Left/RightLowerArm, Left/RightHand, Left/RightUpperLeg,
//! Left/RightLowerLeg, Left/RightFoot, Left/RightToes. The rotations come from
//! [`crate::post::retarget`]: local rotations of a T-pose rig whose rest orientations
//! are all the identity, as in VRM's normalised humanoid, which is what VMC receivers
//! apply to. Space: Unity's, left-handed, Y up, metres: `(x, y, −z)` from moodcast's
//! world, quaternions `(−x, −y, z, w)`; a performer facing the sensor faces +Z.
//!
//! Positions (local, metres × `scale`, the performer's rest offsets, see [`PLACES`]):
//! receivers that set every bone's local position (EVMC4U's default
//! `BonePositionSynchronize`, Blender's VMC4B) get a humanoid chain of the performer's
//! proportions, every bone where the performer's is. Receivers that apply rotations
//! only (VSeeFace, and EVMC4U with `BonePositionSynchronize` off) keep their avatar's
//! own proportions: each rotation turns its bone from the T-pose, so the bone directions
//! are the performer's on any avatar. The forearm's twist is shared between LowerArm
//! and Hand ([`crate::post::retarget::TwistShare`]: the hand's twist stays within ±90°).
//!
//! Legs (`legs`, [`Legs`]): by default they follow the performer while Kinect tracks
//! them and are held in the rest pose (the Hips at standing height) while it only
//! infers them, as for a seated or upper-body performer.
//!
//! While a body is new, its rest pose (bone lengths, neutral girdle and foot directions,
//! floor) is measured over its first [`CALIBRATION_FRAMES`] frames and refined every
//! frame; after that it is frozen. With no body in view only `OK` (tracking status 0, so
//! a receiver can fall back to its idle pose), `T` and the blendshapes are sent, the face
//! neutral from the first such frame on; it fades back in over `face_fade_s` (the stream's
//! `style.crossfade_s`) when a body is in view again. When the
//! stream ends (file end, Ctrl-C, the tracker stopped) a last bundle sets the face
//! neutral at once and reports tracking lost: `/VMC/Ext/OK 1 3 0 0`, the blendshapes at
//! 0 and `/VMC/Ext/Blend/Apply`.

use super::osc::{Arg, Message, Packets};
use super::{Coordinates, FrameView, SchemaEncoder};
use crate::post::calibration::PerformerControls;
use crate::post::fingers::{Curls, finger_positions, finger_rotations};
use crate::post::retarget::{
    BodyRetargeter, RIG_JOINT_COUNT, RestPose, RigJoint, hold_legs, rest_hip_height,
};
use crate::settings::KeyError;
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// Frames over which a new body's rest pose is measured (2 s of Kinect v2).
pub const CALIBRATION_FRAMES: usize = 60;

/// `[sink.vmc]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VmcOptions {
    /// Move the avatar root with the performer (relative to where the body was first
    /// seen); `false` keeps it at the origin.
    pub root_motion: bool,
    /// Multiplier on every position sent (to fit an avatar smaller or larger than the
    /// performer).
    pub scale: f64,
    /// Send the emotion as `Joy` / `Angry` / `Sorrow` face blendshapes.
    pub blendshapes: bool,
    /// `auto` (default), `follow`, `rest` or `omit`: see [`Legs`].
    pub legs: String,
    /// Also send the 30 finger bones (`LeftThumbProximal` … `RightLittleDistal`), curled
    /// as each hand's state says ([`crate::post::fingers`]): open, closed, lasso.
    pub fingers: bool,
    /// Seconds over which the face fades back in when a body is in view again (it is
    /// neutral at once while none is): `moodcast stream` sets the style's `crossfade_s`. Not a key of the
    /// configuration file.
    #[serde(skip)]
    pub face_fade_s: f64,
}

impl Default for VmcOptions {
    fn default() -> VmcOptions {
        VmcOptions {
            root_motion: true,
            scale: 1.0,
            blendshapes: true,
            legs: "auto".into(),
            fingers: false,
            face_fade_s: 0.5,
        }
    }
}

impl VmcOptions {
    pub(crate) fn validate(&self, prefix: &str) -> Result<(), KeyError> {
        super::validate_scale(prefix, self.scale)?;
        Legs::validate(prefix, &self.legs).map(drop)
    }
}

/// The Unity HumanBodyBones sent, each with the rig joint whose global rotation it
/// takes and its Unity parent (index into this table). Where it sits is [`PLACES`].
pub const BONES: [(&str, &str, Option<usize>); 22] = [
    ("Hips", "Hips", None),
    ("Spine", "Hips", Some(0)),
    ("Chest", "Spine", Some(1)),
    ("UpperChest", "Spine", Some(2)),
    ("Neck", "Neck", Some(3)),
    ("Head", "Neck1", Some(4)),
    ("LeftShoulder", "LeftShoulder", Some(3)),
    ("LeftUpperArm", "LeftArm", Some(6)),
    ("LeftLowerArm", "LeftForeArm", Some(7)),
    ("LeftHand", "LeftHand", Some(8)),
    ("RightShoulder", "RightShoulder", Some(3)),
    ("RightUpperArm", "RightArm", Some(10)),
    ("RightLowerArm", "RightForeArm", Some(11)),
    ("RightHand", "RightHand", Some(12)),
    ("LeftUpperLeg", "LeftUpLeg", Some(0)),
    ("LeftLowerLeg", "LeftLeg", Some(14)),
    ("LeftFoot", "LeftFoot", Some(15)),
    ("LeftToes", "LeftToeBase", Some(16)),
    ("RightUpperLeg", "RightUpLeg", Some(0)),
    ("RightLowerLeg", "RightLeg", Some(18)),
    ("RightFoot", "RightFoot", Some(19)),
    ("RightToes", "RightToeBase", Some(20)),
];

/// Where each of the [`BONES`] sits: at a rig joint, plus this fraction of that joint's
/// segment. The Kinect spine (SpineBase → SpineMid → SpineShoulder → Neck) is shared out
/// over Unity's Hips, Spine, Chest, UpperChest and Neck: Spine a third of the way from
/// the pelvis to SpineMid, Chest at SpineMid, UpperChest halfway to SpineShoulder, Neck
/// and both shoulders at SpineShoulder, Head at Kinect's Neck (the base of the skull).
/// Each bone lies on the segment its parent's rotation aims, so a receiver that sets
/// local positions too (EVMC4U, VMC4B) puts every bone where the performer's is: no
/// zero-length spine, chest, neck or shoulder.
pub const PLACES: [(&str, f64); 22] = [
    ("Hips", 0.0),
    ("Hips", 1.0 / 3.0),
    ("Spine", 0.0),
    ("Spine", 0.5),
    ("Spine1", 0.0),
    ("Neck1", 0.0),
    ("LeftShoulder", 0.0),
    ("LeftArm", 0.0),
    ("LeftForeArm", 0.0),
    ("LeftHand", 0.0),
    ("RightShoulder", 0.0),
    ("RightArm", 0.0),
    ("RightForeArm", 0.0),
    ("RightHand", 0.0),
    ("LeftUpLeg", 0.0),
    ("LeftLeg", 0.0),
    ("LeftFoot", 0.0),
    ("LeftToeBase", 0.0),
    ("RightUpLeg", 0.0),
    ("RightLeg", 0.0),
    ("RightFoot", 0.0),
    ("RightToeBase", 0.0),
];

/// Index of the first leg bone in [`BONES`] (the legs are the last 8).
pub const FIRST_LEG_BONE: usize = 14;

/// What the legs do (`legs` of `[sink.vmc]` and `[sink.vrchat]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Legs {
    /// Follow the performer while the legs are tracked; while the sensor only infers them
    /// (a seated or upper-body performer), VMC holds them in the rest pose and VRChat
    /// leaves their trackers out.
    Auto,
    /// Always follow the performer, inferred or not.
    Follow,
    /// Always the rest pose (straight, under the pelvis).
    Rest,
    /// Never send them (the receiver keeps its own).
    Omit,
}

impl Legs {
    /// The mode named `auto`, `follow`, `rest` or `omit`.
    pub fn from_name(name: &str) -> Option<Legs> {
        Some(match name {
            "auto" => Legs::Auto,
            "follow" => Legs::Follow,
            "rest" => Legs::Rest,
            "omit" => Legs::Omit,
            _ => return None,
        })
    }

    /// Checks `{prefix}.legs`.
    pub(crate) fn validate(prefix: &str, name: &str) -> Result<Legs, KeyError> {
        Legs::from_name(name).ok_or_else(|| {
            KeyError::new(
                format!("{prefix}.legs"),
                format!("{name:?}"),
                "auto, follow, rest or omit",
            )
        })
    }
}

/// The face blendshape for an emotion name (VRM 0.x presets), if any.
pub fn blendshape_of(emotion: &str) -> Option<&'static str> {
    const NAMES: [(&str, &str); 7] = [
        ("happy", "Joy"),
        ("joy", "Joy"),
        ("joyful", "Joy"),
        ("angry", "Angry"),
        ("anger", "Angry"),
        ("sad", "Sorrow"),
        ("sorrow", "Sorrow"),
    ];
    NAMES
        .iter()
        .find(|(name, _)| name.eq_ignore_ascii_case(emotion))
        .map(|(_, shape)| *shape)
}

/// The blendshapes sent, in order.
const BLENDSHAPES: [&str; 3] = ["Joy", "Angry", "Sorrow"];

/// Unity-space local transforms of the [`BONES`] for one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VmcBones {
    /// Local position of each bone (metres, Unity axes, before `scale`).
    pub positions: [DVec3; 22],
    /// Local rotation of each bone relative to the T-pose (Unity axes).
    pub rotations: [DQuat; 22],
}

/// The rig joint index of each bone (looked up by name once per process).
fn rig_index() -> &'static [usize; 22] {
    static RIG: std::sync::OnceLock<[usize; 22]> = std::sync::OnceLock::new();
    RIG.get_or_init(|| {
        let mut out = [0; 22];
        for (slot, (_, rig, _)) in out.iter_mut().zip(BONES.iter()) {
            *slot = RigJoint::from_name(rig).map_or(0, |j| j.0);
        }
        out
    })
}

/// Rest positions of the [`BONES`] (metres, moodcast's world axes, pelvis at the origin).
pub fn rest_places(rest: &RestPose) -> [DVec3; 22] {
    let joints = rest.positions();
    let mut out = [DVec3::ZERO; 22];
    for (slot, (at, along)) in out.iter_mut().zip(PLACES.iter()) {
        let j = RigJoint::from_name(at).map_or(0, |j| j.0);
        *slot = joints[j] + rest.directions[j] * rest.lengths[j] * along;
    }
    out
}

/// Unity-space local bone transforms from rig global rotations and a rest pose. The
/// Hips position is `hips_position` (already in Unity axes).
pub fn bones_of(
    global: &[DQuat; RIG_JOINT_COUNT],
    rest: &RestPose,
    hips_position: DVec3,
) -> VmcBones {
    let rig = rig_index();
    let places = rest_places(rest);
    let unity = Coordinates::Unity;
    let mut out = VmcBones {
        positions: [DVec3::ZERO; 22],
        rotations: [DQuat::IDENTITY; 22],
    };
    for (b, (_, _, parent)) in BONES.iter().enumerate() {
        let g = unity.apply_rotation(global[rig[b]]);
        match parent {
            None => {
                out.positions[b] = hips_position;
                out.rotations[b] = g;
            }
            Some(p) => {
                let pg = unity.apply_rotation(global[rig[*p]]);
                out.rotations[b] = (pg.inverse() * g).normalize();
                out.positions[b] = unity.apply(places[b] - places[*p]);
            }
        }
    }
    out
}

/// The face's blendshapes through style changes. A frame names only its strongest style
/// (the stage's tag): through a cross-fade from A to B the tag is A, fading, until B is
/// the stronger, then B, rising. Sent as tagged, A would drop to 0 and B jump from 0 in
/// one frame; instead A keeps fading at the rate it was fading (the stage's cross-fades
/// are linear, so this is A's own coefficient) and B rises from 0 at twice that rate,
/// which meets its tagged value at the end of the fade: both blendshapes fade, neither
/// steps by more than two fade steps a frame. (B is not known before it is the
/// stronger, so during the first half of the fade only A moves.) After a change
/// without a fade (A steady until the switch) both change at once.
#[derive(Debug, Clone, Copy, Default)]
struct FaceFade {
    values: [f32; 3],
    /// Change per second of each blendshape over its last frames as the tagged style.
    rates: [f32; 3],
    /// The tagged blendshape while it rises to its tagged value, and its rate per second.
    rising: Option<(usize, f32)>,
    active: Option<usize>,
    last_s: Option<f64>,
}

impl FaceFade {
    /// Takes `values` as the face at `time_s` with `active` the strongest (a frame that
    /// named both styles of a cross-fade): nothing left to estimate.
    fn settle(&mut self, active: Option<usize>, values: [f32; 3], time_s: f64) {
        self.values = values;
        self.rates = [0.0; 3];
        self.rising = None;
        self.active = active;
        self.last_s = Some(time_s);
    }

    /// The blendshape values at `time_s` for the frame's strongest blendshape `active`
    /// at `value`.
    fn update(&mut self, active: Option<usize>, value: f32, time_s: f64) -> [f32; 3] {
        let dt = self.last_s.map_or(0.0, |t| (time_s - t).max(0.0)) as f32;
        self.last_s = Some(time_s);
        if self.active != active {
            let fading = self.active.map_or(0.0, |old| self.rates[old].min(0.0));
            if let Some(old) = self.active
                && fading == 0.0
            {
                self.values[old] = 0.0; // it was steady: the style changed at once
            }
            self.rising = match active {
                Some(new) if fading < 0.0 => Some((new, -2.0 * fading)),
                _ => None,
            };
            if let Some(new) = active {
                self.rates[new] = 0.0;
            }
            self.active = active;
        } else if let Some(a) = active
            && dt > 0.0
            && self.rising.is_none()
        {
            self.rates[a] = (value - self.values[a]) / dt;
        }
        for i in 0..3 {
            if Some(i) == active {
                self.values[i] = match self.rising {
                    Some((r, rate)) if r == i && self.values[i] + rate * dt < value => {
                        self.values[i] + rate * dt
                    }
                    _ => {
                        self.rising = None;
                        value
                    }
                };
            } else if self.values[i] > 0.0 {
                let rate = self.rates[i].min(0.0);
                self.values[i] = if rate == 0.0 {
                    0.0
                } else {
                    (self.values[i] + rate * dt).max(0.0)
                };
            }
        }
        self.values
    }
}

/// Encoder of the VMC schema (one body).
pub struct VmcEncoder {
    options: VmcOptions,
    ok: Message,
    time: Message,
    root: Message,
    bones: Vec<Message>,
    blend: Vec<Message>,
    apply: Message,
    retarget: BodyRetargeter,
    origin: Option<(u32, DVec3)>,
    legs: Legs,
    face: FaceFade,
    presence: Presence,
    /// The calibration state sent (the Marionette spec's: 0 uncalibrated, 2 calibrating,
    /// 3 calibrated).
    calibration: i32,
    /// The performer's calibrations and recentres, when followed.
    performer: Option<std::sync::Arc<PerformerControls>>,
    /// The finger bones' messages (empty unless `fingers`) and each hand's curls.
    fingers: Vec<Message>,
    curls: [Curls; 2],
}

/// The VMC Marionette spec's calibration states moodcast reports.
const UNCALIBRATED: i32 = 0;
const CALIBRATING: i32 = 2;
const CALIBRATED: i32 = 3;

/// The most one frame advances the face's fade, seconds.
const MAX_FADE_STEP_S: f64 = 0.1;

/// How much of the face is shown, 0..1: 0 in the first frame without a body (the tracking
/// state says lost in that same frame, and a receiver falls back to its idle pose with a
/// neutral face), rising back over `fade_s` when a body is in view (at once with `fade_s` 0).
#[derive(Debug, Clone, Copy)]
struct Presence {
    value: f32,
    fade_s: f64,
    last_s: Option<f64>,
    /// The frame period last seen (at most [`MAX_FADE_STEP_S`]), seconds.
    period_s: f64,
}

impl Presence {
    fn new(fade_s: f64) -> Presence {
        Presence {
            value: 1.0,
            fade_s: if fade_s.is_finite() {
                fade_s.max(0.0)
            } else {
                0.0
            },
            last_s: None,
            period_s: MAX_FADE_STEP_S,
        }
    }

    /// The presence at `time_s` with a body in view (`present`) or not. While rising, a
    /// frame advances it by at most the frame period seen before, so that a gap in the
    /// frames (a tracker that paused) does not make the face jump on.
    fn update(&mut self, present: bool, time_s: f64) -> f32 {
        let dt = self.last_s.map_or(0.0, |t| (time_s - t).max(0.0));
        self.last_s = Some(time_s);
        if dt > 0.0 && dt <= MAX_FADE_STEP_S {
            self.period_s = dt;
        }
        let dt = dt.min(self.period_s);
        self.value = if !present {
            0.0
        } else if self.fade_s <= 0.0 {
            1.0
        } else {
            (self.value + (dt / self.fade_s) as f32).min(1.0)
        };
        self.value
    }
}

impl VmcEncoder {
    /// The encoder for validated `options`.
    pub fn new(options: &VmcOptions) -> VmcEncoder {
        let msg = |a: &str, args: &[Arg<'_>]| Message::new(a, args).expect("fixed ASCII message");
        fn pose(name: &str) -> [Arg<'_>; 8] {
            let z = Arg::Float(0.0);
            [Arg::Str(name), z, z, z, z, z, z, Arg::Float(1.0)]
        }
        VmcEncoder {
            options: options.clone(),
            ok: msg(
                "/VMC/Ext/OK",
                &[
                    Arg::Int(1),
                    Arg::Int(UNCALIBRATED),
                    Arg::Int(0),
                    Arg::Int(0),
                ],
            ),
            time: msg("/VMC/Ext/T", &[Arg::Float(0.0)]),
            root: msg("/VMC/Ext/Root/Pos", &pose("root")),
            bones: BONES
                .iter()
                .map(|(name, _, _)| msg("/VMC/Ext/Bone/Pos", &pose(name)))
                .collect(),
            blend: BLENDSHAPES
                .iter()
                .map(|name| msg("/VMC/Ext/Blend/Val", &[Arg::Str(name), Arg::Float(0.0)]))
                .collect(),
            apply: msg("/VMC/Ext/Blend/Apply", &[]),
            retarget: BodyRetargeter::new(CALIBRATION_FRAMES),
            origin: None,
            legs: Legs::from_name(&options.legs).unwrap_or(Legs::Auto),
            face: FaceFade::default(),
            presence: Presence::new(options.face_fade_s),
            calibration: UNCALIBRATED,
            performer: None,
            fingers: if options.fingers {
                crate::post::fingers::bone_names()
                    .iter()
                    .map(|name| msg("/VMC/Ext/Bone/Pos", &pose(name)))
                    .collect()
            } else {
                Vec::new()
            },
            curls: [Curls::default(); 2],
        }
    }

    /// The retargeter following the body (its rest pose and last pose).
    pub fn retargeter(&self) -> &BodyRetargeter {
        &self.retarget
    }
}

fn set_pose(msg: &mut Message, p: DVec3, q: DQuat) {
    msg.set_f32s(
        1,
        &[
            p.x as f32, p.y as f32, p.z as f32, q.x as f32, q.y as f32, q.z as f32, q.w as f32,
        ],
    );
}

impl VmcEncoder {
    /// The bones of the first selected body onto `out` (root, then every bone), from the
    /// pose the retargeter solved for it this frame.
    fn encode_body(&mut self, view: &FrameView<'_>, b: usize, out: &mut Packets) {
        let body = &view.frame.bodies[b];
        let mut pose = *self.retarget.pose();
        let held = match self.legs {
            Legs::Auto => !self.retarget.legs_followed(),
            Legs::Rest => true,
            Legs::Follow | Legs::Omit => false,
        };
        if held {
            hold_legs(&mut pose);
        }
        let rest = self.retarget.rest();
        let scale = self.options.scale;
        let origin = match self.origin {
            Some((id, o)) if id == body.id => o,
            _ => {
                self.origin = Some((body.id, pose.root));
                pose.root
            }
        };
        let t = view.frame.time_us;
        let calibrated = self.performer.as_ref().and_then(|p| p.body(body.id));
        // After a calibration (a recentre) the world's floor is at 0 (its origin under the
        // performer): this sink's own fade out as the world's fade in.
        let (floor_weight, origin_weight) = calibrated.map_or((1.0, 1.0), |c| {
            (c.own_floor_weight(t), c.own_origin_weight(t))
        });
        let origin = if calibrated.is_some() {
            origin * origin_weight
        } else {
            origin
        };
        let hips_height = match (rest.floor_y, calibrated) {
            // Legs held (or never seen on the floor): the pelvis at its standing height.
            (Some(floor), None) if !held => pose.root.y - floor,
            (Some(floor), Some(_)) if !held => pose.root.y - floor * floor_weight,
            (_, None) => rest_hip_height(rest),
            (_, Some(c)) => c.hip_height(rest_hip_height(rest), t),
        };
        let root = if self.options.root_motion {
            Coordinates::Unity.apply(DVec3::new(
                pose.root.x - origin.x,
                0.0,
                pose.root.z - origin.z,
            ))
        } else {
            DVec3::ZERO
        };
        set_pose(&mut self.root, root * scale, DQuat::IDENTITY);
        out.push(&self.root);
        let hips = DVec3::new(0.0, hips_height, 0.0);
        let bones = bones_of(&pose.global, rest, hips);
        let count = if self.legs == Legs::Omit {
            FIRST_LEG_BONE
        } else {
            BONES.len()
        };
        for (k, msg) in self.bones.iter_mut().enumerate().take(count) {
            set_pose(msg, bones.positions[k] * scale, bones.rotations[k]);
            out.push(msg);
        }
        self.encode_fingers(body.id, view.frame.time_us, out);
    }

    /// The finger bones (with `fingers`), curled toward each hand's state as the tracker
    /// showed it (the avatar's left hand is the performer's right when mirrored).
    fn encode_fingers(&mut self, id: u32, time_us: i64, out: &mut Packets) {
        if self.fingers.is_empty() {
            return;
        }
        let mut states = self
            .performer
            .as_ref()
            .and_then(|p| p.hands.of(id, time_us))
            .unwrap_or_default();
        if self.performer.as_ref().is_some_and(|p| p.mirrored()) {
            states.swap(0, 1);
        }
        let scale = self.options.scale;
        let hands = self
            .curls
            .iter_mut()
            .zip(states)
            .zip(self.fingers.chunks_mut(15));
        for (side, ((curls, state), messages)) in hands.enumerate() {
            curls.follow(state);
            let rotations = finger_rotations(side, &curls.0);
            let positions = finger_positions(side);
            for ((msg, p), q) in messages.iter_mut().zip(positions).zip(rotations) {
                set_pose(msg, p * scale, q);
                out.push(msg);
            }
        }
    }
}

impl VmcEncoder {
    /// `/VMC/Ext/OK` with the calibration state and `tracking` (1 tracking, 0 lost).
    fn push_ok(&mut self, tracking: bool, out: &mut Packets) {
        self.ok.set_i32(1, self.calibration);
        self.ok.set_i32(3, i32::from(tracking));
        out.push(&self.ok);
    }

    /// The stream's end: tracking lost and the face neutral, at once.
    fn encode_end(&mut self, view: &FrameView<'_>, out: &mut Packets) {
        self.push_ok(false, out);
        self.time.set_f32(0, view.frame.time_s() as f32);
        out.push(&self.time);
        self.presence.value = 0.0;
        if self.options.blendshapes {
            for msg in self.blend.iter_mut() {
                msg.set_f32(1, 0.0);
                out.push(msg);
            }
            out.push(&self.apply);
        }
    }
}

impl SchemaEncoder for VmcEncoder {
    fn reports_end(&self) -> bool {
        true
    }

    fn attach_performer(&mut self, controls: std::sync::Arc<PerformerControls>) {
        self.performer = Some(controls);
    }

    fn encode(&mut self, view: &FrameView<'_>, out: &mut Packets) {
        if view.end {
            self.encode_end(view, out);
            return;
        }
        let body = view.bodies.first().copied();
        if let Some(b) = body {
            // Solved first: the calibration state in `OK`, which leads the bundle, is this
            // frame's.
            let body = &view.frame.bodies[b];
            let calibration = self.performer.as_ref().and_then(|p| p.body(body.id));
            let t = view.frame.time_us;
            self.retarget
                .update_calibrated(view.skeleton, body, calibration.as_ref(), t);
            self.calibration = if self.retarget.is_calibrated() {
                CALIBRATED
            } else {
                CALIBRATING
            };
        }
        self.push_ok(body.is_some(), out);
        self.time.set_f32(0, view.frame.time_s() as f32);
        out.push(&self.time);
        if let Some(b) = body {
            self.encode_body(view, b, out);
        }
        let shown = self.presence.update(body.is_some(), view.frame.time_s());
        if self.options.blendshapes {
            let style = &view.frame.style;
            let active = style
                .emotion
                .as_deref()
                .and_then(blendshape_of)
                .and_then(|name| BLENDSHAPES.iter().position(|b| *b == name));
            let value = if style.intensity.is_finite() {
                style.intensity.clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut values = self.face.update(active, value, view.frame.time_s());
            if let Some((name, coef)) = &style.fading {
                // The stage names both styles of its cross-fade: each blendshape at its
                // own coefficient (the estimate above only follows the strongest).
                values = [0.0; 3];
                if let Some(a) = active {
                    values[a] = value;
                }
                if let Some(f) =
                    blendshape_of(name).and_then(|n| BLENDSHAPES.iter().position(|b| *b == n))
                {
                    values[f] = (values[f] + coef.clamp(0.0, 1.0)).min(1.0);
                }
                self.face.settle(active, values, view.frame.time_s());
            }
            for (v, msg) in values.iter().zip(self.blend.iter_mut()) {
                msg.set_f32(1, *v * shown);
                out.push(msg);
            }
            out.push(&self.apply);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::post::retarget::{KinectPositions, RestEstimator, solve};
    use crate::skeleton::KinectJoint as K;

    /// A hand-made pose: standing facing the sensor, left arm straight forward, right
    /// arm straight up.
    fn hand_made() -> KinectPositions {
        let mut p = [None; 25];
        let mut set = |k: K, x: f64, y: f64, z: f64| p[k.index()] = Some(DVec3::new(x, y, z));
        set(K::SpineBase, 0.0, 0.0, 2.0);
        set(K::SpineMid, 0.0, 0.3, 2.0);
        set(K::SpineShoulder, 0.0, 0.5, 2.0);
        set(K::Neck, 0.0, 0.58, 2.0);
        set(K::Head, 0.0, 0.72, 2.0);
        set(K::ShoulderLeft, -0.18, 0.5, 2.0);
        set(K::ElbowLeft, -0.18, 0.5, 1.73);
        set(K::WristLeft, -0.18, 0.5, 1.48);
        set(K::ShoulderRight, 0.18, 0.5, 2.0);
        set(K::ElbowRight, 0.18, 0.77, 2.0);
        set(K::WristRight, 0.18, 1.02, 2.0);
        set(K::HipLeft, -0.08, 0.0, 2.0);
        set(K::KneeLeft, -0.08, -0.42, 2.0);
        set(K::AnkleLeft, -0.08, -0.82, 2.0);
        set(K::FootLeft, -0.08, -0.86, 1.9);
        set(K::HipRight, 0.08, 0.0, 2.0);
        set(K::KneeRight, 0.08, -0.42, 2.0);
        set(K::AnkleRight, 0.08, -0.82, 2.0);
        set(K::FootRight, 0.08, -0.86, 1.9);
        KinectPositions::from_array(p)
    }

    #[test]
    fn unity_space_conversion_on_a_hand_made_pose() {
        let p = hand_made();
        let mut est = RestEstimator::new(1);
        est.add(&p);
        let rest = est.estimate();
        let pose = solve(&p, &rest);
        let bones = bones_of(&pose.global, &rest, DVec3::ZERO);
        // Unity global rotation of a bone: product of locals from the Hips.
        let global = |b: usize| {
            let mut chain = vec![b];
            while let Some(p) = BONES[*chain.last().unwrap()].2 {
                chain.push(p);
            }
            chain
                .iter()
                .rev()
                .fold(DQuat::IDENTITY, |acc, &i| acc * bones.rotations[i])
        };
        let idx = |name: &str| BONES.iter().position(|b| b.0 == name).unwrap();
        // In Unity's T-pose the left upper arm points along -X, the right along +X.
        // Left arm forward: the performer faces the sensor, which is Unity's +Z.
        let left = global(idx("LeftUpperArm")) * DVec3::NEG_X;
        assert!((left - DVec3::Z).length() < 1e-6, "{left}");
        let right = global(idx("RightUpperArm")) * DVec3::X;
        assert!((right - DVec3::Y).length() < 1e-6, "{right}");
        // Unity is left-handed: rotating +X to +Y about +Z is a rotation of -90° in
        // right-handed terms; the quaternion the receiver gets must do exactly that to
        // Unity vectors with Unity's (Hamilton) quaternion product.
        let q = global(idx("RightUpperArm"));
        assert!((q * DVec3::X - DVec3::Y).length() < 1e-6);
        // Legs straight down: thighs at rest; feet at their measured neutral.
        assert!(global(idx("LeftUpperLeg")).angle_between(DQuat::IDENTITY) < 1e-6);
        assert!(bones.rotations[idx("LeftFoot")].angle_between(DQuat::IDENTITY) < 1e-6);
        // Positions: the left upper arm sits at -X of the left shoulder bone's origin.
        let la = bones.positions[idx("LeftUpperArm")];
        assert!((la - DVec3::new(-0.18, 0.0, 0.0)).length() < 1e-9, "{la}");
        // The head is above the neck base: +Y.
        assert!(bones.positions[idx("Head")].y > 0.07);
    }

    #[test]
    fn the_face_cross_fades_from_the_strongest_style_tags() {
        // The stage's linear cross-fade over 30 frames from Angry (index 1) at 1.0 to
        // Sorrow (index 2) at 1.0, tagged with the stronger only.
        let mut face = FaceFade::default();
        let mut last = [0.0f32; 3];
        for k in 0..60 {
            let w = (k as f32 / 30.0).clamp(0.0, 1.0);
            let (active, value) = if w <= 0.5 { (1, 1.0 - w) } else { (2, w) };
            let v = face.update(Some(active), value, k as f64 / 30.0);
            if k > 0 {
                for i in 0..3 {
                    assert!(
                        (v[i] - last[i]).abs() <= 2.0 / 30.0 + 1e-5,
                        "frame {k}: {v:?} after {last:?}"
                    );
                }
            }
            if w > 0.5 {
                // The old one fades exactly as the stage's coefficient does.
                assert!((v[1] - (1.0 - w)).abs() < 1e-4, "frame {k}: {v:?}");
            }
            last = v;
        }
        assert_eq!(last, [0.0, 0.0, 1.0]);
        // Without a fade (crossfade 0) both change at once.
        let v = face.update(Some(0), 0.8, 3.0);
        assert_eq!(v, [0.8, 0.0, 0.0]);
    }

    #[test]
    fn emotions_map_to_vrm_blendshapes() {
        assert_eq!(blendshape_of("happy"), Some("Joy"));
        assert_eq!(blendshape_of("Angry"), Some("Angry"));
        assert_eq!(blendshape_of("sad"), Some("Sorrow"));
        assert_eq!(blendshape_of("proud"), None);
    }
}
