//! The gains' change at the tap as one dot product per channel (engine v2 live).
//!
//! For the windows whose transform input is the window itself (predictive, Hann,
//! rectangular: `fft_len = n`), the change at the tap,
//! `Δ = Σ_{k≥1} (g[k] − 1)·Re(U[k]·T_o[k])` with `U` the transform of the weighted,
//! weighted-mean-removed window `y_t = (x_t − x̄_w)·w_t`, is linear in the unweighted
//! window `x`: `Δ = Σ_t x_t·K[t]`. With `h[j] = Σ_k c_k (g[k] − 1) cos(2πkj/L) / (L·w_m)`
//! (an inverse real transform of the gains; `m` the tap index, `c_k` the bin weight),
//! `K[t] = w_t·(h[(m − t) mod L] − κ)` where `κ = Σ_s w_s h[(m − s) mod L] / Σw`.
//! The kernel changes only when the gains do (a choice, a cross-fade step), so a frame
//! costs a dot product per channel instead of a forward transform.

use crate::style::analysis::spectrum::SpectrumError;
use crate::style::live::predict::{AR_ORDER, SharedPredictor};
use crate::style::live::window::{WindowPlan, dot4};
use realfft::num_complex::Complex32;
use realfft::{ComplexToReal, RealFftPlanner};
use std::sync::Arc;

/// The inverse transform and its buffers (one set serves every body of a stage).
pub struct KernelTools {
    inverse: Arc<dyn ComplexToReal<f32>>,
    spectrum: Vec<Complex32>,
    response: Vec<f32>,
    scratch: Vec<Complex32>,
}

impl KernelTools {
    /// Tools for `plan`, or `None` when its transform input is not the window itself
    /// (the mirror window doubles it): such plans keep the transform per frame.
    pub fn new(plan: &WindowPlan) -> Option<KernelTools> {
        if plan.fft_len() != plan.n() {
            return None;
        }
        let inverse = RealFftPlanner::<f32>::new().plan_fft_inverse(plan.fft_len());
        Some(KernelTools {
            spectrum: inverse.make_input_vec(),
            response: inverse.make_output_vec(),
            scratch: inverse.make_scratch_vec(),
            inverse,
        })
    }

    /// The kernel `K` of the gains `gm1` (`g[k] − 1` per bin; bin 0 is ignored) at tap
    /// offset `o` into `kernel` (`n` values). Allocates nothing.
    pub fn kernel_into(
        &mut self,
        plan: &WindowPlan,
        o: usize,
        gm1: &[f32],
        kernel: &mut [f32],
    ) -> Result<(), SpectrumError> {
        let len = plan.fft_len();
        let bins = plan.bins();
        for (k, s) in self.spectrum.iter_mut().enumerate() {
            let g = if k == 0 || k >= bins { 0.0 } else { gm1[k] };
            *s = Complex32::new(g, 0.0);
        }
        self.inverse
            .process_with_scratch(&mut self.spectrum, &mut self.response, &mut self.scratch)
            .map_err(|_| SpectrumError::Length {
                what: "tap kernel inverse transform",
                expected: len,
                found: self.response.len(),
            })?;
        let m = plan.tap_index(o.min(plan.max_offset()));
        let weights = plan.weights();
        let wm = weights[m];
        if wm <= 0.0 {
            kernel.fill(0.0);
            return Ok(());
        }
        let scale = 1.0 / (len as f32 * wm);
        let mut kappa = 0.0f64;
        for (t, (k, w)) in kernel.iter_mut().zip(weights).enumerate() {
            let h = self.response[(m + len - t) % len] * scale;
            *k = h;
            kappa += (*w * h) as f64;
        }
        let kappa = (kappa / plan.weight_sum()) as f32;
        for (k, w) in kernel.iter_mut().zip(weights) {
            *k = *w * (*k - kappa);
        }
        Ok(())
    }
}

