//! Spectral style transfer (DESIGN.md, "The spectral transfer").

pub mod action_check;
pub mod action_kept;
pub mod analysis;
pub mod evaluate;
pub mod learn;
pub mod live;
pub mod model;
pub mod new_performer;
pub mod positional;
pub mod recognition;
pub mod stream;
pub mod stylize;
pub mod v2;
use crate::settings::KeyError;
use serde::{Deserialize, Serialize};

/// `[style]`: which style is applied and how the streaming stage analyses the motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StyleConfig {
    /// The style to apply: a shipped model name (`angry`, `happy`, `sad`, ...), a path to a
    /// model JSON, or `neutral` for none.
    pub emotion: String,
    /// Intensity α: 0 = bypass, 1 = as learned, up to 2 = exaggerated.
    pub intensity: f64,
    /// Transfer mode: `v2` (engine v2, rotations; live and offline), `positions` (clamped,
    /// signed DC posture offset), `thesis` (Deb 2017 exactly) or `ratio`.
    pub mode: String,
    /// Streaming analysis window, seconds.
    pub window_s: f64,
    /// Streaming algorithmic latency d, frames (output tap N-1-d).
    pub latency_frames: usize,
    /// Streaming analysis window: `mirror` (the window and its time reverse), `hann`
    /// (compensated at the tap) or `rectangular` (see `style::live::window`).
    pub analysis_window: String,
    /// Streaming: the most a bin's amplitude may grow by, as a factor (0 = no limit).
    pub max_gain: f64,
    /// Cross-fade time for emotion and intensity changes while streaming, seconds.
    pub crossfade_s: f64,
    /// A body unseen for this long releases its state, seconds.
    pub body_timeout_s: f64,
    /// Engine v2: how many nearest training actions' pairs a body uses (live and
    /// offline default).
    pub pairs_k: usize,
}

impl Default for StyleConfig {
    fn default() -> StyleConfig {
        StyleConfig {
            emotion: "neutral".into(),
            intensity: 1.0,
            mode: "v2".into(),
            window_s: 2.0,
            latency_frames: 0,
            analysis_window: "predictive".into(),
            max_gain: 0.0,
            crossfade_s: 0.5,
            body_timeout_s: 1.0,
            pairs_k: crate::style::v2::transfer::DEFAULT_PAIRS_K,
        }
    }
}

impl StyleConfig {
    pub(crate) fn validate(&self) -> Result<(), KeyError> {
        if !(self.intensity.is_finite() && (0.0..=2.0).contains(&self.intensity)) {
            return Err(KeyError::new(
                "style.intensity",
                self.intensity,
                "a number in 0..=2",
            ));
        }
        if let Err(e) = self
            .mode
            .parse::<crate::style::positional::transfer::TransferMode>()
        {
            return Err(KeyError::new(
                "style.mode",
                format!("{:?}", self.mode),
                format!("one of v2, positions, thesis, ratio ({e})"),
            ));
        }
        if !(self.window_s.is_finite() && (0.2..=20.0).contains(&self.window_s)) {
            return Err(KeyError::new(
                "style.window_s",
                self.window_s,
                "seconds in 0.2..=20",
            ));
        }
        if self.latency_frames > 600 {
            return Err(KeyError::new(
                "style.latency_frames",
                self.latency_frames,
                "frames below the window length (window_s x rate; 0..=600)",
            ));
        }
        if crate::style::live::window::AnalysisWindow::from_name(&self.analysis_window).is_none() {
            return Err(KeyError::new(
                "style.analysis_window",
                format!("{:?}", self.analysis_window),
                "one of predictive, mirror, hann, rectangular",
            ));
        }
        if !(self.max_gain.is_finite() && (self.max_gain == 0.0 || self.max_gain >= 1.0)) {
            return Err(KeyError::new(
                "style.max_gain",
                self.max_gain,
                "0 (no limit) or a factor >= 1",
            ));
        }
        if !(self.crossfade_s.is_finite() && self.crossfade_s >= 0.0) {
            return Err(KeyError::new(
                "style.crossfade_s",
                self.crossfade_s,
                "seconds >= 0",
            ));
        }
        if !(self.body_timeout_s.is_finite() && self.body_timeout_s > 0.0) {
            return Err(KeyError::new(
                "style.body_timeout_s",
                self.body_timeout_s,
                "seconds > 0",
            ));
        }
        if !(1..=crate::style::v2::live::MAX_PAIRS_K).contains(&self.pairs_k) {
            return Err(KeyError::new(
                "style.pairs_k",
                self.pairs_k,
                format!(
                    "a whole number of actions in 1..={}",
                    crate::style::v2::live::MAX_PAIRS_K
                ),
            ));
        }
        Ok(())
    }
}
