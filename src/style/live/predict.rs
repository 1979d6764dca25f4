//! Linear prediction of a body's channels a little way past the newest sample, so that the
//! `predictive` analysis window can be centred on the output tap although the samples
//! after it have not happened yet (`style::live::window`).
//!
//! One autoregressive model of order [`AR_ORDER`] per body, shared by all its channels:
//! the channels move with the same rhythm (a gait cycle, a wave), so their autocorrelations,
//! each normalised by its own energy, are summed, and the Levinson–Durbin recursion gives
//! the predictor `y[n] = −Σ_{j=1..p} a_j·y[n−j]` (on mean-removed samples). The
//! autocorrelations are the biased estimates over the window, which are positive
//! semi-definite, so the predictor is stable (minimum phase): its predictions decay
//! towards the mean instead of blowing up. A small white-noise term (`r_0·(1 + 10⁻³)`)
//! keeps the recursion well conditioned on nearly still channels.
//!
//! Each channel keeps the raw lagged sums `S_k = Σ_i x_i·x_{i+k}` and `Σ x_i` of its ring,
//! updated in O(p) per sample (one pair leaves, one enters); one channel per frame is
//! recomputed from scratch in turn so rounding cannot drift.

/// Order p of the predictor (even). `moodcast stream-fidelity` reads the same figures
/// (to 0.001) for p = 6, 8, 12 and 16 on the shared data, worse for p = 3.
pub const AR_ORDER: usize = 6;

/// The lagged sums of one channel's window.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LagSums {
    /// `S_k = Σ_{i=0}^{n−1−k} x_i·x_{i+k}`, k = 0..=p.
    pub products: [f64; AR_ORDER + 1],
    /// `Σ x_i`.
    pub sum: f64,
}

/// The sample at index `i` (0 = oldest) of a ring given as two slices.
#[inline]
pub fn at(older: &[f64], newer: &[f64], i: usize) -> f64 {
    if i < older.len() {
        older[i]
    } else {
        newer[i - older.len()]
    }
}

impl LagSums {
    /// The sums of a window holding `n` copies of `v`.
    pub fn constant(v: f64, n: usize) -> LagSums {
        let mut s = LagSums {
            sum: v * n as f64,
            ..LagSums::default()
        };
        for (k, p) in s.products.iter_mut().enumerate() {
            *p = v * v * n.saturating_sub(k) as f64;
        }
        s
    }

    /// The sums of the window `older ++ newer`, from scratch.
    pub fn exact(older: &[f64], newer: &[f64]) -> LagSums {
        let n = older.len() + newer.len();
        let mut s = LagSums::default();
        for i in 0..n {
            let x = at(older, newer, i);
            s.sum += x;
            for k in 0..=AR_ORDER.min(n - 1 - i) {
                s.products[k] += x * at(older, newer, i + k);
            }
        }
        s
    }

    /// Updates the sums for pushing `v` into the full window `older ++ newer` (before the
    /// push; its oldest sample leaves).
    pub fn push(&mut self, older: &[f64], newer: &[f64], v: f64) {
        let n = older.len() + newer.len();
        let a0 = at(older, newer, 0);
        self.sum += v - a0;
        for k in 0..=AR_ORDER.min(n.saturating_sub(1)) {
            let leaving = a0 * at(older, newer, k);
            let entering = if k == 0 {
                v * v
            } else {
                at(older, newer, n - k) * v
            };
            self.products[k] += entering - leaving;
        }
    }

