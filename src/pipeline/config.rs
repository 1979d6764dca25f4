//! `[stream]`: the pipeline's part of the configuration file.

use crate::settings::KeyError;
use serde::{Deserialize, Serialize};

/// `[stream]`: what the pipeline runs (the source) and how: pacing, trimming, queues,
/// the status line.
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
    /// Hold a bone that turns faster than a human can or stretches (the tracker's
    /// glitches) before the style and the sinks see it (`skeleton::glitch`).
    pub glitch_filter: bool,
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
            glitch_filter: true,
        }
    }
}

/// The bundled recording `moodcast stream` replays when no source is given.
pub const DEFAULT_SOURCE: &str = "fixtures/kinect-v2/Ges01_wavehand.csv";

impl StreamConfig {
    pub(crate) fn validate(&self) -> Result<(), KeyError> {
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
