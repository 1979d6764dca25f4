//! One body's live engine v2 state: the rings of its segment rotations and deviation
//! channels, the 10 s mean postures, heading, bone medians, feet and the tables of
//! the styles in effect. Made once per slot; nothing here allocates per frame.

use crate::skeleton::Joint;
use crate::style::live::predict::{LagSums, Ring, SharedPredictor, push_sample};
use crate::style::stream::library::PreparedStyle;
use crate::style::stream::mix::MAX_TERMS;
use crate::style::v2::live::math::BoneMedian;
use crate::style::v2::live::{
    BONE_JUMP, BONE_JUMP_FRAMES, BONE_JUMP_MIN_SAMPLES, MAX_PAIRS_K, REREFERENCE_RAD, V2Layout,
};
use crate::style::v2::pose::{heading_of, log, orientations_into, pelvis_of};
use glam::{DQuat, DVec3};
use ringbuf::traits::{Consumer, RingBuffer};
use std::sync::Arc;

/// One style's tables for one body: the pairs chosen for it, their log gains, posture
/// deltas and height offset, and the cross-fade from the previous choice.
pub struct TermTables {
    /// The style (None: the table is free).
    pub style: Option<Arc<PreparedStyle>>,
    /// Its coefficient in the mixture now (intensity × fade).
    pub coef: f64,
    /// Chosen actions (indices into the style's actions), nearest first.
    pub chosen: [usize; MAX_PAIRS_K],
    pub n_chosen: usize,
    /// The last choice seen (a different one is taken when seen twice in a row).
    pub pending: [usize; MAX_PAIRS_K],
    pub pending_count: usize,
    /// Whether a choice has been made since the table was taken.
    pub chosen_once: bool,
    /// The cadence the gains were computed for, Hz.
    pub cadence_hz: Option<f64>,
    /// Log gains per channel and bin, `[c * bins + k]`: the current choice and the one
    /// cross-faded from.
    pub ell: Vec<f32>,
    pub ell_prev: Vec<f32>,
    /// Per styled segment, posture deltas (radians, body frame), current and previous.
    pub delta: Vec<DVec3>,
    pub delta_prev: Vec<DVec3>,
    /// Pelvis-height offsets, metres, current and previous.
    pub height_m: f64,
    pub height_prev_m: f64,
    /// Progress of the cross-fade from `prev` to the current choice, 0..=1.
    pub progress: f64,
}

impl TermTables {
    fn new(lay: &V2Layout) -> TermTables {
        let cb = lay.channel_count() * lay.bins;
        let segs = lay.styled_segments.len();
        TermTables {
            style: None,
            coef: 0.0,
            chosen: [0; MAX_PAIRS_K],
            n_chosen: 0,
            pending: [0; MAX_PAIRS_K],
            pending_count: 0,
            chosen_once: false,
            cadence_hz: None,
            ell: vec![0.0; cb],
            ell_prev: vec![0.0; cb],
            delta: vec![DVec3::ZERO; segs],
            delta_prev: vec![DVec3::ZERO; segs],
            height_m: 0.0,
            height_prev_m: 0.0,
            progress: 1.0,
        }
    }

    /// Frees the table (nothing chosen, no gains).
    pub fn clear(&mut self) {
        self.style = None;
        self.coef = 0.0;
        self.n_chosen = 0;
        self.pending_count = 0;
        self.chosen_once = false;
        self.cadence_hz = None;
        self.ell.fill(0.0);
        self.ell_prev.fill(0.0);
        self.delta.fill(DVec3::ZERO);
        self.delta_prev.fill(DVec3::ZERO);
        self.height_m = 0.0;
        self.height_prev_m = 0.0;
        self.progress = 1.0;
    }
}

/// One foot's contact state at the output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootState {
    /// In a contact of the input at the last output sample.
    pub on: bool,
    /// Where the output ankle is held, world metres.
    pub pin: DVec3,
    /// Samples since the contact ended (the hold blends out).
    pub since_off: usize,
}

impl Default for FootState {
    fn default() -> FootState {
        FootState {
            on: false,
            pin: DVec3::ZERO,
            since_off: usize::MAX,
        }
    }
}

