//! `[[sink]]`: one OSC target's settings ([`SinkConfig`]), from the configuration file or
//! the command line's `--osc HOST:PORT[,schema][,key=value...]`; the schemas
//! ([`Schema`]) and body selections they name; validation with the key in errors, and the
//! settings in effect once the schema's defaults are filled in.

use super::osc::Packing;
use super::{Coordinates, NimateOptions, OsceletonOptions, VmcOptions, VrchatOptions};
use crate::settings::KeyError;
use serde::{Deserialize, Serialize};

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
    /// port): moodcast 9010 (not 9000, which is VRChat's own), OSCeleton 7110, VMC 39539,
    /// VRChat 9000, NI mate's add-on 7000.
    pub fn default_port(self) -> u16 {
        match self {
            Schema::Moodcast => 9010,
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
    /// Required in a `[[sink]]` entry: one without it is an error, not 127.0.0.1:9010.
    #[serde(default)]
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
    /// Announce the bodies present again every this many seconds (OSCeleton's
    /// `/new_user` + `/new_skel`, the native `/moodcast/body/new`), so that a receiver
    /// started after a body appeared creates it; 0 = only when a body appears.
    pub announce_s: f64,
    /// Smoothing of what this target sends, 0 (none, the default) to 1 (the heaviest):
    /// the One Euro filter on every joint ([`crate::post::smoothing::knob_params`]);
    /// changed live for every target by `/moodcast/smoothing`, the keys and the page.
    #[serde(skip_serializing_if = "is_zero")]
    pub smoothing: f64,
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
            target: "127.0.0.1:9010".into(),
            schema: "moodcast".into(),
            every: 1,
            max_rate_hz: 0.0,
            coordinates: None,
            bodies: None,
            bundles: None,
            announce_s: 1.0,
            smoothing: 0.0,
            osceleton: OsceletonOptions::default(),
            vmc: VmcOptions::default(),
            vrchat: VrchatOptions::default(),
            nimate: NimateOptions::default(),
        }
    }
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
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
    pub(super) fn resolve(&self, prefix: &str) -> Result<Resolved, KeyError> {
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
                if self.target.is_empty() {
                    "nothing (the key is missing or empty)".to_string()
                } else {
                    format!("{:?}", self.target)
                },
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
        if !(self.announce_s.is_finite() && self.announce_s >= 0.0) {
            return Err(KeyError::new(
                key("announce_s"),
                self.announce_s,
                "seconds >= 0 (0 = announce a body only when it appears)",
            ));
        }
        if !(self.smoothing.is_finite() && (0.0..=1.0).contains(&self.smoothing)) {
            return Err(KeyError::new(
                key("smoothing"),
                self.smoothing,
                "0 (no smoothing) to 1 (the heaviest)",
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
        let default = self
            .schema_kind()
            .map_or(Schema::Moodcast.default_port(), Schema::default_port);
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
pub(super) struct Resolved {
    pub(super) schema: Schema,
    /// `HOST:PORT`, the port filled in.
    pub(super) target: String,
    pub(super) coordinates: Coordinates,
    pub(super) bodies: BodySelection,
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
