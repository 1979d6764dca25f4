//! moodcast's native OSC schema: every joint of every selected body, with body ids,
//! confidence and tracking state, the frame counter and time, and the style in effect.
//!
//! One frame, in the order sent (all in the frame's bundle, split over several bundles
//! with the same timetag when it does not fit one datagram):
//!
//! | address | arguments | meaning |
//! |---|---|---|
//! | `/moodcast/frame` | `i seq, d time_s, i bodies` | frame counter (mod 2³¹), seconds since the session start, bodies that follow |
//! | `/moodcast/style` | `s emotion, f intensity` | style applied (`neutral` when none) and its intensity α (0..2) |
//! | `/moodcast/smoothing` | `f knob` | only while the target smooths: the smoothing knob (0..1) the frame's joints were smoothed with (`smoothing=`, `/moodcast/smoothing`) |
//! | `/moodcast/hand` | `i id, s side, s state` | after a body's joints, for each hand whose state the source reports itself (KinectV2-OSC): `Left`/`Right` (the body's, mirrored with it), `Open`, `Closed` or `Lasso` |
//! | `/moodcast/body/new` | `i id` | a body id not in the previous sent frame; every body sent, again every `announce_s` (default 1 s) |
//! | `/moodcast/body/lost` | `i id` | a body id of the previous sent frame that is gone; every body sent, when the stream ends (file end, Ctrl-C, the OSC tracker stops) |
//! | `/moodcast/body` | `i id, i joints` | a body's joints follow |
//! | `/moodcast/joint` | `i id, s name, f x, f y, f z, f confidence, i state` | one joint: body id, the skeleton's joint name (Kinect SDK names for Kinect), position in metres in the target's coordinate preset (default moodcast's world: X to the sensor's left, Y up, Z away from the sensor), confidence 0..1, tracking state 0 not tracked / 1 inferred / 2 tracked |
//! | `/moodcast/frame/end` | `i seq` | the frame is complete |
//!
//! A joint without a usable position (not tracked, NaN) is sent as `0 0 0` with
//! confidence 0 and state 0, so every body always has all its joints. Addresses are fixed
//! and the body id is an argument, so one python-osc handler per address reads every body:
//!
//! ```python
//! disp.map("/moodcast/joint", lambda addr, body, name, x, y, z, conf, state: ...)
//! ```

use super::osc::{Arg, Message, Packets};
use super::{FrameView, SchemaEncoder, SkeletonKey, joint_position};
use crate::skeleton::{Skeleton, TrackingState};

/// Encoder of the native schema.
pub struct MoodcastEncoder {
    frame: Message,
    style: Message,
    emotion: String,
    new_body: Message,
    lost_body: Message,
    body: Message,
    joints: Vec<Message>,
    skeleton_key: SkeletonKey,
    end: Message,
    smoothing: Message,
    /// `/moodcast/hand` for each side and state, and where the states come from.
    hands: [[Message; 3]; 2],
    performer: Option<std::sync::Arc<crate::post::calibration::PerformerControls>>,
}

