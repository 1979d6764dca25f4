//! The status line on stderr while the pipeline runs, and the words it shares with the
//! monitor page.

use crate::post::calibration::PerformerControls;
use crate::telemetry::{Telemetry, TelemetrySnapshot, human_us};
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::time::{Duration, Instant};

/// Prints the status line on stderr every `interval` (`None`: never; in place on a
/// terminal, below the log lines ([`crate::term`]), one line each otherwise) until `done` is set, `delay_ms` being the stage's
/// delay, ms. Woken early by the sink thread when it ends.
pub(super) fn print_status(
    done: &AtomicBool,
    interval: Option<Duration>,
    delay_ms: f64,
    t: &Telemetry,
    performer: Option<(&PerformerControls, Option<&std::path::Path>)>,
) {
    let mut last_status = Instant::now();
    let mut last_sent = 0u64;
    let mut kept = 0u64;
    let keep = |kept: &mut u64| {
        if let Some((p, Some(path))) = performer {
            crate::post::calibration_file::save_if_new(p, path, kept);
        }
    };
    while !done.load(Relaxed) {
        keep(&mut kept);
        // Woken early by the sink thread when it ends (spurious wake-ups only mean one
        // more look at the flag).
        std::thread::park_timeout(Duration::from_millis(20));
        if let Some(every) = interval
            && last_status.elapsed() >= every
        {
            let snap = t.snapshot();
            let rate = (snap.sent - last_sent) as f64 / last_status.elapsed().as_secs_f64();
            last_sent = snap.sent;
            last_status = Instant::now();
            let mut line = status_line(&snap, rate, delay_ms, &t.style());
            let pairs = t.pairs();
            if !pairs.is_empty() {
                line.push_str(&format!("  pairs {pairs}"));
            }
            if let Some((p, _)) = performer {
                for said in [p.status(), p.smoothing_status()] {
                    if !said.is_empty() {
                        line.push_str(&format!("  {said}"));
                    }
                }
            }
            crate::term::draw_status(&line);
        }
    }
    keep(&mut kept);
    crate::term::end_status();
}

/// What the status line and the monitor page add to the body count while bodies pass
/// through unstyled (engine v2 styles a body only while its hips, or a pelvis made from
/// them, are tracked).
pub fn unstyled_note(unstyled: u64) -> String {
    if unstyled == 0 {
        String::new()
    } else {
        format!(
            " ({unstyled} unstyled: {})",
            crate::telemetry::UNSTYLED_REASON
        )
    }
}

/// One status line: frames, rate, bodies, drops (capture -> process + process -> send),
/// capture-to-send latency beyond the algorithmic delay, the delay itself
/// (`delay_ms`), and the style.
pub fn status_line(s: &TelemetrySnapshot, rate: f64, delay_ms: f64, style: &str) -> String {
    format!(
        "moodcast: {} frames  {:.1} fps  bodies {}{}  drops {}+{}  latency p50 {} p99 {} max {} + d {:.0} ms  style {}",
        s.sent,
        rate,
        s.bodies_now,
        unstyled_note(s.bodies_unstyled_now),
        s.dropped_capture,
        s.dropped_process,
        human_us(s.latency.p50_us),
        human_us(s.latency.p99_us),
        human_us(s.latency.max_us),
        delay_ms,
        style
    )
}
