//! One tracked body's state in the streaming stage: the ring buffers of its channels, the
//! delay line of its last `d + 1` samples, held values for joints that cannot be
//! trusted, its body-part class, its size and its One Euro filters. Everything is made
//! once per slot (the stage has six) and reused for every body that takes the slot.

use crate::post::bones::BoneRestorer;
use crate::post::one_euro::{OneEuroBody, OneEuroParams};
use crate::skeleton::{
    Body, BodyFrame, BodyTransform, Joint, KINECT_JOINT_COUNT, KinectJoint, TrackingState,
};
use crate::style::analysis::classes::{
    BodyClass, ClassThresholds, LOWER_JOINTS, UPPER_JOINTS, classify_energies, classify_samples,
};
use crate::style::analysis::follow::Follow;
pub use crate::style::live::engine::{BodyEngine, TapTools};
use crate::style::live::layout::classify_every;
pub use crate::style::live::layout::{CLASS_MEMORY_S, ChannelRef, Layout};
use crate::style::live::predict::{
    LagSums, PREDICTOR_REFIT, Ring, SharedPredictor, at, push_sample,
};
use crate::style::live::tap_kernel::KernelTools;
use crate::style::live::turn_limit::{MAX_STYLE_TURN_RAD_S, TurnLimit};
use crate::style::live::window::{WindowPlan, WindowScratch};
use crate::style::model::body_size_m;
use crate::style::positional::transfer::TransferMode;
use crate::style::stream::effects::Effects;
use glam::DVec3;
use ringbuf::traits::{Consumer, RingBuffer};

/// Why a body could not be taken in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// It has no plausible joint at all (every one non-finite or beyond
    /// [`MAX_POSITION_M`]): nothing to place a body-local frame at.
    NoBodyFrame,
}

/// What the output of one slot needs from the stage.
pub struct OutputContext<'a, E: BodyEngine> {
    pub layout: &'a Layout<E>,
    pub plan: &'a WindowPlan,
    pub effects: &'a Effects,
    /// The follow plan; `None` while no style has been seen (nothing is styled).
    pub follow: Option<&'a [Follow]>,
    pub mode: TransferMode,
    /// Body size to assume when a body's cannot be measured, metres.
    pub fallback_size_m: f64,
    pub restorer: &'a mut BoneRestorer,
    pub scratch: &'a mut WindowScratch,
    pub filter: Option<&'a OneEuroParams>,
    /// The most a bin's amplitude may grow by (a factor; infinite = no limit).
    pub max_gain: f64,
    /// Seconds per grid step.
    pub period_s: f64,
    /// Engine v2's tap kernels' tools (`None`: the transform runs per frame).
    pub kernel_tools: Option<&'a mut KernelTools>,
}

/// Farthest a joint may be from the origin, metres: beyond, a position is impossible
/// (the Kinect sees 8 m; any room-scale tracker stays well within this).
pub const MAX_POSITION_M: f64 = 100.0;

/// Fastest a joint may move relative to the pelvis, m/s (a pitched ball's hand is about
/// 20 m/s): a faster jump is held for one frame.
pub const MAX_SPEED_M_S: f64 = 50.0;

/// Bones shorter than this, metres (Kinect v2's wrist to hand, hand tip and thumb, ankle
/// to foot, neck to head), hold an unreliable joint at its last reliable offset from its
/// parent rather than where it last was in the body: a held hand left behind by a wrist
/// that moves 4 cm flips its 3 cm bone round (Rec01, frame 128). Longer bones keep their
/// joint where it was: a held wrist does not swing with a tracked elbow.
pub const HELD_WITH_PARENT_M: f64 = 0.15;

/// Jitter allowed on top of [`MAX_SPEED_M_S`] per frame, metres.
const JUMP_SLACK_M: f64 = 0.5;

/// A position that a body's joint can have: finite and within [`MAX_POSITION_M`].
fn plausible(p: DVec3) -> bool {
    p.abs().max_element() <= MAX_POSITION_M
}

