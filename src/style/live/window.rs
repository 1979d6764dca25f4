//! The analysis window of the streaming stage and the inverse DFT evaluated at the output
//! tap only.
//!
//! Every frame a channel's last `n` samples `x[0..n]` (oldest first) are analysed. With
//! weights `w` and their weighted mean `μ = Σ w·x / Σ w`, the transform input is
//! `u = w·(x − μ)` (the mean is posture and is moved separately, as the model learned it),
//! `U = FFT(u)`, and amplitudes read in the model's units (a sinusoid of amplitude `a`
//! reads `a`, as in `style::analysis::spectrum::WelchAnalyzer`): `R[k] = c_k·|U[k]| / Σw`, `c_k = 2`
//! (1 at Nyquist). The stage changes each bin by a real gain `g[k]` (input phase kept) and
//! needs the result at one sample only, the tap `m` (`o` = 0..=d samples before the
//! newest). The inverse DFT at that one sample is
//! `y[m] = (1/L)·Σ_k c'_k·Re(U'[k]·e^{i2πkm/L})` (`c'_k` = 1 at DC and Nyquist, else 2),
//! so the displacement the style causes there, undoing the window's weight at the tap, is
//! `Δ = Σ_{k≥1} (g[k] − 1)·Re(U[k]·T_o[k])` with `T_o[k] = c'_k·e^{i2πkm/L} / (L·w[m])`:
//! the same number as a full inverse FFT read at the tap, in O(L) instead of
//! O(L log L) (a test checks it against `FftPlan::inverse`).
//!
//! The window's samples are body-local coordinates (metres, within a few metres of the
//! origin) and their means are taken in `f64`; the mean-removed window, its transform and
//! the per-bin arithmetic are `f32` (7 significant digits: well under a micrometre here),
//! which halves the cost of the FFT and lets the bin loops run four bins at a time.
//!
//! Windows ([`AnalysisWindow`]; `moodcast stream-fidelity` measures them):
//! - `rectangular`: `w = 1`, `L = n`, tap `m = n − 1 − o`. The newest samples sit at the
//!   window's edge, where the circular wrap from the newest to the oldest sample is a
//!   jump.
//! - `hann`: the periodic Hann window the model was learned with, `L = n`, tap
//!   `m = n − 1 − o`; the tap is divided by `w[m]`, which is small near the edge
//!   (`w[n−1] = sin²(π/n)`), so small delays amplify errors.
//! - `mirror`: the window followed by its time reverse, `L = 2n`, `w = 1`: the transform
//!   sees `x[0..n], x[n−1..0]`, a signal without a jump at the wrap or after the newest
//!   sample (a reversed signal has the same amplitude spectrum).
//! - `predictive`: a Hann window (as the model was learned with) centred on the tap: the
//!   `n/2 − 1 − o` samples after the newest are predicted by the body's linear predictor
//!   (`style::live::predict`), so the tap sits at the window's peak (`m = n/2`,
//!   `w[m] = 1`) and the analysis sees the motion on both sides of it, as offline does.

use crate::style::analysis::spectrum::{SpectrumError, bin_weight, hann};
use crate::style::live::predict::{AR_ORDER, SharedPredictor, at};
use realfft::num_complex::Complex32;
use realfft::{RealFftPlanner, RealToComplex};
use std::sync::Arc;

/// The analysis window of the streaming stage (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum AnalysisWindow {
    /// No weighting; the newest sample is at the window's edge.
    Rectangular,
    /// The periodic Hann window, compensated at the tap.
    Hann,
    /// The window followed by its time reverse (an even extension, twice as long).
    Mirror,
    /// A Hann window centred on the tap, the samples after the newest predicted.
    #[default]
    Predictive,
}

impl AnalysisWindow {
    /// Every window, in the order tables list them.
    pub const ALL: [AnalysisWindow; 4] = [
        AnalysisWindow::Rectangular,
        AnalysisWindow::Hann,
        AnalysisWindow::Mirror,
        AnalysisWindow::Predictive,
    ];

    /// `rectangular`, `hann`, `mirror`, `predictive`.
    pub fn name(self) -> &'static str {
        match self {
            AnalysisWindow::Rectangular => "rectangular",
            AnalysisWindow::Hann => "hann",
            AnalysisWindow::Mirror => "mirror",
            AnalysisWindow::Predictive => "predictive",
        }
    }

    /// The window named `name`.
    pub fn from_name(name: &str) -> Option<AnalysisWindow> {
        AnalysisWindow::ALL.into_iter().find(|w| w.name() == name)
    }
}

