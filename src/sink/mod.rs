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

pub mod moodcast;
pub mod nimate;
pub mod osc;
pub mod osceleton;
pub mod udp;
pub mod vmc;
pub mod vrchat;

use crate::settings::KeyError;
use crate::skeleton::{Frame, Skeleton};
use glam::{DQuat, DVec3};
use osc::{Packets, Packing, Timetag};
use serde::{Deserialize, Serialize};

pub use nimate::NimateOptions;
pub use osceleton::OsceletonOptions;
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
}

/// A destination for frames. `send` must never block for long or fail the pipeline: a
/// receiver that is down is counted in [`SinkStats::send_errors`].
pub trait Sink: Send {
    /// A label for logs and the summary ("127.0.0.1:9000 moodcast").
    fn label(&self) -> String;

    /// Encodes and sends one frame.
    fn send(&mut self, frame: &Frame, skeleton: &Skeleton);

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

/// The OSC schemas moodcast speaks.
pub const SCHEMAS: &[&str] = &["moodcast", "osceleton", "vmc", "vrchat", "nimate"];

/// One of [`SCHEMAS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Schema {
    /// moodcast's own schema.
    Moodcast,
    /// OSCeleton (Sensebloom).
    Osceleton,
    /// VMC protocol, Performer to Marionette.
    Vmc,
    /// VRChat OSC trackers.
    Vrchat,
    /// Delicode NI mate (Blender add-on).
    Nimate,
}

impl Schema {
    /// The schema with this name (as in [`SCHEMAS`]).
    pub fn from_name(name: &str) -> Option<Schema> {
        Some(match name {
            "moodcast" => Schema::Moodcast,
            "osceleton" => Schema::Osceleton,
            "vmc" => Schema::Vmc,
            "vrchat" => Schema::Vrchat,
            "nimate" => Schema::Nimate,
            _ => return None,
        })
    }

    /// The schema's name.
    pub fn name(self) -> &'static str {
        match self {
            Schema::Moodcast => "moodcast",
            Schema::Osceleton => "osceleton",
            Schema::Vmc => "vmc",
            Schema::Vrchat => "vrchat",
            Schema::Nimate => "nimate",
        }
    }

    /// The port the schema's receivers listen on by default (used when a target has no
    /// port): moodcast 9000, OSCeleton 7110, VMC 39539, VRChat 9000, NI mate's add-on 7000.
    pub fn default_port(self) -> u16 {
        match self {
            Schema::Moodcast => 9000,
            Schema::Osceleton => 7110,
            Schema::Vmc => 39539,
            Schema::Vrchat => 9000,
            Schema::Nimate => 7000,
        }
    }

    /// Which bodies the schema sends unless told otherwise: VMC and VRChat drive one
    /// avatar, NI mate's add-on names objects after joints (one body), the others all.
    pub fn default_bodies(self) -> BodySelection {
        match self {
            Schema::Moodcast | Schema::Osceleton => BodySelection::All,
            Schema::Vmc | Schema::Vrchat | Schema::Nimate => BodySelection::First,
        }
    }

    /// OSC bundles, except for NI mate, whose Blender add-on reads one plain message per
    /// datagram and silently drops bundles.
    pub fn default_packing(self) -> Packing {
        match self {
            Schema::Nimate => Packing::Messages,
            _ => Packing::Bundles,
        }
    }

    /// The coordinate space the schema's receivers expect: Unity for VMC and VRChat,
    /// the sensor's (moodcast's world) for the others.
    pub fn default_coordinates(self) -> Coordinates {
        match self {
            Schema::Vmc | Schema::Vrchat => Coordinates::Unity,
            _ => Coordinates::Kinect,
        }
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

/// Which bodies of a frame a target gets.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BodySelection {
    /// Every body.
    All,
    /// One body: the one sent last while it stays in view, else the frame's first.
    First,
    /// The bodies with these ids (those present).
    Ids(Vec<u32>),
}

impl BodySelection {
    /// Parses `all`, `first`, or a list of body ids (`3`, `1,4`, `1 4`).
    pub fn parse(s: &str) -> Option<BodySelection> {
        match s.trim() {
            "all" => Some(BodySelection::All),
            "first" => Some(BodySelection::First),
            list => {
                let ids = list
                    .split(|c: char| c == ',' || c.is_whitespace())
                    .filter(|t| !t.is_empty())
                    .map(|t| t.parse::<u32>().ok())
                    .collect::<Option<Vec<u32>>>()?;
                (!ids.is_empty()).then_some(BodySelection::Ids(ids))
            }
        }
    }

