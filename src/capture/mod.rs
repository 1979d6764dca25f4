//! Where skeletons come from. A [`Source`] yields [`Frame`]s one at a time, paced as they
//! happen (live) or by their own timestamps (replay); the capture thread of
//! [`crate::pipeline`] drives it.
//!
//! - [`replay`]: plays any motion file at a speed factor, optionally looped and trimmed.

pub mod replay;

use crate::skeleton::{Frame, Skeleton};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// An error from a source. Live sources retry on their own; what reaches the pipeline
/// ends the capture.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// Opening or reading a file failed.
    #[error(transparent)]
    Format(#[from] crate::formats::FormatError),
    /// A device, library or socket problem, with what to do about it.
    #[error("{0}")]
    Device(String),
    /// A bad setting for the source.
    #[error("{0}")]
    Config(String),
}

/// A producer of skeleton frames.
pub trait Source: Send {
    /// The joint set every body of every frame speaks.
    fn skeleton(&self) -> Arc<Skeleton>;

    /// The nominal frame rate, Hz.
    fn nominal_rate_hz(&self) -> f64;

    /// A short description for the status line and logs ("Ges01_wavehand.csv at 1x").
    fn describe(&self) -> String;

    /// Blocks until the next frame is due and returns it; `Ok(None)` at the end of input.
    /// Must return within about 100 ms once `stop` is set (then `Ok(None)`).
    fn next_frame(&mut self, stop: &AtomicBool) -> Result<Option<Frame>, CaptureError>;
}

use crate::config::KeyError;
use serde::{Deserialize, Serialize};

/// `[capture]`: live sources.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CaptureConfig {
    /// Path to `libNiTE2.so` (or its folder); empty = `NITE2_REDIST64`, then the library
    /// search path.
    pub nite2_path: String,
    /// OpenNI2 device URI to open; empty = the first device.
    pub device_uri: String,
    /// Address the `osc:PORT` source binds to (127.0.0.1 unless you need other machines).
    pub osc_bind: String,
}

impl Default for CaptureConfig {
    fn default() -> CaptureConfig {
        CaptureConfig {
            nite2_path: String::new(),
            device_uri: String::new(),
            osc_bind: "127.0.0.1".into(),
        }
    }
}

impl CaptureConfig {
    pub(crate) fn validate(&self) -> Result<(), KeyError> {
        if self.osc_bind.parse::<std::net::IpAddr>().is_err() {
            return Err(KeyError::new("capture.osc_bind", format!("{:?}", self.osc_bind), "an IP address such as 127.0.0.1"));
        }
        Ok(())
    }
}
