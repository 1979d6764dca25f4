//! Real FFT helpers for the spectral transfer (thesis eq. 3.1–3.5, DESIGN.md "The spectral
//! transfer").
//!
//! For a channel `f[t]`, `t = 0..N-1`, sampled at `fs` Hz: `F[k] = Σ f[t] e^{-i2πkt/N}` for
//! `k = 0..=N/2`; the single-sided amplitude is `R[k] = (2/N)|F[k]|`, except at DC and (for
//! even N) at Nyquist where it is `(1/N)|F[k]|`; the phase is `A[k] = ∠F[k]`; bin `k` sits at
//! `k·fs/N` Hz. With this scaling a sinusoid of amplitude `a` on a bin has `R = a` whatever
//! N is, so amplitudes from clips of different lengths and rates can be compared on the
//! Hz axis ([`resample_onto_bins`]).
//!
//! Plans are made once ([`FftPlan::new`]) and every transform works in caller-owned
//! buffers ([`FftScratch`]), so [`FftPlan::forward`] and [`FftPlan::inverse`] allocate
//! nothing (the streaming stage plans its own `f32` transform: `style::live::window`).
//! [`WelchAnalyzer`] averages
//! Hann-windowed, 50 %-overlapped amplitude spectra, which is how style models are learned
//! so that they do not depend on one clip's length.

use realfft::num_complex::Complex64;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use std::sync::Arc;

/// Errors of the spectral helpers: buffers of the wrong length or signals too short.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpectrumError {
    /// A buffer does not match the plan.
    #[error("{what} has {found} elements, expected {expected}")]
    Length {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    /// A transform length of 0 was asked for.
    #[error("an FFT needs at least one sample")]
    Empty,
    /// A signal too short for the analysis.
    #[error("{what}: {found} samples, need at least {needed}")]
    TooShort {
        what: &'static str,
        needed: usize,
        found: usize,
    },
}

fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), SpectrumError> {
    if expected == found {
        Ok(())
    } else {
        Err(SpectrumError::Length {
            what,
            expected,
            found,
        })
    }
}

/// A forward and an inverse real FFT of one length, planned once.
#[derive(Clone)]
pub struct FftPlan {
    n: usize,
    forward: Arc<dyn RealToComplex<f64>>,
    inverse: Arc<dyn ComplexToReal<f64>>,
}

impl std::fmt::Debug for FftPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FftPlan").field("n", &self.n).finish()
    }
}

/// Work buffers for one [`FftPlan`]: made once with [`FftPlan::make_scratch`], reused for
/// every transform.
#[derive(Debug, Clone)]
pub struct FftScratch {
    time: Vec<f64>,
    spectrum: Vec<Complex64>,
    fft: Vec<Complex64>,
}

impl FftPlan {
    /// Plans the transforms for signals of `n` samples.
    pub fn new(n: usize) -> Result<FftPlan, SpectrumError> {
        if n == 0 {
            return Err(SpectrumError::Empty);
        }
        let mut planner = RealFftPlanner::<f64>::new();
        Ok(FftPlan {
            n,
            forward: planner.plan_fft_forward(n),
            inverse: planner.plan_fft_inverse(n),
        })
    }

    /// Signal length N, samples.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false: a plan has at least one sample.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Number of single-sided bins, N/2 + 1.
    pub fn bins(&self) -> usize {
        self.n / 2 + 1
    }

    /// Buffers for [`FftPlan::forward`] and [`FftPlan::inverse`].
    pub fn make_scratch(&self) -> FftScratch {
        let fft = self
            .forward
            .get_scratch_len()
            .max(self.inverse.get_scratch_len());
        FftScratch {
            time: vec![0.0; self.n],
            spectrum: vec![Complex64::new(0.0, 0.0); self.bins()],
            fft: vec![Complex64::new(0.0, 0.0); fft],
        }
    }

    /// A zeroed spectrum buffer of [`FftPlan::bins`] values.
    pub fn make_spectrum(&self) -> Vec<Complex64> {
        vec![Complex64::new(0.0, 0.0); self.bins()]
    }

