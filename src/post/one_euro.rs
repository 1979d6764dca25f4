//! The One Euro filter (Casiez, Roussel & Vogel, "1€ Filter: A Simple Speed-based Low-pass
//! Filter for Noisy Input in Interactive Systems", CHI 2012), for the jitter a tracker
//! leaves in joint positions.
//!
//! A first-order low-pass whose cutoff rises with speed: at rest the cutoff is
//! `min_cutoff_hz` (little jitter), when moving it is `min_cutoff_hz + beta·|v|` (little
//! lag), with the speed `v` itself low-passed at `d_cutoff_hz`. Per sample with interval
//! `dt` seconds, the smoothing factor of a cutoff `fc` is `a = 1 / (1 + τ/dt)`,
//! `τ = 1/(2π·fc)`, and `x̂ = x̂_prev + a·(x − x̂_prev)`.
//!
//! [`OneEuro3`] filters a 3-D point: the speed is the norm of the (low-passed) velocity
//! vector in m/s, so the three axes of a joint share one cutoff and a diagonal motion is
//! smoothed like an axis-aligned one. [`OneEuroBody`] holds one per joint of a body,
//! made once; filtering allocates nothing.

use super::FilterConfig;
use glam::DVec3;

/// The filter's parameters (see [`FilterConfig`] for the `[filter]` keys).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneEuroParams {
    /// Cutoff at rest, Hz.
    pub min_cutoff_hz: f64,
    /// Cutoff increase per unit of speed, Hz per (m/s).
    pub beta: f64,
    /// Cutoff of the speed estimate, Hz.
    pub d_cutoff_hz: f64,
}

impl From<&FilterConfig> for OneEuroParams {
    fn from(c: &FilterConfig) -> OneEuroParams {
        OneEuroParams {
            min_cutoff_hz: c.min_cutoff_hz,
            beta: c.beta,
            d_cutoff_hz: c.d_cutoff_hz,
        }
    }
}

/// The smoothing factor of a first-order low-pass with cutoff `cutoff_hz` for a sample
/// interval of `dt_s` seconds, in (0, 1].
pub fn smoothing_factor(cutoff_hz: f64, dt_s: f64) -> f64 {
    let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz);
    1.0 / (1.0 + tau / dt_s)
}

/// The One Euro filter of one 3-D point (metres).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OneEuro3 {
    /// The last output, metres; `None` before the first sample.
    x: Option<DVec3>,
    /// The low-passed velocity, m/s.
    dx: DVec3,
}

impl OneEuro3 {
    /// Forgets the history: the next sample passes through unchanged.
    pub fn reset(&mut self) {
        *self = OneEuro3::default();
    }

    /// Filters the sample `x` taken `dt_s` seconds after the previous one. The first
    /// sample, a non-finite sample and a non-positive or non-finite `dt_s` pass through
    /// (the last two without touching the state, so one bad sample cannot poison it).
    pub fn filter(&mut self, x: DVec3, dt_s: f64, p: &OneEuroParams) -> DVec3 {
        if !x.is_finite() {
            return x;
        }
        let Some(prev) = self.x else {
            self.x = Some(x);
            self.dx = DVec3::ZERO;
            return x;
        };
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return prev;
        }
        let v = (x - prev) / dt_s;
        let ad = smoothing_factor(p.d_cutoff_hz, dt_s);
        self.dx += ad * (v - self.dx);
        let cutoff = p.min_cutoff_hz + p.beta * self.dx.length();
        let a = smoothing_factor(cutoff, dt_s);
        let out = prev + a * (x - prev);
        self.x = Some(out);
        out
    }
}

/// One [`OneEuro3`] per joint of a body.
#[derive(Debug, Clone, PartialEq)]
pub struct OneEuroBody {
    joints: Vec<OneEuro3>,
}

