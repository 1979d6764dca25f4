//! What goes over the wire between moodcast and its page: control messages in (JSON),
//! frames out (a compact binary layout the page decodes with a `DataView`), and the
//! `hello` that tells the page the skeleton, the colours and the styles.
//!
//! A control message is one JSON object with one key, turned into the OSC message the
//! control port would get and validated by the very same function
//! ([`crate::control::command_of`]), so that both ports accept and refuse the same:
//! - `{"emotion": "sad"}` — `/moodcast/emotion s` (a style name; the style policy and
//!   loading then happen as for OSC);
//! - `{"intensity": 0.5}` — `/moodcast/intensity f`, 0..2, refused (not clamped) outside;
//! - `{"bypass": true}` — `/moodcast/bypass i` (a bool, or 0 / 1);
//! - `{"calibrate": "stand"}` (or `"tpose"`, or `true` for standing) —
//!   `/moodcast/calibrate s`; `{"recentre": true}` — `/moodcast/recentre`;
//!   `{"mirror": true}` — `/moodcast/mirror i`; `{"smoothing": 0.5}` —
//!   `/moodcast/smoothing f` (and `smoothing_min_cutoff`, `smoothing_beta`)
//!   ([`parse_performer`]).
//!
//! Frame layout (little-endian), one WebSocket binary message per frame:
//! `u8 'F', u8 version (1), u16 joints per body J, u32 seq (low 32 bits), f64 time (s),
//! u8 input bodies, u8 output bodies, u16 0`, then each input body, then each output
//! body: `u32 id`, then J × `f32 x, y, z` (metres, world space; NaN for a joint that is
//! not tracked or not finite). At most 255 bodies a side.

use crate::control::{Malformed, command_of};
use crate::pipeline::FramePair;
use crate::post::calibration::PerformerCommand;
use crate::render::theme;
use crate::skeleton::{Body, Skeleton, TrackingState};
use crate::stage::ControlCommand;
use rosc::{OscMessage, OscType};
use serde::Serialize;

/// The largest control message taken, bytes.
pub const MAX_CONTROL_BYTES: usize = 4096;

/// The frame layout's version byte.
pub const FRAME_VERSION: u8 = 1;

/// Why a control message from the page was dropped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PageMalformed {
    #[error("control message of {0} bytes; at most {MAX_CONTROL_BYTES} are taken")]
    TooLong(usize),
    #[error("not JSON: {0}")]
    NotJson(String),
    #[error(
        "expected one JSON object with one key, emotion, intensity, bypass, calibrate, recentre, mirror or smoothing (e.g. {{\"emotion\":\"sad\"}}); found {0}"
    )]
    Shape(String),
    /// What the control port's own validation said.
    #[error("{0}")]
    Control(Malformed),
}

/// The command of one control message from the page: the OSC message it stands for,
/// validated as the control port validates it. Never panics, whatever the bytes.
pub fn parse_control(bytes: &[u8]) -> Result<ControlCommand, PageMalformed> {
    if bytes.len() > MAX_CONTROL_BYTES {
        return Err(PageMalformed::TooLong(bytes.len()));
    }
    let value: serde_json::Value =
        serde_json::from_slice(bytes).map_err(|e| PageMalformed::NotJson(e.to_string()))?;
    let shape = || PageMalformed::Shape(crate::settings::echo_text(&value.to_string()));
    let Some(object) = value.as_object() else {
        return Err(shape());
    };
    let mut entries = object.iter();
    let (Some((key, v)), None) = (entries.next(), entries.next()) else {
        return Err(shape());
    };
    let arg = match v {
        serde_json::Value::String(s) => OscType::String(s.clone()),
        serde_json::Value::Bool(b) => OscType::Bool(*b),
        serde_json::Value::Number(n) => match (key.as_str(), n.as_i64()) {
            // `{"bypass": 1}` is the int OSC's `/moodcast/bypass i 1` is.
            ("bypass", Some(i)) => OscType::Long(i),
            ("bypass", None) => OscType::Float(n.as_f64().unwrap_or(f64::NAN) as f32),
            _ => OscType::Double(n.as_f64().unwrap_or(f64::NAN)),
        },
        _ => return Err(shape()),
    };
    let addr = match key.as_str() {
        "emotion" | "intensity" | "bypass" => format!("/moodcast/{key}"),
        _ => return Err(shape()),
    };
    command_of(&OscMessage {
        addr,
        args: vec![arg],
    })
    .map_err(PageMalformed::Control)
}

