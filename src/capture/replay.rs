//! Replay of a motion file as a [`Source`]: frames are paced by their own timestamps at a
//! speed factor (1 = real time, 2 = twice as fast, 0 = as fast as possible), optionally
//! trimmed to a time range and looped. Looping keeps time monotonic: each pass starts one
//! frame period after the previous pass ended.

use super::{CaptureError, Source};
use crate::skeleton::{Clip, Frame, Skeleton};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How to replay a clip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayOptions {
    /// 1 = real time, 0 = as fast as possible.
    pub speed: f64,
    /// Start again at the end.
    pub looped: bool,
    /// Skip the first seconds of the clip.
    pub trim_start_s: f64,
    /// Stop at this time into the clip, seconds (0 = the end).
    pub trim_end_s: f64,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            speed: 1.0,
            looped: false,
            trim_start_s: 0.0,
            trim_end_s: 0.0,
        }
    }
}

/// A clip played back as a live source.
pub struct ReplaySource {
    clip: Clip,
    options: ReplayOptions,
    /// Index of the next frame within `clip.frames`.
    next: usize,
    /// Time added to the clip's times for the current pass, µs.
    pass_offset_us: i64,
    /// Length of one pass including one frame period, µs.
    pass_length_us: i64,
    /// Output sequence number.
    seq: u64,
    /// Wall-clock instant of output time 0 (set at the first frame).
    started: Option<Instant>,
    passes: u64,
}

/// Slowest replay speed (a thousandth of real time).
pub const MIN_SPEED: f64 = 1e-3;

/// Fastest paced replay speed (faster than this, use 0: as fast as possible).
pub const MAX_SPEED: f64 = 1e3;

/// Longest single sleep, so that a stop request is seen quickly.
const SLEEP_SLICE: Duration = Duration::from_millis(20);

impl ReplaySource {
    /// Prepares `clip` for replay: trims it, rebases its times to start at 0.
    pub fn new(mut clip: Clip, options: ReplayOptions) -> Result<ReplaySource, CaptureError> {
        if !(options.speed == 0.0 || (MIN_SPEED..=MAX_SPEED).contains(&options.speed)) {
            return Err(CaptureError::Config(format!(
                "replay speed {} is not valid; expected 0 (as fast as possible) or {MIN_SPEED}..={MAX_SPEED} (1 = real time)",
                crate::formats::number_text(options.speed)
            )));
        }
        let Some(first) = clip.frames.first().map(|f| f.time_us) else {
            return Err(CaptureError::Config(format!(
                "{}: the file has no frames to replay",
                clip.source
            )));
        };
        let duration_s = clip.duration_s();
        let start = first.saturating_add((options.trim_start_s * 1e6).round() as i64);
        let end = if options.trim_end_s > 0.0 {
            first.saturating_add((options.trim_end_s * 1e6).round() as i64)
        } else {
            i64::MAX
        };
        clip.frames
            .retain(|f| f.time_us >= start && f.time_us <= end);
        let Some(t0) = clip.frames.first().map(|f| f.time_us) else {
            return Err(CaptureError::Config(format!(
                "{}: no frames between {} s and {} (the clip lasts {:.3} s)",
                clip.source,
                crate::formats::number_text(options.trim_start_s),
                if options.trim_end_s > 0.0 {
                    format!("{} s", crate::formats::number_text(options.trim_end_s))
                } else {
                    "the end".into()
                },
                duration_s
            )));
        };
        for f in &mut clip.frames {
            f.time_us -= t0;
        }
        let period_us = if clip.rate_hz > 0.0 {
            (1e6 / clip.rate_hz).round() as i64
        } else {
            33_333
        };
        let last = clip.frames.last().map_or(0, |f| f.time_us);
        Ok(ReplaySource {
            pass_length_us: last + period_us,
            clip,
            options,
            next: 0,
            pass_offset_us: 0,
            seq: 0,
            started: None,
            passes: 0,
        })
    }

    /// The clip being replayed (trimmed, times from 0).
    pub fn clip(&self) -> &Clip {
        &self.clip
    }

    /// Completed passes through the clip.
    pub fn passes(&self) -> u64 {
        self.passes
    }

    /// Sleeps until output time `t_us` is due; false when stopped meanwhile.
    fn wait_until(&mut self, t_us: i64, stop: &AtomicBool) -> bool {
        if self.options.speed == 0.0 {
            return !stop.load(Ordering::Relaxed);
        }
        let started = *self.started.get_or_insert_with(Instant::now);
        // Beyond what an `Instant` can hold, the frame is never due: wait for the stop.
        let due = Duration::try_from_secs_f64(t_us.max(0) as f64 * 1e-6 / self.options.speed)
            .ok()
            .and_then(|d| started.checked_add(d));
        loop {
            if stop.load(Ordering::Relaxed) {
                return false;
            }
            let now = Instant::now();
            match due {
                Some(due) if now >= due => return true,
                Some(due) => std::thread::sleep((due - now).min(SLEEP_SLICE)),
                None => std::thread::sleep(SLEEP_SLICE),
            }
        }
    }

