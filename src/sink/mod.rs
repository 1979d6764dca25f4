//! Where stylized skeletons go: OSC over UDP, one schema per file.

use crate::skeleton::{Frame, Skeleton};

/// Counters of one sink (one target).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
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

use crate::config::KeyError;
use serde::{Deserialize, Serialize};

/// One `[[sink]]` entry: an OSC target and its schema.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SinkConfig {
    /// `HOST:PORT` to send to.
    pub target: String,
    /// `moodcast` (native), `osceleton`, `vmc`, `vrchat` or `nimate`.
    pub schema: String,
}

impl Default for SinkConfig {
    fn default() -> SinkConfig {
        SinkConfig {
            target: "127.0.0.1:9000".into(),
            schema: "moodcast".into(),
        }
    }
}

impl SinkConfig {
    /// Parses the command line's `HOST:PORT[,schema]`.
    pub fn parse_flag(s: &str) -> Result<SinkConfig, String> {
        let (target, schema) = match s.split_once(',') {
            Some((t, sc)) => (t.trim(), sc.trim()),
            None => (s.trim(), "moodcast"),
        };
        let c = SinkConfig {
            target: target.to_string(),
            schema: schema.to_string(),
        };
        c.validate(0).map_err(|e| format!("--osc {s}: found {}, expected {}", e.found, e.expected))?;
        Ok(c)
    }

    pub(crate) fn validate(&self, index: usize) -> Result<(), KeyError> {
        let port_ok = self
            .target
            .rsplit_once(':')
            .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok_and(|p| p > 0));
        if !port_ok {
            return Err(KeyError::new(format!("sink[{index}].target"), format!("{:?}", self.target), "HOST:PORT, e.g. 127.0.0.1:9000"));
        }
        if !SCHEMAS.contains(&self.schema.as_str()) {
            return Err(KeyError::new(format!("sink[{index}].schema"), format!("{:?}", self.schema), format!("one of {}", SCHEMAS.join(", "))));
        }
        Ok(())
    }
}

/// The OSC schemas moodcast speaks.
pub const SCHEMAS: &[&str] = &["moodcast", "osceleton", "vmc", "vrchat", "nimate"];
