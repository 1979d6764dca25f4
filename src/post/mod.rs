//! After the spectral stage: bone lengths, filters, positions to rotations.

pub mod bones;
pub mod calibration;
pub mod calibration_file;
pub mod fingers;
pub mod mirror;
pub mod one_euro;
pub mod retarget;
pub mod smoothing;

use crate::settings::KeyError;
use serde::{Deserialize, Serialize};

/// `[filter]`: the One Euro filter (Casiez et al. 2012) applied after the spectral stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterConfig {
    /// Apply the filter.
    pub enabled: bool,
    /// Minimum cutoff frequency, Hz (lower = less jitter, more lag at rest).
    pub min_cutoff_hz: f64,
    /// Speed coefficient (higher = less lag when moving fast).
    pub beta: f64,
    /// Cutoff for the derivative, Hz.
    pub d_cutoff_hz: f64,
}

impl Default for FilterConfig {
    fn default() -> FilterConfig {
        FilterConfig {
            enabled: false,
            min_cutoff_hz: 1.0,
            beta: 0.3,
            d_cutoff_hz: 1.0,
        }
    }
}

impl FilterConfig {
    pub(crate) fn validate(&self) -> Result<(), KeyError> {
        for (key, v) in [
            ("filter.min_cutoff_hz", self.min_cutoff_hz),
            ("filter.d_cutoff_hz", self.d_cutoff_hz),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(KeyError::new(key, v, "a frequency > 0 Hz"));
            }
        }
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return Err(KeyError::new("filter.beta", self.beta, "a number >= 0"));
        }
        Ok(())
    }
}
