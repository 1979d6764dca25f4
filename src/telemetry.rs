//! Counters, latency histograms and the status line. Everything here is lock-free
//! (atomics): the capture, process and sink threads update it, the status thread reads it.

use serde::Serialize;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Duration;

/// Sub-buckets per power of two: values are kept with at most 1/16 (6.25 %) relative error.
const SUB_BUCKETS: usize = 16;
/// Powers of two covered: 1 µs .. 2^40 µs.
const OCTAVES: usize = 40;

/// A lock-free histogram of durations in microseconds with log-spaced buckets
/// (HdrHistogram-like, 6.25 % resolution), for p50 / p99 / max.
pub struct LatencyHistogram {
    buckets: Box<[AtomicU64]>,
    count: AtomicU64,
    max_us: AtomicU64,
    sum_us: AtomicU64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    pub fn new() -> LatencyHistogram {
        LatencyHistogram {
            buckets: (0..SUB_BUCKETS * (OCTAVES + 1))
                .map(|_| AtomicU64::new(0))
                .collect(),
            count: AtomicU64::new(0),
            max_us: AtomicU64::new(0),
            sum_us: AtomicU64::new(0),
        }
    }

    fn bucket_of(us: u64) -> usize {
        if us < SUB_BUCKETS as u64 {
            return us as usize;
        }
        let octave = 63 - us.leading_zeros() as usize; // >= 4
        let shift = octave - 4; // SUB_BUCKETS = 2^4
        let sub = ((us >> shift) as usize) & (SUB_BUCKETS - 1);
        ((octave - 3) * SUB_BUCKETS + sub).min(SUB_BUCKETS * (OCTAVES + 1) - 1)
    }

    /// The largest value (µs) that falls in bucket `b` (an upper bound of its values).
    fn bucket_upper(b: usize) -> u64 {
        if b < SUB_BUCKETS {
            return b as u64;
        }
        let octave = b / SUB_BUCKETS + 3;
        let sub = (b % SUB_BUCKETS) as u64;
        let shift = octave - 4;
        (((SUB_BUCKETS as u64) | sub) << shift) + (1u64 << shift) - 1
    }

    /// Records one duration.
    pub fn record(&self, d: Duration) {
        let us = d.as_micros().min(u64::MAX as u128) as u64;
        self.buckets[Self::bucket_of(us)].fetch_add(1, Relaxed);
        self.count.fetch_add(1, Relaxed);
        self.sum_us.fetch_add(us, Relaxed);
        self.max_us.fetch_max(us, Relaxed);
    }

    pub fn count(&self) -> u64 {
        self.count.load(Relaxed)
    }

    /// The `q`-quantile (0..1) in µs: an upper bound within 6.25 % of the true value,
    /// never above the maximum seen. 0 when empty.
    pub fn quantile_us(&self, q: f64) -> u64 {
        let n = self.count();
        if n == 0 {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (b, c) in self.buckets.iter().enumerate() {
            seen += c.load(Relaxed);
            if seen >= rank {
                return Self::bucket_upper(b).min(self.max_us());
            }
        }
        self.max_us()
    }

    pub fn max_us(&self) -> u64 {
        self.max_us.load(Relaxed)
    }

    pub fn mean_us(&self) -> f64 {
        let n = self.count();
        if n == 0 {
            0.0
        } else {
            self.sum_us.load(Relaxed) as f64 / n as f64
        }
    }

    /// p50 / p99 / max summary.
    pub fn summary(&self) -> LatencySummary {
        LatencySummary {
            count: self.count(),
            p50_us: self.quantile_us(0.5),
            p99_us: self.quantile_us(0.99),
            max_us: self.max_us(),
            mean_us: self.mean_us(),
        }
    }
}

/// A latency summary, microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct LatencySummary {
    pub count: u64,
    pub p50_us: u64,
    pub p99_us: u64,
    pub max_us: u64,
    pub mean_us: f64,
}

