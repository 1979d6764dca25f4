//! The style mixture as per-class tables on the stage's bins, rebuilt only when the
//! mixture changes (during cross-fades) and shared by every body.
//!
//! For the `default` and `ratio` modes the additive tables hold `Σ_M a_M·δ_M / size_M`
//! (and the posture offsets likewise), so that a body multiplies by its own size to get
//! `α·s·δ` with `s = size / size_M` for every style `M` at once; the `thesis` mode is
//! unscaled (`Σ a_M·δ_M`). The ratio mode's gain is `exp(Σ_M a_M·ln ratio_M)`.

use crate::style::positional::transfer::TransferMode;
use crate::style::stream::library::LibrarySpec;
use crate::style::stream::mix::{Term, strongest};

/// Per class: the mixture's tables.
#[derive(Debug, Clone)]
pub struct Effects {
    bins: usize,
    channels: usize,
    /// Additive amplitude change per channel and bin, `[class][c * bins + k]`, metres
    /// (`f32`, like the stage's bin arithmetic).
    pub add: [Vec<f32>; 3],
    /// Ratio-mode gain per channel and bin.
    pub gain: [Vec<f32>; 3],
    /// Posture offset per channel (scaled like `add`), metres.
    pub mean: [Vec<f64>; 3],
    /// Thesis-mode DC magnitude change per channel, metres.
    pub dc_magnitude: [Vec<f64>; 3],
    /// Per channel: whether any style in effect changes it.
    pub live: Vec<bool>,
    /// Whether any style is in effect at all.
    pub active: bool,
}

impl Effects {
    /// Empty (no style) tables for `spec`.
    pub fn new(spec: &LibrarySpec) -> Effects {
        let bins = spec.bins();
        let channels = spec.channels.len();
        let table = || {
            [
                vec![0.0; channels * bins],
                vec![0.0; channels * bins],
                vec![0.0; channels * bins],
            ]
        };
        let per_channel = || {
            [
                vec![0.0; channels],
                vec![0.0; channels],
                vec![0.0; channels],
            ]
        };
        Effects {
            bins,
            channels,
            add: table(),
            gain: [
                vec![1.0; channels * bins],
                vec![1.0; channels * bins],
                vec![1.0; channels * bins],
            ],
            mean: per_channel(),
            dc_magnitude: per_channel(),
            live: vec![false; channels],
            active: false,
        }
    }

    /// Bins per channel.
    pub fn bins(&self) -> usize {
        self.bins
    }

    /// Rebuilds the tables for `terms`. Allocates nothing.
    pub fn rebuild(&mut self, terms: &[Term], mode: TransferMode) {
        self.live.fill(false);
        self.active = false;
        for class in 0..3 {
            self.add[class].fill(0.0);
            self.mean[class].fill(0.0);
            self.dc_magnitude[class].fill(0.0);
            self.gain[class].fill(if mode == TransferMode::Ratio {
                0.0
            } else {
                1.0
            });
        }
        for term in terms {
            if term.coef <= 0.0 {
                continue;
            }
            self.active = true;
            let s = &term.style;
            let per_size = match mode {
                TransferMode::Thesis => term.coef,
                _ => term.coef / s.body_size_m,
            };
            for (c, live) in self.live.iter_mut().enumerate() {
                *live |= s.has_channel.get(c).copied().unwrap_or(false);
            }
            for class in 0..3 {
                let t = &s.classes[class];
                if t.delta.len() != self.channels * self.bins {
                    continue;
                }
                for (a, d) in self.add[class].iter_mut().zip(&t.delta) {
                    *a += (per_size * d) as f32;
                }
                if mode == TransferMode::Ratio {
                    // Accumulate the log gain here; exponentiated below.
                    for (g, lr) in self.gain[class].iter_mut().zip(&t.log_ratio) {
                        *g += (term.coef * lr) as f32;
                    }
                }
                for (m, o) in self.mean[class].iter_mut().zip(&t.mean_offset_m) {
                    *m += per_size * o;
                }
                for (m, o) in self.dc_magnitude[class]
                    .iter_mut()
                    .zip(&t.dc_magnitude_delta_m)
                {
                    *m += term.coef * o;
                }
            }
        }
        if mode == TransferMode::Ratio {
            for class in 0..3 {
                self.gain[class].iter_mut().for_each(|g| *g = g.exp());
            }
        }
    }

    /// The body size to assume for a body whose size cannot be measured: the strongest
    /// style's training actors' (so that `s = 1` for it).
    pub fn fallback_size_m(terms: &[Term]) -> f64 {
        strongest(terms).map(|t| t.style.body_size_m).unwrap_or(1.0)
    }
}
