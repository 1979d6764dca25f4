//! Pairs chosen live (DESIGN.md "Pairs like the input"): every
//! [`crate::style::v2::live::CHOICE_EVERY_S`] a body's descriptor (the amplitude spectra of its deviation
//! windows, its window means in the body frame and its cadence, each averaged over the
//! last [`crate::style::v2::live::DESCRIPTOR_MEMORY_S`] of choices, as the offline Welch average spans
//! the whole clip) is compared with each training action's
//! neutral clip exactly as offline (RMS spectral difference over 0.2–6 Hz and RMS posture
//! angle, each over its median across the actions), and the `k` nearest actions' pairs
//! give the body's gains. Everything works in buffers made once.

use crate::style::analysis::spectrum::{SpectrumError, hann};
use crate::style::live::predict::SharedPredictor;
use crate::style::live::window::{AnalysisWindow, WindowPlan, WindowScratch};
use crate::style::stream::mix::{Term, strongest_by};
use crate::style::v2::change::{
    EPSILON_M, EPSILON_RAD, MAX_LOG_GAIN, at_hz, cadence_factor_values, shrink,
};
use crate::style::v2::live::math::nearest_rotation;
use crate::style::v2::live::prepared::{LiveStyle, MAX_ACTIONS, MAX_PAIRS};
use crate::style::v2::live::track::{TermTables, V2Track, cadence_fft_len, descriptor_bins};
use crate::style::v2::live::{V2Channel, V2Layout};
use crate::style::v2::pose::log;
use glam::{DMat3, DVec3};
use realfft::num_complex::Complex64;
use realfft::{RealFftPlanner, RealToComplex};
use ringbuf::traits::Consumer;
use std::sync::Arc;

/// Power iterations for a window's chordal mean at a choice, started from the last
/// choice's mean (0.5 s old).
const MEAN_ITERATIONS: usize = 16;

/// Plans and buffers the stage shares between its bodies' choices.
pub struct ChoiceTools {
    /// A Hann window of `n` samples: the descriptor's analysis (the model's).
    pub plan: WindowPlan,
    pub scratch: WindowScratch,
    /// The zero-padded transform of the ankles' separation (the cadence).
    cadence_fft: Arc<dyn RealToComplex<f64>>,
    cadence_scratch: Vec<Complex64>,
    cadence_window: Vec<f64>,
    predictor: SharedPredictor,
}

impl ChoiceTools {
    /// Tools for windows of `n` samples and `cadence_samples` of separation history.
    pub fn new(n: usize, cadence_samples: usize) -> Result<ChoiceTools, SpectrumError> {
        let plan = WindowPlan::new(AnalysisWindow::Hann, n, 0)?;
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(cadence_fft_len(cadence_samples));
        Ok(ChoiceTools {
            scratch: plan.make_scratch(),
            plan,
            cadence_scratch: fft.make_scratch_vec(),
            cadence_fft: fft,
            cadence_window: hann(cadence_samples),
            predictor: SharedPredictor::default(),
        })
    }
}

/// The actions chosen for one table, and whether they differ from the table's.
struct Choice {
    chosen: [usize; crate::style::v2::live::MAX_PAIRS_K],
    count: usize,
}

impl V2Track {
    /// Makes the body's tables follow the mixture's styles: a style new to the mixture
    /// takes a free table (chosen for at once), one that left frees its table, and
    /// coefficients are copied. Allocates nothing (styles are shared pointers).
    pub fn sync_terms(&mut self, terms: &[Term]) {
        for t in &mut self.terms {
            let in_mix = t
                .style
                .as_ref()
                .is_some_and(|s| terms.iter().any(|m| Arc::ptr_eq(&m.style, s)));
            if t.style.is_some() && !in_mix {
                t.clear();
                self.eff_dirty = true;
            }
        }
        for m in terms {
            if m.style.v2.is_none() {
                continue;
            }
            let found = self
                .terms
                .iter_mut()
                .find(|t| t.style.as_ref().is_some_and(|s| Arc::ptr_eq(s, &m.style)));
            match found {
                Some(t) => {
                    if t.coef != m.coef {
                        t.coef = m.coef;
                        self.eff_dirty = true;
                    }
                }
                None => {
                    if let Some(t) = self.terms.iter_mut().find(|t| t.style.is_none()) {
                        t.clear();
                        t.style = Some(m.style.clone());
                        t.coef = m.coef;
                        self.eff_dirty = true;
                        self.since_choice = usize::MAX / 2;
                    }
                }
            }
        }
    }