    /// True when at most one body is selected per frame.
    pub fn is_single(&self) -> bool {
        match self {
            BodySelection::All => false,
            BodySelection::First => true,
            BodySelection::Ids(ids) => ids.len() == 1,
        }
    }
}

/// One `[[sink]]` entry: an OSC target, its schema and how it is fed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SinkConfig {
    /// `HOST:PORT` to send to (`HOST` alone: the schema's usual port; IPv6 as `[::1]:9000`).
    pub target: String,
    /// `moodcast` (native), `osceleton`, `vmc`, `vrchat` or `nimate`.
    pub schema: String,
    /// Send every k-th frame (1 = every frame).
    pub every: u32,
    /// Send at most this many frames per second, by the frames' own timestamps (0 = no
    /// limit). With `every`, both apply.
    pub max_rate_hz: f64,
    /// Coordinate preset: `kinect`, `unity` or `blender` (default: the schema's own; VMC
    /// and VRChat are always `unity`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coordinates: Option<String>,
    /// Which bodies: `all`, `first`, or ids (`"2"`, `"1,3"`) (default: the schema's; VMC,
    /// VRChat and NI mate take one body).
    #[serde(
        skip_serializing_if = "Option::is_none",
        deserialize_with = "bodies_from_toml"
    )]
    pub bodies: Option<String>,
    /// OSC bundles (true) or one plain message per datagram (false) (default: bundles,
    /// except NI mate).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bundles: Option<bool>,
    /// `[sink.osceleton]`: options of the `osceleton` schema.
    pub osceleton: OsceletonOptions,
    /// `[sink.vmc]`: options of the `vmc` schema.
    pub vmc: VmcOptions,
    /// `[sink.vrchat]`: options of the `vrchat` schema.
    pub vrchat: VrchatOptions,
    /// `[sink.nimate]`: options of the `nimate` schema.
    pub nimate: NimateOptions,
}

impl Default for SinkConfig {
    fn default() -> SinkConfig {
        SinkConfig {
            target: "127.0.0.1:9000".into(),
            schema: "moodcast".into(),
            every: 1,
            max_rate_hz: 0.0,
            coordinates: None,
            bodies: None,
            bundles: None,
            osceleton: OsceletonOptions::default(),
            vmc: VmcOptions::default(),
            vrchat: VrchatOptions::default(),
            nimate: NimateOptions::default(),
        }
    }
}

/// `bodies` as written in TOML: a word or list in a string, one id, or an array of ids.
fn bodies_from_toml<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<String>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Bodies {
        Text(String),
        One(u32),
        Many(Vec<u32>),
    }
    Ok(Option::<Bodies>::deserialize(d)?.map(|b| match b {
        Bodies::Text(s) => s,
        Bodies::One(id) => id.to_string(),
        Bodies::Many(ids) => ids.iter().map(u32::to_string).collect::<Vec<_>>().join(","),
    }))
}

/// Splits at commas outside brackets (`[1, 2, 3]` stays whole).
fn split_top_level(s: &str) -> Vec<&str> {
    let mut parts = Vec::new();
    let (mut depth, mut start) = (0i32, 0usize);
    for (i, c) in s.char_indices() {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&s[start..]);
    parts
}