fn message(address: &str, args: &[Arg<'_>]) -> Message {
    Message::new(address, args).expect("fixed ASCII addresses and arguments")
}

impl MoodcastEncoder {
    /// The encoder, with its fixed messages laid out.
    pub fn new() -> MoodcastEncoder {
        let mut emotion = String::with_capacity(64);
        emotion.push_str("neutral");
        MoodcastEncoder {
            frame: message(
                "/moodcast/frame",
                &[Arg::Int(0), Arg::Double(0.0), Arg::Int(0)],
            ),
            style: message("/moodcast/style", &[Arg::Str("neutral"), Arg::Float(0.0)]),
            emotion,
            new_body: message("/moodcast/body/new", &[Arg::Int(0)]),
            lost_body: message("/moodcast/body/lost", &[Arg::Int(0)]),
            body: message("/moodcast/body", &[Arg::Int(0), Arg::Int(0)]),
            joints: Vec::new(),
            skeleton_key: SkeletonKey::default(),
            end: message("/moodcast/frame/end", &[Arg::Int(0)]),
            smoothing: message("/moodcast/smoothing", &[Arg::Float(0.0)]),
            hands: ["Left", "Right"].map(|side| {
                ["Open", "Closed", "Lasso"].map(|state| {
                    message(
                        "/moodcast/hand",
                        &[Arg::Int(0), Arg::Str(side), Arg::Str(state)],
                    )
                })
            }),
            performer: None,
        }
    }

    /// Lays out one joint message per joint of `skeleton` (once per skeleton).
    fn prepare(&mut self, skeleton: &Skeleton) {
        if !self.skeleton_key.changed(skeleton) {
            return;
        }
        self.joints = skeleton
            .joint_names()
            .enumerate()
            .map(|(i, name)| {
                let fallback = format!("joint{i}");
                let with_name = |n: &str| {
                    Message::new(
                        "/moodcast/joint",
                        &[
                            Arg::Int(0),
                            Arg::Str(n),
                            Arg::Float(0.0),
                            Arg::Float(0.0),
                            Arg::Float(0.0),
                            Arg::Float(0.0),
                            Arg::Int(0),
                        ],
                    )
                };
                with_name(name)
                    .or_else(|_| with_name(&fallback))
                    .expect("an ASCII fallback name")
            })
            .collect();
    }
}

impl MoodcastEncoder {
    /// The hand states the source reported for body `id` (sides swapped when mirrored).
    fn push_hands(&mut self, id: u32, out: &mut Packets) {
        let Some(p) = &self.performer else {
            return;
        };
        let mut said = p.source_hands.of(id);
        if p.mirrored() {
            said.swap(0, 1);
        }
        for (side, state) in said.iter().enumerate() {
            let Some(state) = state else { continue };
            let msg = &mut self.hands[side][*state as usize];
            msg.set_i32(0, id as i32);
            out.push(msg);
        }
    }
}

impl Default for MoodcastEncoder {
    fn default() -> Self {
        Self::new()
    }
}

impl SchemaEncoder for MoodcastEncoder {
    fn attach_performer(
        &mut self,
        controls: std::sync::Arc<crate::post::calibration::PerformerControls>,
    ) {
        self.performer = Some(controls);
    }

    fn encode(&mut self, view: &FrameView<'_>, out: &mut Packets) {
        self.prepare(view.skeleton);
        if view.end {
            // The stream ended: the bodies are lost, and that is all (no frame).
            for &id in view.lost {
                self.lost_body.set_i32(0, id as i32);
                out.push(&self.lost_body);
            }
            return;
        }
        let frame = view.frame;
        let seq = (frame.seq & 0x7fff_ffff) as i32;
        self.frame.set_i32(0, seq);
        self.frame.set_f64(1, frame.time_s());
        self.frame.set_i32(2, view.bodies.len() as i32);
        out.push(&self.frame);

        let emotion = frame.style.emotion.as_deref().unwrap_or("neutral");
        if emotion != self.emotion && self.style.set_str(0, emotion).is_ok() {
            self.emotion.clear();
            self.emotion.push_str(emotion);
        }
        let intensity = if frame.style.intensity.is_finite() {
            frame.style.intensity
        } else {
            0.0
        };
        self.style.set_f32(1, intensity);
        out.push(&self.style);
        if let Some(k) = view.smoothing {
            self.smoothing.set_f32(0, k);
            out.push(&self.smoothing);
        }

        // The periodic re-announcement names every body sent (those new included).
        if view.announce {
            for &b in view.bodies {
                self.new_body.set_i32(0, frame.bodies[b].id as i32);
                out.push(&self.new_body);
            }
        } else {
            for &id in view.appeared {
                self.new_body.set_i32(0, id as i32);
                out.push(&self.new_body);
            }
        }
        for &id in view.lost {
            self.lost_body.set_i32(0, id as i32);
            out.push(&self.lost_body);
        }
        for &b in view.bodies {
            let body = &frame.bodies[b];
            let id = body.id as i32;
            let count = body.joints.len().min(self.joints.len());
            self.body.set_i32(0, id);
            self.body.set_i32(1, count as i32);
            out.push(&self.body);
            for (j, msg) in self.joints.iter_mut().enumerate().take(count) {
                let joint = &body.joints[j];
                msg.set_i32(0, id);
                match joint_position(view, b, j) {
                    Some(p) => {
                        msg.set_f32s(2, &[p.x as f32, p.y as f32, p.z as f32]);
                        msg.set_f32(5, joint.confidence.clamp(0.0, 1.0));
                        msg.set_i32(6, i32::from(joint.state.to_kinect()));
                    }
                    None => {
                        msg.set_f32s(2, &[0.0, 0.0, 0.0, 0.0]);
                        msg.set_i32(6, i32::from(TrackingState::NotTracked.to_kinect()));
                    }
                }
                out.push(msg);
            }
            self.push_hands(body.id, out);
        }
        self.end.set_i32(0, seq);
        out.push(&self.end);
    }
}

#[cfg(test)]
mod tests {
    use super::super::{FrameEncoder, SinkConfig};
    use crate::skeleton::{Body, CaptureStamp, Frame, Joint, Skeleton, StyleTag};
    use glam::DVec3;
    use rosc::{OscPacket, OscType};

    fn messages(datagrams: Vec<Vec<u8>>) -> Vec<rosc::OscMessage> {
        let mut out = Vec::new();
        for d in datagrams {
            let OscPacket::Bundle(b) = rosc::decoder::decode_udp(&d).unwrap().1 else {
                panic!("bundles expected")
            };
            for c in b.content {
                let OscPacket::Message(m) = c else { panic!() };
                out.push(m);
            }
        }
        out
    }

    #[test]
    fn every_joint_of_every_body_goes_out_with_style_and_events() {
        let sk = Skeleton::kinect_v2();
        let body = |id: u32| Body {
            id,
            joints: (0..25)
                .map(|j| Joint::tracked(DVec3::new(j as f64 * 0.01, 1.0, 2.0 + id as f64)))
                .collect(),
        };
        let mut frame = Frame {
            time_us: 1_500_000,
            seq: 45,
            bodies: vec![body(1), body(3)],
            captured: Some(CaptureStamp::now()),
            style: StyleTag {
                emotion: Some("angry".into()),
                intensity: 0.75,
                fading: None,
            },
        };
        frame.bodies[1].joints[4].position.x = f64::NAN;
        let mut enc = FrameEncoder::new(&SinkConfig::default()).unwrap();
        let packets = enc.encode(&frame, &sk).unwrap();
        assert!(
            packets
                .iter()
                .all(|d| d.len() <= super::super::osc::MAX_DATAGRAM)
        );
        let msgs = messages(packets.iter().map(<[u8]>::to_vec).collect());
        assert_eq!(msgs[0].addr, "/moodcast/frame");
        assert_eq!(
            msgs[0].args,
            vec![OscType::Int(45), OscType::Double(1.5), OscType::Int(2)]
        );
        assert_eq!(
            msgs[1].args,
            vec![OscType::String("angry".into()), OscType::Float(0.75)]
        );
        let new: Vec<_> = msgs
            .iter()
            .filter(|m| m.addr == "/moodcast/body/new")
            .map(|m| m.args[0].clone())
            .collect();
        assert_eq!(new, vec![OscType::Int(1), OscType::Int(3)]);
        let joints: Vec<_> = msgs
            .iter()
            .filter(|m| m.addr == "/moodcast/joint")
            .collect();
        assert_eq!(joints.len(), 50);
        let j = joints
            .iter()
            .find(|m| m.args[0] == OscType::Int(3) && m.args[1] == OscType::String("Head".into()))
            .unwrap();
        assert_eq!(
            &j.args[2..],
            &[
                OscType::Float(0.03),
                OscType::Float(1.0),
                OscType::Float(5.0),
                OscType::Float(1.0),
                OscType::Int(2)
            ]
        );
        let bad = joints
            .iter()
            .find(|m| {
                m.args[0] == OscType::Int(3) && m.args[1] == OscType::String("ShoulderLeft".into())
            })
            .unwrap();
        assert_eq!(bad.args[6], OscType::Int(0));
        assert_eq!(msgs.last().unwrap().addr, "/moodcast/frame/end");

        // Next frame: body 1 gone, a new emotion, no new bodies.
        frame.bodies.remove(0);
        frame.style.emotion = Some("not-confident".into());
        let msgs = messages(
            enc.encode(&frame, &sk)
                .unwrap()
                .iter()
                .map(<[u8]>::to_vec)
                .collect(),
        );
        assert_eq!(msgs[1].args[0], OscType::String("not-confident".into()));
        assert!(msgs.iter().all(|m| m.addr != "/moodcast/body/new"));
        let lost: Vec<_> = msgs
            .iter()
            .filter(|m| m.addr == "/moodcast/body/lost")
            .collect();
        assert_eq!(lost.len(), 1);
        assert_eq!(lost[0].args, vec![OscType::Int(1)]);
    }
}