/// Why engine v2 passes a body through unstyled, as the status line and the monitor
/// page say it.
pub const UNSTYLED_REASON: &str = "hips not tracked";

/// The pipeline's shared counters.
#[derive(Default)]
pub struct Telemetry {
    /// Frames the source produced.
    pub captured: AtomicU64,
    /// Frames dropped because the capture -> process queue was full (oldest dropped).
    pub dropped_capture: AtomicU64,
    /// Frames the process stage handled (the flushed ones included).
    pub processed: AtomicU64,
    /// Empty frames the process stage ran after the source ended, one period apart, so
    /// that the last d frames of motion leave too (d = the stage's algorithmic delay).
    pub flushed: AtomicU64,
    /// Frames dropped because the process -> sink queue was full (oldest dropped).
    pub dropped_process: AtomicU64,
    /// Frames handed to every sink.
    pub sent: AtomicU64,
    /// Body-frames sent (sum over frames of the bodies in them).
    pub body_frames: AtomicU64,
    /// Bodies in the most recent frame.
    pub bodies_now: AtomicU64,
    /// Most bodies seen in one frame.
    pub bodies_max: AtomicU64,
    /// Frames whose processing found non-finite or untracked joints (counted, not fatal).
    pub frames_with_bad_joints: AtomicU64,
    /// Joint samples the style stage held at their last reliable position (not
    /// tracked, inferred, confidence < 0.5 or non-finite), summed over bodies and frames.
    pub joints_held: AtomicU64,
    /// Bodies the style stage started (a new id, or back after its state was released).
    pub bodies_started: AtomicU64,
    /// Bodies whose state the style stage released (unseen longer than the timeout).
    pub bodies_released: AtomicU64,
    /// Bodies the style stage could not take: more than six at once, a wrong joint
    /// count, or no plausible joint at all (counted per frame, left out of the output).
    pub bodies_rejected: AtomicU64,
    /// Engine v2 bodies that started afresh because their bone lengths jumped (a
    /// tracker id taken over by another performer).
    pub bodies_restarted: AtomicU64,
    /// Engine v2 body-frames passed through unstyled because the hips were not tracked.
    pub v2_passthrough_body_frames: AtomicU64,
    /// Bodies of the newest frame passing through unstyled because their hips are not
    /// tracked ([`UNSTYLED_REASON`]) (engine v2; the status line and the monitor page say so while it lasts).
    pub bodies_unstyled_now: AtomicU64,
    /// Joint samples the style stage gave a stand-in made from tracked joints (a pelvis
    /// from the hips, a wrist from the hand: `style::live::derive`), summed over bodies
    /// and frames.
    pub joints_derived: AtomicU64,
    /// Bone-frames whose style turn was slowed to `style::live::turn_limit`'s step (the
    /// style's change of a bone would have jumped), summed over bodies.
    pub style_turns_limited: AtomicU64,
    /// Joint samples the live glitch filter (`skeleton::glitch`) moved back: a bone that
    /// turned faster than a human can or changed its length, summed over bodies.
    pub joints_glitch_filtered: AtomicU64,
    /// Engine v2 changes of a body's chosen actions (or of the cadence its gains are
    /// read at), each cross-faded.
    pub v2_pair_changes: AtomicU64,
    /// Control commands applied (OSC control port and keyboard).
    pub control_applied: AtomicU64,
    /// Control datagrams dropped as malformed (not OSC, unknown address, wrong types).
    pub control_malformed: AtomicU64,
    /// Control commands rejected (an unknown style name or unreadable model file).
    pub control_rejected: AtomicU64,
    /// Control commands dropped because the stage's control queue was full.
    pub control_dropped: AtomicU64,
    /// Capture -> all sinks sent, per frame.
    pub latency: LatencyHistogram,
    /// Time spent in the process stage per frame.
    pub process_time: LatencyHistogram,
    /// The style in effect ("angry 1.00", "neutral"), updated by the process thread when
    /// it changes (rarely; the lock is never held across I/O).
    pub style_label: std::sync::Mutex<String>,
    /// The style pairs the stage chose for the input (engine v2's nearest training
    /// actions, e.g. "walk, walk-left"), for the status; empty until a stage reports
    /// them (the monitor page shows it when it is not empty).
    pub pairs: std::sync::Mutex<String>,
    /// Frames not handed to the monitor page because it still held every buffer or its
    /// queue was full (a slow page gets fewer frames; the stream never waits for it).
    pub monitor_dropped: AtomicU64,
    /// Per target, in the order of the sinks: its label and counters as the sink thread
    /// last published them (about every 100 ms, and at the end). Held only to copy.
    pub targets: std::sync::Mutex<Vec<TargetCounters>>,
}