/// The share of recent samples a joint must be tracked in for the classifier to count
/// its motion (offline: half the clip's frames).
const MIN_TRACKED_SHARE: f64 = 0.5;

/// One body slot.
pub struct BodySlot<E: BodyEngine> {
    /// The body's id while the slot is taken.
    pub id: u32,
    /// True while a body holds the slot.
    pub active: bool,
    /// Grid index of the body's first sample (since its last (re)start).
    pub first_g: u64,
    /// Grid index of its newest sample.
    pub latest_g: u64,
    /// Frame time it was last seen at, µs.
    pub last_seen_us: i64,
    /// Joints held in the last frame taken in.
    pub held: usize,
    /// Joints given a stand-in in the last frame taken in ([`crate::style::live::derive`]).
    pub derived: usize,
    /// The frame being taken in, its stand-ins made.
    derived_joints: Vec<Joint>,
    samples: usize,
    pub(crate) rings: Vec<Ring>,
    pub(crate) lags: Vec<LagSums>,
    lag_refresh: usize,
    pub(crate) predictor: SharedPredictor,
    /// Samples since the predictor was fitted.
    pub(crate) since_fit: usize,
    pelvis_ring: Ring,
    rec_joints: Vec<Joint>,
    rec_local: Vec<DVec3>,
    rec_frame: Vec<BodyFrame>,
    rec_head: usize,
    last_good: Vec<DVec3>,
    has_good: Vec<bool>,
    /// Per joint: its offset from its parent when it was last reliable (body-local,
    /// metres). A joint on a bone shorter than [`HELD_WITH_PARENT_M`] is held there.
    held_offset: Vec<DVec3>,
    /// Per joint: the last frame's position was held for moving impossibly fast.
    jumped: Vec<bool>,
    cur_local: Vec<DVec3>,
    cur_joints: Vec<Joint>,
    last_frame: Option<BodyFrame>,
    pub(crate) class_w: [f64; 3],
    class_from: [f64; 3],
    class_target: usize,
    class_progress: f64,
    class_pending: Option<usize>,
    class_evaluations: f64,
    /// Per Kinect joint: the share of recent samples in which the tracker tracked it,
    /// 0..1: the mean over the samples since the body appeared, and once there are a
    /// window's worth a running mean over about a window. The classifier counts only
    /// joints tracked in at least half of them, as offline
    /// ([`crate::style::analysis::tracks::LocalTracks::classify`]): a seated performer's inferred
    /// legs are noise, not motion.
    tracked_share: [f64; KINECT_JOINT_COUNT],
    /// Samples in `tracked_share` (up to the window length).
    share_samples: usize,
    energy_upper: f64,
    energy_lower: f64,
    since_classify: usize,
    size_sum: f64,
    size_count: usize,
    filter: OneEuroBody,
    last_out_g: Option<u64>,
    /// The output joints of the last [`BodySlot::output`].
    pub out: Vec<Joint>,
    pub(crate) delta: Vec<DVec3>,
    /// One channel's mixture of class tables, `bins` values.
    pub(crate) row: Vec<f32>,
    /// One channel's per-bin displacement contributions, `bins` values, metres.
    pub(crate) contrib: Vec<f32>,
    /// The body's engine state (when the stage runs an engine: engine v2).
    pub engine: Option<E>,
    /// Times the engine started afresh in the last ingest (bone lengths jumped).
    pub engine_restarted: u64,
    /// How fast the style may change each bone's turn ([`crate::style::live::turn_limit`]).
    turn_limit: TurnLimit,
    /// Bone-frames whose style turn was slowed since the stage last took the count.
    pub turns_limited: u64,
}