/// The performer's command of a control message from the page (`calibrate`, `recentre`,
/// `mirror`), validated as the control port validates `/moodcast/calibrate` and the
/// others; `None` when the message is not one of theirs.
pub fn parse_performer(bytes: &[u8]) -> Option<Result<PerformerCommand, PageMalformed>> {
    if bytes.len() > MAX_CONTROL_BYTES {
        return None;
    }
    let value: serde_json::Value = serde_json::from_slice(bytes).ok()?;
    let object = value.as_object()?;
    let mut entries = object.iter();
    let (Some((key, v)), None) = (entries.next(), entries.next()) else {
        return None;
    };
    let shape = || PageMalformed::Shape(crate::settings::echo_text(&value.to_string()));
    let (addr, args) = match (key.as_str(), v) {
        ("calibrate", serde_json::Value::Bool(true)) => ("/moodcast/calibrate", vec![]),
        ("calibrate", serde_json::Value::String(s)) => {
            ("/moodcast/calibrate", vec![OscType::String(s.clone())])
        }
        ("recentre" | "recenter", serde_json::Value::Bool(true)) => ("/moodcast/recentre", vec![]),
        ("mirror", serde_json::Value::Bool(b)) => ("/moodcast/mirror", vec![OscType::Bool(*b)]),
        ("smoothing", serde_json::Value::Number(n)) => (
            "/moodcast/smoothing",
            vec![OscType::Double(n.as_f64().unwrap_or(f64::NAN))],
        ),
        ("smoothing_min_cutoff", serde_json::Value::Number(n)) => (
            "/moodcast/smoothing/min_cutoff",
            vec![OscType::Double(n.as_f64().unwrap_or(f64::NAN))],
        ),
        ("smoothing_beta", serde_json::Value::Number(n)) => (
            "/moodcast/smoothing/beta",
            vec![OscType::Double(n.as_f64().unwrap_or(f64::NAN))],
        ),
        (
            "calibrate"
            | "recentre"
            | "recenter"
            | "mirror"
            | "smoothing"
            | "smoothing_min_cutoff"
            | "smoothing_beta",
            _,
        ) => return Some(Err(shape())),
        _ => return None,
    };
    let message = OscMessage {
        addr: addr.into(),
        args,
    };
    Some(match crate::control::performer::command_of(&message)? {
        Ok(Some(c)) => Ok(c),
        Ok(None) => Err(shape()),
        Err(e) => Err(PageMalformed::Control(e)),
    })
}

/// Appends one frame pair in the frame layout (see the module's doc) to `out`.
pub fn encode_frame(pair: &FramePair, joints: usize, out: &mut Vec<u8>) {
    let n_in = pair.input.bodies.len().min(255);
    let n_out = pair.output.bodies.len().min(255);
    let joints16 = joints.min(u16::MAX as usize);
    out.reserve(16 + (n_in + n_out) * (4 + joints16 * 12));
    out.push(b'F');
    out.push(FRAME_VERSION);
    out.extend_from_slice(&(joints16 as u16).to_le_bytes());
    out.extend_from_slice(&(pair.output.seq as u32).to_le_bytes());
    out.extend_from_slice(&(pair.output.time_us as f64 / 1e6).to_le_bytes());
    out.push(n_in as u8);
    out.push(n_out as u8);
    out.extend_from_slice(&0u16.to_le_bytes());
    for body in pair.input.bodies[..n_in]
        .iter()
        .chain(&pair.output.bodies[..n_out])
    {
        encode_body(body, joints16, out);
    }
}