    /// Whether a style of the mixture has no pairs chosen for this body yet.
    pub fn needs_first_choice(&self) -> bool {
        self.terms
            .iter()
            .any(|t| t.style.is_some() && !t.chosen_once)
    }

    /// Advances the cross-fades between choices by `dt_s` seconds.
    pub fn advance(&mut self, dt_s: f64, crossfade_s: f64) {
        let step = if crossfade_s > 0.0 {
            dt_s.max(0.0) / crossfade_s
        } else {
            1.0
        };
        for t in &mut self.terms {
            if t.style.is_some() && t.progress < 1.0 {
                t.progress = (t.progress + step).min(1.0);
                self.eff_dirty = true;
            }
        }
    }

    /// Chooses pairs for every table when a choice is due (every
    /// [`crate::style::v2::live::CHOICE_EVERY_S`], once half a window is in). `size_m`: the performer's
    /// body size, metres. Returns true when a choice was made.
    pub fn choose(&mut self, lay: &V2Layout, tools: &mut ChoiceTools, size_m: Option<f64>) -> bool {
        if self.samples < lay.n / 2 || self.since_choice < lay.choice_every {
            return false;
        }
        if !self.terms.iter().any(|t| t.style.is_some()) {
            return false;
        }
        self.since_choice = 0;
        // This choice's window joins the remembered ones with weight `w`.
        let w = self.memory_weight(lay);
        self.update_descriptor(lay, tools, w);
        let fresh = self.cadence(lay, tools);
        self.cadence_hz = match (self.cadence_hz, fresh) {
            (Some(old), Some(new)) => Some((1.0 - w) * old + w * new),
            (_, new) => new,
        };
        self.update_body_means(lay);
        self.remember_posture(w);
        // Until the first full window is in, each choice is provisional and taken at once.
        let provisional = self.descriptor_count <= 1;
        for ti in 0..self.terms.len() {
            let Some(style) = self.terms[ti].style.clone() else {
                continue;
            };
            let Some(live) = style.v2.as_deref() else {
                continue;
            };
            let choice = self.rank(lay, live);
            let t = &mut self.terms[ti];
            // A different choice is taken when it is seen at two choices in a row (a
            // short stretch of motion that resembles another action does not flip it),
            // or at once while the choice is provisional.
            let differs = t.chosen_once
                && (t.n_chosen != choice.count
                    || t.chosen[..t.n_chosen] != choice.chosen[..choice.count]);
            let confirmed = t.pending_count == choice.count
                && t.pending[..choice.count] == choice.chosen[..choice.count];
            t.pending = choice.chosen;
            t.pending_count = choice.count;
            let choice = if differs && !confirmed && !provisional {
                Choice {
                    chosen: t.chosen,
                    count: t.n_chosen,
                }
            } else {
                choice
            };
            let t = &self.terms[ti];
            let same = t.chosen_once
                && t.n_chosen == choice.count
                && t.chosen[..t.n_chosen] == choice.chosen[..choice.count]
                && same_cadence(t.cadence_hz, self.cadence_hz);
            if same {
                continue;
            }
            let cadence = self.cadence_hz;
            let t = &mut self.terms[ti];
            t.chosen = choice.chosen;
            t.n_chosen = choice.count;
            t.cadence_hz = cadence;
            if t.chosen_once {
                self.pair_changes += 1;
            }
            compute_tables(lay, live, t, size_m);
            self.eff_dirty = true;
        }
        true
    }

    /// The weight of the newest window in the descriptor: 1 for the first, then
    /// `1/m` for the m-th, never below `1/descriptor_memory` (counts the window in).
    fn memory_weight(&mut self, lay: &V2Layout) -> f64 {
        if self.samples < lay.n {
            // A window still padded with the first sample is not remembered.
            self.descriptor_count = 0;
        }
        self.descriptor_count = (self.descriptor_count + 1).min(lay.descriptor_memory);
        1.0 / self.descriptor_count as f64
    }

