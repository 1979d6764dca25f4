//! The positional engine live: the body-local displacement a style causes at the output
//! tap, per joint, from a body slot's channel rings (the sliding-window form of
//! [`super::transfer`]): per channel the window analysed around the tap (predicted past
//! the newest sample where the window needs it), each bin's gain from the stage's
//! per-class tables mixed by the body's class weights, the change at the tap summed.
//! The slot ([`BodySlot::output`]) places the displacements on the delayed record.

use crate::style::analysis::follow::Follow;
use crate::style::live::body::{BodyEngine, BodySlot, OutputContext};
use crate::style::live::predict::{AR_ORDER, PREDICTOR_REFIT};
use crate::style::live::window::sum4;
use crate::style::positional::transfer::TransferMode;
use glam::DVec3;
use ringbuf::traits::Consumer;

impl<E: BodyEngine> BodySlot<E> {
    /// The body-local displacement the style causes at tap offset `o`, per joint, into
    /// `self.delta`.
    pub(crate) fn displacements(
        &mut self,
        ctx: &mut OutputContext<'_, E>,
        o: usize,
        plan: &[Follow],
    ) {
        let layout = ctx.layout;
        let e = ctx.effects;
        let bins = e.bins();
        let wplan = ctx.plan;
        let size = match ctx.mode {
            TransferMode::Thesis => 1.0,
            _ => self.size_m().unwrap_or(ctx.fallback_size_m),
        };
        // The classes in effect for this body and their weights.
        let mut classes = [(0usize, 0.0f64); 3];
        let mut nc = 0;
        for (c, &w) in self.class_w.iter().enumerate() {
            if w > 0.0 {
                classes[nc] = (c, w);
                nc += 1;
            }
        }
        let classes = &classes[..nc];
        // One table when steady, else the body's mixture of classes per channel.
        let single = (classes.len() == 1).then(|| classes[0].0);
        let tables = if ctx.mode == TransferMode::Ratio {
            &e.gain
        } else {
            &e.add
        };
        self.delta.fill(DVec3::ZERO);
        if wplan.predicted(o) > 0 && self.since_fit >= PREDICTOR_REFIT {
            // One predictor for the body, from the channels the style changes, refitted
            // every PREDICTOR_REFIT samples (the rhythm changes slowly).
            self.since_fit = 0;
            self.predictor.clear();
            let mut r = [0.0; AR_ORDER + 1];
            for (c, ch) in layout.channels.iter().enumerate() {
                if e.live[c] && plan[ch.joint] == Follow::Styled {
                    let (older, newer) = self.rings[c].as_slices();
                    self.lags[c].autocorrelation(older, newer, &mut r);
                    self.predictor.add(&r);
                }
            }
            self.predictor.solve();
        }
        for (c, ch) in layout.channels.iter().enumerate() {
            if !e.live[c] || plan[ch.joint] != Follow::Styled {
                continue;
            }
            let (older, newer) = self.rings[c].as_slices();
            let Ok(mean) = wplan.analyse(older, newer, o, &self.predictor, ctx.scratch) else {
                continue;
            };
            wplan.project(o, ctx.scratch);
            let (inv_amplitude, at_tap) = (&ctx.scratch.inv_amplitude, &ctx.scratch.at_tap);
            let row = c * bins..(c + 1) * bins;
            let table: &[f32] = match single {
                Some(cls) => &tables[cls][row.clone()],
                None => {
                    self.row.fill(0.0);
                    for &(cls, w) in classes {
                        for (acc, v) in self.row.iter_mut().zip(&tables[cls][row.clone()]) {
                            *acc += w as f32 * v;
                        }
                    }
                    &self.row
                }
            };
            // Per-bin contributions into a buffer (loops without branches, which the
            // compiler vectorises), then one sum.
            let contrib = &mut self.contrib[..bins];
            match ctx.mode {
                TransferMode::Ratio => {
                    for ((c, g), p) in contrib.iter_mut().zip(table).zip(at_tap) {
                        *c = (g - 1.0) * p;
                    }
                }
                TransferMode::V2 | TransferMode::Positions | TransferMode::Thesis => {
                    // g − 1 = (R' − R)/R = s·add/R, at least −1 where the default mode
                    // clamps R' at 0, at most max_gain − 1; 0 where the bin has no phase
                    // (inverse amplitude 0).
                    let lo = if ctx.mode != TransferMode::Thesis {
                        -1.0
                    } else {
                        f32::NEG_INFINITY
                    };
                    let hi = (ctx.max_gain - 1.0) as f32;
                    let size32 = size as f32;
                    for (((c, &add), &inv), &p) in
                        contrib.iter_mut().zip(table).zip(inv_amplitude).zip(at_tap)
                    {
                        *c = (size32 * add * inv).max(lo).min(hi) * p;
                    }
                    // A bin without a phase (a perfectly still window, as when a body
                    // has just appeared and its window holds its first sample) is left
                    // alone: offline would add a cosine of phase 0 there, which in a
                    // sliding window is no motion at all but a fixed offset pattern.
                }
            }
            contrib[0] = 0.0;
            let d_ac = sum4(contrib) as f64;
            let mut d_mean = 0.0;
            for &(cls, w) in classes {
                d_mean += w * match ctx.mode {
                    TransferMode::Thesis => {
                        let dm = e.dc_magnitude[cls][c];
                        let sign = if mean < 0.0 { -1.0 } else { 1.0 };
                        sign * (mean.abs() + dm) - mean
                    }
                    _ => size * e.mean[cls][c],
                };
            }
            self.delta[ch.joint][ch.axis.index()] = d_ac + d_mean;
        }
        for (i, f) in plan.iter().enumerate() {
            if let Follow::Mean(from) = f {
                let mut s = DVec3::ZERO;
                for &a in from {
                    s += self.delta[a];
                }
                self.delta[i] = s / from.len() as f64;
            }
        }
    }
}