/// One body's live engine v2 state (see the module docs of [`super`]).
pub struct V2Track {
    /// Samples since the track (re)started, at most `n`.
    pub samples: usize,
    /// Ring index of the newest sample.
    pub(super) head: usize,
    /// Per sample and segment, the local rotation: `local[i * S + s]`.
    pub(super) local: Vec<DQuat>,
    /// Per sample: the smoothed heading (radians) and the pelvis (world metres).
    pub(super) heading: Vec<f64>,
    pub(super) pelvis: Vec<DVec3>,
    /// Per sample: both ankles (world metres) and the lower one's height.
    pub(super) ankles: Vec<[DVec3; 2]>,
    pub(super) floor: Vec<f64>,
    /// Per sample: the ankles' separation in the body frame (x, z), metres.
    pub(super) separation: Vec<[f64; 2]>,
    pub(super) sep_head: usize,
    yaw: Vec<f64>,
    yaw_head: usize,
    yaw_sum: f64,
    last_yaw: f64,
    /// Per segment: the window's chordal mean, made at each choice (its only reader)
    /// and warm-starting the next.
    pub(super) mean: Vec<DQuat>,
    /// Per segment: the mean local rotation of every sample over the last
    /// [`crate::style::v2::live::DESCRIPTOR_MEMORY_S`] (equally weighted while the body is younger): the
    /// posture the deltas turn, as the offline transfer turns the whole clip's mean.
    pub(super) long_mean: Vec<DQuat>,
    long_count: usize,
    /// Per segment: the rotation the deviations are log-maps about (it follows
    /// `long_mean`, see `rereference_one`).
    pub(super) reference: Vec<DQuat>,
    reref_next: usize,
    /// Per channel: the deviation ring and its lagged sums.
    pub(super) rings: Vec<Ring>,
    pub(super) lags: Vec<LagSums>,
    lag_refresh: usize,
    pub(super) predictor: SharedPredictor,
    pub(super) since_fit: usize,
    /// Per segment: the reliability weight (0 = pass-through, 1 = styled).
    pub(super) seg_weight: Vec<f64>,
    /// The output's positions while its arms are kept (`BodyEngine::output`), metres.
    pub(super) arm_positions: Vec<DVec3>,
    /// The whole body's weight (0 while its hips are unreliable).
    pub(super) body_weight: f64,
    /// Per joint: the running median of its distance to its carrier.
    pub(super) bones: Vec<BoneMedian>,
    jump_run: usize,
    /// Changes of the chosen actions (or of the cadence the gains are read at) since
    /// the stage last collected them.
    pub pair_changes: u64,
    pub(super) feet: [FootState; 2],
    /// The live descriptor: per segment channel, amplitude per descriptor bin.
    pub(super) descriptor: Vec<f32>,
    pub(super) descriptor_valid: bool,
    /// Choices the descriptor holds (at most `V2Layout::descriptor_memory`).
    pub(super) descriptor_count: usize,
    /// Per segment: the remembered body-frame mean orientation (the descriptor's
    /// posture), averaged over the same choices as the spectra.
    pub(super) posture_memory: Vec<DQuat>,
    pub(super) since_choice: usize,
    pub(super) cadence_hz: Option<f64>,
    /// One table per style in the mixture.
    pub terms: Vec<TermTables>,
    /// The effective `e^{Σ coef·ℓ} − 1` per channel and bin, posture deltas per styled
    /// segment, pelvis offset, and whether anything is applied.
    pub(super) gm1: Vec<f32>,
    pub(super) channel_on: Vec<bool>,
    pub(super) eff_delta: Vec<DVec3>,
    pub(super) eff_height_m: f64,
    pub(super) eff_any: bool,
    pub(super) eff_dirty: bool,
    /// Per channel the tap kernel of its gains (`n` values, [`crate::style::live::tap_kernel`]),
    /// remade when the gains change or the tap moves.
    pub(super) kernels: Vec<f32>,
    pub(super) kernel_dirty: bool,
    pub(super) kernel_offset: usize,
    /// Per channel the kernel with the window's mean and prediction folded in (applied
    /// to the ring as it is), refolded when the kernel or the predictor changes.
    pub(super) folded: Vec<f64>,
    pub(super) folded_ok: Vec<bool>,
    pub(super) fold_dirty: bool,
    // Per-frame work buffers.
    pub(super) positions: Vec<DVec3>,
    pub(super) global: Vec<DQuat>,
    prev_global: Vec<DQuat>,
    pub(super) out_local: Vec<DQuat>,
    pub(super) out_global: Vec<DQuat>,
    pub(super) in_global: Vec<DQuat>,
    pub(super) offsets: Vec<DVec3>,
    pub(super) change: Vec<f64>,
    pub(super) body_mean: Vec<DQuat>,
    pub(super) turned_body: Vec<DQuat>,
    pub(super) amplitude: Vec<f32>,
    pub(super) cadence_buf: Vec<f64>,
    pub(super) cadence_spec: Vec<realfft::num_complex::Complex64>,
}

