//! Where stylized skeletons go: OSC over UDP to the tools that animate avatars, one
//! schema per file.
//!
//! - [`moodcast`]: the native schema (every joint, body ids, confidence, emotion).
//! - [`osceleton`]: OSCeleton's `/joint s i fff` (+ `/new_user`, `/new_skel`, `/lost_user`).
//! - [`vmc`]: a VMC protocol Performer (Unity HumanBodyBones local rotations, face
//!   blendshapes for the emotion), for VSeeFace, Warudo, VNyan, VMC4B, EVMC4U.
//! - [`vrchat`]: VRChat's OSC trackers (`/tracking/trackers/N/position|rotation`).
//! - [`nimate`]: NI mate's format for its Blender add-on (`Head fff`, `/NI_mate_sync`).
//!
//! Each `[[sink]]` of the configuration (or `--osc HOST:PORT[,schema][,key=value...]`)
//! becomes one [`Sink`] through [`build`]: a [`FrameEncoder`] (rate limit, body
//! selection, appear/disappear tracking, the schema's encoder, coordinate preset) in front
//! of a [`udp::UdpSender`]. Every frame goes out as OSC bundles timetagged with the
//! capture time (NTP; "immediately" for frames without one), split so that no datagram
//! exceeds [`osc::MAX_DATAGRAM`] bytes; NI mate's add-on cannot parse bundles, so that
//! schema sends plain messages. Messages are laid out once and updated in place: in
//! steady state nothing here allocates per frame.
//!
//! A receiver that is down, goes away or comes back never stops or slows the pipeline:
//! sends are non-blocking, failures are counted per target ([`SinkStats::send_errors`])
//! and warned about at most every 5 s.

mod bodies;
mod config;
mod encoder;
pub mod moodcast;
pub mod nimate;
pub mod osc;
mod osc_sink;
pub mod osceleton;
mod rate;
pub mod udp;
pub mod vmc;
pub mod vrchat;

use crate::settings::KeyError;
use crate::skeleton::{Frame, Skeleton};
use glam::{DQuat, DVec3};
use serde::Serialize;

pub(crate) use config::validate_scale;
pub use config::{BodySelection, SCHEMAS, Schema, SinkConfig};
pub use encoder::{FrameEncoder, FrameView, SchemaEncoder};
pub use nimate::NimateOptions;
pub use osc::Packing;
pub use osc_sink::{OscSink, build, build_all};
pub use osceleton::OsceletonOptions;
pub use rate::RateLimiter;
pub use vmc::VmcOptions;
pub use vrchat::VrchatOptions;

/// Counters of one sink (one target), as the JSON summary shows them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SinkStats {
    /// Frames handed to the sink.
    pub frames: u64,
    /// Datagrams sent without error.
    pub datagrams: u64,
    /// Bytes sent.
    pub bytes: u64,
    /// Send errors (e.g. ECONNREFUSED when nobody listens), counted, never fatal.
    pub send_errors: u64,
    /// Frames skipped by the rate limit.
    pub rate_limited: u64,
    /// The latest send error, with when it happened (`None`: none yet).
    #[serde(skip)]
    pub problem: Option<SendProblem>,
}

/// Why the latest send to a target failed, kept as the socket reported it (no text is
/// made while streaming: [`SendProblem::reason`] makes it when a view asks).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SendProblem {
    /// The address datagrams go to.
    pub peer: std::net::SocketAddr,
    /// The error's kind.
    pub kind: std::io::ErrorKind,
    /// The system's error code, when it gave one.
    pub os_error: Option<i32>,
    /// When it happened.
    pub at: std::time::Instant,
}

impl SendProblem {
    /// The problem from the socket's own error.
    pub fn of(peer: std::net::SocketAddr, error: &std::io::Error) -> SendProblem {
        SendProblem {
            peer,
            kind: error.kind(),
            os_error: error.raw_os_error(),
            at: std::time::Instant::now(),
        }
    }