impl<E: BodyEngine> BodySlot<E> {
    /// A free slot for `layout`.
    pub fn new(layout: &Layout<E>) -> BodySlot<E> {
        let j = layout.joints();
        let r = layout.d + 1;
        BodySlot {
            id: 0,
            active: false,
            first_g: 0,
            latest_g: 0,
            last_seen_us: 0,
            held: 0,
            derived: 0,
            derived_joints: vec![Joint::default(); j],
            samples: 0,
            rings: (0..layout.channels.len())
                .map(|_| Ring::new(layout.n))
                .collect(),
            lags: vec![LagSums::default(); layout.channels.len()],
            lag_refresh: 0,
            predictor: SharedPredictor::new(layout.n / 2),
            since_fit: PREDICTOR_REFIT,
            pelvis_ring: Ring::new(layout.n),
            rec_joints: vec![Joint::default(); r * j],
            rec_local: vec![DVec3::ZERO; r * j],
            rec_frame: vec![BodyFrame::IDENTITY; r],
            rec_head: 0,
            last_good: vec![DVec3::ZERO; j],
            has_good: vec![false; j],
            held_offset: vec![DVec3::ZERO; j],
            jumped: vec![false; j],
            cur_local: vec![DVec3::ZERO; j],
            cur_joints: vec![Joint::default(); j],
            last_frame: None,
            class_w: one_hot(BodyClass::WholeBody.index()),
            class_from: one_hot(BodyClass::WholeBody.index()),
            class_target: BodyClass::WholeBody.index(),
            class_progress: 1.0,
            class_pending: None,
            class_evaluations: 0.0,
            tracked_share: [0.0; KINECT_JOINT_COUNT],
            share_samples: 0,
            energy_upper: 0.0,
            energy_lower: 0.0,
            since_classify: 0,
            size_sum: 0.0,
            size_count: 0,
            filter: OneEuroBody::new(j),
            last_out_g: None,
            out: vec![Joint::default(); j],
            delta: vec![DVec3::ZERO; j],
            row: vec![0.0; layout.bins],
            contrib: vec![0.0; layout.bins],
            engine: layout.engine.as_deref().map(E::new),
            engine_restarted: 0,
            turn_limit: TurnLimit::new(j),
            turns_limited: 0,
        }
    }

    /// Frees the slot: the next body starts from nothing.
    pub fn release(&mut self) {
        self.active = false;
        self.samples = 0;
        self.last_frame = None;
        self.has_good.fill(false);
        self.size_sum = 0.0;
        self.size_count = 0;
        self.filter.reset();
        self.turn_limit.reset();
        self.last_out_g = None;
        self.settle_class(BodyClass::WholeBody);
        self.since_classify = 0;
        self.class_evaluations = 0.0;
        self.tracked_share = [0.0; KINECT_JOINT_COUNT];
        self.share_samples = 0;
        self.energy_upper = 0.0;
        self.energy_lower = 0.0;
        if let Some(t) = &mut self.engine {
            t.release();
        }
    }

    /// Styles the body as `class` from now on, without a cross-fade.
    fn settle_class(&mut self, class: BodyClass) {
        self.class_w = one_hot(class.index());
        self.class_from = self.class_w;
        self.class_target = class.index();
        self.class_progress = 1.0;
        self.class_pending = None;
    }

    /// The body-local frame from the reliable hips (and pelvis) of `joints`.
    fn frame_of(layout: &Layout<E>, joints: &[Joint]) -> Option<BodyFrame> {
        let reliable = |i: Option<usize>| {
            i.and_then(|i| joints.get(i))
                .filter(|j| j.is_reliable() && plausible(j.position))
                .map(|j| j.position)
        };
        let (l, r) = (reliable(layout.hip_left)?, reliable(layout.hip_right)?);
        let pelvis = reliable(layout.spine_base).unwrap_or((l + r) * 0.5);
        BodyFrame::from_hips(pelvis, l, r)
    }

