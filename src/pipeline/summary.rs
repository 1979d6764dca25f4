//! What a finished pipeline did ([`Summary`]) and its end-of-run report.

use crate::sink::SinkStats;
use crate::telemetry::{TelemetrySnapshot, human_us};
use serde::Serialize;

/// What a finished pipeline did.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The source's description.
    pub source: String,
    /// The stage's description at the end of the run (the style in effect after any live
    /// change).
    pub stage: String,
    /// Algorithmic delay of the stage, frames.
    pub algorithmic_latency_frames: usize,
    /// The source's nominal rate, Hz.
    pub nominal_rate_hz: f64,
    /// Wall-clock run time, seconds.
    pub elapsed_s: f64,
    /// Every counter.
    pub telemetry: TelemetrySnapshot,
    /// Per target: label and counters.
    pub sinks: Vec<SinkSummary>,
    /// True when the run ended because `stop` was set (Ctrl-C).
    pub interrupted: bool,
    /// Engine v2: the actions each body's pairs came from at the end ("1: like
    /// walk-left"; empty when the stage chose none).
    pub pairs: String,
}

/// One target's line of the summary.
#[derive(Debug, Clone, Serialize)]
pub struct SinkSummary {
    pub label: String,
    #[serde(flatten)]
    pub stats: SinkStats,
}

impl Summary {
    /// The human-readable end-of-run report.
    pub fn report(&self) -> String {
        let t = &self.telemetry;
        let mut s = format!(
            "{} frames captured, {} processed{}, {} sent ({} body-frames, up to {} bodies) in {:.2} s ({:.1} frames/s)\n\
             dropped: {} at capture -> process, {} at process -> send\n\
             stage: {}{}\n\
             capture -> send latency: p50 {}, p99 {}, max {}, beyond the algorithmic delay of {} frames = {:.0} ms at {:.1} Hz",
            t.captured,
            t.processed,
            if t.flushed > 0 {
                format!(
                    " ({} empty after the source ended, to let the delayed motion out)",
                    t.flushed
                )
            } else {
                String::new()
            },
            t.sent,
            t.body_frames,
            t.bodies_max,
            self.elapsed_s,
            if self.elapsed_s > 0.0 {
                t.sent as f64 / self.elapsed_s
            } else {
                0.0
            },
            t.dropped_capture,
            t.dropped_process,
            self.stage,
            if self.pairs.is_empty() {
                String::new()
            } else {
                format!("; pairs {}", self.pairs)
            },
            human_us(t.latency.p50_us),
            human_us(t.latency.p99_us),
            human_us(t.latency.max_us),
            self.algorithmic_latency_frames,
            if self.nominal_rate_hz > 0.0 {
                self.algorithmic_latency_frames as f64 * 1e3 / self.nominal_rate_hz
            } else {
                0.0
            },
            self.nominal_rate_hz,
        );
        if t.bodies_started + t.bodies_released + t.bodies_rejected + t.joints_held > 0 {
            s.push_str(&format!(
                "\nstyle stage: {} bodies started, {} released, {} body-frames rejected; {} joint samples held (unreliable), {} frames with unreliable joints",
                t.bodies_started,
                t.bodies_released,
                t.bodies_rejected,
                t.joints_held,
                t.frames_with_bad_joints,
            ));
            if t.joints_derived > 0 {
                s.push_str(&format!(
                    "; {} joint samples made from tracked ones (the source lacks them: a pelvis from the hips, wrists from the hands, ...)",
                    t.joints_derived
                ));
            }
            if t.style_turns_limited > 0 {
                s.push_str(&format!(
                    "; {} bone-frames where the style's turn was slowed to {:.0}°/s (it would have snapped)",
                    t.style_turns_limited,
                    crate::style::live::turn_limit::MAX_STYLE_TURN_RAD_S.to_degrees()
                ));
            }
        }
        if t.joints_glitch_filtered > 0 {
            s.push_str(&format!(
                "\nglitch filter: {} joint samples moved back (a bone that turned faster than {:.0}°/s or stretched; --no-glitch-filter sends them as tracked)",
                t.joints_glitch_filtered,
                crate::skeleton::glitch::MAX_BONE_TURN_RAD_S.to_degrees()
            ));
        }
        if t.v2_pair_changes + t.bodies_restarted + t.v2_passthrough_body_frames > 0 {
            s.push_str(&format!(
                "\nengine v2: {} changes of a body's pairs (cross-faded), {} bodies restarted (bone lengths jumped), {} body-frames passed through (hips not tracked)",
                t.v2_pair_changes, t.bodies_restarted, t.v2_passthrough_body_frames,
            ));
        }
        if t.control_applied + t.control_malformed + t.control_rejected + t.control_dropped > 0 {
            s.push_str(&format!(
                "\ncontrol: {} commands applied, {} malformed datagrams dropped, {} rejected, {} dropped (queue full)",
                t.control_applied, t.control_malformed, t.control_rejected, t.control_dropped,
            ));
        }
        for sk in &self.sinks {
            s.push_str(&format!(
                "\n-> {}: {} frames, {} datagrams, {} bytes, {} send errors{}",
                sk.label,
                sk.stats.frames,
                sk.stats.datagrams,
                sk.stats.bytes,
                sk.stats.send_errors,
                if sk.stats.rate_limited > 0 {
                    format!(", {} skipped by its rate limit", sk.stats.rate_limited)
                } else {
                    String::new()
                }
            ));
        }
        s
    }
}