    /// In words: `nothing listens at 127.0.0.1:9010 (Connection refused (os error 111))`
    /// for a refused datagram (the receiver's port is closed: the ICMP "port unreachable"
    /// that a connected UDP socket reports as ECONNREFUSED), else the socket's error.
    pub fn reason(&self) -> String {
        let error = self.os_error.map_or_else(
            || std::io::Error::from(self.kind),
            std::io::Error::from_raw_os_error,
        );
        if self.kind == std::io::ErrorKind::ConnectionRefused {
            format!("nothing listens at {} ({error})", self.peer)
        } else {
            format!("sending to {}: {error}", self.peer)
        }
    }
}

/// A destination for frames. `send` must never block for long or fail the pipeline: a
/// receiver that is down is counted in [`SinkStats::send_errors`].
pub trait Sink: Send {
    /// A label for logs and the summary ("127.0.0.1:9010 moodcast").
    fn label(&self) -> String;

    /// Encodes and sends one frame.
    fn send(&mut self, frame: &Frame, skeleton: &Skeleton);

    /// The stream has ended (the file ended, Ctrl-C, the source stopped): tell the
    /// receiver that the bodies it was sent are gone (`/lost_user`,
    /// `/moodcast/body/lost`). The default does nothing.
    fn finish(&mut self, _skeleton: &Skeleton) {}

    /// Follows the performer's calibrations and recentres (see
    /// [`SchemaEncoder::attach_performer`]).
    fn attach_performer(
        &mut self,
        _controls: &std::sync::Arc<crate::post::calibration::PerformerControls>,
    ) {
    }

    /// The counters so far.
    fn stats(&self) -> SinkStats;
}

/// An error setting up a sink: a bad setting, a host that does not resolve, a socket that
/// cannot be opened.
#[derive(Debug, thiserror::Error)]
pub enum SinkError {
    /// A setting is wrong; the key names it (`sink[1].rate_hz`, `--osc`).
    #[error("key `{}`: found {}, expected {}", .0.key, .0.found, .0.expected)]
    Config(KeyError),
    /// The target's host name does not resolve.
    #[error("cannot resolve OSC target {target}: {message}")]
    Resolve { target: String, message: String },
    /// The local socket could not be opened or connected.
    #[error("cannot open a UDP socket for OSC target {target}: {message}")]
    Socket { target: String, message: String },
}

impl From<KeyError> for SinkError {
    fn from(e: KeyError) -> SinkError {
        SinkError::Config(e)
    }
}

/// A coordinate preset: how world positions (metres, right-handed, Y up, X to the
/// sensor's left, Z away from the sensor) are turned into the receiver's axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coordinates {
    /// moodcast's world as is (the Kinect camera convention).
    Kinect,
    /// Unity: left-handed, Y up: `(x, y, -z)`. A performer facing the sensor faces +Z,
    /// their right hand is +X.
    Unity,
    /// Blender: right-handed, Z up: `(-x, z, y)`. A performer facing the sensor faces
    /// -Y (Blender's front view) with their left side at +X.
    Blender,
}

impl Coordinates {
    /// The preset with this name (`kinect`, `unity`, `blender`).
    pub fn from_name(name: &str) -> Option<Coordinates> {
        Some(match name {
            "kinect" => Coordinates::Kinect,
            "unity" => Coordinates::Unity,
            "blender" => Coordinates::Blender,
            _ => return None,
        })
    }

    /// A world point (or direction) in the receiver's axes.
    pub fn apply(self, p: DVec3) -> DVec3 {
        match self {
            Coordinates::Kinect => p,
            Coordinates::Unity => DVec3::new(p.x, p.y, -p.z),
            Coordinates::Blender => DVec3::new(-p.x, p.z, p.y),
        }
    }

    /// A world rotation in the receiver's axes: the rotation that does to converted
    /// vectors what `q` does to world vectors (`apply(q * v) == apply_rotation(q) *
    /// apply(v)`). Unity's mirror flips the axis' x and y: `(-x, -y, z, w)`.
    pub fn apply_rotation(self, q: DQuat) -> DQuat {
        match self {
            Coordinates::Kinect => q,
            Coordinates::Unity => DQuat::from_xyzw(-q.x, -q.y, q.z, q.w),
            Coordinates::Blender => DQuat::from_xyzw(-q.x, q.z, q.y, q.w),
        }
    }
}