/// Bins of the live descriptor (a Hann window of `n` samples).
pub fn descriptor_bins(n: usize) -> usize {
    n / 2 + 1
}

/// Length of the zero-padded transform the cadence is read from.
pub fn cadence_fft_len(n: usize) -> usize {
    // `n`: the samples of separation history.
    (n * 8).next_power_of_two().max(512)
}

impl V2Track {
    /// A free track for `lay`.
    pub fn new(lay: &V2Layout) -> V2Track {
        let n = lay.n;
        let segs = lay.segments();
        let joints = lay.joints();
        let channels = lay.channel_count();
        let styled = lay.styled_segments.len();
        let cad = cadence_fft_len(lay.cadence_samples);
        V2Track {
            samples: 0,
            head: 0,
            local: vec![DQuat::IDENTITY; n * segs],
            heading: vec![0.0; n],
            pelvis: vec![DVec3::ZERO; n],
            ankles: vec![[DVec3::ZERO; 2]; n],
            floor: vec![0.0; n],
            separation: vec![[0.0; 2]; lay.cadence_samples],
            sep_head: 0,
            yaw: vec![0.0; lay.heading_samples],
            yaw_head: 0,
            yaw_sum: 0.0,
            last_yaw: 0.0,
            mean: vec![DQuat::IDENTITY; segs],
            long_mean: vec![DQuat::IDENTITY; segs],
            long_count: 0,
            reference: vec![DQuat::IDENTITY; segs],
            reref_next: 0,
            rings: (0..channels).map(|_| Ring::new(n)).collect(),
            lags: vec![LagSums::default(); channels],
            lag_refresh: 0,
            predictor: SharedPredictor::new(n / 2),
            since_fit: usize::MAX,
            seg_weight: vec![1.0; segs],
            arm_positions: vec![DVec3::ZERO; joints],
            body_weight: 1.0,
            bones: vec![BoneMedian::default(); joints],
            jump_run: 0,
            pair_changes: 0,
            feet: [FootState::default(); 2],
            descriptor: vec![0.0; styled * 3 * descriptor_bins(n)],
            descriptor_valid: false,
            descriptor_count: 0,
            posture_memory: vec![DQuat::IDENTITY; segs],
            since_choice: 0,
            cadence_hz: None,
            terms: (0..=MAX_TERMS).map(|_| TermTables::new(lay)).collect(),
            gm1: vec![0.0; channels * lay.bins],
            channel_on: vec![false; channels],
            eff_delta: vec![DVec3::ZERO; styled],
            eff_height_m: 0.0,
            eff_any: false,
            eff_dirty: true,
            kernels: vec![0.0; channels * n],
            kernel_dirty: true,
            kernel_offset: 0,
            folded: vec![0.0; channels * n],
            folded_ok: vec![false; channels],
            fold_dirty: true,
            positions: vec![DVec3::ZERO; joints],
            global: vec![DQuat::IDENTITY; segs],
            prev_global: vec![DQuat::IDENTITY; segs],
            out_local: vec![DQuat::IDENTITY; segs],
            out_global: vec![DQuat::IDENTITY; segs],
            in_global: vec![DQuat::IDENTITY; segs],
            offsets: vec![DVec3::ZERO; joints],
            change: vec![0.0; channels],
            body_mean: vec![DQuat::IDENTITY; segs],
            turned_body: vec![DQuat::IDENTITY; segs],
            amplitude: vec![0.0; descriptor_bins(n).max(lay.bins)],
            cadence_buf: vec![0.0; cad],
            cadence_spec: vec![realfft::num_complex::Complex64::new(0.0, 0.0); cad / 2 + 1],
        }
    }