    /// The mean-removed biased autocorrelation `r_k = Σ (x_i − μ)(x_{i+k} − μ)`,
    /// k = 0..=p, of the window `older ++ newer`, into `r`; returns μ.
    pub fn autocorrelation(
        &self,
        older: &[f64],
        newer: &[f64],
        r: &mut [f64; AR_ORDER + 1],
    ) -> f64 {
        let n = older.len() + newer.len();
        let mean = self.sum / n as f64;
        // first[k] / last[k]: the sums of the first / last k samples.
        let (mut first, mut last) = (0.0, 0.0);
        for (k, rk) in r.iter_mut().enumerate() {
            if k > 0 && k <= n {
                first += at(older, newer, k - 1);
                last += at(older, newer, n - k);
            }
            let m = n.saturating_sub(k) as f64;
            let a = self.sum - last; // Σ_{i < n−k} x_i
            let b = self.sum - first; // Σ_{i ≥ k} x_i
            *rk = self.products[k] - mean * (a + b) + m * mean * mean;
        }
        mean
    }
}

/// Accumulates channels' normalised autocorrelations and solves for the predictor.
///
/// Because every channel of the body uses the same predictor, its `s`-step response is
/// worked out once per solve: prediction `s` is a fixed linear combination of the last
/// p samples, `y[s] = Σ_j M[s][j]·h[j]`. Each channel then costs p independent
/// multiply-adds per predicted sample instead of a recursion whose every step waits for
/// the previous one.
#[derive(Debug, Clone, PartialEq)]
pub struct SharedPredictor {
    r: [f64; AR_ORDER + 1],
    channels: usize,
    /// The predictor `a_1..a_p` (`y[n] = −Σ a_j·y[n−j]`); all 0 = predict the mean.
    coefficients: [f64; AR_ORDER],
    /// `M[s][j]`, stored by columns (`j * max_steps + s`) so that a channel's
    /// predictions are a few vectorised multiply-adds, for `s < max_steps`; `h` oldest
    /// first. `f32`, like the analysis it feeds.
    response: Vec<f32>,
    max_steps: usize,
}

impl Default for SharedPredictor {
    fn default() -> SharedPredictor {
        SharedPredictor::new(0)
    }
}

/// Below this energy (m², summed over the window) a channel is still: it says nothing
/// about the rhythm.
const STILL_ENERGY_M2: f64 = 1e-10;

impl SharedPredictor {
    /// A predictor whose step responses are kept for up to `max_steps` predictions (more
    /// are predicted by the plain recursion).
    pub fn new(max_steps: usize) -> SharedPredictor {
        SharedPredictor {
            r: [0.0; AR_ORDER + 1],
            channels: 0,
            coefficients: [0.0; AR_ORDER],
            response: vec![0.0; max_steps * AR_ORDER],
            max_steps,
        }
    }

    /// Starts a new accumulation.
    pub fn clear(&mut self) {
        self.r = [0.0; AR_ORDER + 1];
        self.channels = 0;
    }

    /// Adds one channel's autocorrelation (normalised by its energy `r_0`).
    pub fn add(&mut self, r: &[f64; AR_ORDER + 1]) {
        if r[0].is_nan() || r[0] <= STILL_ENERGY_M2 || !r.iter().all(|v| v.is_finite()) {
            return;
        }
        let inv = 1.0 / r[0];
        for (acc, v) in self.r.iter_mut().zip(r) {
            *acc += v * inv;
        }
        self.channels += 1;
    }

    /// Solves for the predictor (Levinson–Durbin) from what was added.
    pub fn solve(&mut self) {
        self.coefficients = [0.0; AR_ORDER];
        if self.channels == 0 {
            return;
        }
        let mut r = self.r;
        r[0] *= 1.0 + 1e-3;
        let mut a = [0.0; AR_ORDER + 1];
        a[0] = 1.0;
        let mut err = r[0];
        for m in 1..=AR_ORDER {
            let mut acc = r[m];
            for j in 1..m {
                acc += a[j] * r[m - j];
            }
            if err.is_nan() || err <= 0.0 {
                break;
            }
            let k = -acc / err;
            if !(k.is_finite() && k.abs() < 1.0) {
                break;
            }
            let prev = a;
            for j in 1..m {
                a[j] = prev[j] + k * prev[m - j];
            }
            a[m] = k;
            err *= 1.0 - k * k;
        }
        self.coefficients.copy_from_slice(&a[1..]);
        // The step responses: predict from each unit history e_j.
        for j in 0..AR_ORDER {
            let mut h = [0.0; AR_ORDER];
            h[j] = 1.0;
            for s in 0..self.max_steps {
                self.response[j * self.max_steps + s] = step(&self.coefficients, &mut h) as f32;
            }
        }
    }

