//! The near-real-time sliding-window spectral transfer: the process stage of
//! `moodcast stream` (DESIGN.md, "Streaming"). Engine v2 runs in rotations
//! ([`crate::style::v2::live`]);
//! what follows describes the positional modes, whose machinery (grid, bodies, held
//! joints, delay, windows, prediction, cross-fades) engine v2 shares.
//!
//! Per body (up to [`MAX_BODIES`], all state made once), per joint with a Kinect v2 twin
//! and axis of the body-local frame (and the pelvis height; the horizontal root trajectory
//! and heading pass through), a ring buffer keeps the last `n = window_s · rate` samples.
//! Every frame, for every channel the style changes: the window is analysed
//! ([`crate::style::live::window::WindowPlan::analyse`]), every bin's amplitude is changed by the style
//! mixture resampled once onto the window's bins (`R' = max(0, R + α·s·(R^s − R^r))` in
//! the default mode, the input phase kept), and the inverse transform is read at the
//! output tap, the sample `d` before the newest. Joints the style has no data for follow
//! their styled neighbours as offline; the result goes back to world space with the body
//! frame of that same sample, bone lengths are restored from the input
//! ([`crate::post::bones`]), and the optional One Euro filter smooths it
//! ([`crate::post::one_euro`]).
//!
//! Delay: the frame that leaves the stage at capture instant `t` carries the stylized
//! motion of `t − d` frames. The whole body is delayed together: positions, the root
//! trajectory, the heading, orientations, confidences and tracking states, and which
//! bodies are present (a body appears `d` frames after it was first seen and stays `d`
//! frames after it was last seen). The frame keeps its own time, sequence number and
//! capture stamp, so latency figures measure the processing beyond `d`. When a replay
//! ends, the pipeline runs `d` empty frames more, one period apart: the bodies stay for
//! them, so the last `d` frames of motion leave too.
//! [`crate::pipeline::Stage::latency_frames`] reports `d`.
//!
//! Engine v2 (`mode = v2`, the default) keeps rings of joint rotations instead
//! ([`crate::style::v2::live`]): the same grid, delay, bodies, held joints and cross-fades, the change made
//! in rotations with pairs chosen live. The default `d = 0` (no delay) comes from
//! `moodcast stream-fidelity` on the shared data (21 neutral clips × angry, happy, sad,
//! against offline engine v2 with `--keep-timing`): the error is flat in d (0.871, 0.872,
//! 0.865, 0.861 at d = 0, 1, 2, 4; 0.851 centred), so delay buys nothing, and the jerk
//! ratio is lowest at d = 0 (0.93; 0.99 at d = 1, 1.28 at d = 2); the feet, the hands and
//! the cues measure the same at d = 0, 1 and 2 (`tests/stream_v2.rs`).
//!
//! The positional modes: the analysis window and their `d` come from the same command
//! (the error against the positional offline transfer over the size of the style's
//! effect). Read at the
//! tap `n − 1 − d` of a plain window, the newest samples sit at the window's edge: with a
//! rectangular window the error is 0.57–0.66 for d ≤ 4 (the wrap from the newest to the
//! oldest sample is a jump), with a Hann window compensated at the tap 1.8–12.5 (dividing
//! by the window's small weight there), with the mirrored window 0.52–0.77 and a jerk
//! 3–8 times the offline output's. The `predictive` window
//! ([`crate::style::live::window`], [`crate::style::live::predict`]) continues each channel by linear prediction so that the Hann window the
//! model was learned with is centred on the tap: 0.46 at d = 0, 0.43 at d = 2, 0.40 at
//! d = 4, against 0.35 for the centred stream (d = n/2, one second), with a jerk 0.6
//! times the offline output's; d = 4 (133 ms) keeps the error under 0.5 with margin
//! both when the stream uses the class detected offline on the whole clip (0.40) and
//! when it detects each body's class itself (0.47; 0.50 at d = 2).
//!
//! Samples are on a uniform grid at the source's nominal rate: a frame that comes more
//! than one period after the previous one (a dropped Kinect frame) advances the grid by
//! the number of periods, and each body's gap is filled by linear interpolation, so the
//! bins mean what the model's bins mean.
//!
//! Bodies: a new id takes a free slot and starts with its window filled with its first
//! sample; its style fades in from pass-through (raised cosine) while the window fills.
//! A body unseen for longer than `body_timeout_s` releases its slot; one that comes back
//! sooner keeps its state and its gap is interpolated. Each body's class (upper-, lower-
//! or whole-body, `style::analysis::classes`) is detected every `n/4` samples from a running mean
//! of its windows' motion energies (about the last [`crate::style::live::body::CLASS_MEMORY_S`] seconds, so
//! that it reflects the action, as the offline transfer's detection on the whole clip
//! does), and a change, seen twice in a row, cross-fades to that class's pairs.
//!
//! A bin whose amplitude is below a nanometre has no phase to keep (a still window, as
//! right after a body appears) and is left alone. `max_gain` can limit how much any bin
//! may grow (`R' ≤ max_gain·R`): in a sliding window the phase of a weak bin changes from
//! frame to frame, so a large gain there adds motion the input does not have; off by
//! default (0), as the offline transfer has no such limit (a limit of 3 lowers the error
//! above from 0.40 to 0.38).
//!
//! Unreliable joints (not tracked, inferred, confidence below 0.5, NaN) never enter the
//! spectrum: the last reliable body-local position is held (a joint never seen reliably
//! starts from its first finite position, else its parent's). They are flagged out: the
//! output keeps their tracking state and confidence (NaN ones become not tracked, 0).
//!
//! Live control ([`crate::pipeline::Stage::control`]): emotion, intensity and bypass
//! changes cross-fade over `crossfade_s` ([`mix`]).
//!
//! Nothing here allocates per frame once every slot has been used: rings, delay lines,
//! FFT plans and buffers, tables and output bodies are made when the stage is built
//! (`tests/alloc_stream.rs` counts).