    /// Forgets the body: windows, medians, feet, choices.
    pub fn release(&mut self) {
        self.samples = 0;
        for b in &mut self.bones {
            b.clear();
        }
        self.jump_run = 0;
        self.feet = [FootState::default(); 2];
        self.descriptor_valid = false;
        self.descriptor_count = 0;
        self.cadence_hz = None;
        for t in &mut self.terms {
            t.clear();
        }
        self.eff_any = false;
        self.eff_dirty = true;
    }

    /// Ring index `o` samples before the newest.
    pub fn index_back(&self, n: usize, o: usize) -> usize {
        (self.head + n - o.min(n - 1)) % n
    }

    /// Takes in one grid sample of the body: `joints` as the slot holds them (world
    /// metres, unreliable ones held). `start`: the body's first sample (or first after
    /// a restart). Returns true when the track started afresh because the bone lengths
    /// jumped (a different performer).
    pub fn push(&mut self, lay: &V2Layout, joints: &[Joint], start: bool) -> bool {
        for (p, j) in self.positions.iter_mut().zip(joints) {
            *p = j.position;
        }
        let mut start = start || self.samples == 0;
        let jumped = !start && self.bones_jumped(lay, joints);
        if jumped {
            self.release();
            start = true;
        }
        let prev = (!start).then_some(&self.prev_global[..]);
        orientations_into(
            &lay.tree,
            &self.positions,
            &lay.rest,
            prev,
            &mut self.global,
        );
        self.prev_global.copy_from_slice(&self.global);
        let heading = self.smooth_heading(start);
        let n = lay.n;
        let segs = lay.segments();
        if start {
            self.head = 0;
        } else {
            self.head = (self.head + 1) % n;
        }
        let i = self.head;
        let turn = DQuat::from_rotation_y(heading).inverse();
        for (s, seg) in lay.tree.segments.iter().enumerate() {
            let l = match seg.parent {
                Some(p) => self.global[p].inverse() * self.global[s],
                None => turn * self.global[s],
            }
            .normalize();
            self.local[i * segs + s] = l;
            if start {
                self.mean[s] = l;
                self.reference[s] = l;
                self.long_mean[s] = l;
            } else {
                let w = 1.0 / (self.long_count + 1).min(lay.long_mean_samples) as f64;
                self.long_mean[s] = self.long_mean[s].lerp(l, w);
            }
        }
        self.long_count = if start {
            1
        } else {
            (self.long_count + 1).min(lay.long_mean_samples)
        };
        self.heading[i] = heading;
        let pelvis = pelvis_of(&lay.tree, &self.positions);
        self.pelvis[i] = pelvis;
        self.push_feet(lay, i, turn);
        if start {
            self.fill_all(lay, i);
        }
        self.push_channels(lay, i, start);
        self.update_bones(lay, joints);
        self.update_weights(lay, joints, start);
        self.samples = if start { 1 } else { (self.samples + 1).min(n) };
        self.since_choice = self.since_choice.saturating_add(1);
        self.since_fit = self.since_fit.saturating_add(1);
        if !start {
            self.rereference_one(lay);
        }
        jumped
    }

    /// The causal moving average of the unwrapped hip-line yaw.
    fn smooth_heading(&mut self, start: bool) -> f64 {
        let raw = heading_of(self.global[0]);
        let tau = std::f64::consts::TAU;
        let h = self.yaw.len();
        if start {
            self.last_yaw = raw;
            self.yaw.fill(raw);
            self.yaw_sum = raw * h as f64;
            self.yaw_head = 0;
        } else {
            let a = raw + tau * ((self.last_yaw - raw) / tau).round();
            self.last_yaw = a;
            self.yaw_sum += a - self.yaw[self.yaw_head];
            self.yaw[self.yaw_head] = a;
            self.yaw_head = (self.yaw_head + 1) % h;
        }
        self.yaw_sum / h as f64
    }