impl SinkConfig {
    /// Parses the command line's `HOST:PORT[,schema][,key=value...]`, e.g.
    /// `127.0.0.1:39539,vmc,max_rate_hz=30` or
    /// `127.0.0.1:7110,osceleton,osceleton.units=metres,osceleton.confidence=true`.
    /// Keys are those of a `[[sink]]` entry (dotted for the schema tables); values are
    /// TOML values, or plain words taken as strings.
    pub fn parse_flag(s: &str) -> Result<SinkConfig, String> {
        let parts = split_top_level(s);
        let mut table = toml::Table::new();
        table.insert(
            "target".into(),
            toml::Value::String(parts[0].trim().to_string()),
        );
        for (k, part) in parts.iter().enumerate().skip(1) {
            let part = part.trim();
            let Some((key, value)) = part.split_once('=') else {
                if k == 1 {
                    table.insert("schema".into(), toml::Value::String(part.to_string()));
                    continue;
                }
                return Err(format!(
                    "--osc {s}: found {part:?}, expected key=value (e.g. max_rate_hz=30) after the target and schema"
                ));
            };
            let (key, value) = (key.trim(), value.trim());
            let parsed = toml::from_str::<toml::Table>(&format!("v = {value}"))
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(value.to_string()));
            let mut path = key.split('.').peekable();
            let mut at = &mut table;
            while let Some(name) = path.next() {
                if path.peek().is_none() {
                    at.insert(name.to_string(), parsed.clone());
                    break;
                }
                let entry = at
                    .entry(name.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                let toml::Value::Table(inner) = entry else {
                    return Err(format!("--osc {s}: key {key:?} is not a table"));
                };
                at = inner;
            }
        }
        let config: SinkConfig = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| format!("--osc {s}: {}", e.message()))?;
        config.validate_as("--osc").map_err(|e| {
            format!(
                "--osc {s}: key `{}`: found {}, expected {}",
                e.key, e.found, e.expected
            )
        })?;
        Ok(config)
    }

    pub(crate) fn validate(&self, index: usize) -> Result<(), KeyError> {
        self.validate_as(&format!("sink[{index}]"))
    }

    /// Checks every setting; keys in errors start with `prefix` (`sink[1]`, `--osc`).
    pub fn validate_as(&self, prefix: &str) -> Result<(), KeyError> {
        self.resolve(prefix).map(drop)
    }

    /// Checks every setting (as [`SinkConfig::validate_as`]) and returns the ones that
    /// have defaults or need parsing, as they are in effect.
    fn resolve(&self, prefix: &str) -> Result<Resolved, KeyError> {
        let key = |k: &str| format!("{prefix}.{k}");
        let Some(schema) = Schema::from_name(&self.schema) else {
            return Err(KeyError::new(
                key("schema"),
                format!("{:?}", self.schema),
                format!("one of {}", SCHEMAS.join(", ")),
            ));
        };
        let Some(target) = self.resolved_target() else {
            return Err(KeyError::new(
                key("target"),
                format!("{:?}", self.target),
                "HOST:PORT (or HOST), e.g. 127.0.0.1:9000 or [::1]:9000",
            ));
        };
        if self.every == 0 {
            return Err(KeyError::new(
                key("every"),
                self.every,
                "1 or more (1 = every frame)",
            ));
        }
        if !(self.max_rate_hz.is_finite() && self.max_rate_hz >= 0.0) {
            return Err(KeyError::new(
                key("max_rate_hz"),
                self.max_rate_hz,
                "a rate >= 0 Hz (0 = no limit)",
            ));
        }
        let coordinates = self.coordinates_preset().ok_or_else(|| {
            KeyError::new(
                key("coordinates"),
                format!("{:?}", self.coordinates.as_deref().unwrap_or("")),
                "kinect, unity or blender",
            )
        })?;
        if matches!(schema, Schema::Vmc | Schema::Vrchat) && coordinates != Coordinates::Unity {
            return Err(KeyError::new(
                key("coordinates"),
                format!("{coordinates:?}").to_lowercase(),
                format!(
                    "unity (the {} schema is defined in Unity's space)",
                    schema.name()
                ),
            ));
        }
        let bodies = self.body_selection().ok_or_else(|| {
            KeyError::new(
                key("bodies"),
                format!("{:?}", self.bodies.as_deref().unwrap_or("")),
                "all, first, or body ids such as \"1,3\"",
            )
        })?;
        if matches!(schema, Schema::Vmc | Schema::Vrchat) && !bodies.is_single() {
            return Err(KeyError::new(
                key("bodies"),
                format!("{:?}", self.bodies.as_deref().unwrap_or("")),
                format!(
                    "first or one body id (the {} schema drives one avatar)",
                    schema.name()
                ),
            ));
        }
        self.osceleton.validate(&key("osceleton"))?;
        self.vmc.validate(&key("vmc"))?;
        self.vrchat.validate(&key("vrchat"))?;
        self.nimate.validate(&key("nimate"))?;
        Ok(Resolved {
            schema,
            target,
            coordinates,
            bodies,
        })
    }

    /// The schema (`None` when the name is not one of [`SCHEMAS`]).
    pub fn schema_kind(&self) -> Option<Schema> {
        Schema::from_name(&self.schema)
    }

    /// `HOST:PORT` with the schema's default port filled in when the target has none;
    /// `None` for an empty host or a bad port.
    pub fn resolved_target(&self) -> Option<String> {
        let t = self.target.trim();
        let port_of = |p: &str| p.parse::<u16>().ok().filter(|&p| p > 0);
        let default = self.schema_kind().map_or(9000, Schema::default_port);
        if let Some(rest) = t.strip_prefix('[') {
            let (host, after) = rest.split_once(']')?;
            if host.is_empty() {
                return None;
            }
            return match after.strip_prefix(':') {
                Some(p) => port_of(p).map(|p| format!("[{host}]:{p}")),
                None if after.is_empty() => Some(format!("[{host}]:{default}")),
                None => None,
            };
        }
        match t.rsplit_once(':') {
            Some((host, p)) if !host.is_empty() && !host.contains(':') => {
                port_of(p).map(|p| format!("{host}:{p}"))
            }
            Some(_) => None,
            None if !t.is_empty() => Some(format!("{t}:{default}")),
            None => None,
        }
    }

    /// The coordinate preset in effect (`None` for an unknown name).
    pub fn coordinates_preset(&self) -> Option<Coordinates> {
        match &self.coordinates {
            Some(name) => Coordinates::from_name(name),
            None => Some(
                self.schema_kind()
                    .map_or(Coordinates::Kinect, Schema::default_coordinates),
            ),
        }
    }

    /// The body selection in effect (`None` when it does not parse).
    pub fn body_selection(&self) -> Option<BodySelection> {
        match &self.bodies {
            Some(s) => BodySelection::parse(s),
            None => Some(
                self.schema_kind()
                    .map_or(BodySelection::All, Schema::default_bodies),
            ),
        }
    }

    /// Bundles or plain messages, as configured or the schema's default.
    pub fn packing(&self) -> Packing {
        match self.bundles {
            Some(true) => Packing::Bundles,
            Some(false) => Packing::Messages,
            None => self
                .schema_kind()
                .map_or(Packing::Bundles, Schema::default_packing),
        }
    }
}

