//! The TOML configuration: `config/default.toml` unless `--config` names another file;
//! command-line flags override it. Each section belongs to the layer it configures; this
//! module composes them, loads the file and validates it with the key's name in errors.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The shipped default configuration, embedded so that moodcast runs from any directory.
pub const DEFAULT_TOML: &str = include_str!("../config/default.toml");

/// The whole configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// `[stream]`: where frames come from and how they are paced.
    pub stream: StreamConfig,
    /// `[style]`: which style, how strong, and the streaming analysis.
    pub style: crate::style::StyleConfig,
    /// `[filter]`: the optional One Euro jitter filter after the spectral stage.
    pub filter: crate::post::FilterConfig,
    /// `[control]`: the OSC control port (`/moodcast/emotion`, ...).
    pub control: crate::pipeline::ControlConfig,
    /// `[capture]`: live sources (Kinect via OpenNI2 + NiTE2, OSC in).
    pub capture: crate::capture::CaptureConfig,
    /// `[[sink]]`: OSC targets, each with its schema.
    pub sink: Vec<crate::sink::SinkConfig>,
}

impl Default for Config {
    /// The built-in defaults; `config/default.toml` spells out the same values (a test
    /// keeps the two equal).
    fn default() -> Config {
        Config {
            stream: StreamConfig::default(),
            style: Default::default(),
            filter: Default::default(),
            control: Default::default(),
            capture: Default::default(),
            sink: vec![crate::sink::SinkConfig::default()],
        }
    }
}

/// `[stream]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StreamConfig {
    /// `FILE` (.bvh, .csv, .mcr), `kinect`, or `osc:PORT`.
    pub source: String,
    /// Replay speed factor: 1 = real time, 2 = twice as fast, 0 = as fast as possible.
    pub speed: f64,
    /// Replay the file again from the start when it ends.
    #[serde(rename = "loop")]
    pub looped: bool,
    /// Skip this much from the start of the file, seconds.
    pub trim_start_s: f64,
    /// Stop this far into the file, seconds (0 = to the end).
    pub trim_end_s: f64,
    /// Capacity of each bounded channel between threads, frames. When full, the oldest
    /// frame is dropped and counted.
    pub queue_frames: usize,
    /// Seconds between status-line updates on stderr (0 = no status line).
    pub status_interval_s: f64,
}

impl Default for StreamConfig {
    fn default() -> StreamConfig {
        StreamConfig {
            source: DEFAULT_SOURCE.to_string(),
            speed: 1.0,
            looped: false,
            trim_start_s: 0.0,
            trim_end_s: 0.0,
            queue_frames: 8,
            status_interval_s: 1.0,
        }
    }
}

/// The bundled recording `moodcast stream` replays when no source is given.
pub const DEFAULT_SOURCE: &str = "fixtures/kinect-v2/Ges01_wavehand.csv";

/// A configuration error: which file, which key, what was found, what was expected.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{file}: cannot read: {error}")]
    Io { file: String, error: std::io::Error },
    #[error("{file}: {message}")]
    Syntax { file: String, message: String },
    #[error("{file}: key `{key}`: found {found}, expected {expected}")]
    Invalid {
        file: String,
        key: String,
        found: String,
        expected: String,
    },
}

/// A problem with one key, before the file name is known (sections report these).
#[derive(Debug, Clone, PartialEq)]
pub struct KeyError {
    /// Dotted key (`stream.speed`, `sink[1].schema`).
    pub key: String,
    pub found: String,
    pub expected: String,
}

impl KeyError {
    pub fn new(key: impl Into<String>, found: impl ToString, expected: impl Into<String>) -> Self {
        KeyError {
            key: key.into(),
            found: found.to_string(),
            expected: expected.into(),
        }
    }
}

impl KeyError {
    /// Checks that `value`, the setting `key`, is an IP address (addresses to bind).
    pub(crate) fn check_ip(key: &str, value: &str) -> Result<(), KeyError> {
        match value.parse::<std::net::IpAddr>() {
            Ok(_) => Ok(()),
            Err(_) => Err(KeyError::new(
                key,
                format!("{value:?}"),
                "an IP address such as 127.0.0.1",
            )),
        }
    }
}