impl std::fmt::Display for AnalysisWindow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for AnalysisWindow {
    type Err = String;
    fn from_str(s: &str) -> Result<AnalysisWindow, String> {
        AnalysisWindow::from_name(s).ok_or_else(|| {
            format!(
                "'{s}' is not an analysis window; expected predictive, mirror, hann or rectangular"
            )
        })
    }
}

/// Below this amplitude (metres) a bin has no usable phase.
pub const PHASELESS_M: f32 = 1e-9;

/// One window length's plan: weights, FFT, amplitude scale and the tap coefficients for
/// the offsets `0..=max_offset` samples before the newest. Made once per stage.
#[derive(Clone)]
pub struct WindowPlan {
    kind: AnalysisWindow,
    n: usize,
    fft_len: usize,
    weights: Vec<f32>,
    weight_sum: f64,
    amp_scale: Vec<f32>,
    max_offset: usize,
    taps: Vec<Complex32>,
    /// The forward real FFT, called directly so that it works in the scratch input
    /// buffer in place (no copy per channel).
    forward: Arc<dyn RealToComplex<f32>>,
}

impl std::fmt::Debug for WindowPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WindowPlan")
            .field("kind", &self.kind)
            .field("n", &self.n)
            .field("fft_len", &self.fft_len)
            .field("max_offset", &self.max_offset)
            .finish()
    }
}

/// Per-channel work buffers of a [`WindowPlan`] (one set is shared by every channel).
#[derive(Debug, Clone)]
pub struct WindowScratch {
    /// Transform input, `fft_len` samples (mean-removed, weighted).
    pub input: Vec<f32>,
    /// Transform output, `fft_len/2 + 1` bins.
    pub spectrum: Vec<Complex32>,
    /// Per bin, `1 / R[k]`, the inverse of the amplitude `R[k] = c_k·|U[k]| / Σw`, or 0
    /// where the bin has no phase (`R ≤` [`PHASELESS_M`]) (after [`WindowPlan::project`]).
    pub inv_amplitude: Vec<f32>,
    /// Per bin, `Re(U[k]·T_o[k])`: what the bin contributes to the tap as it is, metres.
    pub at_tap: Vec<f32>,
    fft: Vec<Complex32>,
}

impl WindowPlan {
    /// A plan for windows of `n` samples (at least 4) and taps up to `max_offset`
    /// samples before the newest (less than `n`).
    pub fn new(
        kind: AnalysisWindow,
        n: usize,
        max_offset: usize,
    ) -> Result<WindowPlan, SpectrumError> {
        if n < 4 {
            return Err(SpectrumError::TooShort {
                what: "streaming window",
                needed: 4,
                found: n,
            });
        }
        if max_offset >= n {
            return Err(SpectrumError::Length {
                what: "tap offset (latency) range",
                expected: n - 1,
                found: max_offset,
            });
        }
        let (fft_len, weights) = match kind {
            AnalysisWindow::Rectangular => (n, vec![1.0; n]),
            AnalysisWindow::Hann | AnalysisWindow::Predictive => (n, hann(n)),
            AnalysisWindow::Mirror => (2 * n, vec![1.0; n]),
        };
        // Sum of the weights over the whole transform input.
        let weight_sum = match kind {
            AnalysisWindow::Mirror => fft_len as f64,
            _ => weights.iter().sum(),
        };
        let forward = RealFftPlanner::<f32>::new().plan_fft_forward(fft_len);
        let bins = fft_len / 2 + 1;
        let amp_scale = (0..bins)
            .map(|k| (bin_weight(k, fft_len) / weight_sum) as f32)
            .collect();
        let mut taps = Vec::with_capacity((max_offset + 1) * bins);
        for o in 0..=max_offset {
            let m = tap_index(kind, n, o);
            let wm = weights[m];
            for k in 0..bins {
                let c = bin_weight(k, fft_len);
                let phase = 2.0 * std::f64::consts::PI * (k * m % fft_len) as f64 / fft_len as f64;
                let scale = if wm > 0.0 {
                    c / (fft_len as f64 * wm)
                } else {
                    0.0
                };
                taps.push(Complex32::new(
                    (scale * phase.cos()) as f32,
                    (scale * phase.sin()) as f32,
                ));
            }
        }
        Ok(WindowPlan {
            kind,
            n,
            fft_len,
            weights: weights.into_iter().map(|w| w as f32).collect(),
            weight_sum,
            amp_scale,
            max_offset,
            taps,
            forward,
        })
    }