    /// Advances to the next frame index, looping if asked; `None` at the end.
    fn advance(&mut self) -> Option<usize> {
        if self.next >= self.clip.frames.len() {
            if !self.options.looped {
                return None;
            }
            self.passes += 1;
            self.next = 0;
            self.pass_offset_us += self.pass_length_us;
        }
        let i = self.next;
        self.next += 1;
        Some(i)
    }
}

impl Source for ReplaySource {
    fn skeleton(&self) -> Arc<Skeleton> {
        self.clip.skeleton.clone()
    }

    fn nominal_rate_hz(&self) -> f64 {
        self.clip.rate_hz
    }

    fn describe(&self) -> String {
        let speed = if self.options.speed == 0.0 {
            "as fast as possible".to_string()
        } else {
            format!("at {}x", self.options.speed)
        };
        format!(
            "{} ({} frames, {:.1} s) {speed}{}",
            self.clip.source,
            self.clip.frames.len(),
            self.clip.duration_s(),
            if self.options.looped { ", looped" } else { "" }
        )
    }

    fn next_frame_into(
        &mut self,
        stop: &AtomicBool,
        frame: &mut Frame,
    ) -> Result<bool, CaptureError> {
        let Some(i) = self.advance() else {
            return Ok(false);
        };
        let t = self.clip.frames[i].time_us + self.pass_offset_us;
        if !self.wait_until(t, stop) {
            return Ok(false);
        }
        frame.copy_from(&self.clip.frames[i]);
        frame.time_us = t;
        frame.seq = self.seq;
        self.seq += 1;
        Ok(true)
    }

    fn is_live(&self) -> bool {
        self.options.speed > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;
    use glam::DVec3;

    fn clip(n: usize) -> Clip {
        Clip::single_body(
            Skeleton::kinect_v2_arc(),
            100.0,
            0,
            "test",
            (0..n).map(|i| {
                (
                    1_000_000 + i as i64 * 10_000,
                    vec![Joint::tracked(DVec3::splat(i as f64)); 25],
                )
            }),
        )
    }

    fn drain(src: &mut ReplaySource, max: usize) -> Vec<Frame> {
        let stop = AtomicBool::new(false);
        let mut out = Vec::new();
        while out.len() < max {
            match src.next_frame(&stop).unwrap() {
                Some(f) => out.push(f),
                None => break,
            }
        }
        out
    }

    #[test]
    fn trims_rebases_and_loops_with_monotonic_time() {
        let opts = ReplayOptions {
            speed: 0.0,
            looped: true,
            trim_start_s: 0.02,
            trim_end_s: 0.05,
        };
        let mut src = ReplaySource::new(clip(10), opts).unwrap();
        assert_eq!(src.clip().frames.len(), 4); // 20, 30, 40, 50 ms
        let frames = drain(&mut src, 9);
        let times: Vec<i64> = frames.iter().map(|f| f.time_us).collect();
        assert_eq!(
            times,
            vec![
                0, 10_000, 20_000, 30_000, 40_000, 50_000, 60_000, 70_000, 80_000
            ]
        );
        assert_eq!(frames[4].bodies[0].joints[0].position, DVec3::splat(2.0));
        assert!(frames.windows(2).all(|w| w[1].seq == w[0].seq + 1));
        assert_eq!(src.passes(), 2);
    }

    #[test]
    fn paced_replay_takes_the_clip_duration_over_the_speed() {
        // 10 frames at 100 Hz = 90 ms of clip; at 3x about 30 ms.
        let mut src = ReplaySource::new(
            clip(10),
            ReplayOptions {
                speed: 3.0,
                ..Default::default()
            },
        )
        .unwrap();
        let t = Instant::now();
        assert_eq!(drain(&mut src, 100).len(), 10);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        assert!(ms >= 29.0, "{ms} ms");
    }

    #[test]
    fn stop_ends_a_paced_replay_promptly() {
        let mut src = ReplaySource::new(
            clip(10),
            ReplayOptions {
                speed: 0.001,
                ..Default::default()
            },
        )
        .unwrap();
        let stop = AtomicBool::new(false);
        assert!(src.next_frame(&stop).unwrap().is_some());
        stop.store(true, Ordering::Relaxed);
        let t = Instant::now();
        assert!(src.next_frame(&stop).unwrap().is_none());
        assert!(t.elapsed() < Duration::from_millis(200));
    }

    #[test]
    fn bad_options_and_empty_ranges_are_errors() {
        assert!(
            ReplaySource::new(
                clip(10),
                ReplayOptions {
                    speed: -1.0,
                    ..Default::default()
                }
            )
            .is_err()
        );
        let e = ReplaySource::new(
            clip(10),
            ReplayOptions {
                trim_start_s: 5.0,
                ..Default::default()
            },
        );
        assert!(e.err().unwrap().to_string().contains("no frames between"));
        assert!(ReplaySource::new(clip(0), ReplayOptions::default()).is_err());
    }
}