    /// Records the ankles at ring index `i` (for contacts and the cadence).
    fn push_feet(&mut self, lay: &V2Layout, i: usize, turn: DQuat) {
        let mut a = [self.pelvis[i]; 2];
        for (k, leg) in lay.legs.iter().take(2).enumerate() {
            a[k] = self.positions[leg.ankle];
        }
        self.ankles[i] = a;
        self.floor[i] = a[0].y.min(a[1].y);
        let sep = turn * (a[0] - a[1]);
        self.sep_head = (self.sep_head + 1) % self.separation.len();
        self.separation[self.sep_head] = [sep.x, sep.z];
    }

    /// Fills every ring with the sample at ring index `i` (a body's first sample).
    fn fill_all(&mut self, lay: &V2Layout, i: usize) {
        let n = lay.n;
        let segs = lay.segments();
        for k in 0..n {
            if k == i {
                continue;
            }
            let (dst, src) = if k < i {
                let (a, b) = self.local.split_at_mut(i * segs);
                (&mut a[k * segs..(k + 1) * segs], &b[..segs])
            } else {
                let (a, b) = self.local.split_at_mut(k * segs);
                (&mut b[..segs], &a[i * segs..(i + 1) * segs])
            };
            dst.copy_from_slice(src);
            self.heading[k] = self.heading[i];
            self.pelvis[k] = self.pelvis[i];
            self.ankles[k] = self.ankles[i];
            self.floor[k] = self.floor[i];
        }
        let first = self.separation[self.sep_head];
        self.separation.fill(first);
        for w in &mut self.seg_weight {
            *w = 1.0;
        }
        self.body_weight = 1.0;
        self.since_choice = usize::MAX / 2;
        self.since_fit = usize::MAX / 2;
    }

    /// Pushes the newest sample's channels (on a start: fills the rings with it).
    fn push_channels(&mut self, lay: &V2Layout, i: usize, start: bool) {
        let n = lay.n;
        let segs = lay.segments();
        let push = |ring: &mut Ring, lag: &mut LagSums, v: f64| {
            if start {
                ring.clear();
                for _ in 0..n {
                    ring.push_overwrite(v);
                }
                *lag = LagSums::constant(v, n);
            } else {
                push_sample(ring, lag, v);
            }
        };
        for (si, &s) in lay.styled_segments.iter().enumerate() {
            let v = log(self.reference[s].inverse() * self.local[i * segs + s]);
            for axis in 0..3 {
                let c = si * 3 + axis;
                push(&mut self.rings[c], &mut self.lags[c], v[axis]);
            }
        }
        let h = lay.height_channel();
        push(&mut self.rings[h], &mut self.lags[h], self.pelvis[i].y);
        if !start && !self.rings.is_empty() {
            // One channel's lagged sums recomputed exactly per sample, in turn.
            let c = self.lag_refresh % self.rings.len();
            let (older, newer) = self.rings[c].as_slices();
            self.lags[c] = LagSums::exact(older, newer);
            self.lag_refresh = self.lag_refresh.wrapping_add(1);
        }
    }

    /// Re-expresses one segment's deviations about its 10 s mean (`long_mean`) when that
    /// mean has moved more than [`REREFERENCE_RAD`] from their reference (one segment per
    /// sample, in turn).
    fn rereference_one(&mut self, lay: &V2Layout) {
        let Some(&s) = lay
            .styled_segments
            .get(self.reref_next % lay.styled_segments.len().max(1))
        else {
            return;
        };
        self.reref_next = self.reref_next.wrapping_add(1);
        let n = lay.n;
        let segs = lay.segments();
        if self.reference[s].angle_between(self.long_mean[s]) <= REREFERENCE_RAD {
            return;
        }
        self.reference[s] = self.long_mean[s];
        let Some(si) = lay.styled_index[s] else {
            return;
        };
        let inverse = self.reference[s].inverse();
        for c in si * 3..si * 3 + 3 {
            self.rings[c].clear();
        }
        for back in (0..n).rev() {
            let k = self.index_back(n, back);
            let v = log(inverse * self.local[k * segs + s]);
            for axis in 0..3 {
                self.rings[si * 3 + axis].push_overwrite(v[axis]);
            }
        }
        for c in si * 3..si * 3 + 3 {
            let (older, newer) = self.rings[c].as_slices();
            self.lags[c] = LagSums::exact(older, newer);
        }
    }

