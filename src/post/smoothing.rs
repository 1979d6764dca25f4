//! Smoothing that the performer sets, per target and live: the One Euro filter
//! ([`super::one_euro`]) on every joint a target sends, with one "smoothing 0–1" knob
//! that maps to the filter's minimum cutoff and beta ([`knob_params`]: 0 off, 1 the
//! heaviest), and the latency it adds measured on the motion itself ([`Smoother::lag_ms`]).
//!
//! The lag is the least-squares time shift between the raw and the smoothed positions:
//! the smoothed point trails the raw one by about v·lag, so lag = Σ (raw − smoothed)·v /
//! Σ |v|² over the joints and frames of the last second or so (an exponential average
//! with a 1 s time constant), v each joint's raw velocity. Only frames where the joints
//! move (Σ |v|² above a floor) count, so a performer standing still keeps the last figure.

use super::one_euro::{OneEuro3, OneEuroParams};
use crate::skeleton::{Body, TrackingState};
use glam::DVec3;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

/// The heaviest smoothing's minimum cutoff, Hz (knob 1).
pub const HEAVIEST_CUTOFF_HZ: f64 = 0.2;
/// The lightest smoothing's minimum cutoff, Hz (knob → 0).
pub const LIGHTEST_CUTOFF_HZ: f64 = 10.0;
/// Bodies smoothed at once.
const BODIES: usize = 8;

/// The One Euro parameters of the knob `k` (0..1): `None` at 0 (no smoothing); the
/// minimum cutoff falls geometrically from 10 Hz to 0.2 Hz, beta from 0.7 to 0.007.
pub fn knob_params(k: f64) -> Option<OneEuroParams> {
    if !(k.is_finite() && k > 0.0) {
        return None;
    }
    let k = k.min(1.0);
    Some(OneEuroParams {
        min_cutoff_hz: LIGHTEST_CUTOFF_HZ * (HEAVIEST_CUTOFF_HZ / LIGHTEST_CUTOFF_HZ).powf(k),
        beta: 0.7 * (1.0 - k) + 0.007,
        d_cutoff_hz: 1.0,
    })
}

/// The smoothing set live (the control port, the keys, the page), for every target; NaN
/// where nothing was set live (each target keeps its own `smoothing=`). Lock-free.
#[derive(Debug)]
pub struct LiveSmoothing {
    knob: AtomicU64,
    min_cutoff_hz: AtomicU64,
    beta: AtomicU64,
    lag_ms: AtomicU64,
}

impl Default for LiveSmoothing {
    fn default() -> LiveSmoothing {
        let nan = || AtomicU64::new(f64::NAN.to_bits());
        LiveSmoothing {
            knob: nan(),
            min_cutoff_hz: nan(),
            beta: nan(),
            lag_ms: nan(),
        }
    }
}

fn load(a: &AtomicU64) -> Option<f64> {
    let v = f64::from_bits(a.load(Relaxed));
    (!v.is_nan()).then_some(v)
}

impl LiveSmoothing {
    /// Sets the knob (0..1) for every target; the cutoff and beta follow it again.
    pub fn set_knob(&self, k: f64) {
        self.knob.store(k.clamp(0.0, 1.0).to_bits(), Relaxed);
        self.min_cutoff_hz.store(f64::NAN.to_bits(), Relaxed);
        self.beta.store(f64::NAN.to_bits(), Relaxed);
    }

    /// Sets the minimum cutoff, Hz (> 0), over the knob's.
    pub fn set_min_cutoff(&self, hz: f64) {
        self.min_cutoff_hz.store(hz.to_bits(), Relaxed);
    }

    /// Sets beta (>= 0), over the knob's.
    pub fn set_beta(&self, beta: f64) {
        self.beta.store(beta.to_bits(), Relaxed);
    }

    /// The knob set live, if any.
    pub fn knob(&self) -> Option<f64> {
        load(&self.knob)
    }