pub mod effects;
pub mod fidelity;
pub mod library;
pub mod mix;
#[doc(hidden)]
pub mod testkit;

use crate::post::FilterConfig;
use crate::post::bones::BoneRestorer;
use crate::post::one_euro::OneEuroParams;
use crate::skeleton::{Body, Clip, Frame, Skeleton};
use crate::stage::{ControlCommand, Stage};
use crate::style::StyleConfig;
use crate::style::analysis::classes::{BodyClass, ClassThresholds};
use crate::style::analysis::follow::{Follow, follow_plan};
use crate::style::analysis::spectrum::SpectrumError;
use crate::style::live::body::{BodySlot, Layout, OutputContext};
use crate::style::live::tap_kernel::KernelTools;
use crate::style::live::window::{AnalysisWindow, WindowPlan, WindowScratch};
use crate::style::model::ModelError;
use crate::style::positional::transfer::TransferMode;
use crate::style::stream::effects::Effects;
use crate::style::stream::library::{LibrarySpec, PreparedStyle, StyleLibrary};
use crate::style::stream::mix::StyleMix;
use crate::style::v2::live::V2Layout;
use crate::style::v2::live::choice::ChoiceTools;
use crate::style::v2::live::track::V2Track;
use crate::telemetry::Telemetry;
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;

/// Bodies tracked at once (the Kinect v2 tracks six).
pub const MAX_BODIES: usize = 6;

/// How the streaming stage works.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamOptions {
    /// The style at the start: a shipped name, a model file, or `neutral`.
    pub emotion: String,
    /// Intensity α at the start, 0..=2.
    pub intensity: f64,
    /// Transfer mode.
    pub mode: TransferMode,
    /// Analysis window length, seconds.
    pub window_s: f64,
    /// Algorithmic delay d, samples (frames at the nominal rate).
    pub latency_frames: usize,
    /// Analysis window function.
    pub analysis_window: AnalysisWindow,
    /// Cross-fade time of style changes (and of body class changes), seconds.
    pub crossfade_s: f64,
    /// A body unseen for this long releases its state, seconds.
    pub body_timeout_s: f64,
    /// The One Euro filter after bone restoration, if any.
    pub filter: Option<OneEuroParams>,
    /// Thresholds of the per-body class detection.
    pub thresholds: ClassThresholds,
    /// Use this class's pairs for every body instead of detecting each body's class.
    pub class: Option<BodyClass>,
    /// The most a bin's amplitude may grow by, as a factor (`R' ≤ max_gain·R`); 0 = no
    /// limit. See [`StreamStage`]'s docs.
    pub max_gain: f64,
    /// Engine v2: how many nearest training actions' pairs each body uses.
    pub pairs_k: usize,
}

impl Default for StreamOptions {
    fn default() -> StreamOptions {
        StreamOptions::from_config(&StyleConfig::default(), &FilterConfig::default())
            .unwrap_or_else(|_| unreachable_defaults())
    }
}

// The built-in defaults always parse; this keeps `Default` free of panics all the same.
fn unreachable_defaults() -> StreamOptions {
    StreamOptions {
        emotion: crate::style::stream::library::NEUTRAL.into(),
        intensity: 1.0,
        mode: TransferMode::V2,
        window_s: 2.0,
        latency_frames: 0,
        analysis_window: AnalysisWindow::default(),
        crossfade_s: 0.5,
        body_timeout_s: 1.0,
        filter: None,
        thresholds: ClassThresholds::default(),
        class: None,
        max_gain: 0.0,
        pairs_k: crate::style::v2::transfer::DEFAULT_PAIRS_K,
    }
}

impl StreamOptions {
    /// The options of `[style]` and `[filter]`.
    pub fn from_config(
        style: &StyleConfig,
        filter: &FilterConfig,
    ) -> Result<StreamOptions, StreamError> {
        let mode = style
            .mode
            .parse::<TransferMode>()
            .map_err(|e| StreamError::Config {
                key: "style.mode",
                message: e,
            })?;
        let analysis_window = style
            .analysis_window
            .parse::<AnalysisWindow>()
            .map_err(|e| StreamError::Config {
                key: "style.analysis_window",
                message: e,
            })?;
        Ok(StreamOptions {
            emotion: style.emotion.clone(),
            intensity: style.intensity,
            mode,
            window_s: style.window_s,
            latency_frames: style.latency_frames,
            analysis_window,
            crossfade_s: style.crossfade_s,
            body_timeout_s: style.body_timeout_s,
            filter: filter.enabled.then(|| OneEuroParams::from(filter)),
            thresholds: ClassThresholds::default(),
            class: None,
            max_gain: style.max_gain,
            pairs_k: style.pairs_k,
        })
    }