    /// The weights the predictions' weighted sum `Σ_s w[s]·ŷ[s]` puts on each history
    /// sample (the adjoint of [`SharedPredictor::extend_from`]): `out[j] = Σ_s w[s]·R_j[s]`.
    /// False when `w` is longer than the planned steps (then nothing is written).
    pub fn fold_weights(&self, w: &[f32], out: &mut [f64; AR_ORDER]) -> bool {
        if w.len() > self.max_steps {
            return false;
        }
        for (j, o) in out.iter_mut().enumerate() {
            let column = &self.response[j * self.max_steps..j * self.max_steps + w.len()];
            *o = column.iter().zip(w).map(|(m, x)| m * x).sum::<f32>() as f64;
        }
        true
    }

    /// Writes into `out` the predictions continuing the mean-removed `history` (the
    /// newest [`AR_ORDER`] samples, oldest first), as `f32`. Allocates nothing.
    pub fn extend_from(&self, history: &[f64; AR_ORDER], out: &mut [f32]) {
        if out.len() <= self.max_steps {
            out.fill(0.0);
            for (j, h) in history.iter().enumerate() {
                let h = *h as f32;
                let column = &self.response[j * self.max_steps..j * self.max_steps + out.len()];
                for (v, m) in out.iter_mut().zip(column) {
                    *v += m * h;
                }
            }
            return;
        }
        let mut h = *history;
        for v in out.iter_mut() {
            *v = step(&self.coefficients, &mut h) as f32;
        }
    }
}

/// One step of the predictor `coefficients`: the sample after the history `h` (oldest
/// first), `y = −Σ_k a_k·h[p − k]`, which is then shifted into `h`.
fn step(coefficients: &[f64; AR_ORDER], h: &mut [f64; AR_ORDER]) -> f64 {
    let p = AR_ORDER;
    let y = -(1..=p).map(|k| coefficients[k - 1] * h[p - k]).sum::<f64>();
    h.copy_within(1.., 0);
    h[p - 1] = y;
    y
}

/// Samples between refits of a body's predictor.
pub const PREDICTOR_REFIT: usize = 4;

/// A ring of the last `n` samples of one channel, oldest first.
pub type Ring = ringbuf::LocalRb<ringbuf::storage::Heap<f64>>;