    /// The knob and the filter's parameters in effect for a target configured with
    /// `smoothing = configured` (`None`: no smoothing).
    pub fn params(&self, configured: f64) -> (f64, Option<OneEuroParams>) {
        let knob = self.knob().unwrap_or(configured);
        let (cutoff, beta) = (load(&self.min_cutoff_hz), load(&self.beta));
        if cutoff.is_none() && beta.is_none() {
            return (knob, knob_params(knob));
        }
        let base = knob_params(if knob > 0.0 { knob } else { 0.5 }).expect("knob > 0");
        let p = OneEuroParams {
            min_cutoff_hz: cutoff.unwrap_or(base.min_cutoff_hz),
            beta: beta.unwrap_or(base.beta),
            d_cutoff_hz: base.d_cutoff_hz,
        };
        (knob, Some(p))
    }

    /// Publishes a target's measured lag.
    pub fn publish_lag(&self, ms: Option<f64>) {
        self.lag_ms.store(ms.unwrap_or(f64::NAN).to_bits(), Relaxed);
    }

    /// The lag last measured, ms.
    pub fn lag_ms(&self) -> Option<f64> {
        load(&self.lag_ms)
    }

    /// What the status line and the page say: `smoothing 0.50 (min cutoff 1.41 Hz, beta
    /// 0.36): +48 ms measured`, or nothing while no target smooths.
    pub fn status(&self, configured: f64) -> String {
        let (knob, params) = self.params(configured);
        let Some(p) = params else {
            return String::new();
        };
        let lag = self
            .lag_ms()
            .map_or("latency not measured yet".to_string(), |ms| {
                format!("+{ms:.0} ms measured")
            });
        format!(
            "smoothing {knob:.2} (min cutoff {:.2} Hz, beta {:.3}): {lag}",
            p.min_cutoff_hz, p.beta
        )
    }
}

/// One body's filters and last raw positions.
#[derive(Debug, Clone)]
struct Slot {
    id: u32,
    filters: Vec<OneEuro3>,
    last_raw: Vec<Option<DVec3>>,
    last_us: Option<i64>,
    seen: u64,
}

/// Smooths the bodies of the frames one target sends (allocation-free once each body
/// has its slot).
#[derive(Debug, Clone, Default)]
pub struct Smoother {
    slots: Vec<Slot>,
    frame: u64,
    /// Σ e·v and Σ |v|², exponentially averaged.
    ev: f64,
    vv: f64,
    lag_ms: Option<f64>,
    params: Option<OneEuroParams>,
}

impl Smoother {
    /// The slot of body `id` (a new body takes a free slot or the one seen longest ago,
    /// and starts unfiltered).
    fn slot(&mut self, id: u32, joints: usize) -> &mut Slot {
        let frame = self.frame;
        let i = match self.slots.iter().position(|s| s.id == id) {
            Some(i) => i,
            None => {
                let fresh = Slot {
                    id,
                    filters: vec![OneEuro3::default(); joints],
                    last_raw: vec![None; joints],
                    last_us: None,
                    seen: frame,
                };
                if self.slots.len() < BODIES {
                    self.slots.push(fresh);
                    self.slots.len() - 1
                } else {
                    let oldest = (0..self.slots.len())
                        .min_by_key(|&i| self.slots[i].seen)
                        .unwrap_or(0);
                    self.slots[oldest] = fresh;
                    oldest
                }
            }
        };
        let slot = &mut self.slots[i];
        slot.seen = frame;
        if slot.filters.len() != joints {
            slot.filters.resize(joints, OneEuro3::default());
            slot.last_raw.resize(joints, None);
        }
        slot
    }