    /// The window length in samples at `rate_hz`, `round(window_s · rate_hz)`.
    pub fn window_frames(&self, rate_hz: f64) -> usize {
        (self.window_s * rate_hz).round().max(0.0) as usize
    }
}

/// Why the streaming stage cannot be built.
/// Longest streaming window, samples (16 s at 1 kHz, 546 s at 30 Hz).
pub const MAX_WINDOW_SAMPLES: usize = 16_384;

#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    /// A setting is out of range.
    #[error("{key}: {message}")]
    Config { key: &'static str, message: String },
    /// The skeleton has nothing the stage can style.
    #[error(
        "skeleton '{0}' maps no HipLeft/HipRight onto Kinect v2 joints, so it has no body-local frame; give a joint map (--joint-map)"
    )]
    NoHips(String),
    /// The style cannot be loaded or prepared.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The window cannot be planned.
    #[error("streaming window: {0}")]
    Spectrum(#[from] SpectrumError),
    /// The skeleton has no rotation representation for engine v2.
    #[error("{0} (or stream with --mode positions)")]
    Pose(#[from] crate::style::v2::pose::PoseError),
}

/// The streaming spectral stage (see the module docs).
pub struct StreamStage {
    layout: Layout<V2Track>,
    plan: WindowPlan,
    library: StyleLibrary,
    mix: StyleMix,
    effects: Effects,
    follow: Option<Vec<Follow>>,
    slots: Vec<BodySlot<V2Track>>,
    scratch: WindowScratch,
    restorer: BoneRestorer,
    options: StreamOptions,
    rate_hz: f64,
    period_us: f64,
    fallback_size_m: f64,
    g: u64,
    last_time_us: Option<i64>,
    order: [(u32, usize); MAX_BODIES],
    spare: Vec<Body>,
    telemetry: Option<Arc<Telemetry>>,
    /// Engine v2's shared choice tools (when the stage runs engine v2).
    choice: Option<ChoiceTools>,
    /// Engine v2's tap kernels' inverse transform (windows whose transform is the window).
    kernel_tools: Option<KernelTools>,
    /// The chosen actions last reported, per slot, as a hash (0: none).
    reported_pairs: u64,
    /// Bodies passing through unstyled in the last frame (hips not tracked), as last
    /// told to the telemetry.
    unstyled_now: u64,
}

impl StreamStage {
    /// A stage for bodies of `skeleton` arriving at `rate_hz` (the source's nominal rate).
    /// The window (`window_s · rate_hz` samples) holds at most [`MAX_WINDOW_SAMPLES`]: every
    /// body's buffers are sized from it.
    pub fn new(
        skeleton: Arc<Skeleton>,
        rate_hz: f64,
        options: &StreamOptions,
    ) -> Result<StreamStage, StreamError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(StreamError::Config {
                key: "stream.source",
                message: format!(
                    "the source's rate is {rate_hz} Hz; the streaming stage needs a rate > 0"
                ),
            });
        }
        if !skeleton.has_body_frame() {
            return Err(StreamError::NoHips(skeleton.name().to_string()));
        }
        if !(options.intensity.is_finite() && (0.0..=2.0).contains(&options.intensity)) {
            return Err(StreamError::Config {
                key: "style.intensity",
                message: format!(
                    "{} is out of range; expected a number in 0..=2",
                    options.intensity
                ),
            });
        }
        let n = options.window_frames(rate_hz);
        if n > MAX_WINDOW_SAMPLES {
            return Err(StreamError::Config {
                key: "style.window_s",
                message: format!(
                    "{} s at {} Hz is {n} samples; expected a window of at most {MAX_WINDOW_SAMPLES} samples (a shorter window, or a source of a lower rate)",
                    crate::formats::number_text(options.window_s),
                    crate::formats::number_text(rate_hz)
                ),
            });
        }
        if n < 4 {
            return Err(StreamError::Config {
                key: "style.window_s",
                message: format!(
                    "{} s at {rate_hz} Hz is {n} samples; expected a window of at least 4 samples",
                    options.window_s
                ),
            });
        }
        let d = options.latency_frames;
        if d >= n {
            return Err(StreamError::Config {
                key: "style.latency_frames",
                message: format!(
                    "{d} frames; expected less than the window's {n} samples (style.window_s = {} s at {rate_hz} Hz); d = {} is centred",
                    options.window_s,
                    n / 2
                ),
            });
        }
        let plan = WindowPlan::new(options.analysis_window, n, d)?;
        let mut layout: Layout<V2Track> = Layout::new(skeleton.clone(), n, d, rate_hz, plan.bins());
        let mut choice = None;
        let mut kernel_tools = None;
        if options.mode == TransferMode::V2 {
            let v2 = V2Layout::new(
                &skeleton,
                n,
                d,
                rate_hz,
                plan.fft_len(),
                options.crossfade_s,
                options.pairs_k,
            )?;
            // Engine v2 keeps rings of rotations, not of positions.
            layout.channels.clear();
            layout.kinect_channel.fill(None);
            choice = Some(ChoiceTools::new(n, v2.cadence_samples)?);
            kernel_tools = KernelTools::new(&plan);
            layout.engine = Some(Arc::new(v2));
        }
        let library = StyleLibrary::new(LibrarySpec {
            channels: layout.channels.iter().map(|c| (c.kinect, c.axis)).collect(),
            fft_len: plan.fft_len(),
            rate_hz,
            v2_segments: layout
                .engine
                .as_ref()
                .map(|v| v.styled_kinect.clone())
                .unwrap_or_default(),
        });
        let style = library.prepare(&options.emotion)?;
        let mut stage = StreamStage {
            scratch: plan.make_scratch(),
            restorer: BoneRestorer::new(&skeleton),
            slots: (0..MAX_BODIES).map(|_| BodySlot::new(&layout)).collect(),
            spare: (0..2 * MAX_BODIES)
                .map(|_| Body {
                    id: 0,
                    joints: Vec::with_capacity(skeleton.len()),
                })
                .collect(),
            effects: Effects::new(library.spec()),
            mix: StyleMix::new(None, options.intensity, options.crossfade_s),
            follow: None,
            layout,
            plan,
            library,
            options: options.clone(),
            rate_hz,
            period_us: 1e6 / rate_hz,
            fallback_size_m: 1.0,
            g: d as u64,
            last_time_us: None,
            order: [(0, 0); MAX_BODIES],
            telemetry: None,
            choice,
            kernel_tools,
            reported_pairs: 0,
            unstyled_now: 0,
        };
        stage.set_style(style);
        // Start settled (no fade from neutral at the start).
        stage.mix = StyleMix::new(
            stage.mix.target().cloned(),
            options.intensity,
            options.crossfade_s,
        );
        stage.rebuild_effects();
        Ok(stage)
    }

    /// Counts into `telemetry` (held joints, bodies started/released/rejected).
    pub fn with_telemetry(mut self, telemetry: Arc<Telemetry>) -> StreamStage {
        self.telemetry = Some(telemetry);
        self
    }

    /// The styles this stage can switch to without loading (shared with control threads).
    pub fn library(&self) -> StyleLibrary {
        self.library.clone()
    }

    fn set_style(&mut self, style: Option<Arc<PreparedStyle>>) {
        if self.follow.is_none()
            && let Some(s) = &style
        {
            // The joints the first style has data for are transformed; the rest follow.
            let mut styled = vec![false; self.layout.joints()];
            for (c, ch) in self.layout.channels.iter().enumerate() {
                if s.has_channel.get(c).copied().unwrap_or(false) {
                    styled[ch.joint] = true;
                }
            }
            if let Some(p) = self.layout.spine_base {
                styled[p] = true;
            }
            self.follow = Some(follow_plan(&self.layout.skeleton, &styled));
        }
        self.mix.set_style(style);
    }

    fn rebuild_effects(&mut self) {
        self.effects.rebuild(self.mix.terms(), self.options.mode);
        self.fallback_size_m = Effects::fallback_size_m(self.mix.terms());
    }

    fn count(&self, f: impl FnOnce(&Telemetry)) {
        if let Some(t) = &self.telemetry {
            f(t);
        }
    }

    /// Engine v2: every active body's tables follow the style mixture, cross-fades
    /// advance by `dt_s`, pairs are chosen when due, the effective gains refreshed; a
    /// change of the chosen actions is reported to the telemetry. Returns the bodies
    /// passed through because their hips are not tracked.
    fn update_v2(&mut self, dt_s: f64) -> u64 {
        let (Some(lay), Some(tools)) = (self.layout.engine.as_deref(), self.choice.as_mut()) else {
            return 0;
        };
        let terms = self.mix.terms();
        let mut passthrough = 0;
        let mut changes = 0;
        let mut report = 0u64;
        // One body's routine choice per frame (bodies that start together would
        // otherwise all choose on the same frame, every 0.5 s); a style new to a body
        // is chosen for at once.
        let mut chose = false;
        for (i, s) in self.slots.iter_mut().enumerate() {
            if !s.active {
                continue;
            }
            let size = s.size_m();
            let Some(t) = s.engine.as_mut() else { continue };
            t.sync_terms(terms);
            t.advance(dt_s, self.options.crossfade_s);
            if !chose || t.needs_first_choice() {
                chose |= t.choose(lay, tools, size);
            }
            changes += std::mem::take(&mut t.pair_changes);
            t.refresh_effective(lay);
            if t.eff_any_styled() && !t.hips_tracked() {
                passthrough += 1;
            }
            report = report.wrapping_mul(31).wrapping_add(pairs_hash(i, s.id, t));
        }
        if report != self.reported_pairs {
            self.reported_pairs = report;
            self.report_pairs();
        }
        if changes > 0 {
            self.count(|t| {
                t.v2_pair_changes.fetch_add(changes, Relaxed);
            });
        }
        passthrough
    }

    /// Writes every body's chosen actions to the telemetry's pairs label (only when they
    /// changed; the label's buffer is reused).
    fn report_pairs(&self) {
        let Some(t) = &self.telemetry else { return };
        let Ok(mut label) = t.pairs.try_lock() else {
            return;
        };
        use std::fmt::Write;
        label.clear();
        for s in self.slots.iter().filter(|s| s.active) {
            let Some(v2) = &s.engine else { continue };
            let mut names = v2.chosen_names().peekable();
            if names.peek().is_none() {
                continue;
            }
            if !label.is_empty() {
                label.push_str("; ");
            }
            let _ = write!(label, "{}: like ", s.id);
            for (k, name) in names.enumerate() {
                if k > 0 {
                    label.push_str(", ");
                }
                label.push_str(name);
            }
        }
    }

    /// Rewrites `frame.bodies` with the outputs listed in `self.order[..count]`,
    /// reusing body buffers.
    fn write_bodies(&mut self, frame: &mut Frame, count: usize) {
        while frame.bodies.len() > count {
            if let Some(b) = frame.bodies.pop()
                && self.spare.len() < self.spare.capacity()
            {
                self.spare.push(b);
            }
        }
        while frame.bodies.len() < count {
            let b = self.spare.pop().unwrap_or_else(|| Body {
                id: 0,
                joints: Vec::with_capacity(self.layout.joints()),
            });
            frame.bodies.push(b);
        }
        for (b, &(id, i)) in frame.bodies.iter_mut().zip(&self.order[..count]) {
            b.id = id;
            b.joints.clear();
            b.joints.extend_from_slice(&self.slots[i].out);
        }
    }
}