    /// A body-local frame for a body that never had reliable hips, so that it is still
    /// taken in (and passes through unstyled) rather than left out: from its hips as
    /// the tracker guesses them (inferred), else facing the camera at the middle of its
    /// plausible joints. `None` when no joint is plausible.
    fn guessed_frame(layout: &Layout<E>, joints: &[Joint]) -> Option<BodyFrame> {
        let plausible_at = |i: Option<usize>| {
            i.and_then(|i| joints.get(i))
                .map(|j| j.position)
                .filter(|&p| plausible(p))
        };
        if let (Some(l), Some(r)) = (
            plausible_at(layout.hip_left),
            plausible_at(layout.hip_right),
        ) && let Some(f) = BodyFrame::from_hips((l + r) * 0.5, l, r)
        {
            return Some(f);
        }
        let (sum, n) = joints
            .iter()
            .map(|j| j.position)
            .filter(|&p| plausible(p))
            .fold((DVec3::ZERO, 0.0), |(s, n), p| (s + p, n + 1.0));
        (n > 0.0).then(|| BodyFrame {
            origin: DVec3::new(sum.x / n, 0.0, sum.z / n),
            yaw: 0.0,
        })
    }

    /// Takes in `body` as the sample at grid index `g` (frame time `time_us`). A body
    /// new to the slot, or back after more than a window's worth of samples, starts
    /// afresh; a shorter gap is filled by linear interpolation so that the rings stay
    /// on the uniform grid. Unreliable joints (not tracked, inferred, confidence below
    /// 0.5, non-finite) are replaced by their last reliable body-local position, or on
    /// a short bone ([`HELD_WITH_PARENT_M`]) by their last reliable offset from their
    /// parent.
    pub fn ingest(
        &mut self,
        layout: &Layout<E>,
        body: &Body,
        g: u64,
        time_us: i64,
        thresholds: &ClassThresholds,
        fixed_class: Option<BodyClass>,
    ) -> Result<(), Reject> {
        self.derived_joints.copy_from_slice(&body.joints);
        self.derived = layout.derivations.apply(&mut self.derived_joints);
        let joints = &self.derived_joints;
        let frame = match Self::frame_of(layout, joints) {
            Some(f) => f,
            None => match (self.active, self.last_frame) {
                (true, Some(f)) => f,
                _ => Self::guessed_frame(layout, joints).ok_or(Reject::NoBodyFrame)?,
            },
        };
        let restart =
            !self.active || g.saturating_sub(self.latest_g) > layout.n as u64 || g <= self.latest_g;
        if !self.active {
            self.has_good.fill(false);
        }
        self.last_frame = Some(frame);
        self.held = 0;
        let t = frame.transform();
        let dt_s = if restart {
            f64::INFINITY
        } else {
            (time_us - self.last_seen_us) as f64 * 1e-6
        };
        let mut impossible = false;
        self.share_samples = if restart {
            1
        } else {
            (self.share_samples + 1).min(layout.n.max(1))
        };
        for &j in &layout.order {
            impossible |= self.take_joint(layout, j, t, dt_s);
        }
        if restart {
            self.start(layout, g, frame);
            if let Some(c) = fixed_class {
                self.settle_class(c);
            }
        } else {
            let steps = (g - self.latest_g) as usize;
            for s in 1..steps {
                self.push_interpolated(layout, s as f64 / steps as f64, frame);
            }
            self.push_current(layout, frame);
            self.samples = (self.samples + steps).min(layout.n);
        }
        if !self.rings.is_empty() {
            // Recompute one channel's lagged sums exactly per frame, in turn.
            let c = self.lag_refresh % self.rings.len();
            let (older, newer) = self.rings[c].as_slices();
            self.lags[c] = LagSums::exact(older, newer);
            self.lag_refresh = self.lag_refresh.wrapping_add(1);
        }
        self.latest_g = g;
        self.last_seen_us = time_us;
        if self.size_count < layout.n
            && !impossible
            && let Some(s) = body_size_m(&layout.skeleton, std::iter::once(body))
        {
            self.size_sum += s;
            self.size_count += 1;
        }
        self.since_classify += 1;
        self.since_fit = if restart {
            PREDICTOR_REFIT
        } else {
            self.since_fit + 1
        };
        if fixed_class.is_none()
            && self.samples >= layout.n / 2
            && self.since_classify >= classify_every(layout.n)
        {
            self.since_classify = 0;
            self.reclassify(layout, thresholds);
        }
        Ok(())
    }