/// Folds the window's construction into `kernel` (from [`KernelTools::kernel_into`]):
/// `folded` (`n` values) such that `Σ_t folded[t]·x_t` over the raw window `x` (oldest
/// first) equals `Σ_t kernel[t]·u_t` over [`WindowPlan::fill_unweighted`]'s `u` (the
/// mean removed, and for the predictive window the newest `n − p` samples then `p`
/// predicted from the newest [`AR_ORDER`]). False when the predictor cannot be folded
/// (more predicted samples than it planned): then the window is filled per frame.
pub fn fold_window(
    plan: &WindowPlan,
    o: usize,
    kernel: &[f32],
    predictor: &SharedPredictor,
    folded: &mut [f64],
) -> bool {
    let n = plan.n();
    let p = plan.predicted(o);
    folded.fill(0.0);
    let mut total = 0.0f64;
    // The real samples: u[t] = x[p + t] − μ.
    for (f, k) in folded[p..n].iter_mut().zip(&kernel[..n - p]) {
        *f = *k as f64;
        total += *f;
    }
    if p > 0 {
        // The predicted ones: u[n − p + s] = Σ_j R_j[s]·(x[n − AR + j] − μ).
        let mut on_history = [0.0f64; AR_ORDER];
        if !predictor.fold_weights(&kernel[n - p..n], &mut on_history) {
            return false;
        }
        for (j, w) in on_history.iter().enumerate() {
            folded[(n + j).saturating_sub(AR_ORDER)] += w;
            total += w;
        }
    }
    // μ = Σx / n enters every term it was removed from.
    let shift = total / n as f64;
    for f in folded.iter_mut() {
        *f -= shift;
    }
    true
}

/// `Σ older[i]·w[i] + Σ newer[i]·w[older.len() + i]`: a folded kernel applied to a ring.
pub fn apply_folded(older: &[f64], newer: &[f64], folded: &[f64]) -> f64 {
    let (wa, wb) = folded.split_at(older.len().min(folded.len()));
    dot4(older, wa) + dot4(newer, wb)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::style::live::window::AnalysisWindow;

    /// The kernel's dot product equals the transform path's change at the tap, for
    /// every window it serves and several taps and gains.
    #[test]
    fn the_kernel_gives_the_transform_paths_change_at_the_tap() {
        for kind in [
            AnalysisWindow::Predictive,
            AnalysisWindow::Hann,
            AnalysisWindow::Rectangular,
        ] {
            for n in [60usize, 64, 33] {
                let plan = WindowPlan::new(kind, n, 8).expect("a plan");
                let mut tools = KernelTools::new(&plan).expect("kernel tools");
                let mut scratch = plan.make_scratch();
                let mut fill = plan.make_scratch();
                let bins = plan.bins();
                let x: Vec<f64> = (0..n)
                    .map(|t| {
                        let t = t as f64;
                        0.3 * (0.37 * t).sin() + 0.1 * (1.9 * t).cos() + 0.002 * t * t
                    })
                    .collect();
                let (older, newer) = x.split_at(n / 3);
                let gm1: Vec<f32> = (0..bins).map(|k| 0.8 * (k as f32 * 0.4).sin()).collect();
                let mut predictor = SharedPredictor::new(n / 2);
                predictor.clear();
                let mut r = [0.0f64; AR_ORDER + 1];
                for (lag, v) in r.iter_mut().enumerate() {
                    *v = (0..n - lag).map(|t| x[t] * x[t + lag]).sum::<f64>();
                }
                predictor.add(&r);
                predictor.solve();
                let mut kernel = vec![0.0f32; n];
                let mut folded = vec![0.0f64; n];
                for o in [0usize, 1, 2, 5] {
                    plan.analyse(older, newer, o, &predictor, &mut scratch)
                        .expect("analysis");
                    plan.project_tap(o, &mut scratch);
                    let by_fft: f64 = scratch.at_tap[1..]
                        .iter()
                        .zip(&gm1[1..])
                        .map(|(a, g)| (*a * *g) as f64)
                        .sum();
                    plan.fill_unweighted(older, newer, o, &predictor, &mut fill.input)
                        .expect("fill");
                    tools
                        .kernel_into(&plan, o, &gm1, &mut kernel)
                        .expect("kernel");
                    let by_kernel: f64 = fill.input[..n]
                        .iter()
                        .zip(&kernel)
                        .map(|(a, k)| (*a * *k) as f64)
                        .sum();
                    assert!(
                        (by_fft - by_kernel).abs() <= 1e-4 * (1.0 + by_fft.abs()),
                        "{kind:?} n {n} o {o}: transform {by_fft}, kernel {by_kernel}"
                    );
                    assert!(fold_window(&plan, o, &kernel, &predictor, &mut folded));
                    let by_folded = apply_folded(older, newer, &folded);
                    assert!(
                        (by_fft - by_folded).abs() <= 1e-4 * (1.0 + by_fft.abs()),
                        "{kind:?} n {n} o {o}: transform {by_fft}, folded {by_folded}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_mirror_window_keeps_its_transform() {
        let plan = WindowPlan::new(AnalysisWindow::Mirror, 64, 4).expect("a plan");
        assert!(KernelTools::new(&plan).is_none());
    }
}