impl Stage for StreamStage {
    fn process(&mut self, frame: &mut Frame) {
        let n = self.layout.n as u64;
        let (steps, dt_s) = match self.last_time_us {
            Some(t) => {
                let dt = frame.time_us.saturating_sub(t);
                let steps = if dt <= 0 {
                    1
                } else {
                    ((dt as f64 / self.period_us).round() as u64).clamp(1, n + 1)
                };
                (steps, (dt as f64 * 1e-6).clamp(0.0, 1.0))
            }
            None => (1, 0.0),
        };
        self.last_time_us = Some(frame.time_us);
        if self.mix.advance(dt_s) {
            self.rebuild_effects();
        }
        self.g += steps;
        let g = self.g;
        let class_step = if self.options.crossfade_s > 0.0 {
            dt_s / self.options.crossfade_s
        } else {
            1.0
        };
        let (mut held, mut started, mut rejected, mut restarted) = (0u64, 0u64, 0u64, 0u64);
        let mut derived = 0u64;
        let joints = self.layout.joints();
        for body in &frame.bodies {
            if body.joints.len() != joints {
                rejected += 1;
                continue;
            }
            let slot = match self.slots.iter().position(|s| s.active && s.id == body.id) {
                Some(i) if self.slots[i].latest_g == g => continue, // the same id twice
                Some(i) => i,
                None => match self.slots.iter().position(|s| !s.active) {
                    Some(i) => i,
                    None => {
                        rejected += 1;
                        continue;
                    }
                },
            };
            let s = &mut self.slots[slot];
            let was_active = s.active;
            s.id = body.id;
            match s.ingest(
                &self.layout,
                body,
                g,
                frame.time_us,
                &self.options.thresholds,
                self.options.class,
            ) {
                Ok(()) => {
                    held += s.held as u64;
                    derived += s.derived as u64;
                    started += u64::from(!was_active);
                }
                Err(_) => rejected += 1,
            }
            restarted += std::mem::take(&mut s.engine_restarted);
        }
        let timeout_us = self.options.body_timeout_s * 1e6;
        let mut released = 0u64;
        for s in self.slots.iter_mut().filter(|s| s.active) {
            if s.latest_g != g && (frame.time_us - s.last_seen_us).abs() as f64 > timeout_us {
                s.release();
                released += 1;
            } else {
                s.advance_class(class_step);
            }
        }
        let passthrough = self.update_v2(dt_s);
        let target = g - self.layout.d as u64;
        let mut count = 0;
        let mut ctx = OutputContext {
            layout: &self.layout,
            plan: &self.plan,
            effects: &self.effects,
            follow: self.follow.as_deref(),
            mode: self.options.mode,
            fallback_size_m: self.fallback_size_m,
            restorer: &mut self.restorer,
            scratch: &mut self.scratch,
            filter: self.options.filter.as_ref(),
            max_gain: if self.options.max_gain > 0.0 {
                self.options.max_gain
            } else {
                f64::INFINITY
            },
            period_s: 1.0 / self.rate_hz,
            kernel_tools: self.kernel_tools.as_mut(),
        };
        let mut turns_limited = 0u64;
        for (i, s) in self.slots.iter_mut().enumerate() {
            if s.active && s.first_g <= target && target <= s.latest_g {
                s.output(&mut ctx, (s.latest_g - target) as usize, target);
                turns_limited += std::mem::take(&mut s.turns_limited);
                self.order[count] = (s.id, i);
                count += 1;
            }
        }
        self.order[..count].sort_unstable_by_key(|&(id, _)| id);
        self.write_bodies(frame, count);
        let (emotion, intensity) = self.mix.tag();
        frame.style.emotion = emotion;
        frame.style.intensity = intensity;
        frame.style.fading = self.mix.fading_tag();
        if restarted + passthrough + derived + turns_limited > 0 || self.unstyled_now != passthrough
        {
            self.unstyled_now = passthrough;
            self.count(|t| {
                t.style_turns_limited.fetch_add(turns_limited, Relaxed);
                t.bodies_restarted.fetch_add(restarted, Relaxed);
                t.v2_passthrough_body_frames.fetch_add(passthrough, Relaxed);
                t.joints_derived.fetch_add(derived, Relaxed);
                t.bodies_unstyled_now.store(passthrough, Relaxed);
            });
        }
        if held + started + rejected + released > 0 {
            self.count(|t| {
                t.joints_held.fetch_add(held, Relaxed);
                t.bodies_started.fetch_add(started, Relaxed);
                t.bodies_released.fetch_add(released, Relaxed);
                t.bodies_rejected.fetch_add(rejected, Relaxed);
                if held > 0 {
                    t.frames_with_bad_joints.fetch_add(1, Relaxed);
                }
            });
        }
    }