/// The settings of a checked [`SinkConfig`] as they are in effect.
struct Resolved {
    schema: Schema,
    /// `HOST:PORT`, the port filled in.
    target: String,
    coordinates: Coordinates,
    bodies: BodySelection,
}

/// What a schema encoder sees of one frame.
pub struct FrameView<'a> {
    /// The frame (time, seq, style, all bodies).
    pub frame: &'a Frame,
    /// The joint set of every body.
    pub skeleton: &'a Skeleton,
    /// Indices into `frame.bodies` of the bodies this target gets, in frame order.
    pub bodies: &'a [usize],
    /// Ids of selected bodies that were not in the previous sent frame.
    pub appeared: &'a [u32],
    /// Ids of bodies sent in the previous sent frame that are gone (or deselected) now.
    pub lost: &'a [u32],
    /// The target's coordinate preset.
    pub coordinates: Coordinates,
}

/// One schema: turns a frame into OSC messages pushed onto `out`.
pub trait SchemaEncoder: Send {
    /// Encodes one frame. `out` has been started with the frame's timetag.
    fn encode(&mut self, view: &FrameView<'_>, out: &mut Packets);
}

/// Admits frames by count (`every`) and by rate (`max_rate_hz`, by frame timestamps).
#[derive(Debug, Clone)]
pub struct RateLimiter {
    every: u32,
    period_us: i64,
    offered: u64,
    next_due_us: Option<i64>,
    last_time_us: Option<i64>,
}

impl RateLimiter {
    /// Every `every`-th frame, and at most `max_rate_hz` frames per second (0 = no limit).
    pub fn new(every: u32, max_rate_hz: f64) -> RateLimiter {
        let period_us = if max_rate_hz > 0.0 && max_rate_hz.is_finite() {
            (1e6 / max_rate_hz).round() as i64
        } else {
            0
        };
        RateLimiter {
            every: every.max(1),
            period_us,
            offered: 0,
            next_due_us: None,
            last_time_us: None,
        }
    }

