//! The live pipeline's threads and channels (DESIGN.md, "Data flow").

use crate::config::KeyError;
use serde::{Deserialize, Serialize};

/// `[control]`: the OSC control port (`/moodcast/emotion s`, `/moodcast/intensity f`,
/// `/moodcast/bypass i`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlConfig {
    /// UDP port to listen on; 0 = no control port.
    pub port: u16,
    /// Address to bind (127.0.0.1: only this machine can steer the stream).
    pub bind: String,
}

impl Default for ControlConfig {
    fn default() -> ControlConfig {
        ControlConfig {
            port: 9100,
            bind: "127.0.0.1".into(),
        }
    }
}

impl ControlConfig {
    pub(crate) fn validate(&self) -> Result<(), KeyError> {
        if self.bind.parse::<std::net::IpAddr>().is_err() {
            return Err(KeyError::new("control.bind", format!("{:?}", self.bind), "an IP address such as 127.0.0.1"));
        }
        Ok(())
    }
}