    /// Blends the window's body means into the remembered posture with weight `w`
    /// (normalised quaternion average, the chordal mean for nearby orientations).
    fn remember_posture(&mut self, w: f64) {
        for (m, &b) in self.posture_memory.iter_mut().zip(&self.body_mean) {
            *m = m.lerp(b, w);
        }
    }

    /// Each segment's window mean (the chordal mean of its ring of local rotations,
    /// warm-started from the last choice's) and their body means (body frame: heading
    /// removed).
    fn update_body_means(&mut self, lay: &V2Layout) {
        let (n, segs) = (lay.n, lay.segments());
        for (s, seg) in lay.tree.segments.iter().enumerate() {
            let mut sum = DMat3::ZERO;
            for k in 0..n {
                sum += DMat3::from_quat(self.local[k * segs + s]);
            }
            self.mean[s] = nearest_rotation(&sum, n as f64, self.mean[s], MEAN_ITERATIONS);
            self.body_mean[s] = match seg.parent {
                Some(p) => self.body_mean[p] * self.mean[s],
                None => self.mean[s],
            };
        }
    }

    /// The amplitude spectra of the segment channels' windows (Hann, as the model's
    /// Welch analysis), blended into the remembered ones with weight `w`.
    fn update_descriptor(&mut self, lay: &V2Layout, tools: &mut ChoiceTools, w: f64) {
        let db = descriptor_bins(lay.n);
        let keep = if self.descriptor_valid {
            (1.0 - w) as f32
        } else {
            0.0
        };
        for (c, ch) in lay.channels.iter().enumerate() {
            if !matches!(ch, V2Channel::Segment { .. }) {
                continue;
            }
            let (older, newer) = self.rings[c].as_slices();
            if tools
                .plan
                .analyse(older, newer, 0, &tools.predictor, &mut tools.scratch)
                .is_err()
            {
                continue;
            }
            tools
                .plan
                .amplitudes(&tools.scratch, &mut self.amplitude[..db]);
            let row = &mut self.descriptor[c * db..(c + 1) * db];
            for (d, a) in row.iter_mut().zip(&self.amplitude[..db]) {
                *d = keep * *d + (1.0 - keep) * a;
            }
        }
        self.descriptor_valid = true;
    }