fn encode_body(body: &Body, joints: usize, out: &mut Vec<u8>) {
    out.extend_from_slice(&body.id.to_le_bytes());
    for j in 0..joints {
        let p = body
            .joints
            .get(j)
            .filter(|j| j.state != TrackingState::NotTracked && j.position.is_finite())
            .map(|j| j.position.as_vec3().to_array())
            .unwrap_or([f32::NAN; 3]);
        for c in p {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
}

/// The first message on every WebSocket: what the page needs to draw and steer.
#[derive(Debug, Serialize)]
pub struct Hello<'a> {
    #[serde(rename = "type")]
    pub kind: &'static str,
    pub version: &'static str,
    pub source: &'a str,
    /// The stage's delay d, ms.
    pub delay_ms: f64,
    pub skeleton: SkeletonView,
    /// Colours as CSS `#rrggbb`: render's theme.
    pub colors: Colors,
    /// Style buttons (`neutral` first).
    pub styles: &'a [String],
    /// Whether the controls can steer the stage.
    pub controls: bool,
}

/// The skeleton as the page draws it.
#[derive(Debug, Serialize)]
pub struct SkeletonView {
    pub name: String,
    pub joints: usize,
    /// (parent, child) joint indices.
    pub bones: Vec<[usize; 2]>,
    /// Per joint, its body part's index into [`Colors::parts`].
    pub parts: Vec<usize>,
}

/// The theme's colours for the page.
#[derive(Debug, Serialize)]
pub struct Colors {
    pub background: String,
    pub text: String,
    pub muted: String,
    pub ground: String,
    pub grid: String,
    /// Body-part colours in the order of `theme::PARTS` (trunk, head, left arm, right
    /// arm, left leg, right leg).
    pub parts: Vec<String>,
}

fn css(c: theme::Rgb) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

/// The skeleton's bones and parts, and the theme's colours.
pub fn skeleton_view(skeleton: &Skeleton) -> (SkeletonView, Colors) {
    let part_index = |i: usize| {
        let part = skeleton.part(i);
        theme::PARTS.iter().position(|p| *p == part).unwrap_or(0)
    };
    let view = SkeletonView {
        name: skeleton.name().to_string(),
        joints: skeleton.len(),
        bones: skeleton.bones().map(|(p, c)| [p, c]).collect(),
        parts: (0..skeleton.len()).map(part_index).collect(),
    };
    let colors = Colors {
        background: css(theme::BACKGROUND),
        text: css(theme::TEXT),
        muted: css(theme::MUTED),
        ground: css(theme::GROUND),
        grid: css(theme::GRID),
        parts: theme::PARTS
            .iter()
            .map(|p| css(theme::part_color(*p)))
            .collect(),
    };
    (view, colors)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Frame, Joint};
    use glam::DVec3;

    #[test]
    fn control_messages_mean_what_the_osc_ones_mean() {
        assert_eq!(
            parse_control(br#"{"emotion":"sad"}"#),
            Ok(ControlCommand::Emotion("sad".into()))
        );
        assert_eq!(
            parse_control(br#"{"intensity":0.5}"#),
            Ok(ControlCommand::Intensity(0.5))
        );
        assert_eq!(
            parse_control(br#"{"intensity":2}"#),
            Ok(ControlCommand::Intensity(2.0))
        );
        assert_eq!(
            parse_control(br#"{"bypass":true}"#),
            Ok(ControlCommand::Bypass(true))
        );
        assert_eq!(
            parse_control(br#"{"bypass":0}"#),
            Ok(ControlCommand::Bypass(false))
        );
    }

    #[test]
    fn malformed_messages_say_why() {
        let e = parse_control(br#"{"intensity":2.5}"#).unwrap_err();
        assert!(
            matches!(e, PageMalformed::Control(Malformed::Intensity(_))),
            "{e}"
        );
        assert!(e.to_string().contains("0..2"), "{e}");
        let e = parse_control(br#"{"emotion":""}"#).unwrap_err();
        assert!(matches!(e, PageMalformed::Control(_)), "{e}");
        let e = parse_control(br#"{"emotion":"sad","bypass":true}"#).unwrap_err();
        assert!(matches!(e, PageMalformed::Shape(_)), "{e}");
        let e = parse_control(br#"{"volume":1}"#).unwrap_err();
        assert!(
            e.to_string()
                .contains("emotion, intensity, bypass, calibrate, recentre, mirror or smoothing"),
            "{e}"
        );
        // The performer's: taken as the control port takes them.
        use crate::post::calibration::{CalibrationPose, PerformerCommand as P};
        assert_eq!(
            parse_performer(br#"{"calibrate":"tpose"}"#),
            Some(Ok(P::Calibrate(CalibrationPose::TPose)))
        );
        assert_eq!(
            parse_performer(br#"{"recentre":true}"#),
            Some(Ok(P::Recentre))
        );
        assert_eq!(
            parse_performer(br#"{"mirror":false}"#),
            Some(Ok(P::Mirror(false)))
        );
        assert_eq!(parse_performer(br#"{"emotion":"sad"}"#), None);
        let e = parse_performer(br#"{"calibrate":"sit"}"#)
            .unwrap()
            .unwrap_err();
        assert!(e.to_string().contains("stand or tpose"), "{e}");
        let e = parse_performer(br#"{"mirror":"yes"}"#)
            .unwrap()
            .unwrap_err();
        assert!(matches!(e, PageMalformed::Shape(_)), "{e}");
        assert!(matches!(
            parse_control(b"sad"),
            Err(PageMalformed::NotJson(_))
        ));
        assert!(matches!(
            parse_control(br#"["emotion","sad"]"#),
            Err(PageMalformed::Shape(_))
        ));
        assert!(matches!(
            parse_control(br#"{"intensity":null}"#),
            Err(PageMalformed::Shape(_))
        ));
        assert!(matches!(
            parse_control(&[b' '; MAX_CONTROL_BYTES + 1]),
            Err(PageMalformed::TooLong(_))
        ));
        // A number too large for f64 parses as infinity: refused like OSC's.
        assert!(parse_control(br#"{"intensity":1e999}"#).is_err());
    }

    #[test]
    fn frames_encode_in_the_documented_layout() {
        let body = |id, x| Body {
            id,
            joints: vec![Joint::tracked(DVec3::new(x, 1.0, 2.0)); 3],
        };
        let mut pair = FramePair {
            input: Frame {
                seq: 7,
                bodies: vec![body(4, 0.5)],
                ..Frame::default()
            },
            output: Frame {
                seq: 7,
                time_us: 1_500_000,
                bodies: vec![body(4, 0.25), body(9, -1.0)],
                ..Frame::default()
            },
        };
        pair.output.bodies[1].joints[2].state = TrackingState::NotTracked;
        let mut out = Vec::new();
        encode_frame(&pair, 3, &mut out);
        assert_eq!(out.len(), 20 + 3 * (4 + 3 * 12));
        assert_eq!(&out[..4], &[b'F', 1, 3, 0]);
        assert_eq!(u32::from_le_bytes(out[4..8].try_into().unwrap()), 7);
        assert_eq!(f64::from_le_bytes(out[8..16].try_into().unwrap()), 1.5);
        assert_eq!((out[16], out[17]), (1, 2));
        let f = |at: usize| f32::from_le_bytes(out[at..at + 4].try_into().unwrap());
        assert_eq!(u32::from_le_bytes(out[20..24].try_into().unwrap()), 4);
        assert_eq!(f(24), 0.5);
        let third = 20 + 2 * 40;
        assert_eq!(
            u32::from_le_bytes(out[third..third + 4].try_into().unwrap()),
            9
        );
        assert!(f(third + 4 + 2 * 12).is_nan());
        assert_eq!(f(third + 4 + 12 + 4), 1.0);
    }

    #[test]
    fn the_page_gets_render_colours_and_every_bone() {
        let sk = Skeleton::kinect_v2();
        let (view, colors) = skeleton_view(&sk);
        assert_eq!(view.joints, 25);
        assert_eq!(view.bones.len(), 24);
        assert_eq!(colors.parts.len(), 6);
        let left_arm = theme::part_color(crate::skeleton::BodyPart::ArmLeft);
        assert_eq!(colors.parts[2], css(left_arm));
        assert_eq!(css(theme::Rgb(214, 39, 40)), "#d62728");
    }

    proptest::proptest! {
        /// Any bytes, and any one-key object of the three keys with any JSON scalar: a
        /// command whose intensity is in 0..=2 and whose emotion is a name, or a reason.
        #[test]
        fn any_message_gives_a_valid_command_or_a_reason(
            bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..300),
            key in proptest::sample::select(vec!["emotion", "intensity", "bypass", "x"]),
            number in proptest::num::f64::ANY,
            text in ".{0,20}",
        ) {
            let check = |r: Result<ControlCommand, PageMalformed>| match r {
                Ok(ControlCommand::Intensity(a)) => assert!((0.0..=2.0).contains(&a), "{a}"),
                Ok(ControlCommand::Emotion(e)) => assert!(!e.trim().is_empty()),
                Ok(ControlCommand::Bypass(_)) => {}
                Err(e) => assert!(!e.to_string().is_empty()),
            };
            check(parse_control(&bytes));
            check(parse_control(serde_json::json!({ key: number }).to_string().as_bytes()));
            check(parse_control(serde_json::json!({ key: text }).to_string().as_bytes()));
        }
    }
}