    /// True when the frame at `time_us` (µs, the frame's own clock) should be sent.
    ///
    /// The rate limit schedules sends one period apart and admits a frame up to 10 % of
    /// a period early, so a 30 Hz input limited to 15 Hz sends every other frame despite
    /// timestamp jitter, while over any stretch of time no more than `rate × time + 1`
    /// frames pass. A clock that jumps back (a looped file) restarts the schedule.
    pub fn admit(&mut self, time_us: i64) -> bool {
        self.offered += 1;
        if !(self.offered - 1).is_multiple_of(u64::from(self.every)) {
            return false;
        }
        if self.period_us == 0 {
            return true;
        }
        if self.last_time_us.is_some_and(|t| time_us < t) {
            self.next_due_us = None;
        }
        self.last_time_us = Some(time_us);
        let slack = self.period_us / 10;
        match self.next_due_us {
            Some(due) if time_us < due - slack => false,
            Some(due) => {
                self.next_due_us = Some(if time_us > due + self.period_us {
                    time_us + self.period_us
                } else {
                    due + self.period_us
                });
                true
            }
            None => {
                self.next_due_us = Some(time_us + self.period_us);
                true
            }
        }
    }
}

/// Which body ids a target saw in its last sent frame, to report appearances and losses.
#[derive(Debug, Clone, Default)]
struct BodyTracker {
    last: Vec<u32>,
    now: Vec<u32>,
    appeared: Vec<u32>,
    lost: Vec<u32>,
}

impl BodyTracker {
    fn new() -> BodyTracker {
        BodyTracker {
            last: Vec::with_capacity(16),
            now: Vec::with_capacity(16),
            appeared: Vec::with_capacity(16),
            lost: Vec::with_capacity(16),
        }
    }

    fn update(&mut self, frame: &Frame, selected: &[usize]) {
        self.now.clear();
        self.now
            .extend(selected.iter().map(|&i| frame.bodies[i].id));
        self.appeared.clear();
        self.appeared.extend(
            self.now
                .iter()
                .copied()
                .filter(|id| !self.last.contains(id)),
        );
        self.lost.clear();
        self.lost.extend(
            self.last
                .iter()
                .copied()
                .filter(|id| !self.now.contains(id)),
        );
        std::mem::swap(&mut self.last, &mut self.now);
    }
}

/// Everything of a target but the socket: rate limit, body selection, body events, the
/// schema's encoder and the reusable datagram buffer. Usable on its own (tests,
/// benchmarks, writing datagrams elsewhere).
pub struct FrameEncoder {
    schema: Schema,
    encoder: Box<dyn SchemaEncoder>,
    packets: Packets,
    rate: RateLimiter,
    selection: BodySelection,
    sticky: Option<u32>,
    selected: Vec<usize>,
    tracker: BodyTracker,
    coordinates: Coordinates,
}

impl FrameEncoder {
    /// Builds the encoder for `config` (validated with keys starting `sink`).
    pub fn new(config: &SinkConfig) -> Result<FrameEncoder, SinkError> {
        Ok(Self::resolved(config, config.resolve("sink")?))
    }

    /// The encoder for `config`, whose settings in effect are `resolved`.
    fn resolved(config: &SinkConfig, resolved: Resolved) -> FrameEncoder {
        let Resolved {
            schema,
            coordinates,
            bodies,
            ..
        } = resolved;
        let encoder: Box<dyn SchemaEncoder> = match schema {
            Schema::Moodcast => Box::new(moodcast::MoodcastEncoder::new()),
            Schema::Osceleton => Box::new(osceleton::OsceletonEncoder::new(&config.osceleton)),
            Schema::Vmc => Box::new(vmc::VmcEncoder::new(&config.vmc)),
            Schema::Vrchat => Box::new(vrchat::VrchatEncoder::new(&config.vrchat)),
            Schema::Nimate => Box::new(nimate::NimateEncoder::new(&config.nimate)),
        };
        FrameEncoder {
            schema,
            encoder,
            packets: Packets::new(config.packing()),
            rate: RateLimiter::new(config.every, config.max_rate_hz),
            selection: bodies,
            sticky: None,
            selected: Vec::with_capacity(16),
            tracker: BodyTracker::new(),
            coordinates,
        }
    }

    /// The schema this encoder speaks.
    pub fn schema(&self) -> Schema {
        self.schema
    }

    fn select(&mut self, frame: &Frame) {
        self.selected.clear();
        match &self.selection {
            BodySelection::All => self.selected.extend(0..frame.bodies.len()),
            BodySelection::Ids(ids) => self.selected.extend(
                frame
                    .bodies
                    .iter()
                    .enumerate()
                    .filter(|(_, b)| ids.contains(&b.id))
                    .map(|(i, _)| i),
            ),
            BodySelection::First => {
                let keep = self
                    .sticky
                    .and_then(|id| frame.bodies.iter().position(|b| b.id == id));
                if let Some(i) = keep.or(if frame.bodies.is_empty() {
                    None
                } else {
                    Some(0)
                }) {
                    self.sticky = Some(frame.bodies[i].id);
                    self.selected.push(i);
                }
            }
        }
    }