    /// The body's stride frequency, Hz, as offline (`rotations::analysis::cadence_hz`):
    /// the strongest 0.3–3 Hz peak of the ankles' separation along its principal
    /// horizontal direction, over the window; `None` when the feet do not alternate.
    fn cadence(&mut self, lay: &V2Layout, tools: &mut ChoiceTools) -> Option<f64> {
        let n = self.separation.len();
        if lay.legs.len() < 2 {
            return None;
        }
        let (mut mx, mut mz) = (0.0, 0.0);
        for s in &self.separation {
            mx += s[0];
            mz += s[1];
        }
        mx /= n as f64;
        mz /= n as f64;
        let (mut cxx, mut cxz, mut czz) = (0.0, 0.0, 0.0);
        for s in &self.separation {
            let (x, z) = (s[0] - mx, s[1] - mz);
            cxx += x * x;
            cxz += x * z;
            czz += z * z;
        }
        let angle = 0.5 * (2.0 * cxz).atan2(cxx - czz);
        let (dx, dz) = (angle.cos(), angle.sin());
        let buf = &mut self.cadence_buf;
        buf.fill(0.0);
        let (mut sum, mut sq) = (0.0, 0.0);
        for back in 0..n {
            let i = (self.sep_head + n - back) % n;
            let s = self.separation[i];
            let v = (s[0] - mx) * dx + (s[1] - mz) * dz;
            buf[n - 1 - back] = v;
            sum += v;
            sq += v * v;
        }
        let mean = sum / n as f64;
        let rms = (sq / n as f64 - mean * mean).max(0.0).sqrt();
        if rms < 0.04 {
            return None;
        }
        for (v, w) in buf[..n].iter_mut().zip(&tools.cadence_window) {
            *v = (*v - mean) * w;
        }
        tools
            .cadence_fft
            .process_with_scratch(buf, &mut self.cadence_spec, &mut tools.cadence_scratch)
            .ok()?;
        let len = buf.len() as f64;
        let rate = lay.rate_hz;
        let spec = &self.cadence_spec;
        let power = |k: usize| spec[k].norm_sqr();
        let lo = ((0.3 * len / rate).ceil() as usize).max(1);
        let hi = ((3.0 * len / rate).floor() as usize).min(spec.len() - 2);
        let k = (lo..=hi).max_by(|&a, &b| power(a).total_cmp(&power(b)))?;
        let (a, b, c) = (power(k - 1), power(k), power(k + 1));
        let den = a - 2.0 * b + c;
        let shift = if den.abs() > 1e-300 {
            (0.5 * (a - c) / den).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        Some((k as f64 + shift) * rate / len)
    }

    /// The `k` candidate actions of `live` nearest to the body's descriptor.
    fn rank(&self, lay: &V2Layout, live: &LiveStyle) -> Choice {
        let mut spectral = [f64::INFINITY; MAX_ACTIONS];
        let mut posture = [f64::INFINITY; MAX_ACTIONS];
        let na = live.actions.len().min(MAX_ACTIONS);
        for (a, action) in live.actions.iter().take(na).enumerate() {
            if action.candidate {
                spectral[a] = self.spectral_distance(lay, live, a);
                posture[a] = self.posture_distance(lay, live, a);
            }
        }
        let ms = median_finite(&spectral[..na]);
        let mp = median_finite(&posture[..na]);
        let norm = |v: f64, m: f64| if m > 1e-12 { v / m } else { v };
        let mut distance = [f64::INFINITY; MAX_ACTIONS];
        for a in 0..na {
            distance[a] = norm(spectral[a], ms) + norm(posture[a], mp);
        }
        let mut choice = Choice {
            chosen: [0; crate::style::v2::live::MAX_PAIRS_K],
            count: 0,
        };
        let mut taken = [false; MAX_ACTIONS];
        while choice.count < lay.pairs_k {
            let best = (0..na)
                .filter(|&a| !taken[a] && distance[a].is_finite())
                .min_by(|&a, &b| distance[a].total_cmp(&distance[b]));
            let Some(b) = best else { break };
            taken[b] = true;
            choice.chosen[choice.count] = b;
            choice.count += 1;
        }
        choice
    }

    fn spectral_distance(&self, lay: &V2Layout, live: &LiveStyle, a: usize) -> f64 {
        let db = descriptor_bins(lay.n);
        let step_hz = lay.rate_hz / lay.n as f64;
        let band = &live.actions[a].band;
        let nb = live.band_hz.len();
        let (mut sum, mut count) = (0.0, 0usize);
        // Band frequency by band frequency: where it falls among the descriptor's bins
        // is worked out once for every channel.
        for (b, &f) in live.band_hz.iter().enumerate() {
            let x = f / step_hz;
            let i = (x.floor() as usize).min(db - 1);
            let w = (x - i as f64) as f32;
            let j = (i + 1).min(db - 1);
            for c in 0..lay.styled_segments.len() * 3 {
                let want = band[c * nb + b];
                if !want.is_finite() {
                    continue;
                }
                let row = &self.descriptor[c * db..(c + 1) * db];
                let got = row[i] * (1.0 - w) + row[j] * w;
                sum += (got as f64 - want).powi(2);
                count += 1;
            }
        }
        if count == 0 {
            f64::INFINITY
        } else {
            (sum / count as f64).sqrt()
        }
    }

    fn posture_distance(&self, lay: &V2Layout, live: &LiveStyle, a: usize) -> f64 {
        let (mut sum, mut count) = (0.0, 0usize);
        for (si, &s) in lay.styled_segments.iter().enumerate() {
            if let Some(q) = live.actions[a].posture[si] {
                sum += log(q.inverse() * self.posture_memory[s]).length_squared();
                count += 1;
            }
        }
        if count == 0 {
            f64::INFINITY
        } else {
            (sum / count as f64).sqrt()
        }
    }

    /// The chosen actions' names for the strongest style in effect, nearest first.
    pub fn chosen_names(&self) -> impl Iterator<Item = &str> {
        let candidates = self
            .terms
            .iter()
            .filter(|t| t.style.is_some() && t.chosen_once);
        let strongest = strongest_by(candidates, |t| t.coef);
        strongest.into_iter().flat_map(|t| {
            let live = t.style.as_ref().and_then(|s| s.v2.as_deref());
            t.chosen[..t.n_chosen]
                .iter()
                .filter_map(move |&a| live.and_then(|l| l.actions.get(a)).map(|x| &*x.name))
        })
    }

    /// Recomputes the effective gains, posture deltas and height offset from every
    /// table when something changed (a coefficient, a choice, a cross-fade step).
    pub fn refresh_effective(&mut self, lay: &V2Layout) {
        if !self.eff_dirty {
            return;
        }
        self.eff_dirty = false;
        self.kernel_dirty = true;
        let bins = lay.bins;
        self.gm1.fill(0.0);
        self.eff_delta.fill(DVec3::ZERO);
        self.eff_height_m = 0.0;
        for t in &self.terms {
            if t.style.is_none() || !t.chosen_once || t.coef <= 0.0 {
                continue;
            }
            let (a, p) = (t.coef, t.progress);
            let (wa, wb) = ((a * (1.0 - p)) as f32, (a * p) as f32);
            for ((g, prev), cur) in self.gm1.iter_mut().zip(&t.ell_prev).zip(&t.ell) {
                *g += wa * prev + wb * cur;
            }
            for ((d, prev), cur) in self.eff_delta.iter_mut().zip(&t.delta_prev).zip(&t.delta) {
                *d += *prev * (a * (1.0 - p)) + *cur * (a * p);
            }
            self.eff_height_m += a * ((1.0 - p) * t.height_prev_m + p * t.height_m);
        }
        let mut any = self.eff_height_m != 0.0 || self.eff_delta.iter().any(|d| *d != DVec3::ZERO);
        for (c, row) in self.gm1.chunks_exact_mut(bins).enumerate() {
            let on = row[1..].iter().any(|&l| l != 0.0);
            self.channel_on[c] = on;
            any |= on;
            row[0] = 0.0;
            for g in &mut row[1..] {
                *g = g.exp() - 1.0;
            }
        }
        self.eff_any = any;
    }
}

/// Whether two cadences are the same for the gains (within 3 %, or both unknown).
fn same_cadence(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(x), Some(y)) => (x - y).abs() <= 0.03 * x.abs().max(y.abs()),
        _ => false,
    }
}