/// Which skeleton (name and joint count) a schema last laid out its per-joint messages
/// for, so that it lays them out again only when the skeleton changes.
#[derive(Debug, Default)]
pub(crate) struct SkeletonKey(Option<(String, usize)>);

impl SkeletonKey {
    /// True when `skeleton` is not the one seen last (which it then remembers).
    pub(crate) fn changed(&mut self, skeleton: &Skeleton) -> bool {
        let same = self
            .0
            .as_ref()
            .is_some_and(|(name, len)| name == skeleton.name() && *len == skeleton.len());
        if !same {
            self.0 = Some((skeleton.name().to_string(), skeleton.len()));
        }
        !same
    }
}

/// A joint position in the receiver's axes, or `None` when the joint is missing, not
/// tracked or not finite.
pub(crate) fn joint_position(view: &FrameView<'_>, body: usize, joint: usize) -> Option<DVec3> {
    let j = view.frame.bodies.get(body)?.joints.get(joint)?;
    (j.position.is_finite() && j.state != crate::skeleton::TrackingState::NotTracked)
        .then(|| view.coordinates.apply(j.position))
}

/// How far above Kinect's Neck (the base of the skull) its Head joint (the top of the
/// head) sits, metres: the median over `fixtures/kinect-v2/Ges01_wavehand.csv`.
pub const HEAD_ABOVE_NECK_M: f64 = 0.13;

/// A head position for a skeleton that has no head-top joint (the Bandai BVH skeleton,
/// whose `Head` is Kinect's Neck): [`HEAD_ABOVE_NECK_M`] beyond the neck along the neck
/// (SpineShoulder → Neck), in the receiver's axes; `None` without both joints.
pub(crate) fn derived_head(view: &FrameView<'_>, body: usize) -> Option<DVec3> {
    let sk = view.skeleton;
    let neck = joint_position(
        view,
        body,
        sk.kinect_index(crate::skeleton::KinectJoint::Neck)?,
    )?;
    let base = joint_position(
        view,
        body,
        sk.kinect_index(crate::skeleton::KinectJoint::SpineShoulder)?,
    )?;
    let up = (neck - base).try_normalize()?;
    Some(neck + up * HEAD_ABOVE_NECK_M)
}

