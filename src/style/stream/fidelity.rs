//! How close the streaming stage comes to the offline transfer of the same clip
//! (`moodcast stream-fidelity`).
//!
//! For a clip `x`, its offline transfer `y_off` (`style::positional::transfer::stylize_clip`, the
//! whole clip as one window) and the streaming output `y_d` with delay `d` (each output
//! frame holds the motion of `d` samples earlier; it is aligned back by time), over the
//! frames whose window is full and which every measured delay reaches (sample times
//! `n − 1 .. L − 1 − n/2`), all joints, world positions:
//! - `vs_offline = ‖y_d − y_off‖ / ‖y_off − x‖`: the streaming error relative to the size
//!   of the style's effect (0 = the offline result, 1 = as far off as doing nothing);
//! - `vs_centred = ‖y_d − y_{n/2}‖ / ‖y_off − x‖`: the same against the centred stream;
//! - `jerk_ratio`: the mean squared jerk (third difference · rate³) of `y_d` over that of
//!   `y_off`: above 1 the stream is shakier than the offline result.
//!
//! Joint samples the input marks unreliable (inferred, not tracked, low confidence) are
//! left out: the stream holds them on purpose where the offline transfer takes them raw.
//! By default the stream uses the class the offline transfer detected on the whole clip
//! ([`ClassChoice::Offline`]), so that the figures measure the windowing, not the
//! difference between classifying a clip and classifying a 2 s window.
//!
//! Sums are pooled over bodies and clips, so a table row is one figure for a whole set.

use crate::skeleton::Clip;
use crate::style::model::StyleModel;
use crate::style::positional::transfer::{
    TransferError, TransferMode, TransferOptions, stylize_clip,
};
use crate::style::stream::{StreamError, StreamOptions, stream_clip};
use crate::style::v2::transfer::{V2Error, V2Options, stylize_clip as stylize_v2};
use glam::DVec3;

/// Why a clip cannot be measured.
#[derive(Debug, thiserror::Error)]
pub enum FidelityError {
    #[error(transparent)]
    Stream(#[from] StreamError),
    #[error(transparent)]
    Transfer(#[from] TransferError),
    #[error(transparent)]
    V2(#[from] V2Error),
}

/// Which body-part class the stream uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClassChoice {
    /// The class the offline transfer detected on the whole clip: the figures then
    /// measure the windowing alone.
    Offline,
    /// Whatever the stream options say (by default detected on each body's window, as
    /// `moodcast stream` does).
    Stream,
}

/// Pooled sums for one delay.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FidelitySums {
    /// Σ |y_d − y_off|², m².
    pub stream_offline: f64,
    /// Σ |y_d − y_{n/2}|², m².
    pub stream_centred: f64,
    /// Σ |y_off − x|², m² (over the same samples).
    pub offline_input: f64,
    /// Σ |jerk(y_d)|², (m/s³)².
    pub jerk_stream: f64,
    /// Σ |jerk(y_off)|², (m/s³)².
    pub jerk_offline: f64,
    /// Joint samples compared.
    pub samples: usize,
    /// Joint samples whose jerk was compared.
    pub jerk_samples: usize,
}

impl FidelitySums {
    /// Adds `other` to these sums.
    pub fn add(&mut self, other: &FidelitySums) {
        self.stream_offline += other.stream_offline;
        self.stream_centred += other.stream_centred;
        self.offline_input += other.offline_input;
        self.jerk_stream += other.jerk_stream;
        self.jerk_offline += other.jerk_offline;
        self.samples += other.samples;
        self.jerk_samples += other.jerk_samples;
    }

    /// `‖y_d − y_off‖ / ‖y_off − x‖` (NaN when nothing was compared).
    pub fn vs_offline(&self) -> f64 {
        (self.stream_offline / self.offline_input).sqrt()
    }

    /// `‖y_d − y_{n/2}‖ / ‖y_off − x‖`.
    pub fn vs_centred(&self) -> f64 {
        (self.stream_centred / self.offline_input).sqrt()
    }