    /// The window.
    pub fn kind(&self) -> AnalysisWindow {
        self.kind
    }

    /// Transform length (n, or 2n for the mirror window).
    pub fn fft_len(&self) -> usize {
        self.fft_len
    }

    /// Samples of the window.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The largest tap offset planned, samples.
    pub fn max_offset(&self) -> usize {
        self.max_offset
    }

    /// The window's weights (`n` values).
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }

    /// The sum of the weights over the whole transform input.
    pub fn weight_sum(&self) -> f64 {
        self.weight_sum
    }

    /// Bins of the transform, `fft_len/2 + 1`.
    pub fn bins(&self) -> usize {
        self.fft_len / 2 + 1
    }

    /// Samples predicted after the newest for tap offset `o` (0 unless `predictive`).
    pub fn predicted(&self, o: usize) -> usize {
        predicted(self.kind, self.n, o)
    }

    /// Index of the tap in the transform input for offset `o`.
    pub fn tap_index(&self, o: usize) -> usize {
        tap_index(self.kind, self.n, o)
    }

    /// The tap coefficients `T_o[k]` for offset `o` (clamped to the planned range).
    pub fn taps(&self, o: usize) -> &[Complex32] {
        let bins = self.bins();
        let o = o.min(self.max_offset);
        &self.taps[o * bins..(o + 1) * bins]
    }

    /// Buffers for [`WindowPlan::analyse`] and [`WindowPlan::project`].
    pub fn make_scratch(&self) -> WindowScratch {
        WindowScratch {
            input: vec![0.0; self.fft_len],
            spectrum: vec![Complex32::new(0.0, 0.0); self.bins()],
            inv_amplitude: vec![0.0; self.bins()],
            at_tap: vec![0.0; self.bins()],
            fft: vec![Complex32::new(0.0, 0.0); self.forward.get_scratch_len()],
        }
    }

    /// Analyses the window given as two slices, oldest first (a ring buffer's two
    /// halves; together `n` samples) for the tap `o` samples before the newest: fills
    /// `scratch.spectrum` with `U` and returns the weighted mean `μ`. The `predictive`
    /// window continues the samples with `predictor`. Allocates nothing.
    pub fn analyse(
        &self,
        older: &[f64],
        newer: &[f64],
        o: usize,
        predictor: &SharedPredictor,
        scratch: &mut WindowScratch,
    ) -> Result<f64, SpectrumError> {
        let n = self.n;
        if older.len() + newer.len() != n {
            return Err(SpectrumError::Length {
                what: "streaming window samples",
                expected: n,
                found: older.len() + newer.len(),
            });
        }
        let input = &mut scratch.input;
        let mean = (sum4(older) + sum4(newer)) / n as f64;
        let mean = match self.kind {
            AnalysisWindow::Predictive => {
                self.predictive_into(older, newer, o, predictor, mean, input);
                let w = &self.weights;
                let wmean = dot4(&input[..n], w) as f64 / self.weight_sum;
                let wm = wmean as f32;
                for (x, w) in input[..n].iter_mut().zip(w) {
                    *x = (*x - wm) * w;
                }
                mean + wmean
            }
            AnalysisWindow::Hann => {
                let w = &self.weights;
                let (wa, wb) = w.split_at(older.len());
                let s: f64 = older
                    .iter()
                    .zip(wa)
                    .map(|(x, w)| (x - mean) * *w as f64)
                    .sum::<f64>()
                    + newer
                        .iter()
                        .zip(wb)
                        .map(|(x, w)| (x - mean) * *w as f64)
                        .sum::<f64>();
                let wmean = mean + s / self.weight_sum;
                centre_into(&mut input[..older.len()], older, wmean);
                centre_into(&mut input[older.len()..n], newer, wmean);
                for (x, w) in input[..n].iter_mut().zip(w) {
                    *x *= w;
                }
                wmean
            }
            AnalysisWindow::Rectangular | AnalysisWindow::Mirror => {
                centre_into(&mut input[..older.len()], older, mean);
                centre_into(&mut input[older.len()..n], newer, mean);
                if self.kind == AnalysisWindow::Mirror {
                    let (first, second) = input.split_at_mut(n);
                    for (dst, src) in second.iter_mut().zip(first.iter().rev()) {
                        *dst = *src;
                    }
                }
                mean
            }
        };
        // The input buffer is rebuilt for every call, so the FFT may use it as scratch.
        self.forward
            .process_with_scratch(&mut scratch.input, &mut scratch.spectrum, &mut scratch.fft)
            .map_err(|_| SpectrumError::Length {
                what: "streaming FFT buffers",
                expected: self.fft_len,
                found: scratch.input.len(),
            })?;
        Ok(mean)
    }

    /// The newest `n − p` samples less `mean`, then `p` predicted ones, into `input`.
    fn predictive_into(
        &self,
        older: &[f64],
        newer: &[f64],
        o: usize,
        predictor: &SharedPredictor,
        mean: f64,
        input: &mut [f32],
    ) {
        let n = self.n;
        let p = self.predicted(o);
        let skip_older = p.min(older.len());
        let (a, b) = (&older[skip_older..], &newer[p - skip_older..]);
        centre_into(&mut input[..a.len()], a, mean);
        centre_into(&mut input[a.len()..n - p], b, mean);
        if p > 0 {
            let mut history = [0.0; AR_ORDER];
            for (j, h) in history.iter_mut().enumerate() {
                // The newest AR_ORDER samples, oldest first (the oldest repeated when
                // the window is shorter).
                let i = (n + j).saturating_sub(AR_ORDER);
                *h = at(older, newer, i) - mean;
            }
            predictor.extend_from(&history, &mut input[n - p..n]);
        }
    }

    /// The window as [`WindowPlan::analyse`] builds it before weighting, into
    /// `input[..n]`: mean-removed, and for the predictive window its newest `n − p`
    /// samples then `p` predicted ones. What a [`crate::style::live::tap_kernel`] kernel is applied to.
    pub fn fill_unweighted(
        &self,
        older: &[f64],
        newer: &[f64],
        o: usize,
        predictor: &SharedPredictor,
        input: &mut [f32],
    ) -> Result<(), SpectrumError> {
        let n = self.n;
        if older.len() + newer.len() != n || input.len() < n {
            return Err(SpectrumError::Length {
                what: "streaming window samples",
                expected: n,
                found: older.len() + newer.len(),
            });
        }
        let mean = (sum4(older) + sum4(newer)) / n as f64;
        if self.kind == AnalysisWindow::Predictive {
            self.predictive_into(older, newer, o, predictor, mean, input);
        } else {
            centre_into(&mut input[..older.len()], older, mean);
            centre_into(&mut input[older.len()..n], newer, mean);
        }
        Ok(())
    }

    /// From the spectrum of the last [`WindowPlan::analyse`], fills
    /// `scratch.inv_amplitude` and `scratch.at_tap` for tap offset `o` (plain loops
    /// over the bins without branches, which the compiler vectorises). The style's
    /// displacement at the tap is then `Σ_{k≥1} (g[k] − 1)·at_tap[k]`.
    pub fn project(&self, o: usize, scratch: &mut WindowScratch) {
        let taps = self.taps(o);
        // |U|² first (reading the interleaved spectrum), then the square roots and
        // divisions on a plain array.
        for (a, u) in scratch.inv_amplitude.iter_mut().zip(&scratch.spectrum) {
            *a = u.re * u.re + u.im * u.im;
        }
        for (a, s) in scratch.inv_amplitude.iter_mut().zip(&self.amp_scale) {
            let r = a.sqrt() * s;
            *a = if r > PHASELESS_M { 1.0 / r } else { 0.0 };
        }

        for ((p, u), t) in scratch.at_tap.iter_mut().zip(&scratch.spectrum).zip(taps) {
            *p = u.re * t.re - u.im * t.im;
        }
    }
}