    /// Adds this sample's bone lengths to the medians; true when most bones jumped
    /// [`BONE_JUMP_FRAMES`] samples in a row.
    fn bones_jumped(&mut self, lay: &V2Layout, joints: &[Joint]) -> bool {
        let (mut measured, mut jumping) = (0usize, 0usize);
        for u in 0..lay.joints() {
            if !lay.rigid_bone[u] {
                continue;
            }
            let Some(len) = self.bone_length(lay, joints, u) else {
                continue;
            };
            let b = &self.bones[u];
            if b.count() < BONE_JUMP_MIN_SAMPLES {
                continue;
            }
            if let Some(m) = b.median() {
                measured += 1;
                if (len - m).abs() > BONE_JUMP * m {
                    jumping += 1;
                }
            }
        }
        if measured >= 4 && jumping * 2 > measured {
            self.jump_run += 1;
        } else {
            self.jump_run = 0;
        }
        self.jump_run >= BONE_JUMP_FRAMES
    }

    /// The distance of joint `u` to its carrier's joint when both are reliable, metres.
    fn bone_length(&self, lay: &V2Layout, joints: &[Joint], u: usize) -> Option<f64> {
        let carrier = lay.carrier_joint[u]?;
        if !joints[u].is_reliable() {
            return None;
        }
        let at = match carrier {
            Some(a) if joints[a].is_reliable() => self.positions[a],
            Some(_) => return None,
            None => {
                let (l, r) = lay.tree.hips;
                if !(joints[l].is_reliable() && joints[r].is_reliable()) {
                    return None;
                }
                pelvis_of(&lay.tree, &self.positions)
            }
        };
        Some(self.positions[u].distance(at))
    }

    fn update_bones(&mut self, lay: &V2Layout, joints: &[Joint]) {
        for u in 0..lay.joints() {
            if !lay.rigid_bone[u] {
                continue;
            }
            if let Some(len) = self.bone_length(lay, joints, u) {
                self.bones[u].push(len);
            }
        }
    }

    /// Moves each segment's reliability weight (and the body's, by its hips) one step
    /// toward 1 when its joints are reliable in this sample, toward 0 otherwise.
    fn update_weights(&mut self, lay: &V2Layout, joints: &[Joint], start: bool) {
        let ok = |j: Option<usize>| j.is_none_or(|j| joints[j].is_reliable());
        let step = lay.fade_step;
        for (s, deps) in lay.depends.iter().enumerate() {
            let good = deps.iter().all(|&j| ok(j));
            let w = &mut self.seg_weight[s];
            let target = if good { 1.0 } else { 0.0 };
            *w = if start {
                target
            } else if good {
                (*w + step).min(1.0)
            } else {
                (*w - step).max(0.0)
            };
        }
        let (l, r) = lay.tree.hips;
        let hips = ok(Some(l)) && ok(Some(r)) && ok(lay.tree.segments[0].joint);
        self.body_weight = if start {
            if hips { 1.0 } else { 0.0 }
        } else if hips {
            (self.body_weight + step).min(1.0)
        } else {
            (self.body_weight - step).max(0.0)
        };
    }

    /// The fade-in from pass-through while the window fills: a raised cosine over the
    /// first `n` samples.
    pub fn fade_in(&self, n: usize) -> f64 {
        let x = (self.samples as f64 / n as f64).min(1.0);
        0.5 - 0.5 * (std::f64::consts::PI * x).cos()
    }

    /// Whether anything is applied to the body (a style with chosen pairs).
    pub fn eff_any_styled(&self) -> bool {
        self.eff_any
    }

    /// Whether the body's hips are trusted enough to style it (its weight is above 0).
    pub fn hips_tracked(&self) -> bool {
        self.body_weight > 0.0
    }
}