    fn describe(&self) -> String {
        let style = match self.mix.target() {
            Some(s) => format!("{} {:.2}", s.name, self.mix.target_coef()),
            None => "neutral".to_string(),
        };
        format!(
            "{style}, mode {}, window {} s (N = {}, {}), d = {} ({:.0} ms){}",
            self.options.mode,
            self.options.window_s,
            self.layout.n,
            self.plan.kind(),
            self.layout.d,
            self.layout.d as f64 * 1e3 / self.rate_hz,
            if self.options.filter.is_some() {
                ", One Euro filter"
            } else {
                ""
            }
        )
    }

    fn latency_frames(&self) -> usize {
        self.layout.d
    }

    fn control(&mut self, command: &ControlCommand) {
        match command {
            ControlCommand::Emotion(name) => match self.library.prepare(name) {
                Ok(style) => self.set_style(style),
                Err(e) => {
                    tracing::warn!("control: emotion {name:?}: {e}");
                    self.count(|t| {
                        t.control_rejected.fetch_add(1, Relaxed);
                    });
                    return;
                }
            },
            ControlCommand::Intensity(a) => self.mix.set_intensity(*a),
            ControlCommand::Bypass(b) => self.mix.set_bypass(*b),
        }
        self.count(|t| {
            t.control_applied.fetch_add(1, Relaxed);
        });
        self.rebuild_effects();
    }
}