impl WindowPlan {
    /// From the spectrum of the last [`WindowPlan::analyse`], fills `scratch.at_tap` only
    /// (what engine v2's multiplicative gains need: `Δ = Σ_{k≥1} (g[k] − 1)·at_tap[k]`).
    pub fn project_tap(&self, o: usize, scratch: &mut WindowScratch) {
        let taps = self.taps(o);
        for ((p, u), t) in scratch.at_tap.iter_mut().zip(&scratch.spectrum).zip(taps) {
            *p = u.re * t.re - u.im * t.im;
        }
    }

    /// From the spectrum of the last [`WindowPlan::analyse`], the amplitude of every bin
    /// in the model's units (a sinusoid of amplitude `a` reads `a`) into `out`.
    pub fn amplitudes(&self, scratch: &WindowScratch, out: &mut [f32]) {
        for ((a, u), s) in out.iter_mut().zip(&scratch.spectrum).zip(&self.amp_scale) {
            *a = (u.re * u.re + u.im * u.im).sqrt() * s;
        }
    }
}

/// `dst[i] = (src[i] − mean) as f32`.
fn centre_into(dst: &mut [f32], src: &[f64], mean: f64) {
    for (d, x) in dst.iter_mut().zip(src) {
        *d = (x - mean) as f32;
    }
}