    /// Takes in joint `j` of the frame being taken in (`derived_joints`), `dt_s` after
    /// the last frame (infinite after a restart), into `cur_local` and `cur_joints`.
    /// Physically impossible input is held like an unreliable joint: a position beyond
    /// [`MAX_POSITION_M`] always, a jump faster than [`MAX_SPEED_M_S`] from the last
    /// reliable position for one frame (a second one in a row is believed: the joint did
    /// get there). True when the input was impossible.
    fn take_joint(&mut self, layout: &Layout<E>, j: usize, t: BodyTransform, dt_s: f64) -> bool {
        let input = self.derived_joints[j];
        let mut reliable = input.is_reliable() && plausible(input.position);
        if reliable && self.has_good[j] && dt_s.is_finite() {
            let step = (t.to_local(input.position) - self.last_good[j]).length();
            let too_fast = step > MAX_SPEED_M_S * dt_s.max(0.0) + JUMP_SLACK_M;
            reliable = !too_fast || self.jumped[j];
            self.jumped[j] = too_fast && !self.jumped[j];
        } else {
            self.jumped[j] = false;
        }
        let impossible = input.is_reliable() && !reliable;
        // The parent is taken in first (`layout.order`): its position is this frame's.
        let parent = layout.skeleton.joints()[j]
            .parent
            .map(|p| self.cur_local[p]);
        let local = if reliable {
            let p = t.to_local(input.position);
            self.last_good[j] = p;
            self.has_good[j] = true;
            self.held_offset[j] = parent.map_or(DVec3::ZERO, |q| p - q);
            p
        } else {
            self.held += 1;
            if !self.has_good[j] {
                // Never seen reliably: start from its own first finite position, or its
                // parent's, and hold that.
                self.last_good[j] = if plausible(input.position) {
                    t.to_local(input.position)
                } else {
                    match layout.skeleton.joints()[j].parent {
                        Some(p) => self.cur_local[p],
                        None => DVec3::ZERO,
                    }
                };
                self.has_good[j] = true;
                self.held_offset[j] = parent.map_or(DVec3::ZERO, |q| self.last_good[j] - q);
            }
            match parent {
                Some(q) if self.held_offset[j].length() < HELD_WITH_PARENT_M => {
                    q + self.held_offset[j]
                }
                _ => self.last_good[j],
            }
        };
        self.cur_local[j] = local;
        let mut out = input;
        if !reliable {
            out.position = t.to_world(local);
            if !input.position.is_finite() {
                // Missing: not tracked.
                out.state = TrackingState::NotTracked;
                out.confidence = 0.0;
            } else if input.is_reliable() || !plausible(input.position) {
                // Impossible: held where it last was, inferred (as offline,
                // `skeleton::outliers`), whatever the source said of it.
                out.state = TrackingState::Inferred;
                out.confidence = 0.0;
            }
        }
        self.cur_joints[j] = out;
        if let Some(k) = layout.skeleton.joints()[j].kinect {
            let tracked = f64::from(u8::from(input.state == TrackingState::Tracked));
            let share = &mut self.tracked_share[k.index()];
            *share += (tracked - *share) / self.share_samples as f64;
        }
        impossible
    }

    fn start(&mut self, layout: &Layout<E>, g: u64, frame: BodyFrame) {
        self.active = true;
        self.first_g = g;
        self.samples = 1;
        self.filter.reset();
        self.turn_limit.reset();
        self.last_out_g = None;
        for ((ring, lag), ch) in self
            .rings
            .iter_mut()
            .zip(&mut self.lags)
            .zip(&layout.channels)
        {
            ring.clear();
            let v = self.cur_local[ch.joint][ch.axis.index()];
            for _ in 0..layout.n {
                ring.push_overwrite(v);
            }
            *lag = LagSums::constant(v, layout.n);
        }
        let h = pelvis_height(layout, &self.cur_local);
        self.pelvis_ring.clear();
        for _ in 0..layout.n {
            self.pelvis_ring.push_overwrite(h);
        }
        let j = layout.joints();
        for r in 0..=layout.d {
            self.rec_joints[r * j..(r + 1) * j].copy_from_slice(&self.cur_joints);
            self.rec_local[r * j..(r + 1) * j].copy_from_slice(&self.cur_local);
            self.rec_frame[r] = frame;
        }
        self.rec_head = 0;
        self.push_engine(layout, true);
    }