/// The median of the finite values (NaN when none), on a copy: `values` are the
/// actions' distances, at most [`MAX_ACTIONS`].
fn median_finite(values: &[f64]) -> f64 {
    let mut buf = [0.0f64; MAX_ACTIONS];
    let n = values.len().min(MAX_ACTIONS);
    buf[..n].copy_from_slice(&values[..n]);
    crate::style::analysis::median::median_finite(&mut buf[..n]).unwrap_or(f64::NAN)
}

/// Fills `t`'s tables for its chosen actions: the previous tables become what was in
/// effect (nothing before the first choice; so a change during a cross-fade continues
/// from where it was), the new ones the chosen pairs' log gains, posture deltas and
/// height offset, cross-faded from the previous over `crossfade_s`.
fn compute_tables(lay: &V2Layout, live: &LiveStyle, t: &mut TermTables, size_m: Option<f64>) {
    let first = !t.chosen_once;
    if !first {
        let p = t.progress as f32;
        for (prev, cur) in t.ell_prev.iter_mut().zip(&t.ell) {
            *prev = (1.0 - p) * *prev + p * cur;
        }
        let p = t.progress;
        for (prev, cur) in t.delta_prev.iter_mut().zip(&t.delta) {
            *prev = *prev * (1.0 - p) + *cur * p;
        }
        t.height_prev_m = (1.0 - p) * t.height_prev_m + p * t.height_m;
    }
    let mut pairs = [0usize; MAX_PAIRS];
    let mut np = 0;
    for &a in &t.chosen[..t.n_chosen] {
        for p in live.actions[a].pairs.clone() {
            if np < MAX_PAIRS {
                pairs[np] = p;
                np += 1;
            }
        }
    }
    let pairs = &pairs[..np];
    gains_into(lay, live, pairs, t.cadence_hz, &mut t.ell);
    postures_into(live, pairs, &mut t.delta);
    let mut heights = [0.0f64; MAX_PAIRS];
    for (h, &p) in heights.iter_mut().zip(pairs) {
        let pair = &live.pairs[p];
        let scale = match size_m {
            Some(s) if s > 0.0 && pair.neutral_body_size_m > 0.0 => s / pair.neutral_body_size_m,
            _ => 1.0,
        };
        *h = pair.height_delta_m * scale;
    }
    t.height_m = shrink(&heights[..np]);
    if first {
        // The first choice cross-fades in from nothing, like every later one: taken at
        // once it would put half the style on in one frame (the choice comes when half
        // a window is in, where the body's fade-in is at 0.5).
        t.ell_prev.fill(0.0);
        t.delta_prev.fill(DVec3::ZERO);
        t.height_prev_m = 0.0;
    }
    t.progress = 0.0;
    t.chosen_once = true;
}