/// A hash of one body's chosen actions (which styles' tables, which actions).
fn pairs_hash(slot: usize, id: u32, t: &V2Track) -> u64 {
    let mut h = (slot as u64 + 1) * 1_000_003 + u64::from(id);
    for tt in &t.terms {
        if tt.style.is_some() && tt.chosen_once {
            for &a in &tt.chosen[..tt.n_chosen] {
                h = h.wrapping_mul(131).wrapping_add(a as u64 + 1);
            }
        }
    }
    h
}

/// Runs `clip` through a fresh stage frame by frame, as `moodcast stream` would, and
/// returns what came out: the same frames and times, each holding the stylized motion
/// of `d` frames earlier (the first `d` frames hold no bodies).
pub fn stream_clip(clip: &Clip, options: &StreamOptions) -> Result<Clip, StreamError> {
    let stage = StreamStage::new(clip.skeleton.clone(), clip.effective_rate_hz(), options)?;
    Ok(stream_through(stage, clip))
}

/// `clip` through `stage` frame by frame.
fn stream_through(mut stage: StreamStage, clip: &Clip) -> Clip {
    let mut out = clip.clone();
    for f in &mut out.frames {
        stage.process(f);
    }
    out.source = format!("{} (streamed: {})", clip.source, stage.describe());
    out
}