/// One target's counters, as the sink thread publishes them for live views.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct TargetCounters {
    /// The sink's label ("127.0.0.1:9000 moodcast").
    pub label: String,
    /// Frames handed to the sink.
    pub frames: u64,
    /// Datagrams sent without error.
    pub datagrams: u64,
    /// Bytes sent.
    pub bytes: u64,
    /// Send errors (nobody listening, ...).
    pub send_errors: u64,
    /// Frames skipped by the sink's rate limit.
    pub rate_limited: u64,
    /// Why sends fail, while they do: the latest send error if it is at most
    /// [`PROBLEM_FRESH`] old when the counters are read (`reason` in JSON).
    #[serde(rename = "reason", serialize_with = "fresh_reason")]
    pub problem: Option<crate::sink::SendProblem>,
}

/// How long a send error is shown as the reason a target fails: a receiver that comes
/// back is shown as fine again this long after its last refused datagram.
pub const PROBLEM_FRESH: std::time::Duration = std::time::Duration::from_secs(2);

/// Serializes a target's problem as its reason in words, or `null` when there is none or
/// it is older than [`PROBLEM_FRESH`].
fn fresh_reason<S: serde::Serializer>(
    problem: &Option<crate::sink::SendProblem>,
    s: S,
) -> Result<S::Ok, S::Error> {
    match problem {
        Some(p) if p.at.elapsed() <= PROBLEM_FRESH => s.serialize_some(&p.reason()),
        _ => s.serialize_none(),
    }
}

impl Telemetry {
    pub fn new() -> Telemetry {
        Telemetry::default()
    }

    /// Notes the bodies of a frame about to be sent.
    pub fn note_bodies(&self, n: usize) {
        self.bodies_now.store(n as u64, Relaxed);
        self.bodies_max.fetch_max(n as u64, Relaxed);
        self.body_frames.fetch_add(n as u64, Relaxed);
    }

    /// The style label for the status line.
    pub fn style(&self) -> String {
        self.style_label
            .lock()
            .map(|s| s.clone())
            .unwrap_or_default()
    }