impl OneEuroBody {
    /// Filters for a body of `joints` joints.
    pub fn new(joints: usize) -> OneEuroBody {
        OneEuroBody {
            joints: vec![OneEuro3::default(); joints],
        }
    }

    /// Forgets every joint's history.
    pub fn reset(&mut self) {
        self.joints.iter_mut().for_each(OneEuro3::reset);
    }

    /// Filters the positions of `joints` in place.
    pub fn filter_joints(
        &mut self,
        joints: &mut [crate::skeleton::Joint],
        dt_s: f64,
        p: &OneEuroParams,
    ) {
        for (f, j) in self.joints.iter_mut().zip(joints.iter_mut()) {
            j.position = f.filter(j.position, dt_s, p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const P: OneEuroParams = OneEuroParams {
        min_cutoff_hz: 1.0,
        beta: 0.3,
        d_cutoff_hz: 1.0,
    };

    #[test]
    fn the_first_sample_passes_and_a_constant_stays_constant() {
        let mut f = OneEuro3::default();
        let x = DVec3::new(0.1, 1.2, 2.0);
        assert_eq!(f.filter(x, 1.0 / 30.0, &P), x);
        for _ in 0..100 {
            assert!((f.filter(x, 1.0 / 30.0, &P) - x).length() < 1e-15);
        }
    }

    #[test]
    fn jitter_at_rest_is_reduced_and_fast_motion_lags_less_with_beta() {
        // ±5 mm alternating jitter around a still point at 30 Hz.
        let mut f = OneEuro3::default();
        let mut max_out: f64 = 0.0;
        for i in 0..300 {
            let x = DVec3::new(if i % 2 == 0 { 0.005 } else { -0.005 }, 0.0, 0.0);
            let y = f.filter(x, 1.0 / 30.0, &P);
            if i > 30 {
                max_out = max_out.max(y.x.abs());
            }
        }
        assert!(max_out < 0.001, "jitter of 5 mm left {max_out} m");
        // A 2 m/s ramp: with beta the lag after 1 s is far below a fixed 1 Hz low-pass's.
        let lag = |beta: f64| {
            let p = OneEuroParams { beta, ..P };
            let mut f = OneEuro3::default();
            let mut y = DVec3::ZERO;
            for i in 0..31 {
                y = f.filter(DVec3::new(2.0 * i as f64 / 30.0, 0.0, 0.0), 1.0 / 30.0, &p);
            }
            2.0 - y.x
        };
        assert!(
            lag(1.0) < 0.5 * lag(0.0),
            "beta 1: {} vs beta 0: {}",
            lag(1.0),
            lag(0.0)
        );
    }

    #[test]
    fn bad_samples_and_intervals_do_not_poison_the_state() {
        let mut f = OneEuro3::default();
        let x = DVec3::ONE;
        f.filter(x, 0.033, &P);
        assert!(!f.filter(DVec3::NAN, 0.033, &P).is_finite());
        assert_eq!(f.filter(DVec3::ZERO, 0.0, &P), x);
        assert_eq!(f.filter(DVec3::ZERO, f64::NAN, &P), x);
        assert!(f.filter(x, 0.033, &P).is_finite());
        let mut body = OneEuroBody::new(2);
        let mut joints = vec![crate::skeleton::Joint::tracked(x); 3];
        body.filter_joints(&mut joints, 0.033, &P);
        assert_eq!(joints[2].position, x);
        body.reset();
    }

    proptest! {
        #[test]
        fn the_output_stays_within_the_range_of_the_input(
            xs in proptest::collection::vec(-2.0f64..2.0, 2..100),
            dt in 0.001f64..0.2,
        ) {
            let (lo, hi) = xs.iter().fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
            let mut f = OneEuro3::default();
            for &x in &xs {
                let y = f.filter(DVec3::splat(x), dt, &P);
                prop_assert!(y.x >= lo - 1e-12 && y.x <= hi + 1e-12);
            }
        }
    }
}