/// Pushes `v` into a full ring, keeping its lagged sums in step.
pub fn push_sample(ring: &mut Ring, lag: &mut LagSums, v: f64) {
    use ringbuf::traits::{Consumer, RingBuffer};
    let (older, newer) = ring.as_slices();
    lag.push(older, newer, v);
    ring.push_overwrite(v);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plain recursion of `predictor` (the reference the fast paths are checked
    /// against): continues the mean-removed samples `history` (the newest last, at least
    /// [`AR_ORDER`] long, else fewer taps are used) by `out.len()` predicted samples.
    fn predict(predictor: &SharedPredictor, history: &[f64], out: &mut [f64]) {
        let h = history.len();
        for n in 0..out.len() {
            let mut y = 0.0;
            for (j, a) in predictor.coefficients.iter().enumerate() {
                // y[n − 1 − j]: from the predictions so far, else from the history.
                let back = j + 1;
                let v = if back <= n {
                    out[n - back]
                } else if back - n <= h {
                    history[h - (back - n)]
                } else {
                    break;
                };
                y -= a * v;
            }
            out[n] = y;
        }
    }

    #[test]
    fn sliding_sums_match_the_exact_sums() {
        let n = 40;
        let xs: Vec<f64> = (0..300)
            .map(|t| 1.0 + (t as f64 * 0.31).sin() + 0.01 * t as f64)
            .collect();
        let mut window: std::collections::VecDeque<f64> = std::iter::repeat_n(xs[0], n).collect();
        let mut s = LagSums::constant(xs[0], n);
        for &x in &xs {
            let (a, b) = window.as_slices();
            s.push(a, b, x);
            window.pop_front();
            window.push_back(x);
            let (a, b) = window.as_slices();
            let e = LagSums::exact(a, b);
            for k in 0..=AR_ORDER {
                assert!((s.products[k] - e.products[k]).abs() < 1e-9, "lag {k}");
            }
            assert!((s.sum - e.sum).abs() < 1e-9);
            let mut r = [0.0; AR_ORDER + 1];
            let mean = s.autocorrelation(a, b, &mut r);
            let v: Vec<f64> = window.iter().map(|x| x - mean).collect();
            for (k, rk) in r.iter().enumerate() {
                let direct: f64 = (0..n - k).map(|i| v[i] * v[i + k]).sum();
                assert!((rk - direct).abs() < 1e-9, "r[{k}] {rk} vs {direct}");
            }
        }
    }

    #[test]
    fn a_sinusoid_is_continued_and_noise_decays() {
        let n = 64;
        let x: Vec<f64> = (0..n)
            .map(|t| (2.0 * std::f64::consts::PI * t as f64 / 16.0).sin())
            .collect();
        let mut r = [0.0; AR_ORDER + 1];
        LagSums::exact(&x, &[]).autocorrelation(&x, &[], &mut r);
        let mut p = SharedPredictor::new(20);
        p.add(&r);
        p.solve();
        let mut out = [0.0; 20];
        predict(&p, &x, &mut out);
        // In phase, slowly decaying (the autocorrelation method's poles sit inside the
        // unit circle).
        let want: Vec<f64> = (0..out.len())
            .map(|i| (2.0 * std::f64::consts::PI * (n + i) as f64 / 16.0).sin())
            .collect();
        for i in 0..6 {
            assert!(
                (out[i] - want[i]).abs() < 0.15,
                "{i}: {} vs {}",
                out[i],
                want[i]
            );
        }
        let dot: f64 = out.iter().zip(&want).map(|(a, b)| a * b).sum();
        let norm = (out.iter().map(|a| a * a).sum::<f64>()
            * want.iter().map(|b| b * b).sum::<f64>())
        .sqrt();
        assert!(dot / norm > 0.98, "correlation {}", dot / norm);
        let mut history = [0.0; AR_ORDER];
        history.copy_from_slice(&x[n - AR_ORDER..]);
        let mut fast = [0.0f32; 20];
        p.extend_from(&history, &mut fast);
        let mut slow = [0.0f32; 20];
        SharedPredictor {
            max_steps: 0,
            ..p.clone()
        }
        .extend_from(&history, &mut slow);
        for ((a, b), c) in fast.iter().zip(&slow).zip(&out) {
            assert!((a - b).abs() < 1e-6 && (*a as f64 - c).abs() < 1e-6);
        }
        // Nothing added: predict the mean (0).
        let mut q = SharedPredictor::default();
        q.solve();
        predict(&q, &x, &mut out);
        assert!(out.iter().all(|v| *v == 0.0));
        // Any predictor from real autocorrelations is stable: long predictions stay bounded.
        let noise: Vec<f64> = (0..n)
            .map(|t| ((t * 7919) % 13) as f64 / 13.0 - 0.5)
            .collect();
        LagSums::exact(&noise, &[]).autocorrelation(&noise, &[], &mut r);
        q.clear();
        q.add(&r);
        q.solve();
        let mut long = vec![0.0; 500];
        predict(&q, &noise, &mut long);
        assert!(long.iter().all(|v| v.abs() < 2.0));
        assert!(
            long[450..].iter().all(|v| v.abs() < 0.1),
            "decays towards the mean"
        );
    }
}