    fn check_scratch(&self, scratch: &FftScratch) -> Result<(), SpectrumError> {
        check_len("FFT scratch (time buffer)", self.n, scratch.time.len())?;
        let need = self
            .forward
            .get_scratch_len()
            .max(self.inverse.get_scratch_len());
        if scratch.fft.len() < need {
            return Err(SpectrumError::Length {
                what: "FFT scratch",
                expected: need,
                found: scratch.fft.len(),
            });
        }
        Ok(())
    }

    /// `spectrum = FFT(signal)` (N/2 + 1 bins, unnormalised). `signal` is left untouched.
    pub fn forward(
        &self,
        signal: &[f64],
        spectrum: &mut [Complex64],
        scratch: &mut FftScratch,
    ) -> Result<(), SpectrumError> {
        check_len("signal", self.n, signal.len())?;
        check_len("spectrum", self.bins(), spectrum.len())?;
        self.check_scratch(scratch)?;
        scratch.time.copy_from_slice(signal);
        self.forward
            .process_with_scratch(&mut scratch.time, spectrum, &mut scratch.fft)
            .map_err(|_| SpectrumError::Length {
                what: "FFT buffers",
                expected: self.n,
                found: signal.len(),
            })
    }

    /// `signal = IFFT(spectrum) / N`, so that `inverse(forward(x)) = x`. The imaginary
    /// parts of DC and (for even N) Nyquist, which a real signal cannot have, are
    /// ignored; `spectrum` is left untouched.
    pub fn inverse(
        &self,
        spectrum: &[Complex64],
        signal: &mut [f64],
        scratch: &mut FftScratch,
    ) -> Result<(), SpectrumError> {
        check_len("spectrum", self.bins(), spectrum.len())?;
        check_len("signal", self.n, signal.len())?;
        self.check_scratch(scratch)?;
        scratch.spectrum.copy_from_slice(spectrum);
        scratch.spectrum[0].im = 0.0;
        if self.n.is_multiple_of(2) {
            let last = self.bins() - 1;
            scratch.spectrum[last].im = 0.0;
        }
        self.inverse
            .process_with_scratch(&mut scratch.spectrum, signal, &mut scratch.fft)
            .map_err(|_| SpectrumError::Length {
                what: "inverse FFT buffers",
                expected: self.n,
                found: signal.len(),
            })?;
        let scale = 1.0 / self.n as f64;
        for v in signal.iter_mut() {
            *v *= scale;
        }
        Ok(())
    }
}

/// How many times bin `k` of a length-`n` real transform counts in the single-sided
/// spectrum: 1 at DC and (for even N) at Nyquist, 2 elsewhere (its mirror image too).
pub fn bin_weight(k: usize, n: usize) -> f64 {
    if k == 0 || (n.is_multiple_of(2) && k == n / 2) {
        1.0
    } else {
        2.0
    }
}

/// The factor from `|F[k]|` to the single-sided amplitude for a length-`n` transform:
/// `1/N` at DC and (for even N) at Nyquist, `2/N` elsewhere.
pub fn amplitude_scale(k: usize, n: usize) -> f64 {
    bin_weight(k, n) / n as f64
}

/// Frequency of bin `k` of a length-`n` transform at `rate_hz`, Hz.
pub fn bin_hz(k: usize, n: usize, rate_hz: f64) -> f64 {
    k as f64 * rate_hz / n as f64
}

/// Single-sided amplitude `R[k]` and phase `A[k]` (radians) of a length-`n` spectrum.
pub fn amplitude_phase(
    spectrum: &[Complex64],
    n: usize,
    amplitude: &mut [f64],
    phase: &mut [f64],
) -> Result<(), SpectrumError> {
    let bins = n / 2 + 1;
    check_len("spectrum", bins, spectrum.len())?;
    check_len("amplitude", bins, amplitude.len())?;
    check_len("phase", bins, phase.len())?;
    for (k, f) in spectrum.iter().enumerate() {
        amplitude[k] = f.norm() * amplitude_scale(k, n);
        phase[k] = f.arg();
    }
    Ok(())
}