    /// Hands the newest record to the engine, if any.
    fn push_engine(&mut self, layout: &Layout<E>, start: bool) {
        if let (Some(t), Some(l)) = (&mut self.engine, layout.engine.as_deref()) {
            let j = layout.joints();
            let r = self.rec_head;
            if t.push(l, &self.rec_joints[r * j..(r + 1) * j], start) {
                self.engine_restarted += 1;
            }
        }
    }

    fn push_current(&mut self, layout: &Layout<E>, frame: BodyFrame) {
        for ((ring, lag), ch) in self
            .rings
            .iter_mut()
            .zip(&mut self.lags)
            .zip(&layout.channels)
        {
            push_sample(ring, lag, self.cur_local[ch.joint][ch.axis.index()]);
        }
        let h = pelvis_height(layout, &self.cur_local);
        self.pelvis_ring.push_overwrite(h);
        let j = layout.joints();
        self.rec_head = (self.rec_head + 1) % (layout.d + 1);
        let r = self.rec_head;
        self.rec_joints[r * j..(r + 1) * j].copy_from_slice(&self.cur_joints);
        self.rec_local[r * j..(r + 1) * j].copy_from_slice(&self.cur_local);
        self.rec_frame[r] = frame;
        self.push_engine(layout, false);
    }

    /// Pushes the sample a fraction `w` of the way from the newest record to the
    /// current input (filling a gap in the grid).
    fn push_interpolated(&mut self, layout: &Layout<E>, w: f64, frame: BodyFrame) {
        let j = layout.joints();
        let prev = self.rec_head;
        let next = (prev + 1) % (layout.d + 1);
        let pf = self.rec_frame[prev];
        let mut dyaw = frame.yaw - pf.yaw;
        dyaw = (dyaw + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        let f = BodyFrame {
            origin: pf.origin.lerp(frame.origin, w),
            yaw: pf.yaw + w * dyaw,
        };
        let t = f.transform();
        for i in 0..j {
            let local = self.rec_local[prev * j + i].lerp(self.cur_local[i], w);
            let mut jt = self.rec_joints[prev * j + i];
            jt.position = t.to_world(local);
            self.rec_local[next * j + i] = local;
            self.rec_joints[next * j + i] = jt;
        }
        self.rec_frame[next] = f;
        self.rec_head = next;
        for (c, ch) in layout.channels.iter().enumerate() {
            let v = self.rec_local[next * j + ch.joint][ch.axis.index()];
            push_sample(&mut self.rings[c], &mut self.lags[c], v);
        }
        let h = pelvis_height(layout, &self.rec_local[next * j..(next + 1) * j]);
        self.pelvis_ring.push_overwrite(h);
        self.push_engine(layout, false);
    }

    fn reclassify(&mut self, layout: &Layout<E>, thresholds: &ClassThresholds) {
        let n = layout.n;
        let (pa, pb) = self.pelvis_ring.as_slices();
        let rings = &self.rings;
        let share = &self.tracked_share;
        let found = classify_samples(
            n,
            |k, axis, i| {
                if share[k.index()] < MIN_TRACKED_SHARE {
                    return None;
                }
                let c = layout.kinect_channel[k.index() * 3 + axis]?;
                let (a, b) = rings[c].as_slices();
                let v = at(a, b, i);
                Some(if axis == 1 { v - at(pa, pb, i) } else { v })
            },
            thresholds,
        );
        let Some(found) = found else { return };
        // A region none of whose joints count now (a seated performer's legs, tracked at
        // first, then only inferred) is forgotten: its past energy no longer describes
        // the body.
        let counted = |joints: &[KinectJoint]| {
            joints.iter().any(|k| {
                share[k.index()] >= MIN_TRACKED_SHARE
                    && layout.kinect_channel[k.index() * 3].is_some()
            })
        };
        if !counted(&UPPER_JOINTS) {
            self.energy_upper = 0.0;
        }
        if !counted(&LOWER_JOINTS) {
            self.energy_lower = 0.0;
        }
        // A running mean of the windows' energies (over about CLASS_MEMORY_S), so that a
        // body's class reflects what it has been doing, as offline, and flips only when
        // its action really changes.
        self.class_evaluations += 1.0;
        let w = (1.0 / self.class_evaluations).max(1.0 / layout.class_memory_evaluations);
        self.energy_upper += w * (found.upper_energy_m2 - self.energy_upper);
        self.energy_lower += w * (found.lower_energy_m2 - self.energy_lower);
        let c = classify_energies(self.energy_upper, self.energy_lower, thresholds)
            .class
            .index();
        if c == self.class_target {
            self.class_pending = None;
        } else if self.class_pending == Some(c) || self.samples < layout.n {
            // Seen twice in a row (or still warming up, when the fade hides it): switch.
            self.class_pending = None;
            self.class_from = self.class_w;
            self.class_target = c;
            self.class_progress = 0.0;
        } else {
            self.class_pending = Some(c);
        }
    }

    /// Advances the body's class cross-fade by `step` (a fraction of the fade).
    pub fn advance_class(&mut self, step: f64) {
        if self.class_progress >= 1.0 {
            return;
        }
        self.class_progress = (self.class_progress + step).min(1.0);
        let to = one_hot(self.class_target);
        for ((w, from), to) in self.class_w.iter_mut().zip(self.class_from).zip(to) {
            *w = from + self.class_progress * (to - from);
        }
    }

    /// The fade-in weight from pass-through while the window fills: a raised cosine
    /// from 0 to 1 over the first `n` samples.
    pub fn fade_in(&self, n: usize) -> f64 {
        let x = (self.samples as f64 / n as f64).min(1.0);
        0.5 - 0.5 * (std::f64::consts::PI * x).cos()
    }

    /// The body's size, metres (mean over its first `n` frames), if it could be measured.
    pub fn size_m(&self) -> Option<f64> {
        (self.size_count > 0).then(|| self.size_sum / self.size_count as f64)
    }

    /// Computes the output for the sample `o` steps before the newest (grid index
    /// `out_g`) into [`BodySlot::out`].
    pub fn output(&mut self, ctx: &mut OutputContext<'_, E>, o: usize, out_g: u64) {
        let layout = ctx.layout;
        let j = layout.joints();
        let r = (self.rec_head + layout.d + 1 - o.min(layout.d)) % (layout.d + 1);
        if let (Some(t), Some(l)) = (&mut self.engine, layout.engine.as_deref()) {
            let tools = TapTools {
                plan: ctx.plan,
                scratch: ctx.scratch,
                kernels: ctx.kernel_tools.as_deref_mut(),
            };
            t.output(
                l,
                tools,
                o,
                &self.rec_joints[r * j..(r + 1) * j],
                &mut self.out,
            );
            self.limit_turns(layout, r, ctx.period_s);
            if let (Some(t), Some(l)) = (&mut self.engine, layout.engine.as_deref()) {
                t.after_turn_limit(l, &self.rec_joints[r * j..(r + 1) * j], &mut self.out);
            }
            self.filter_output(ctx, out_g);
            return;
        }
        let styled = match ctx.follow {
            Some(plan) if ctx.effects.active => {
                self.displacements(ctx, o, plan);
                true
            }
            _ => false,
        };
        let frame = self.rec_frame[r].transform();
        let fade = self.fade_in(layout.n);
        for i in 0..j {
            let mut jt = self.rec_joints[r * j + i];
            if styled {
                jt.position = frame.to_world(self.rec_local[r * j + i] + fade * self.delta[i]);
            }
            self.out[i] = jt;
        }
        if styled {
            // Lengths match by construction; an error cannot happen here.
            let _ = ctx
                .restorer
                .restore(&self.rec_joints[r * j..(r + 1) * j], &mut self.out);
        }
        self.filter_output(ctx, out_g);
    }

    /// Slows the style's change of each bone's turn in [`BodySlot::out`] against record
    /// `r` (the same sample unstyled) to [`MAX_STYLE_TURN_RAD_S`] for an output period
    /// of `period_s` seconds (engine v2; the other modes reproduce the offline transfer).
    fn limit_turns(&mut self, layout: &Layout<E>, r: usize, period_s: f64) {
        let j = layout.joints();
        let joints = layout.skeleton.joints();
        self.turns_limited += self.turn_limit.apply(
            &layout.order,
            |u| joints[u].parent,
            &self.rec_joints[r * j..(r + 1) * j],
            &mut self.out,
            MAX_STYLE_TURN_RAD_S * period_s,
        ) as u64;
    }

    /// The optional One Euro filter on the output.
    fn filter_output(&mut self, ctx: &OutputContext<'_, E>, out_g: u64) {
        if let Some(p) = ctx.filter {
            let dt = match self.last_out_g {
                Some(prev) if out_g > prev => (out_g - prev) as f64 * ctx.period_s,
                _ => ctx.period_s,
            };
            self.filter.filter_joints(&mut self.out, dt, p);
        }
        self.last_out_g = Some(out_g);
    }
}

/// The pelvis height of one body-local pose: its SpineBase's, else the hips' mean.
fn pelvis_height<E: BodyEngine>(layout: &Layout<E>, local: &[DVec3]) -> f64 {
    match (layout.spine_base, layout.hip_left, layout.hip_right) {
        (Some(p), _, _) => local[p].y,
        (None, Some(l), Some(r)) => 0.5 * (local[l].y + local[r].y),
        _ => 0.0,
    }
}

fn one_hot(i: usize) -> [f64; 3] {
    let mut w = [0.0; 3];
    w[i] = 1.0;
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::{ReadOptions, read_clip};
    use crate::style::v2::live::track::V2Track;
    use std::path::Path;

    /// The class the slot settles on for every frame of `clip`, fed in order (2 s
    /// windows at the clip's rate).
    fn live_class(clip: &crate::skeleton::Clip, fresh: impl Fn(&mut Body)) -> BodyClass {
        let n = (2.0 * clip.rate_hz).round() as usize;
        let layout: Layout<V2Track> =
            Layout::new(clip.skeleton.clone(), n, 0, clip.rate_hz, n / 2 + 1);
        let mut slot = BodySlot::new(&layout);
        let thresholds = ClassThresholds::default();
        for (g, frame) in clip.frames.iter().enumerate() {
            let mut body = frame.bodies[0].clone();
            fresh(&mut body);
            slot.ingest(&layout, &body, g as u64, frame.time_us, &thresholds, None)
                .unwrap();
        }
        BodyClass::ALL[slot.class_target]
    }

    #[test]
    fn the_classifier_leaves_out_joints_the_tracker_only_infers() {
        // The seated Kinect recording: Kinect tracks its legs in 2-10 % of the frames and
        // infers them, noisily, in the rest; the arms gesture. Offline (`inspect`) calls
        // it upper-body with the legs left out; live, counting the inferred legs, it was
        // whole-body.
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/kinect-v2/Rec01_joints.csv");
        let (clip, _) = read_clip(&path, &ReadOptions::default()).unwrap();
        assert_eq!(live_class(&clip, |_| {}), BodyClass::UpperBody);
        // The same frames with every joint marked tracked: the legs' noise counts, and
        // the class is not upper-body (so the test above can fail).
        let all_tracked = live_class(&clip, |b| {
            for j in &mut b.joints {
                if j.position.is_finite() {
                    j.state = TrackingState::Tracked;
                    j.confidence = 1.0;
                }
            }
        });
        assert_ne!(all_tracked, BodyClass::UpperBody);
    }
}