    /// Mean squared jerk of the stream over the offline output's.
    pub fn jerk_ratio(&self) -> f64 {
        self.jerk_stream / self.jerk_offline
    }
}

/// The measurement of one clip: per delay (in the order asked), its sums.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipFidelity {
    /// The window length, samples.
    pub window_frames: usize,
    /// The centred delay used as the reference, `n/2`.
    pub centred: usize,
    /// (d, sums) per delay asked for, then the centred one if it was not asked for.
    pub rows: Vec<(usize, FidelitySums)>,
    /// Sample times compared per body (0 when the clip is too short for the window).
    pub compared_frames: usize,
}

/// The positions of body `id` at the output frame holding time `time_us`, if any.
fn at_time<'a>(
    clip: &'a Clip,
    id: u32,
    time_us: i64,
    delay_us: i64,
    period_us: f64,
    cursor: &mut usize,
) -> Option<&'a [crate::skeleton::Joint]> {
    let want = time_us + delay_us;
    while *cursor < clip.frames.len()
        && (clip.frames[*cursor].time_us as f64) < want as f64 - 0.5 * period_us
    {
        *cursor += 1;
    }
    let f = clip.frames.get(*cursor)?;
    if (f.time_us - want).abs() as f64 > 0.5 * period_us {
        return None;
    }
    f.body(id).map(|b| b.joints.as_slice())
}

/// The offline output the stream is measured against, and the stream options to use
/// (with the offline class when `class` asks for it).
fn offline_reference(
    clip: &Clip,
    model: &StyleModel,
    options: &StreamOptions,
    offline_options: &TransferOptions,
    class: ClassChoice,
) -> Result<(Clip, StreamOptions), FidelityError> {
    let mut options = options.clone();
    let offline = if options.mode == TransferMode::V2 {
        // Engine v2 offline with the input's timing (a stream cannot change tempo), its
        // pairs chosen on the whole clip; the stream chooses its own, live.
        let v2 = V2Options {
            intensity: options.intensity,
            pairs_k: options.pairs_k,
            keep_timing: true,
            ..V2Options::default()
        };
        stylize_v2(clip, model, &v2)?.0
    } else {
        let (offline, report) = stylize_clip(clip, model, offline_options)?;
        if class == ClassChoice::Offline
            && let Some(b) = report.bodies.first()
        {
            options.class = Some(b.class);
        }
        offline
    };
    Ok((offline, options))
}

