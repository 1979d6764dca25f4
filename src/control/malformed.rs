//! Why a control message was dropped ([`Malformed`]), for the control port and the
//! performer's addresses alike.

use crate::capture::osc_in::MAX_BUNDLE_DEPTH;

/// The addresses of the performer's controls (for the "expected" of an unknown address).
pub const PERFORMER_ADDRESSES: &str =
    "/moodcast/calibrate, /moodcast/recentre, /moodcast/mirror, /moodcast/smoothing";

/// Why a control message was dropped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Malformed {
    #[error("not an OSC packet: {0}")]
    NotOsc(String),
    #[error("bundles nested deeper than {MAX_BUNDLE_DEPTH}")]
    TooDeep,
    #[error(
        "unknown address {0} (expected /moodcast/emotion, /moodcast/intensity, /moodcast/bypass, {addresses})",
        addresses = PERFORMER_ADDRESSES
    )]
    Address(String),
    #[error("{addr}: arguments {found}; expected {expected}")]
    Arguments {
        addr: String,
        found: String,
        expected: &'static str,
    },
    #[error(
        "/moodcast/intensity {0} is out of range; expected 0..2 (0 = bypass, 1 = as learned, 2 = exaggerated)"
    )]
    Intensity(String),
    #[error("/moodcast/emotion {0}: {1}")]
    Style(String, String),
}
