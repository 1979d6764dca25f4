//! Shared by the tests and benches that play a tracker sending OSC to moodcast's
//! `osc:PORT` source (`capture_osc`, `capture_record`, `hardening_live`,
//! `benches/capture.rs`): OSCeleton's joint names and one OSCeleton frame as a bundle.
#![allow(dead_code)]

use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

/// OSCeleton's 15 joint names, in the order it sends them.
pub const OSCELETON_JOINTS: [&str; 15] = [
    "head",
    "neck",
    "torso",
    "l_shoulder",
    "l_elbow",
    "l_hand",
    "r_shoulder",
    "r_elbow",
    "r_hand",
    "l_hip",
    "l_knee",
    "l_foot",
    "r_hip",
    "r_knee",
    "r_foot",
];

/// One OSCeleton frame of user `user`: a bundle of 15 `/joint` messages, joint `k` of
/// [`OSCELETON_JOINTS`] at `xyz(k)` (OSCeleton's units: raw millimetres, or 0..1
/// normalised with its `-r`).
pub fn osceleton_bundle(user: i32, xyz: impl Fn(usize) -> [f32; 3]) -> Vec<u8> {
    let content = OSCELETON_JOINTS
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let [x, y, z] = xyz(k);
            OscPacket::Message(OscMessage {
                addr: "/joint".into(),
                args: vec![
                    OscType::String(name.to_string()),
                    OscType::Int(user),
                    OscType::Float(x),
                    OscType::Float(y),
                    OscType::Float(z),
                ],
            })
        })
        .collect();
    rosc::encoder::encode(&OscPacket::Bundle(OscBundle {
        timetag: OscTime {
            seconds: 0,
            fractional: 1,
        },
        content,
    }))
    .unwrap()
}