/// Single-sided amplitude `R[k]` of a length-`n` spectrum.
pub fn amplitude(
    spectrum: &[Complex64],
    n: usize,
    amplitude: &mut [f64],
) -> Result<(), SpectrumError> {
    let bins = n / 2 + 1;
    check_len("spectrum", bins, spectrum.len())?;
    check_len("amplitude", bins, amplitude.len())?;
    for (k, f) in spectrum.iter().enumerate() {
        amplitude[k] = f.norm() * amplitude_scale(k, n);
    }
    Ok(())
}

/// The spectrum bin with single-sided amplitude `r` and phase `a` (radians) at bin `k` of
/// a length-`n` transform: the inverse of [`amplitude_phase`] for one bin. A negative `r`
/// gives the opposite phase (the thesis' unclamped mode relies on exactly that).
pub fn polar_bin(r: f64, a: f64, k: usize, n: usize) -> Complex64 {
    Complex64::from_polar(r / amplitude_scale(k, n), a)
}

/// Resamples values given on the ascending frequency axis `src_hz` onto the bins
/// `k·dst_df_hz`, `k = 0..dst.len()`, linearly in Hz. Bins above the source's last
/// frequency get 0 (a style learned up to 15 Hz says nothing about 40 Hz). Bins equal to
/// a source frequency get that value exactly. Allocates nothing.
pub fn resample_onto_bins(
    src_hz: &[f64],
    src: &[f64],
    dst_df_hz: f64,
    dst: &mut [f64],
) -> Result<(), SpectrumError> {
    check_len("resample source values", src_hz.len(), src.len())?;
    if src.is_empty() {
        dst.fill(0.0);
        return Ok(());
    }
    let last = src_hz.len() - 1;
    let mut j = 0usize;
    for (k, out) in dst.iter_mut().enumerate() {
        let hz = k as f64 * dst_df_hz;
        if hz < src_hz[0] {
            *out = src[0];
            continue;
        }
        if hz > src_hz[last] {
            *out = 0.0;
            continue;
        }
        while j + 1 < last && src_hz[j + 1] < hz {
            j += 1;
        }
        if j == last {
            *out = src[last];
            continue;
        }
        let (h0, h1) = (src_hz[j], src_hz[j + 1]);
        *out = if hz == h0 {
            src[j]
        } else if hz == h1 {
            src[j + 1]
        } else if h1 > h0 {
            let w = (hz - h0) / (h1 - h0);
            src[j] + w * (src[j + 1] - src[j])
        } else {
            src[j]
        };
    }
    Ok(())
}

/// The periodic Hann window of `n` samples, `w[t] = 0.5 − 0.5·cos(2πt/n)`.
pub fn hann(n: usize) -> Vec<f64> {
    (0..n)
        .map(|t| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * t as f64 / n as f64).cos())
        .collect()
}

/// Welch-averaged amplitude spectra: Hann-windowed segments of `segment` samples,
/// overlapped by 50 %, each with its window-weighted mean removed (the mean is posture,
/// which models keep separately as a signed offset), amplitudes normalised by the
/// window's sum so that a sinusoid of amplitude `a` on a bin reads `a`, then averaged.
/// The last segment is aligned to the signal's end so no sample is left out. A signal
/// shorter than one segment is analysed as one segment of its own length and its spectrum
/// resampled onto the segment's bins.
#[derive(Debug, Clone)]
pub struct WelchAnalyzer {
    segment: usize,
    hop: usize,
    window: Vec<f64>,
    plan: FftPlan,
    scratch: FftScratch,
    buffer: Vec<f64>,
    spectrum: Vec<Complex64>,
    amplitude: Vec<f64>,
}

