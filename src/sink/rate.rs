//! A target's rate limit: every k-th frame and at most so many frames per second, by the
//! frames' own timestamps.

/// Admits frames by count (`every`) and by rate (`max_rate_hz`, by frame timestamps).
#[derive(Debug, Clone)]
pub struct RateLimiter {
    every: u32,
    period_us: i64,
    offered: u64,
    next_due_us: Option<i64>,
    last_time_us: Option<i64>,
}

impl RateLimiter {
    /// Every `every`-th frame, and at most `max_rate_hz` frames per second (0 = no limit).
    pub fn new(every: u32, max_rate_hz: f64) -> RateLimiter {
        let period_us = if max_rate_hz > 0.0 && max_rate_hz.is_finite() {
            (1e6 / max_rate_hz).round() as i64
        } else {
            0
        };
        RateLimiter {
            every: every.max(1),
            period_us,
            offered: 0,
            next_due_us: None,
            last_time_us: None,
        }
    }

    /// True when the frame at `time_us` (µs, the frame's own clock) should be sent.
    ///
    /// The rate limit schedules sends one period apart and admits a frame up to 10 % of
    /// a period early, so a 30 Hz input limited to 15 Hz sends every other frame despite
    /// timestamp jitter, while over any stretch of time no more than `rate × time + 1`
    /// frames pass. A clock that jumps back (a looped file) restarts the schedule.
    pub fn admit(&mut self, time_us: i64) -> bool {
        self.offered += 1;
        if !(self.offered - 1).is_multiple_of(u64::from(self.every)) {
            return false;
        }
        if self.period_us == 0 {
            return true;
        }
        if self.last_time_us.is_some_and(|t| time_us < t) {
            self.next_due_us = None;
        }
        self.last_time_us = Some(time_us);
        let slack = self.period_us / 10;
        match self.next_due_us {
            Some(due) if time_us < due - slack => false,
            Some(due) => {
                self.next_due_us = Some(if time_us > due + self.period_us {
                    time_us + self.period_us
                } else {
                    due + self.period_us
                });
                true
            }
            None => {
                self.next_due_us = Some(time_us + self.period_us);
                true
            }
        }
    }
}