    /// The chosen pairs for the status (empty: none reported).
    pub fn pairs(&self) -> String {
        self.pairs.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// The per-target counters last published.
    pub fn targets(&self) -> Vec<TargetCounters> {
        self.targets.lock().map(|v| v.clone()).unwrap_or_default()
    }

    /// A snapshot of every counter.
    pub fn snapshot(&self) -> TelemetrySnapshot {
        TelemetrySnapshot {
            captured: self.captured.load(Relaxed),
            dropped_capture: self.dropped_capture.load(Relaxed),
            processed: self.processed.load(Relaxed),
            dropped_process: self.dropped_process.load(Relaxed),
            sent: self.sent.load(Relaxed),
            body_frames: self.body_frames.load(Relaxed),
            bodies_now: self.bodies_now.load(Relaxed),
            bodies_max: self.bodies_max.load(Relaxed),
            frames_with_bad_joints: self.frames_with_bad_joints.load(Relaxed),
            flushed: self.flushed.load(Relaxed),
            joints_held: self.joints_held.load(Relaxed),
            bodies_started: self.bodies_started.load(Relaxed),
            bodies_released: self.bodies_released.load(Relaxed),
            bodies_rejected: self.bodies_rejected.load(Relaxed),
            bodies_restarted: self.bodies_restarted.load(Relaxed),
            v2_passthrough_body_frames: self.v2_passthrough_body_frames.load(Relaxed),
            bodies_unstyled_now: self.bodies_unstyled_now.load(Relaxed),
            joints_derived: self.joints_derived.load(Relaxed),
            style_turns_limited: self.style_turns_limited.load(Relaxed),
            joints_glitch_filtered: self.joints_glitch_filtered.load(Relaxed),
            v2_pair_changes: self.v2_pair_changes.load(Relaxed),
            control_applied: self.control_applied.load(Relaxed),
            control_malformed: self.control_malformed.load(Relaxed),
            control_rejected: self.control_rejected.load(Relaxed),
            control_dropped: self.control_dropped.load(Relaxed),
            monitor_dropped: self.monitor_dropped.load(Relaxed),
            latency: self.latency.summary(),
            process_time: self.process_time.summary(),
        }
    }
}

/// Every counter at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct TelemetrySnapshot {
    pub captured: u64,
    pub dropped_capture: u64,
    pub processed: u64,
    pub dropped_process: u64,
    pub sent: u64,
    pub body_frames: u64,
    pub bodies_now: u64,
    pub bodies_max: u64,
    pub frames_with_bad_joints: u64,
    pub flushed: u64,
    pub joints_held: u64,
    pub bodies_started: u64,
    pub bodies_released: u64,
    pub bodies_rejected: u64,
    pub bodies_restarted: u64,
    pub v2_passthrough_body_frames: u64,
    pub bodies_unstyled_now: u64,
    pub joints_derived: u64,
    pub style_turns_limited: u64,
    pub joints_glitch_filtered: u64,
    pub v2_pair_changes: u64,
    pub control_applied: u64,
    pub control_malformed: u64,
    pub control_rejected: u64,
    pub control_dropped: u64,
    pub monitor_dropped: u64,
    pub latency: LatencySummary,
    pub process_time: LatencySummary,
}

/// Formats microseconds for people: `850 µs`, `1.25 ms`, `2.0 s`.
pub fn human_us(us: u64) -> String {
    match us {
        0..1_000 => format!("{us} µs"),
        1_000..1_000_000 => format!("{:.2} ms", us as f64 / 1e3),
        _ => format!("{:.1} s", us as f64 / 1e6),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_bound_their_values_within_the_resolution() {
        for us in [0u64, 1, 15, 16, 17, 100, 999, 1000, 1234, 65_535, 1 << 30] {
            let b = LatencyHistogram::bucket_of(us);
            let hi = LatencyHistogram::bucket_upper(b);
            assert!(hi >= us, "{us} -> bucket {b} upper {hi}");
            assert!((hi - us) as f64 <= us as f64 / 16.0 + 1.0, "{us}: {hi}");
            if b > 0 {
                assert!(LatencyHistogram::bucket_upper(b - 1) < us, "{us}");
            }
        }
    }

    #[test]
    fn quantiles_of_a_known_distribution() {
        let h = LatencyHistogram::new();
        for us in 1..=1000u64 {
            h.record(Duration::from_micros(us));
        }
        let p50 = h.quantile_us(0.5);
        let p99 = h.quantile_us(0.99);
        assert!((500..=532).contains(&p50), "{p50}");
        assert!((990..=1000).contains(&p99), "{p99}");
        assert_eq!(h.max_us(), 1000);
        assert_eq!(h.count(), 1000);
        assert!((h.mean_us() - 500.5).abs() < 1e-9);
        assert_eq!(LatencyHistogram::new().quantile_us(0.5), 0);
    }
}