impl StreamConfig {
    fn validate(&self) -> Result<(), KeyError> {
        use crate::capture::replay::{MAX_SPEED, MIN_SPEED};
        if !(self.speed == 0.0 || (MIN_SPEED..=MAX_SPEED).contains(&self.speed)) {
            return Err(KeyError::new(
                "stream.speed",
                crate::formats::number_text(self.speed),
                format!("0 (as fast as possible) or {MIN_SPEED}..={MAX_SPEED} (1 = real time)"),
            ));
        }
        if !(self.trim_start_s.is_finite() && self.trim_start_s >= 0.0) {
            return Err(KeyError::new(
                "stream.trim_start_s",
                self.trim_start_s,
                "seconds >= 0",
            ));
        }
        if !(self.trim_end_s.is_finite() && self.trim_end_s >= 0.0) {
            return Err(KeyError::new(
                "stream.trim_end_s",
                self.trim_end_s,
                "seconds >= 0 (0 = to the end)",
            ));
        }
        if self.trim_end_s > 0.0 && self.trim_end_s <= self.trim_start_s {
            return Err(KeyError::new(
                "stream.trim_end_s",
                self.trim_end_s,
                format!("0 or more than stream.trim_start_s ({})", self.trim_start_s),
            ));
        }
        if self.queue_frames == 0 || self.queue_frames > 4096 {
            return Err(KeyError::new(
                "stream.queue_frames",
                self.queue_frames,
                "1..=4096 frames",
            ));
        }
        if !(self.status_interval_s.is_finite() && self.status_interval_s >= 0.0) {
            return Err(KeyError::new(
                "stream.status_interval_s",
                self.status_interval_s,
                "seconds >= 0",
            ));
        }
        if self.source.trim().is_empty() {
            return Err(KeyError::new(
                "stream.source",
                "\"\"",
                "a file path, `kinect` or `osc:PORT`",
            ));
        }
        Ok(())
    }
}

impl Config {
    /// Parses and validates configuration text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Config, ConfigError> {
        let config: Config = toml::from_str(text).map_err(|e| ConfigError::Syntax {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        config.validate().map_err(|e| ConfigError::Invalid {
            file: file.to_string(),
            key: e.key,
            found: e.found,
            expected: e.expected,
        })?;
        Ok(config)
    }

    /// Loads `path`, or the shipped default when `path` is `None`.
    pub fn load(path: Option<&Path>) -> Result<Config, ConfigError> {
        match path {
            None => Config::from_toml(DEFAULT_TOML, "config/default.toml (built in)"),
            Some(p) => {
                let file = p.display().to_string();
                let text =
                    crate::formats::input::read_small_text(p).map_err(|error| ConfigError::Io {
                        file: file.clone(),
                        error,
                    })?;
                Config::from_toml(&text, &file)
            }
        }
    }

    /// Checks every section; the first problem found is returned.
    pub fn validate(&self) -> Result<(), KeyError> {
        self.stream.validate()?;
        self.style.validate()?;
        self.filter.validate()?;
        self.control.validate()?;
        self.capture.validate()?;
        for (i, s) in self.sink.iter().enumerate() {
            s.validate(i)?;
        }
        Ok(())
    }
}

/// Resolves a path given in the configuration or on the command line: as given when it
/// exists, else relative to the moodcast source tree (so the bundled fixtures are found
/// when running from elsewhere inside a checkout).
pub fn resolve_data_path(p: &str) -> PathBuf {
    let given = PathBuf::from(p);
    if given.exists() || given.is_absolute() {
        return given;
    }
    let in_tree = Path::new(env!("CARGO_MANIFEST_DIR")).join(p);
    if in_tree.exists() { in_tree } else { given }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_default_parses_and_validates() {
        let c = Config::default();
        assert_eq!(c.stream.source, DEFAULT_SOURCE);
        assert_eq!(
            Config::load(None).unwrap(),
            c,
            "config/default.toml and Config::default() differ"
        );
        assert!(!c.sink.is_empty());
    }

    #[test]
    fn errors_name_the_file_and_key() {
        let e = Config::from_toml("[stream]\nspeed = -2\n", "my.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("my.toml") && e.contains("stream.speed") && e.contains("-2"),
            "{e}"
        );
        let e = Config::from_toml("[stream]\nspede = 2\n", "my.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("my.toml") && e.contains("spede"), "{e}");
        let e = Config::from_toml("[stream]\nspeed = \"fast\"\n", "my.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
    }
}