/// Warns once per skeleton that `schema` derives the head of a skeleton without one.
pub(crate) fn warn_derived_head(schema: &str, skeleton: &Skeleton) {
    tracing::warn!(
        "{schema}: skeleton '{}' has no head-top joint; sending `head` {:.0} cm beyond its neck along the neck",
        skeleton.name(),
        HEAD_ABOVE_NECK_M * 100.0
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Body, Joint};

    fn frame(t_us: i64, ids: &[u32]) -> Frame {
        Frame {
            time_us: t_us,
            seq: 0,
            bodies: ids
                .iter()
                .map(|&id| Body {
                    id,
                    joints: vec![Joint::tracked(DVec3::ONE); 25],
                })
                .collect(),
            ..Frame::default()
        }
    }

    #[test]
    fn flags_parse_with_schema_and_options() {
        let c = SinkConfig::parse_flag("127.0.0.1:39539,vmc,max_rate_hz=30").unwrap();
        assert_eq!((c.schema.as_str(), c.max_rate_hz), ("vmc", 30.0));
        let c = SinkConfig::parse_flag("localhost:7110,osceleton,osceleton.units=metres,osceleton.multiply=[2, 2, 1],bodies=1,every=2").unwrap();
        assert_eq!(c.osceleton.units, "metres");
        assert_eq!(c.osceleton.multiply, [2.0, 2.0, 1.0]);
        assert_eq!(c.body_selection(), Some(BodySelection::Ids(vec![1])));
        assert_eq!(c.every, 2);
        let c = SinkConfig::parse_flag("10.0.0.2").unwrap();
        assert_eq!(c.resolved_target().as_deref(), Some("10.0.0.2:9010"));
        let c = SinkConfig::parse_flag("10.0.0.2,vrchat").unwrap();
        assert_eq!(c.resolved_target().as_deref(), Some("10.0.0.2:9000"));
        let c = SinkConfig::parse_flag("10.0.0.2,vmc").unwrap();
        assert_eq!(c.resolved_target().as_deref(), Some("10.0.0.2:39539"));
        let c = SinkConfig::parse_flag("[::1]:9001,nimate").unwrap();
        assert_eq!(c.resolved_target().as_deref(), Some("[::1]:9001"));
        assert_eq!(c.packing(), Packing::Messages);
    }

    #[test]
    fn bad_settings_name_their_key() {
        let e = SinkConfig::parse_flag("127.0.0.1:9000,vmc,bodies=all").unwrap_err();
        assert!(
            e.contains("--osc.bodies") && e.contains("one avatar"),
            "{e}"
        );
        let e = SinkConfig::parse_flag("127.0.0.1:9000,vrchat,coordinates=blender").unwrap_err();
        assert!(e.contains("--osc.coordinates"), "{e}");
        let e = SinkConfig::parse_flag("127.0.0.1:9000,moodcast,max_rate_hz=-1").unwrap_err();
        assert!(e.contains("--osc.max_rate_hz") && e.contains("-1"), "{e}");
        let e = SinkConfig::parse_flag("127.0.0.1:9000,moodcast,rate_hz=5").unwrap_err();
        assert!(e.contains("rate_hz"), "{e}");
        let e = SinkConfig::parse_flag("127.0.0.1:0").unwrap_err();
        assert!(e.contains("--osc.target"), "{e}");
        let e = SinkConfig::parse_flag("127.0.0.1:9000,kinectron").unwrap_err();
        assert!(e.contains("--osc.schema") && e.contains("vmc"), "{e}");
        let e = SinkConfig::parse_flag("127.0.0.1:9000,moodcast,every=0").unwrap_err();
        assert!(e.contains("--osc.every"), "{e}");
        let toml = "[[sink]]\ntarget = \"127.0.0.1:9000\"\n[[sink]]\ntarget = \"127.0.0.1:9001\"\nschema = \"vmc\"\nmax_rate_hz = -3\n";
        let e = crate::config::Config::from_toml(toml, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sink[1].max_rate_hz"), "{e}");
    }

    #[test]
    fn the_commented_examples_of_default_toml_are_valid() {
        // Uncomment every "# key = value", "# [[sink]]" and "# [sink.x]" line.
        let text: String = crate::config::DEFAULT_TOML
            .lines()
            .map(|l| match l.strip_prefix("# ") {
                Some(rest)
                    if rest.starts_with("[[sink]]")
                        || rest.starts_with("[sink.")
                        || rest.split_once(" = ").is_some_and(|(k, _)| {
                            k.chars().all(|c| c.is_ascii_lowercase() || c == '_')
                        }) =>
                {
                    rest
                }
                _ => l,
            })
            .collect::<Vec<_>>()
            .join("\n");
        let c = crate::config::Config::from_toml(&text, "default.toml, uncommented").unwrap();
        let schemas: Vec<&str> = c.sink.iter().map(|s| s.schema.as_str()).collect();
        assert_eq!(
            schemas,
            vec!["moodcast", "vmc", "osceleton", "vrchat", "nimate"]
        );
        assert_eq!(c.sink[1].max_rate_hz, 60.0);
        assert_eq!(c.sink[3].vrchat.trackers.len(), 8);
        for s in &c.sink {
            FrameEncoder::new(s).unwrap();
        }
    }

    proptest::proptest! {
        /// Whatever the command line says, parsing `--osc` returns a config or an error
        /// that names the flag; a config it returns always builds an encoder.
        #[test]
        fn parse_flag_never_panics(s in "[ -~]{0,60}", schema in "(moodcast|vmc|vrchat|osceleton|nimate|x)", key in "(every|max_rate_hz|bodies|coordinates|bundles|vmc.scale|osceleton.units|nimate.slash|vrchat.trackers)", value in "[ -~]{0,12}") {
            for flag in [s.clone(), format!("127.0.0.1:9000,{schema},{key}={value}"), format!("{s},{schema}")] {
                match SinkConfig::parse_flag(&flag) {
                    Ok(c) => { FrameEncoder::new(&c).unwrap(); }
                    Err(e) => proptest::prop_assert!(e.starts_with("--osc "), "{e}"),
                }
            }
        }
    }

    #[test]
    fn an_unresolvable_host_is_a_start_up_error() {
        let c = SinkConfig::parse_flag("no-such-host.invalid:9000").unwrap();
        let e = build(&c).err().expect("must fail").to_string();
        assert!(
            e.contains("cannot resolve") && e.contains("no-such-host.invalid:9000"),
            "{e}"
        );
    }

    #[test]
    fn rate_limits_hold_on_jittery_timestamps() {
        // 30 Hz with ±3 ms jitter, limited to 15 Hz and to 10 Hz; and every 3rd frame.
        for (limit, expect) in [(15.0, 150usize), (10.0, 100)] {
            let mut r = RateLimiter::new(1, limit);
            let mut sent = Vec::new();
            for k in 0..300i64 {
                let t = k * 33_333 + [0, 3_000, -3_000, 1_500][k as usize % 4];
                if r.admit(t) {
                    sent.push(t);
                }
            }
            assert!(
                sent.len().abs_diff(expect) <= 1,
                "{limit} Hz: {}",
                sent.len()
            );
            // Never more than rate * window + 1 in any window.
            for w in sent.windows(2) {
                assert!(
                    w[1] - w[0] >= (0.9e6 / limit) as i64 - 1,
                    "{limit} Hz: {w:?}"
                );
            }
        }
        let mut r = RateLimiter::new(3, 0.0);
        assert_eq!((0..30).filter(|&k| r.admit(k * 33_333)).count(), 10);
        // A clock that jumps back restarts the schedule instead of stalling.
        let mut r = RateLimiter::new(1, 10.0);
        assert!(r.admit(5_000_000));
        assert!(r.admit(0));
        assert!(!r.admit(10_000));
        assert!(r.admit(100_000));
    }

    #[test]
    fn first_sticks_to_one_body_and_events_follow_ids() {
        let config = SinkConfig {
            bodies: Some("first".into()),
            ..SinkConfig::default()
        };
        let mut e = FrameEncoder::new(&config).unwrap();
        let sk = Skeleton::kinect_v2();
        e.encode(&frame(0, &[4, 2]), &sk);
        assert_eq!(e.selected, vec![0]);
        assert_eq!(e.tracker.appeared, vec![4]);
        e.encode(&frame(1, &[2, 4]), &sk);
        assert_eq!(e.selected, vec![1], "stays with body 4");
        assert!(e.tracker.appeared.is_empty() && e.tracker.lost.is_empty());
        e.encode(&frame(2, &[2]), &sk);
        assert_eq!(
            (e.tracker.appeared.clone(), e.tracker.lost.clone()),
            (vec![2], vec![4])
        );
        e.encode(&frame(3, &[]), &sk);
        assert_eq!(e.tracker.lost, vec![2]);
    }

    #[test]
    fn coordinate_presets_keep_handedness_where_promised() {
        let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
        // Blender is a proper rotation of the Kinect axes (right-handed stays right-handed).
        let b = Coordinates::Blender;
        assert!((b.apply(x).cross(b.apply(y)) - b.apply(z)).length() < 1e-12);
        // Unity mirrors Z: left-handed.
        let u = Coordinates::Unity;
        assert!((u.apply(x).cross(u.apply(y)) + u.apply(z)).length() < 1e-12);
        // A performer facing the sensor (-Z in moodcast's world) faces Unity's +Z and
        // Blender's -Y.
        assert_eq!(u.apply(-z), z);
        assert_eq!(b.apply(-z), -y);
        // Rotations follow the vectors they rotate.
        let q = DQuat::from_axis_angle(DVec3::new(0.3, -0.5, 0.8).normalize(), 1.1);
        let v = DVec3::new(0.2, 0.7, -0.4);
        for c in [Coordinates::Kinect, u, b] {
            assert!(
                (c.apply(q * v) - c.apply_rotation(q) * c.apply(v)).length() < 1e-12,
                "{c:?}"
            );
        }
    }
}