/// Measures `clip` against its offline transfer by `model` for every delay in
/// `latencies` (frames) and the centred delay `n/2` (added when missing). `options` gives the style (its `emotion` must name `model`), the
/// window and the mode; `transfer` the offline settings (mode and intensity are taken
/// from `options`).
pub fn measure_clip(
    clip: &Clip,
    model: &StyleModel,
    options: &StreamOptions,
    transfer: &TransferOptions,
    latencies: &[usize],
    class: ClassChoice,
) -> Result<ClipFidelity, FidelityError> {
    let rate = clip.effective_rate_hz();
    let n = options.window_frames(rate);
    let centred = n / 2;
    let offline_options = TransferOptions {
        mode: options.mode,
        intensity: options.intensity,
        ..transfer.clone()
    };
    let (offline, options) = offline_reference(clip, model, options, &offline_options, class)?;
    let options = &options;
    let period_us = 1e6 / rate;
    let mut delays: Vec<usize> = latencies.to_vec();
    if !delays.contains(&centred) {
        delays.push(centred);
    }
    let mut streams = Vec::with_capacity(delays.len());
    for &d in &delays {
        let o = StreamOptions {
            latency_frames: d,
            ..options.clone()
        };
        streams.push((d, stream_clip(clip, &o)?));
    }
    let Some(centred_stream) = streams.iter().find(|(d, _)| *d == centred).map(|(_, s)| s) else {
        return Err(FidelityError::Stream(StreamError::Config {
            key: "style.window_s",
            message: "no centred stream".into(),
        }));
    };
    let mut rows: Vec<(usize, FidelitySums)> = streams
        .iter()
        .map(|(d, _)| (*d, FidelitySums::default()))
        .collect();
    let mut compared_frames = 0;
    for id in clip.body_ids() {
        // The indices of the frames holding the body, in order.
        let frames: Vec<usize> = (0..clip.frames.len())
            .filter(|&i| clip.frames[i].body(id).is_some())
            .collect();
        let Some(&first) = frames.first() else {
            continue;
        };
        let t0 = clip.frames[first].time_us;
        let last_time = clip.frames[*frames.last().unwrap_or(&first)].time_us;
        // Window full, and the centred delay still reaches it.
        let from_us = t0 as f64 + (n as f64 - 1.0) * period_us - 0.5 * period_us;
        let to_us = last_time as f64 - centred as f64 * period_us + 0.5 * period_us;
        let compared: Vec<usize> = frames
            .into_iter()
            .filter(|&i| {
                let t = clip.frames[i].time_us as f64;
                t >= from_us && t <= to_us
            })
            .collect();
        compared_frames = compared_frames.max(compared.len());
        for ((d, stream), (_, sums)) in streams.iter().zip(rows.iter_mut()) {
            let (mut cs, mut cc) = (0usize, 0usize);
            // The last four compared samples: (time, y_d, y_off).
            let mut history: Vec<(i64, Vec<DVec3>, Vec<DVec3>)> = Vec::with_capacity(4);
            for &i in &compared {
                let t = clip.frames[i].time_us;
                let (Some(x), Some(y_off)) = (clip.frames[i].body(id), offline.frames[i].body(id))
                else {
                    continue;
                };
                let Some(y_d) = at_time(
                    stream,
                    id,
                    t,
                    (*d as f64 * period_us).round() as i64,
                    period_us,
                    &mut cs,
                ) else {
                    continue;
                };
                let Some(y_c) = at_time(
                    centred_stream,
                    id,
                    t,
                    (centred as f64 * period_us).round() as i64,
                    period_us,
                    &mut cc,
                ) else {
                    continue;
                };
                for (((xj, oj), dj), cj) in x.joints.iter().zip(&y_off.joints).zip(y_d).zip(y_c) {
                    if !xj.is_reliable() {
                        // The stream holds these on purpose; offline takes them raw.
                        continue;
                    }
                    sums.stream_offline += dj.position.distance_squared(oj.position);
                    sums.stream_centred += dj.position.distance_squared(cj.position);
                    sums.offline_input += oj.position.distance_squared(xj.position);
                    sums.samples += 1;
                }
                if history.len() == 4 {
                    history.remove(0);
                }
                history.push((
                    t,
                    y_d.iter().map(|j| j.position).collect(),
                    y_off.joints.iter().map(|j| j.position).collect(),
                ));
                let h = history.len();
                if h >= 4 {
                    // Only runs of four consecutive grid samples give a third difference.
                    let span = (history[h - 1].0 - history[h - 4].0) as f64;
                    if (span - 3.0 * period_us).abs() < 0.5 * period_us {
                        let k = rate * rate * rate;
                        for j in 0..history[h - 1].1.len() {
                            let jerk = |s: usize| {
                                let p = |a: usize| {
                                    if s == 0 {
                                        history[a].1[j]
                                    } else {
                                        history[a].2[j]
                                    }
                                };
                                (p(h - 1) - 3.0 * p(h - 2) + 3.0 * p(h - 3) - p(h - 4)) * k
                            };
                            sums.jerk_stream += jerk(0).length_squared();
                            sums.jerk_offline += jerk(1).length_squared();
                            sums.jerk_samples += 1;
                        }
                    }
                }
            }
        }
    }
    Ok(ClipFidelity {
        window_frames: n,
        centred,
        rows,
        compared_frames,
    })
}