impl WelchAnalyzer {
    /// An analyzer for segments of `segment` samples (at least 2).
    pub fn new(segment: usize) -> Result<WelchAnalyzer, SpectrumError> {
        if segment < 2 {
            return Err(SpectrumError::TooShort {
                what: "Welch segment",
                needed: 2,
                found: segment,
            });
        }
        let plan = FftPlan::new(segment)?;
        Ok(WelchAnalyzer {
            segment,
            hop: (segment / 2).max(1),
            window: hann(segment),
            scratch: plan.make_scratch(),
            spectrum: plan.make_spectrum(),
            amplitude: vec![0.0; plan.bins()],
            buffer: vec![0.0; segment],
            plan,
        })
    }

    /// An analyzer for segments of `window_s` seconds at `rate_hz` (rounded to whole
    /// samples).
    pub fn from_seconds(window_s: f64, rate_hz: f64) -> Result<WelchAnalyzer, SpectrumError> {
        let samples = window_s * rate_hz;
        if !(samples.is_finite() && samples >= 0.0) {
            return Err(SpectrumError::TooShort {
                what: "Welch segment",
                needed: 2,
                found: 0,
            });
        }
        Self::new(samples.round() as usize)
    }

    /// Segment length, samples.
    pub fn segment(&self) -> usize {
        self.segment
    }

    /// Number of output bins, segment/2 + 1.
    pub fn bins(&self) -> usize {
        self.segment / 2 + 1
    }

    /// Writes the averaged amplitude spectrum of `signal` into `out` (bins of the segment
    /// length) and returns the number of segments averaged. `signal` needs at least 2
    /// samples.
    pub fn amplitude(&mut self, signal: &[f64], out: &mut [f64]) -> Result<usize, SpectrumError> {
        check_len("Welch output", self.bins(), out.len())?;
        if signal.len() < 2 {
            return Err(SpectrumError::TooShort {
                what: "Welch signal",
                needed: 2,
                found: signal.len(),
            });
        }
        if signal.len() < self.segment {
            return self.short_signal(signal, out);
        }
        out.fill(0.0);
        let mut starts = Vec::new();
        let mut s = 0;
        while s + self.segment <= signal.len() {
            starts.push(s);
            s += self.hop;
        }
        let tail = signal.len() - self.segment;
        if starts.last() != Some(&tail) {
            starts.push(tail);
        }
        let window_sum: f64 = self.window.iter().sum();
        for &start in &starts {
            let seg = &signal[start..start + self.segment];
            let wmean = seg
                .iter()
                .zip(&self.window)
                .map(|(x, w)| x * w)
                .sum::<f64>()
                / window_sum;
            for ((b, x), w) in self.buffer.iter_mut().zip(seg).zip(&self.window) {
                *b = (x - wmean) * w;
            }
            self.plan
                .forward(&self.buffer, &mut self.spectrum, &mut self.scratch)?;
            amplitude(&self.spectrum, self.segment, &mut self.amplitude)?;
            // Undo the rectangular-window scale N and use the window's sum instead.
            let rescale = self.segment as f64 / window_sum;
            for (o, a) in out.iter_mut().zip(&self.amplitude) {
                *o += a * rescale;
            }
        }
        let count = starts.len() as f64;
        for o in out.iter_mut() {
            *o /= count;
        }
        // The mean was removed: DC is zero by construction, not rounding noise.
        out[0] = 0.0;
        Ok(starts.len())
    }