/// Per channel and bin of the stage, the pairs' combined log gain at the body's cadence
/// (0 for channels some pair lacks, and at DC).
fn gains_into(
    lay: &V2Layout,
    live: &LiveStyle,
    pairs: &[usize],
    cadence_hz: Option<f64>,
    ell: &mut [f32],
) {
    let bins = lay.bins;
    let mb = live.model_bins();
    let freqs = &live.frequencies_hz;
    let mut factors = [(1.0f64, 1.0f64); MAX_PAIRS];
    for (f, &p) in factors.iter_mut().zip(pairs) {
        let pair = &live.pairs[p];
        *f = cadence_factor_values(cadence_hz, pair.styled_cadence_hz, pair.neutral_cadence_hz);
    }
    let mut logs = [0.0f64; MAX_PAIRS];
    for (c, row) in ell.chunks_exact_mut(bins).enumerate() {
        row.fill(0.0);
        if pairs.is_empty() || !pairs.iter().all(|&p| live.pairs[p].has[c]) {
            continue;
        }
        let epsilon = match lay.channels[c] {
            V2Channel::Segment { .. } => EPSILON_RAD,
            V2Channel::Height => EPSILON_M,
        };
        for (k, g) in row.iter_mut().enumerate().skip(1) {
            let f = k as f64 * lay.rate_hz / lay.fft_len as f64;
            for (i, &p) in pairs.iter().enumerate() {
                let pair = &live.pairs[p];
                let (fs, fn_) = factors[i];
                let a_s = at_hz(&pair.styled[c * mb..(c + 1) * mb], freqs, f * fs);
                let a_n = at_hz(&pair.neutral[c * mb..(c + 1) * mb], freqs, f * fn_);
                logs[i] = ((a_s + epsilon) / (a_n + epsilon)).ln();
            }
            *g = shrink(&logs[..pairs.len()]).clamp(-MAX_LOG_GAIN, MAX_LOG_GAIN) as f32;
        }
    }
}

/// Per styled segment, the pairs' combined posture delta (zero where none has one).
fn postures_into(live: &LiveStyle, pairs: &[usize], delta: &mut [DVec3]) {
    for (si, d) in delta.iter_mut().enumerate() {
        let mut v = [DVec3::ZERO; MAX_PAIRS];
        let mut m = 0;
        for &p in pairs {
            if let Some(x) = live.pairs[p].posture_delta[si] {
                v[m] = x;
                m += 1;
            }
        }
        *d = if m == 0 {
            DVec3::ZERO
        } else {
            let comp = |i: usize| {
                let mut a = [0.0f64; MAX_PAIRS];
                for (o, x) in a.iter_mut().zip(&v[..m]) {
                    *o = x[i];
                }
                shrink(&a[..m])
            };
            DVec3::new(comp(0), comp(1), comp(2))
        };
    }
}
