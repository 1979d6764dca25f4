//! One OSC message of a tracker read as a joint: OSCeleton's `/joint` and Kinect v2 OSC's
//! `/bodies/ID/joints/NAME` layouts, numbers of any OSC type, body ids.

use crate::capture::state_of_confidence;
use crate::skeleton::{Joint, KinectJoint, TrackingState};
use glam::DVec3;
use rosc::OscType;

/// What a message means.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Parsed {
    Joint {
        body: u32,
        joint: KinectJoint,
        value: Joint,
    },
    /// A KinectV2-OSC hand state (`/bodies/{id}/hands/{Left|Right} s state [s confidence]`).
    Hand {
        body: u32,
        side: usize,
        state: crate::post::fingers::HandState,
    },
    Ignored,
    Malformed,
}

/// The body id of a KinectV2-OSC tracking id: folded to 31 bits, top bit set (OSCeleton
/// users are below 2^31).
pub fn kinect_v2_osc_body_id(tracking_id: u64) -> u32 {
    ((tracking_id ^ (tracking_id >> 32)) as u32 & 0x7fff_ffff) | 0x8000_0000
}

/// An OSC number argument (float, double, int or long) as `f64`.
pub(crate) fn number(a: &OscType) -> Option<f64> {
    match a {
        OscType::Float(v) => Some(*v as f64),
        OscType::Double(v) => Some(*v),
        OscType::Int(v) => Some(*v as f64),
        OscType::Long(v) => Some(*v as f64),
        _ => None,
    }
}

/// OSCeleton joint name -> Kinect v2 joint.
pub(super) fn osceleton_joint(name: &str) -> Option<KinectJoint> {
    use KinectJoint::*;
    Some(match name {
        "head" => Head,
        "neck" => Neck,
        "torso" => SpineMid,
        "waist" => SpineBase,
        "l_shoulder" => ShoulderLeft,
        "l_elbow" => ElbowLeft,
        "l_wrist" => WristLeft,
        "l_hand" => HandLeft,
        "l_fingertip" | "l_finger" => HandTipLeft,
        "r_shoulder" => ShoulderRight,
        "r_elbow" => ElbowRight,
        "r_wrist" => WristRight,
        "r_hand" => HandRight,
        "r_fingertip" | "r_finger" => HandTipRight,
        "l_hip" => HipLeft,
        "l_knee" => KneeLeft,
        "l_foot" | "l_ankle" => AnkleLeft,
        "r_hip" => HipRight,
        "r_knee" => KneeRight,
        "r_foot" | "r_ankle" => AnkleRight,
        _ => return None,
    })
}

pub(super) fn joint_with_confidence(position: DVec3, confidence: f32) -> Joint {
    Joint {
        position,
        orientation: None,
        confidence,
        state: state_of_confidence(confidence),
    }
}

/// A coordinate argument: a float or a double (ints are not positions).
pub(super) fn coordinate(a: &OscType) -> Option<f64> {
    match a {
        OscType::Float(v) => Some(*v as f64),
        OscType::Double(v) => Some(*v),
        _ => None,
    }
}

/// `/joint s i f f f [f]`.
pub(super) fn parse_osceleton_joint(args: &[OscType]) -> Parsed {
    let (name, user, coords, confidence) = match args {
        [OscType::String(n), OscType::Int(u), x, y, z] => (n, *u, [x, y, z], None),
        [OscType::String(n), OscType::Int(u), x, y, z, c] => (n, *u, [x, y, z], Some(c)),
        _ => return Parsed::Malformed,
    };
    if user < 0 {
        return Parsed::Malformed;
    }
    let (Some(x), Some(y), Some(z)) = (
        coordinate(coords[0]),
        coordinate(coords[1]),
        coordinate(coords[2]),
    ) else {
        return Parsed::Malformed;
    };
    let confidence = match confidence.map(number) {
        None => 1.0,
        Some(Some(c)) if c.is_finite() => c.clamp(0.0, 1.0) as f32,
        Some(_) => return Parsed::Malformed,
    };
    if !(x.is_finite() && y.is_finite() && z.is_finite()) {
        return Parsed::Malformed;
    }
    let Some(joint) = osceleton_joint(name) else {
        return Parsed::Ignored;
    };
    let position = if z.abs() > 20.0 {
        DVec3::new(x, y, z) * 1e-3
    } else {
        DVec3::new(
            (1280.0 - 2560.0 * x) * 1e-3,
            (960.0 - 1920.0 * y) * 1e-3,
            z * 1.28,
        )
    };
    Parsed::Joint {
        body: user as u32,
        joint,
        value: joint_with_confidence(position, confidence),
    }
}

/// `/bodies/{id}/joints/{name} f f f [s]` (and `/bodies/{id}/hands/...`).
pub(super) fn parse_kinect_v2_osc(addr: &str, args: &[OscType]) -> Parsed {
    let mut parts = addr.split('/').skip(2);
    let (Some(id), Some(kind), Some(name), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Parsed::Malformed;
    };
    let Ok(id) = id.parse::<u64>() else {
        return Parsed::Malformed;
    };
    match kind {
        "joints" => {}
        "hands" => return parse_kinect_v2_hand(kinect_v2_osc_body_id(id), name, args),
        _ => return Parsed::Malformed,
    }
    let (coords, state) = match args {
        [x, y, z] => ([x, y, z], None),
        [x, y, z, OscType::String(s)] => ([x, y, z], Some(s.as_str())),
        _ => return Parsed::Malformed,
    };
    let (Some(x), Some(y), Some(z)) = (
        coordinate(coords[0]),
        coordinate(coords[1]),
        coordinate(coords[2]),
    ) else {
        return Parsed::Malformed;
    };
    if !(x.is_finite() && y.is_finite() && z.is_finite()) {
        return Parsed::Malformed;
    }
    let (state, confidence) = match state {
        None | Some("Tracked") => (TrackingState::Tracked, 1.0),
        Some("Inferred") => (TrackingState::Inferred, 0.5),
        Some("NotTracked") => (TrackingState::NotTracked, 0.0),
        Some(_) => return Parsed::Malformed,
    };
    let Some(joint) = KinectJoint::from_name(name) else {
        return Parsed::Ignored;
    };
    Parsed::Joint {
        body: kinect_v2_osc_body_id(id),
        joint,
        value: Joint {
            position: DVec3::new(x, y, z),
            orientation: None,
            confidence,
            state,
        },
    }
}

/// `/bodies/{id}/hands/{Left|Right} s state [s confidence]`: Open, Closed or Lasso with a
/// High confidence is a state; Unknown, NotTracked or a Low confidence say nothing.
fn parse_kinect_v2_hand(body: u32, name: &str, args: &[OscType]) -> Parsed {
    use crate::post::fingers::HandState;
    let side = match name {
        "Left" => 0,
        "Right" => 1,
        _ => return Parsed::Malformed,
    };
    let (state, confident) = match args {
        [OscType::String(s)] => (s.as_str(), true),
        [OscType::String(s), OscType::String(c)] => (s.as_str(), c != "Low"),
        _ => return Parsed::Malformed,
    };
    let state = match state {
        "Open" => HandState::Open,
        "Closed" => HandState::Closed,
        "Lasso" => HandState::Lasso,
        "Unknown" | "NotTracked" => return Parsed::Ignored,
        _ => return Parsed::Malformed,
    };
    if !confident {
        return Parsed::Ignored;
    }
    Parsed::Hand { body, side, state }
}