    /// Encodes `frame` into datagrams, or returns `None` when the rate limit skips it.
    pub fn encode(&mut self, frame: &Frame, skeleton: &Skeleton) -> Option<&Packets> {
        if !self.rate.admit(frame.time_us) {
            return None;
        }
        let timetag = frame
            .captured
            .map_or(Timetag::IMMEDIATE, |c| Timetag::from_unix_us(c.unix_us));
        self.select(frame);
        self.tracker.update(frame, &self.selected);
        self.packets.begin(timetag);
        let view = FrameView {
            frame,
            skeleton,
            bodies: &self.selected,
            appeared: &self.tracker.appeared,
            lost: &self.tracker.lost,
            coordinates: self.coordinates,
        };
        self.encoder.encode(&view, &mut self.packets);
        self.packets.finish();
        Some(&self.packets)
    }
}

/// An OSC target: a [`FrameEncoder`] feeding a [`udp::UdpSender`].
pub struct OscSink {
    label: String,
    encoder: FrameEncoder,
    sender: udp::UdpSender,
    stats: SinkStats,
}

impl OscSink {
    /// Validates `config`, resolves its host and opens the socket (keys in errors start
    /// with `prefix`, e.g. `sink[1]`).
    pub fn new(config: &SinkConfig, prefix: &str) -> Result<OscSink, SinkError> {
        let resolved = config.resolve(prefix)?;
        let sender = udp::UdpSender::connect(&resolved.target)?;
        let label = format!("{} {}", resolved.target, resolved.schema.name());
        Ok(OscSink {
            label,
            encoder: FrameEncoder::resolved(config, resolved),
            sender,
            stats: SinkStats::default(),
        })
    }

    /// Where datagrams go.
    pub fn peer(&self) -> std::net::SocketAddr {
        self.sender.peer()
    }
}

impl Sink for OscSink {
    fn label(&self) -> String {
        self.label.clone()
    }

    fn send(&mut self, frame: &Frame, skeleton: &Skeleton) {
        self.stats.frames += 1;
        let Some(packets) = self.encoder.encode(frame, skeleton) else {
            self.stats.rate_limited += 1;
            return;
        };
        for datagram in packets.iter() {
            match self.sender.send(datagram) {
                Ok(()) => {
                    self.stats.datagrams += 1;
                    self.stats.bytes += datagram.len() as u64;
                }
                Err(_) => self.stats.send_errors += 1,
            }
        }
    }

    fn stats(&self) -> SinkStats {
        self.stats
    }
}

/// Builds the sink for one `[[sink]]` entry (or `--osc` flag): validates it, resolves the
/// host (an unresolvable host is an error naming it) and opens a non-blocking UDP socket.
pub fn build(config: &SinkConfig) -> Result<Box<dyn Sink>, SinkError> {
    Ok(Box::new(OscSink::new(config, "sink")?))
}

/// Builds every sink, naming the entry (`sink[2]`) in errors.
pub fn build_all(configs: &[SinkConfig]) -> Result<Vec<Box<dyn Sink>>, SinkError> {
    configs
        .iter()
        .enumerate()
        .map(|(i, c)| OscSink::new(c, &format!("sink[{i}]")).map(|s| Box::new(s) as Box<dyn Sink>))
        .collect()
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

/// Checks a schema's position multiplier, `{prefix}.scale`: finite and above 0.
pub(crate) fn validate_scale(prefix: &str, scale: f64) -> Result<(), KeyError> {
    if scale.is_finite() && scale > 0.0 {
        Ok(())
    } else {
        Err(KeyError::new(
            format!("{prefix}.scale"),
            scale,
            "a multiplier > 0",
        ))
    }
}

/// A joint position in the receiver's axes, or `None` when the joint is missing, not
/// tracked or not finite.
pub(crate) fn joint_position(view: &FrameView<'_>, body: usize, joint: usize) -> Option<DVec3> {
    let j = view.frame.bodies.get(body)?.joints.get(joint)?;
    (j.position.is_finite() && j.state != crate::skeleton::TrackingState::NotTracked)
        .then(|| view.coordinates.apply(j.position))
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
        assert_eq!(c.sink[3].vrchat.trackers.len(), 3);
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