    /// Smooths `bodies` (taken at `time_us`) in place with `params` (`None`: left as they
    /// are, and the filters forget, so that smoothing turned on again starts afresh).
    pub fn apply(&mut self, bodies: &mut [Body], time_us: i64, params: Option<OneEuroParams>) {
        self.frame += 1;
        if params.is_none() {
            if self.params.is_some() {
                self.slots.clear();
                self.lag_ms = None;
                (self.ev, self.vv) = (0.0, 0.0);
            }
            self.params = None;
            return;
        }
        let p = params.expect("checked above");
        self.params = params;
        let (mut ev, mut vv, mut dt_all) = (0.0, 0.0, 0.0);
        for body in bodies.iter_mut() {
            let slot = self.slot(body.id, body.joints.len());
            let dt = slot.last_us.map_or(0.0, |t| (time_us - t) as f64 / 1e6);
            slot.last_us = Some(time_us);
            dt_all = dt;
            for (k, j) in body.joints.iter_mut().enumerate() {
                if j.state == TrackingState::NotTracked || !j.position.is_finite() {
                    continue;
                }
                let raw = j.position;
                let smoothed = slot.filters[k].filter(raw, dt, &p);
                if let Some(prev) = slot.last_raw[k]
                    && dt > 0.0
                {
                    let v = (raw - prev) / dt;
                    ev += (raw - smoothed).dot(v);
                    vv += v.length_squared();
                }
                slot.last_raw[k] = Some(raw);
                j.position = smoothed;
            }
        }
        self.measure(ev, vv, dt_all);
    }

    /// Folds one frame's sums into the average lag.
    fn measure(&mut self, ev: f64, vv: f64, dt: f64) {
        // Joints moving at 5 cm/s on average over 25 joints: below that, too little motion.
        const MOVING: f64 = 25.0 * 0.05 * 0.05;
        if !(dt > 0.0 && vv > MOVING) {
            return;
        }
        let w = (dt / 1.0).min(1.0);
        self.ev += w * (ev - self.ev);
        self.vv += w * (vv - self.vv);
        if self.vv > 0.0 {
            self.lag_ms = Some((self.ev / self.vv * 1e3).max(0.0));
        }
    }

    /// Whether it smoothed the last frame.
    pub fn is_on(&self) -> bool {
        self.params.is_some()
    }

    /// The latency the smoothing adds, ms, measured on the motion (`None` while off or
    /// before the joints moved).
    pub fn lag_ms(&self) -> Option<f64> {
        self.lag_ms
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    #[test]
    fn the_knob_maps_onto_cutoff_and_beta_and_the_measured_lag_follows_the_cutoff() {
        assert!(knob_params(0.0).is_none());
        let light = knob_params(0.2).unwrap();
        let heavy = knob_params(1.0).unwrap();
        assert!((heavy.min_cutoff_hz - HEAVIEST_CUTOFF_HZ).abs() < 1e-12);
        assert!(light.min_cutoff_hz > heavy.min_cutoff_hz && light.beta > heavy.beta);
        // A joint moving at a steady 0.5 m/s, 30 Hz: a low-pass of cutoff fc trails it by
        // 1 / (2π fc) (once the speed term settles; beta 0 here).
        let p = OneEuroParams {
            min_cutoff_hz: 2.0,
            beta: 0.0,
            d_cutoff_hz: 1.0,
        };
        let mut s = Smoother::default();
        for k in 0..300i64 {
            let x = 0.5 * k as f64 / 30.0;
            let mut bodies = vec![Body {
                id: 1,
                joints: vec![Joint::tracked(DVec3::new(x, 1.0, 2.0)); 25],
            }];
            s.apply(&mut bodies, k * 33_333, Some(p));
        }
        let want = 1e3 / (2.0 * std::f64::consts::PI * 2.0);
        let got = s.lag_ms().unwrap();
        // The discrete filter trails by tau + a sampling term (within a frame).
        assert!((got - want).abs() < 34.0, "{got} vs {want}");
        let mut bodies = vec![Body {
            id: 1,
            joints: vec![Joint::tracked(DVec3::ONE); 25],
        }];
        let before = bodies.clone();
        s.apply(&mut bodies, 301 * 33_333, None);
        assert_eq!(bodies, before);
        assert!(s.lag_ms().is_none());
    }
}