    fn short_signal(&mut self, signal: &[f64], out: &mut [f64]) -> Result<usize, SpectrumError> {
        let n = signal.len();
        let window = hann(n);
        let window_sum: f64 = window.iter().sum();
        let wmean = signal.iter().zip(&window).map(|(x, w)| x * w).sum::<f64>() / window_sum;
        let buffer: Vec<f64> = signal
            .iter()
            .zip(&window)
            .map(|(x, w)| (x - wmean) * w)
            .collect();
        let plan = FftPlan::new(n)?;
        let mut scratch = plan.make_scratch();
        let mut spectrum = plan.make_spectrum();
        plan.forward(&buffer, &mut spectrum, &mut scratch)?;
        let mut amp = vec![0.0; plan.bins()];
        amplitude(&spectrum, n, &mut amp)?;
        let rescale = n as f64 / window_sum;
        for a in amp.iter_mut() {
            *a *= rescale;
        }
        // Own bins at k/n cycles per sample, onto the segment's k/segment.
        let src_hz: Vec<f64> = (0..amp.len()).map(|k| k as f64 / n as f64).collect();
        resample_onto_bins(&src_hz, &amp, 1.0 / self.segment as f64, out)?;
        out[0] = 0.0;
        Ok(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn sinusoid(n: usize, k: f64, amp: f64, phase: f64, mean: f64) -> Vec<f64> {
        (0..n)
            .map(|t| mean + amp * (2.0 * PI * k * t as f64 / n as f64 + phase).cos())
            .collect()
    }

    #[test]
    fn a_sinusoid_on_a_bin_reads_its_amplitude_and_phase() {
        for n in [16usize, 17, 60, 135] {
            let plan = FftPlan::new(n).unwrap();
            let mut scratch = plan.make_scratch();
            let mut spec = plan.make_spectrum();
            let x = sinusoid(n, 3.0, 0.25, 0.7, 1.5);
            plan.forward(&x, &mut spec, &mut scratch).unwrap();
            let (mut r, mut a) = (vec![0.0; plan.bins()], vec![0.0; plan.bins()]);
            amplitude_phase(&spec, n, &mut r, &mut a).unwrap();
            assert!((r[0] - 1.5).abs() < 1e-12, "DC {}", r[0]);
            assert!((r[3] - 0.25).abs() < 1e-12, "n={n} R[3]={}", r[3]);
            assert!((a[3] - 0.7).abs() < 1e-9);
            assert!(r[5] < 1e-12);
        }
        // Nyquist: (-1)^t has amplitude 1 with the 1/N scale.
        let plan = FftPlan::new(8).unwrap();
        let mut scratch = plan.make_scratch();
        let mut spec = plan.make_spectrum();
        let x: Vec<f64> = (0..8)
            .map(|t| if t % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        plan.forward(&x, &mut spec, &mut scratch).unwrap();
        let mut r = vec![0.0; 5];
        amplitude(&spec, 8, &mut r).unwrap();
        assert!((r[4] - 1.0).abs() < 1e-12);
        assert!((polar_bin(r[4], 0.0, 4, 8) - spec[4]).norm() < 1e-12);
    }

    #[test]
    fn wrong_buffer_lengths_are_errors() {
        let plan = FftPlan::new(10).unwrap();
        let mut scratch = plan.make_scratch();
        let mut spec = plan.make_spectrum();
        assert!(matches!(
            plan.forward(&[0.0; 9], &mut spec, &mut scratch),
            Err(SpectrumError::Length { .. })
        ));
        let other = FftPlan::new(12).unwrap();
        let mut other_scratch = other.make_scratch();
        assert!(
            plan.forward(&[0.0; 10], &mut spec, &mut other_scratch)
                .is_err()
        );
        assert_eq!(FftPlan::new(0).unwrap_err(), SpectrumError::Empty);
        assert!(WelchAnalyzer::new(1).is_err());
        let mut w = WelchAnalyzer::new(8).unwrap();
        assert!(w.amplitude(&[1.0], &mut [0.0; 5]).is_err());
        assert!(resample_onto_bins(&[0.0, 1.0], &[1.0], 0.5, &mut [0.0; 3]).is_err());
    }

    #[test]
    fn welch_reads_a_sinusoid_amplitude_whatever_the_length() {
        let mut w = WelchAnalyzer::from_seconds(2.0, 30.0).unwrap();
        assert_eq!(w.segment(), 60);
        assert!(WelchAnalyzer::from_seconds(f64::NAN, 30.0).is_err());
        let mut out = vec![0.0; w.bins()];
        // 30 fps, 1.5 Hz = bin 3 of a 60-sample segment; clips of 60, 135 and 300 samples.
        for len in [60usize, 135, 300] {
            let x: Vec<f64> = (0..len)
                .map(|t| 2.0 + 0.1 * (2.0 * PI * 1.5 * t as f64 / 30.0 + 0.3).sin())
                .collect();
            let segments = w.amplitude(&x, &mut out).unwrap();
            assert!(segments >= 1);
            assert!((out[3] - 0.1).abs() < 1e-9, "len {len}: {}", out[3]);
            assert!(out[0].abs() < 1e-12, "the mean is removed: {}", out[0]);
            assert!(out[10] < 1e-9);
        }
        // Shorter than a segment: one Hann segment of its own length, resampled.
        let x: Vec<f64> = (0..20)
            .map(|t| (2.0 * PI * 1.5 * t as f64 / 30.0).sin())
            .collect();
        assert_eq!(w.amplitude(&x, &mut out).unwrap(), 1);
        assert!((out[3] - 1.0).abs() < 1e-9, "{}", out[3]);
    }

    #[test]
    fn resampling_is_linear_in_hz_and_zero_beyond_the_source() {
        let src_hz = [0.0, 1.0, 2.0];
        let src = [1.0, 3.0, 5.0];
        let mut dst = [0.0; 6];
        resample_onto_bins(&src_hz, &src, 0.5, &mut dst).unwrap();
        assert_eq!(dst, [1.0, 2.0, 3.0, 4.0, 5.0, 0.0]);
        let mut empty = [9.0; 2];
        resample_onto_bins(&[], &[], 1.0, &mut empty).unwrap();
        assert_eq!(empty, [0.0, 0.0]);
    }

    proptest! {
        #[test]
        fn fft_round_trip_and_parseval(x in proptest::collection::vec(-10.0f64..10.0, 1..200)) {
            let n = x.len();
            let plan = FftPlan::new(n).unwrap();
            let mut scratch = plan.make_scratch();
            let mut spec = plan.make_spectrum();
            plan.forward(&x, &mut spec, &mut scratch).unwrap();
            let mut back = vec![0.0; n];
            plan.inverse(&spec, &mut back, &mut scratch).unwrap();
            let energy: f64 = x.iter().map(|v| v * v).sum();
            for (a, b) in x.iter().zip(&back) {
                prop_assert!((a - b).abs() <= 1e-9 * (1.0 + energy.sqrt()));
            }
            // Parseval on the single-sided spectrum: interior bins count twice.
            let mut s = 0.0;
            for (k, f) in spec.iter().enumerate() {
                let twice = !(k == 0 || (n.is_multiple_of(2) && k == n / 2));
                s += f.norm_sqr() * if twice { 2.0 } else { 1.0 };
            }
            prop_assert!((s / n as f64 - energy).abs() <= 1e-8 * (1.0 + energy));
            // Amplitude and phase rebuild the spectrum.
            let (mut r, mut a) = (vec![0.0; plan.bins()], vec![0.0; plan.bins()]);
            amplitude_phase(&spec, n, &mut r, &mut a).unwrap();
            for k in 0..plan.bins() {
                prop_assert!(r[k] >= 0.0);
                prop_assert!((polar_bin(r[k], a[k], k, n) - spec[k]).norm() <= 1e-9 * (1.0 + energy.sqrt()));
            }
        }

        #[test]
        fn resampling_onto_the_same_axis_is_the_identity(
            values in proptest::collection::vec(-5.0f64..5.0, 1..80),
            rate in 1.0f64..240.0,
        ) {
            let n = 2 * (values.len() - 1).max(1);
            let df = rate / n as f64;
            let src_hz: Vec<f64> = (0..values.len()).map(|k| k as f64 * df).collect();
            let mut out = vec![f64::NAN; values.len()];
            resample_onto_bins(&src_hz, &values, df, &mut out).unwrap();
            prop_assert_eq!(out, values);
        }
    }
}