/// `Σ xs` with four interleaved partial sums (a single running sum is one long chain of
/// dependent additions, where successive elements wait for each other).
pub fn sum4<T>(xs: &[T]) -> T
where
    T: Copy + Default + std::ops::Add<Output = T> + std::ops::AddAssign + std::iter::Sum,
{
    let mut acc = [T::default(); 4];
    let chunks = xs.chunks_exact(4);
    let rest: T = chunks.remainder().iter().copied().sum();
    for c in chunks {
        for (a, x) in acc.iter_mut().zip(c) {
            *a += *x;
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + rest
}

/// `Σ x·w` with four interleaved partial sums (f32 or f64).
pub fn dot4<T>(xs: &[T], ws: &[T]) -> T
where
    T: Copy + Default + std::ops::Mul<Output = T> + std::ops::AddAssign + std::ops::Add<Output = T>,
{
    let mut acc = [T::default(); 4];
    let (xc, wc) = (xs.chunks_exact(4), ws.chunks_exact(4));
    let mut rest = T::default();
    for (x, w) in xc.remainder().iter().zip(wc.remainder()) {
        rest += *x * *w;
    }
    for (x, w) in xc.zip(wc) {
        for i in 0..4 {
            acc[i] += x[i] * w[i];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + rest
}

/// Samples predicted after the newest for tap offset `o`: enough to put the tap at the
/// centre `n/2` of the window.
fn predicted(kind: AnalysisWindow, n: usize, o: usize) -> usize {
    match kind {
        AnalysisWindow::Predictive => (n / 2).saturating_sub(1 + o),
        _ => 0,
    }
}

/// Index of the tap in the transform input: `n − 1 − p − o` (the newest real sample sits
/// at `n − 1 − p`).
fn tap_index(kind: AnalysisWindow, n: usize, o: usize) -> usize {
    n - 1 - predicted(kind, n, o) - o
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::style::analysis::spectrum::FftPlan;
    use crate::style::live::predict::LagSums;
    use realfft::num_complex::Complex64;

    /// The displacement at the tap computed by a full inverse FFT (in f64).
    fn full_inverse(plan: &WindowPlan, scratch: &WindowScratch, gains: &[f64], o: usize) -> f64 {
        let fft = FftPlan::new(plan.fft_len()).unwrap();
        let mut fs = fft.make_scratch();
        let spectrum: Vec<Complex64> = scratch
            .spectrum
            .iter()
            .map(|u| Complex64::new(u.re as f64, u.im as f64))
            .collect();
        let changed: Vec<Complex64> = spectrum
            .iter()
            .zip(gains)
            .enumerate()
            .map(|(k, (u, g))| if k == 0 { *u } else { u * g })
            .collect();
        let mut before = vec![0.0; plan.fft_len()];
        let mut after = vec![0.0; plan.fft_len()];
        fft.inverse(&spectrum, &mut before, &mut fs).unwrap();
        fft.inverse(&changed, &mut after, &mut fs).unwrap();
        let m = plan.tap_index(o);
        (after[m] - before[m]) / plan.weights[m] as f64
    }

    /// The predictor fitted on `x` alone.
    fn fitted(x: &[f64]) -> SharedPredictor {
        let mut r = [0.0; AR_ORDER + 1];
        LagSums::exact(x, &[]).autocorrelation(x, &[], &mut r);
        let mut p = SharedPredictor::new(x.len() / 2);
        p.add(&r);
        p.solve();
        p
    }

    #[test]
    fn the_one_tap_inverse_equals_the_full_inverse_fft() {
        for kind in AnalysisWindow::ALL {
            for n in [16usize, 17, 60, 64] {
                let plan = WindowPlan::new(kind, n, 8).unwrap();
                let mut scratch = plan.make_scratch();
                let x: Vec<f64> = (0..n)
                    .map(|t| (t as f64 * 0.37).sin() + 0.01 * t as f64)
                    .collect();
                let predictor = fitted(&x);
                let (a, b) = x.split_at(5);
                let gains: Vec<f64> = (0..plan.bins())
                    .map(|k| 1.0 + 0.3 * (k as f64).cos())
                    .collect();
                for o in [0usize, 3, 8] {
                    let mean = plan.analyse(a, b, o, &predictor, &mut scratch).unwrap();
                    assert!(mean.is_finite());
                    plan.project(o, &mut scratch);
                    let fast: f64 = (1..plan.bins())
                        .map(|k| (gains[k] - 1.0) * scratch.at_tap[k] as f64)
                        .sum();
                    let slow = full_inverse(&plan, &scratch, &gains, o);
                    assert!(
                        (fast - slow).abs() < 1e-5 * (1.0 + slow.abs()),
                        "{kind} n={n} o={o}: {fast} vs {slow}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_predictive_tap_is_the_window_centre() {
        let plan = WindowPlan::new(AnalysisWindow::Predictive, 64, 40).unwrap();
        assert_eq!((plan.predicted(4), plan.tap_index(4)), (27, 32));
        assert_eq!((plan.predicted(0), plan.tap_index(0)), (31, 32));
        assert_eq!((plan.predicted(31), plan.tap_index(31)), (0, 32));
        assert_eq!((plan.predicted(40), plan.tap_index(40)), (0, 23));
        let rect = WindowPlan::new(AnalysisWindow::Rectangular, 64, 4).unwrap();
        assert_eq!((rect.predicted(4), rect.tap_index(4)), (0, 59));
    }

    #[test]
    fn a_sinusoid_reads_its_amplitude_in_every_window() {
        let n = 64;
        for kind in AnalysisWindow::ALL {
            let plan = WindowPlan::new(kind, n, 4).unwrap();
            let mut scratch = plan.make_scratch();
            // 4 cycles per window: on a bin of every transform length.
            let x: Vec<f64> = (0..n)
                .map(|t| 2.0 + 0.1 * (2.0 * std::f64::consts::PI * 4.0 * t as f64 / n as f64).cos())
                .collect();
            let mean = plan.analyse(&x, &[], 4, &fitted(&x), &mut scratch).unwrap();
            assert!((mean - 2.0).abs() < 1e-3, "{kind}: {mean}");
            plan.project(4, &mut scratch);
            let k = 4 * plan.fft_len() / n;
            let r = 1.0 / scratch.inv_amplitude[k];
            // The predicted half decays a little (see `predict`): within 8 % there.
            let tolerance = if kind == AnalysisWindow::Predictive {
                8e-3
            } else {
                4e-3
            };
            assert!((r - 0.1).abs() < tolerance, "{kind}: {r}");
        }
    }

    #[test]
    fn bad_lengths_are_errors_and_names_parse() {
        assert!(WindowPlan::new(AnalysisWindow::Mirror, 3, 0).is_err());
        assert!(WindowPlan::new(AnalysisWindow::Mirror, 8, 8).is_err());
        let plan = WindowPlan::new(AnalysisWindow::Rectangular, 8, 2).unwrap();
        let mut s = plan.make_scratch();
        assert!(
            plan.analyse(&[0.0; 3], &[0.0; 4], 0, &SharedPredictor::default(), &mut s)
                .is_err()
        );
        for w in AnalysisWindow::ALL {
            assert_eq!(w.name().parse::<AnalysisWindow>(), Ok(w));
        }
        assert!(
            "kaiser"
                .parse::<AnalysisWindow>()
                .unwrap_err()
                .contains("mirror")
        );
    }
}