/// [`stream_clip`] with a style held in memory (a model just learned, never written to
/// a file): `model` is prepared into the stage's library under its name and applied
/// from the first frame, settled (no fade from neutral), whatever `options.emotion` says.
pub fn stream_clip_with_model(
    clip: &Clip,
    options: &StreamOptions,
    model: &crate::style::model::StyleModel,
) -> Result<Clip, StreamError> {
    let neutral = StreamOptions {
        emotion: crate::style::stream::library::NEUTRAL.into(),
        ..options.clone()
    };
    let mut stage = StreamStage::new(clip.skeleton.clone(), clip.effective_rate_hz(), &neutral)?;
    let style = stage.library.insert(&model.name, model)?;
    stage.set_style(Some(style));
    stage.mix = StyleMix::new(
        stage.mix.target().cloned(),
        options.intensity,
        options.crossfade_s,
    );
    stage.rebuild_effects();
    Ok(stream_through(stage, clip))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::skeleton::{Joint, KINECT_JOINT_COUNT, KinectJoint, TrackingState};
    use crate::style::model::{
        Analysis, ChannelModel, ClassModel, JointModel, Provenance, StyleModel,
    };
    use crate::style::positional::transfer::{BodyScale, TransferOptions, stylize_clip};
    use glam::DVec3;

    /// A style with data for every Kinect joint but the hand tips and thumbs (as the
    /// Bandai Namco models), for every class, learned on `frames`-sample windows at 30 Hz:
    /// amplitude deltas that rise with frequency and a posture offset per joint.
    pub(crate) fn synthetic_model(name: &str, scale: f64, frames: usize) -> StyleModel {
        let bins = frames / 2 + 1;
        let mut joints: [Option<JointModel>; KINECT_JOINT_COUNT] = Default::default();
        for k in KinectJoint::ALL {
            if matches!(
                k,
                KinectJoint::HandTipLeft
                    | KinectJoint::ThumbLeft
                    | KinectJoint::HandTipRight
                    | KinectJoint::ThumbRight
            ) {
                continue;
            }
            let ch = |axis: f64| ChannelModel {
                delta: (0..bins)
                    .map(|b| {
                        scale
                            * 0.004
                            * ((b as f64 * 0.7 + axis + k.index() as f64).sin() + 0.5)
                            * if b < bins / 2 { 1.0 } else { 0.2 }
                    })
                    .collect(),
                neutral: vec![0.01; bins],
                mean_offset_m: scale * 0.01 * ((k.index() as f64) * 0.3 + axis).cos(),
                dc_magnitude_delta_m: scale * 0.005,
            };
            joints[k.index()] = Some(JointModel {
                x: ch(0.0),
                y: ch(1.0),
                z: ch(2.0),
            });
        }
        let class = || ClassModel {
            pairs: 1,
            actions: vec!["synthetic".into()],
            joints: joints.clone(),
        };
        StyleModel {
            name: name.into(),
            description: "synthetic test style".into(),
            analysis: Analysis {
                window_s: frames as f64 / 30.0,
                rate_hz: 30.0,
                window_frames: frames,
                window: "hann".into(),
                overlap: 0.5,
            },
            frequencies_hz: (0..bins).map(|b| b as f64 * 30.0 / frames as f64).collect(),
            body_size_m: 1.3,
            classes: [Some(class()), Some(class()), Some(class())],
            rotations: Default::default(),
            provenance: Provenance::default(),
        }
    }

    /// A standing Kinect v2 body at `x` m to the side, swaying and waving: joint `j` at
    /// time `t` seconds.
    pub(crate) fn pose(t: f64, x: f64) -> Vec<Joint> {
        use KinectJoint::*;
        let base = |k: KinectJoint| -> DVec3 {
            let (px, py) = match k {
                SpineBase => (0.0, 1.0),
                SpineMid => (0.0, 1.25),
                SpineShoulder => (0.0, 1.45),
                Neck => (0.0, 1.5),
                Head => (0.0, 1.65),
                ShoulderLeft => (-0.18, 1.45),
                ElbowLeft => (-0.25, 1.2),
                WristLeft => (-0.28, 0.98),
                HandLeft => (-0.29, 0.92),
                HandTipLeft => (-0.3, 0.85),
                ThumbLeft => (-0.26, 0.9),
                ShoulderRight => (0.18, 1.45),
                ElbowRight => (0.25, 1.2),
                WristRight => (0.28, 0.98),
                HandRight => (0.29, 0.92),
                HandTipRight => (0.3, 0.85),
                ThumbRight => (0.26, 0.9),
                HipLeft => (-0.1, 0.95),
                KneeLeft => (-0.11, 0.52),
                AnkleLeft => (-0.12, 0.1),
                FootLeft => (-0.12, 0.05),
                HipRight => (0.1, 0.95),
                KneeRight => (0.11, 0.52),
                AnkleRight => (0.12, 0.1),
                FootRight => (0.12, 0.05),
            };
            DVec3::new(px + x, py, 2.5)
        };
        KinectJoint::ALL
            .iter()
            .map(|&k| {
                let i = k.index() as f64;
                let sway = DVec3::new(
                    0.03 * (1.1 * t).sin(),
                    0.01 * (2.2 * t).sin(),
                    0.02 * (0.7 * t).cos(),
                );
                let arm = if matches!(
                    k,
                    ElbowRight | WristRight | HandRight | HandTipRight | ThumbRight
                ) {
                    DVec3::new(
                        0.15 * (3.0 * t + 0.1 * i).sin(),
                        0.1 * (3.0 * t).cos(),
                        0.05 * (6.0 * t).sin(),
                    )
                } else {
                    DVec3::ZERO
                };
                Joint::tracked(base(k) + sway + arm + DVec3::splat(0.002 * (17.0 * t + i).sin()))
            })
            .collect()
    }

    /// `frames` frames at 30 Hz of bodies `ids` (at 0.8 m apart).
    pub(crate) fn clip_of(frames: usize, ids: &[u32]) -> Clip {
        Clip {
            skeleton: Skeleton::kinect_v2_arc(),
            frames: (0..frames)
                .map(|i| Frame {
                    time_us: (i as f64 * 1e6 / 30.0).round() as i64,
                    seq: i as u64,
                    bodies: ids
                        .iter()
                        .enumerate()
                        .map(|(b, &id)| Body {
                            id,
                            joints: pose(i as f64 / 30.0 + b as f64, b as f64 * 0.8),
                        })
                        .collect(),
                    ..Frame::default()
                })
                .collect(),
            rate_hz: 30.0,
            source: "synthetic".into(),
        }
    }

    pub(crate) fn options_with(
        library_key: &str,
        d: usize,
        window: AnalysisWindow,
    ) -> StreamOptions {
        StreamOptions {
            emotion: library_key.into(),
            latency_frames: d,
            analysis_window: window,
            ..StreamOptions::default()
        }
    }

    /// A stage whose library holds `model` under its name.
    pub(crate) fn stage_with(
        model: &StyleModel,
        clip: &Clip,
        mut options: StreamOptions,
    ) -> StreamStage {
        let wanted = std::mem::replace(&mut options.emotion, library::NEUTRAL.into());
        let mut stage = StreamStage::new(clip.skeleton.clone(), clip.rate_hz, &options).unwrap();
        stage.library().insert(&wanted, model).unwrap();
        stage.control(&ControlCommand::Emotion(wanted));
        // Settle at once: tests of the steady state start styled.
        stage.mix.advance(1e9);
        stage.rebuild_effects();
        stage
    }

    #[test]
    fn a_window_the_length_of_the_clip_reproduces_the_offline_transfer() {
        // Rectangular window of exactly the clip: the last frame's window is the clip, so
        // tap n-1-d must equal the offline transfer at that sample.
        let n = 60;
        let model = synthetic_model("synthetic", 1.0, n);
        let clip = clip_of(n, &[1]);
        for mode in [
            TransferMode::Positions,
            TransferMode::Thesis,
            TransferMode::Ratio,
        ] {
            let offline = stylize_clip(
                &clip,
                &model,
                &TransferOptions {
                    mode,
                    class: Some(BodyClass::WholeBody),
                    body_scale: BodyScale::Auto,
                    ..TransferOptions::default()
                },
            )
            .unwrap()
            .0;
            for d in [0usize, 3, 30] {
                let mut options = options_with("synthetic", d, AnalysisWindow::Rectangular);
                options.mode = mode;
                options.class = Some(BodyClass::WholeBody);
                let mut stage = stage_with(&model, &clip, options);
                let mut f = Frame::default();
                for frame in &clip.frames {
                    f.copy_from(frame);
                    stage.process(&mut f);
                }
                let got = &f.bodies[0].joints;
                let want = &offline.frames[n - 1 - d].bodies[0].joints;
                let input = &clip.frames[n - 1 - d].bodies[0].joints;
                let effect: f64 = want
                    .iter()
                    .zip(input)
                    .map(|(a, b)| a.position.distance(b.position))
                    .sum();
                assert!(
                    effect > 1e-3,
                    "{mode} d={d}: the style does something ({effect})"
                );
                for (j, (a, b)) in got.iter().zip(want).enumerate() {
                    // The stage's bin arithmetic is f32: within a micrometre.
                    assert!(
                        a.position.distance(b.position) < 1e-6,
                        "{mode} d={d} joint {j}: {} vs {}",
                        a.position,
                        b.position
                    );
                }
            }
        }
    }

    #[test]
    fn neutral_delays_the_input_by_d_frames_exactly() {
        let clip = clip_of(40, &[3]);
        let mut options = options_with(library::NEUTRAL, 5, AnalysisWindow::Mirror);
        options.window_s = 1.0;
        let mut stage = StreamStage::new(clip.skeleton.clone(), 30.0, &options).unwrap();
        assert_eq!(stage.latency_frames(), 5);
        for (i, frame) in clip.frames.iter().enumerate() {
            let mut f = frame.clone();
            stage.process(&mut f);
            assert_eq!(f.time_us, frame.time_us, "the frame keeps its time");
            if i < 5 {
                assert!(f.bodies.is_empty(), "frame {i}: nothing to show yet");
            } else {
                assert_eq!(f.bodies.len(), 1);
                assert_eq!(
                    f.bodies[0].joints,
                    clip.frames[i - 5].bodies[0].joints,
                    "frame {i}"
                );
            }
            assert_eq!(f.style.emotion, None);
        }
    }

    #[test]
    fn unreliable_joints_are_held_flagged_and_never_nan() {
        let n = 30;
        let model = synthetic_model("synthetic", 1.0, n);
        let mut clip = clip_of(90, &[1]);
        let hand = KinectJoint::HandRight.index();
        let knee = KinectJoint::KneeLeft.index();
        for (i, f) in clip.frames.iter_mut().enumerate() {
            let b = &mut f.bodies[0];
            if (40..50).contains(&i) {
                b.joints[hand].position = DVec3::NAN;
            }
            if (45..60).contains(&i) {
                b.joints[knee].state = TrackingState::Inferred;
                b.joints[knee].position += DVec3::new(0.3, -0.2, 0.5); // inferred garbage
            }
            if i == 70 {
                b.joints[hand].confidence = 0.2;
            }
        }
        let telemetry = Arc::new(Telemetry::new());
        let mut options = options_with("synthetic", 2, AnalysisWindow::Mirror);
        options.window_s = 1.0;
        options.mode = TransferMode::Positions;
        let mut stage = stage_with(&model, &clip, options).with_telemetry(telemetry.clone());
        let mut out = Vec::new();
        for frame in &clip.frames {
            let mut f = frame.clone();
            stage.process(&mut f);
            out.push(f);
        }
        for (i, f) in out.iter().enumerate().skip(2) {
            let src = i - 2;
            let b = &f.bodies[0];
            assert!(
                b.joints.iter().all(|j| j.position.is_finite()),
                "frame {i}: {:?}",
                b.joints
            );
            if (40..50).contains(&src) {
                assert_eq!(b.joints[hand].state, TrackingState::NotTracked, "frame {i}");
                assert_eq!(b.joints[hand].confidence, 0.0);
            }
            if (45..60).contains(&src) {
                assert_eq!(
                    b.joints[knee].state,
                    TrackingState::Inferred,
                    "the state is kept"
                );
                // Held near the last reliable knee, not at the inferred garbage.
                let garbage = clip.frames[src].bodies[0].joints[knee].position;
                assert!(b.joints[knee].position.distance(garbage) > 0.3, "frame {i}");
            }
            if src == 70 {
                assert_eq!(b.joints[hand].confidence, 0.2);
            }
        }
        let held = telemetry.joints_held.load(Relaxed);
        assert_eq!(
            held,
            10 + 15 + 1,
            "every unreliable joint sample is counted"
        );
        assert_eq!(telemetry.frames_with_bad_joints.load(Relaxed), 10 + 10 + 1);
    }
}
