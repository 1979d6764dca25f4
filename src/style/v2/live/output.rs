//! The output tap of the live engine v2: the styled rotations of the sample `o` before
//! the newest, forward kinematics with the performer's bone lengths, the wrists kept near
//! the performer's (the action kept), feet held in their contacts.

use crate::skeleton::Joint;
use crate::style::live::engine::{BodyEngine, TapTools};
use crate::style::live::predict::{AR_ORDER, PREDICTOR_REFIT, at};
use crate::style::live::tap_kernel::{KernelTools, apply_folded, fold_window};
use crate::style::live::window::{WindowPlan, WindowScratch, dot4, sum4};
use crate::style::v2::arms::{ARM_SLACK_M, LIMITED_ARM_SLACK_M, keep_arm};
use crate::style::v2::feet::{CONTACT_HEIGHT_M, CONTACT_SPEED_M_S, pull_ankle};
use crate::style::v2::live::V2Layout;
use crate::style::v2::live::track::V2Track;
use crate::style::v2::pose::{exp, pelvis_of, place_joints};
use glam::{DQuat, DVec3};
use ringbuf::traits::Consumer;

/// Output samples over which a foot's hold blends out after its contact.
const FOOT_BLEND_SAMPLES: usize = 6;

/// Engine v2 in a body slot of the live machinery: each record the slot keeps goes to
/// [`V2Track::push`], its output is [`V2Track::output`] with the arms kept.
impl BodyEngine for V2Track {
    type Layout = V2Layout;

    fn new(layout: &V2Layout) -> V2Track {
        V2Track::new(layout)
    }

    fn push(&mut self, layout: &V2Layout, record: &[Joint], start: bool) -> bool {
        V2Track::push(self, layout, record, start)
    }

    fn output(
        &mut self,
        layout: &V2Layout,
        tools: TapTools<'_>,
        o: usize,
        record: &[Joint],
        out: &mut [Joint],
    ) {
        V2Track::output(self, layout, tools, o, record, out);
        self.keep_arms(layout, record, out, ARM_SLACK_M);
    }

    fn after_turn_limit(&mut self, layout: &V2Layout, record: &[Joint], out: &mut [Joint]) {
        self.keep_arms(layout, record, out, LIMITED_ARM_SLACK_M);
    }

    fn release(&mut self) {
        V2Track::release(self);
    }
}

impl V2Track {
    /// Keeps each wrist of `out` within `slack_m` of `rec`'s: the action stays the action.
    /// Run with `ARM_SLACK_M` before the slot's turn limit (an elbow the IK swings round
    /// is slowed like any other turn) and with `LIMITED_ARM_SLACK_M` after it (a slowed
    /// turn may leave a wrist behind; only a wrist left further is moved).
    fn keep_arms(&mut self, l: &V2Layout, rec: &[Joint], out: &mut [Joint], slack_m: f64) {
        for (p, o) in self.arm_positions.iter_mut().zip(out.iter()) {
            *p = o.position;
        }
        let mut moved = false;
        for arm in &l.arms {
            let reach = rec[arm.ankle].position - rec[arm.hip].position;
            moved |= keep_arm(&mut self.arm_positions, arm, reach, slack_m);
        }
        if moved {
            for (o, p) in out.iter_mut().zip(&self.arm_positions) {
                o.position = *p;
            }
        }
    }
}

impl V2Track {
    /// The body's output for the sample `o` before the newest into `out`, from the
    /// slot's record of that sample `rec` (states, confidences; unreliable joints held).
    /// With nothing to apply it is `rec` exactly. Returns true when styled.
    pub fn output(
        &mut self,
        lay: &V2Layout,
        tools: TapTools<'_>,
        o: usize,
        rec: &[Joint],
        out: &mut [Joint],
    ) -> bool {
        out.copy_from_slice(rec);
        if !self.eff_any {
            return false;
        }
        let fade = self.fade_in(lay.n) * self.body_weight;
        if fade <= 0.0 {
            return false;
        }
        let ti = self.index_back(lay.n, o);
        self.dynamics(lay, tools, o);
        self.styled_locals(lay, o, ti, fade);
        self.forward(lay, ti, rec, fade);
        for arm in &lay.arms {
            let reach = rec[arm.ankle].position - rec[arm.hip].position;
            keep_arm(&mut self.positions, arm, reach, ARM_SLACK_M);
        }
        self.plant_feet(lay, o, ti, rec);
        for (j, p) in out.iter_mut().zip(&self.positions) {
            j.position = *p;
            j.orientation = None;
        }
        true
    }

    /// Per channel the change the gains make at the tap, into `self.change`: a dot
    /// product with the channel's tap kernel (remade when the gains change), or for a
    /// window without kernels the transform of the window.
    fn dynamics(&mut self, lay: &V2Layout, tools: TapTools<'_>, o: usize) {
        let TapTools {
            plan,
            scratch,
            kernels,
        } = tools;
        if plan.predicted(o) > 0 && self.since_fit >= PREDICTOR_REFIT {
            // One predictor for the body, from the channels the style changes.
            self.since_fit = 0;
            self.fold_dirty = true;
            self.predictor.clear();
            let mut r = [0.0; AR_ORDER + 1];
            for c in 0..lay.channel_count() {
                if self.channel_on[c] {
                    let (older, newer) = self.rings[c].as_slices();
                    self.lags[c].autocorrelation(older, newer, &mut r);
                    self.predictor.add(&r);
                }
            }
            self.predictor.solve();
        }
        if let Some(tools) = kernels {
            self.kernel_dynamics(lay, plan, scratch, tools, o);
            return;
        }
        let bins = lay.bins;
        for c in 0..lay.channel_count() {
            self.change[c] = 0.0;
            if !self.channel_on[c] {
                continue;
            }
            let (older, newer) = self.rings[c].as_slices();
            if plan
                .analyse(older, newer, o, &self.predictor, scratch)
                .is_err()
            {
                continue;
            }
            plan.project_tap(o, scratch);
            let row = &self.gm1[c * bins..(c + 1) * bins];
            for (p, g) in scratch.at_tap.iter_mut().zip(row) {
                *p *= g;
            }
            scratch.at_tap[0] = 0.0;
            self.change[c] = sum4(&scratch.at_tap[..bins]) as f64;
        }
    }

    /// [`V2Track::dynamics`] by tap kernels.
    fn kernel_dynamics(
        &mut self,
        lay: &V2Layout,
        plan: &WindowPlan,
        scratch: &mut WindowScratch,
        tools: &mut KernelTools,
        o: usize,
    ) {
        let (n, bins) = (lay.n, lay.bins);
        let remake = self.kernel_dirty || self.kernel_offset != o;
        let refold = remake || self.fold_dirty;
        self.kernel_dirty = false;
        self.fold_dirty = false;
        self.kernel_offset = o;
        for c in 0..lay.channel_count() {
            self.change[c] = 0.0;
            if !self.channel_on[c] {
                continue;
            }
            let kernel = &mut self.kernels[c * n..(c + 1) * n];
            if remake
                && tools
                    .kernel_into(plan, o, &self.gm1[c * bins..(c + 1) * bins], kernel)
                    .is_err()
            {
                kernel.fill(0.0);
            }
            let folded = &mut self.folded[c * n..(c + 1) * n];
            if refold {
                self.folded_ok[c] = fold_window(plan, o, kernel, &self.predictor, folded);
            }
            let (older, newer) = self.rings[c].as_slices();
            if self.folded_ok[c] {
                self.change[c] = apply_folded(older, newer, folded);
                continue;
            }
            if plan
                .fill_unweighted(older, newer, o, &self.predictor, &mut scratch.input)
                .is_err()
            {
                continue;
            }
            self.change[c] = dot4(&scratch.input[..n], kernel) as f64;
        }
    }

    /// The styled local rotation of every segment at ring index `ti` into
    /// `self.out_local`: the mean turned by the posture delta (body frame), times the
    /// deviation changed by the dynamics, each weighted by the segment's reliability.
    fn styled_locals(&mut self, lay: &V2Layout, o: usize, ti: usize, fade: f64) {
        let segs = lay.segments();
        let n = lay.n;
        for (s, seg) in lay.tree.segments.iter().enumerate() {
            let w = fade * self.seg_weight[s];
            let m = self.long_mean[s];
            let b = match seg.parent {
                Some(p) => self.body_mean[p] * m,
                None => m,
            };
            self.body_mean[s] = b;
            let delta = lay.styled_index[s]
                .map(|si| self.eff_delta[si])
                .unwrap_or(DVec3::ZERO);
            let parent_turned = seg.parent.map(|p| self.turned_body[p]);
            let turned = if delta != DVec3::ZERO {
                (exp(delta * w) * b).normalize()
            } else {
                match parent_turned {
                    Some(pt) => pt * m,
                    None => m,
                }
            };
            self.turned_body[s] = turned;
            // T_s = (B'_parent⁻¹ B'_s) M_s⁻¹: the local mean's turn.
            let local_turned = match parent_turned {
                Some(pt) => pt.inverse() * turned,
                None => turned,
            };
            let turn = (local_turned * m.inverse()).normalize();
            let l_in = self.local[ti * segs + s];
            self.out_local[s] = match lay.styled_index[s] {
                Some(si) => {
                    let tap = n - 1 - o.min(n - 1);
                    let mut v = DVec3::ZERO;
                    for axis in 0..3 {
                        let c = si * 3 + axis;
                        let (older, newer) = self.rings[c].as_slices();
                        v[axis] = at(older, newer, tap) + w * self.change[c];
                    }
                    (turn * self.reference[s] * exp(v)).normalize()
                }
                None => (turn * l_in).normalize(),
            };
        }
    }

    /// Forward kinematics at ring index `ti`: input globals (for the offsets), output
    /// globals, offsets with the bones' median lengths, the pelvis moved by the height
    /// channel and offset; joint positions into `self.positions`.
    fn forward(&mut self, lay: &V2Layout, ti: usize, rec: &[Joint], fade: f64) {
        let segs = lay.segments();
        let heading = DQuat::from_rotation_y(self.heading[ti]);
        for (s, seg) in lay.tree.segments.iter().enumerate() {
            let l_in = self.local[ti * segs + s];
            let (gi, go) = match seg.parent {
                Some(p) => (
                    self.in_global[p] * l_in,
                    self.out_global[p] * self.out_local[s],
                ),
                None => (heading * l_in, heading * self.out_local[s]),
            };
            self.in_global[s] = gi;
            self.out_global[s] = go;
        }
        for (u, p) in self.positions.iter_mut().enumerate() {
            *p = rec[u].position;
        }
        let pelvis_in = pelvis_of(&lay.tree, &self.positions);
        for u in 0..lay.joints() {
            self.offsets[u] = match (lay.tree.carriers[u], lay.carrier_joint[u]) {
                (Some(a), Some(carrier)) => {
                    let at = match carrier {
                        Some(j) => self.positions[j],
                        None => pelvis_in,
                    };
                    let v = self.in_global[a].inverse() * (self.positions[u] - at);
                    match (self.bones[u].median(), v.try_normalize()) {
                        (Some(len), Some(dir)) => dir * len,
                        _ => v,
                    }
                }
                _ => self.positions[u],
            };
        }
        let hc = lay.height_channel();
        let lift = fade * self.change[hc] + fade * self.eff_height_m;
        let pelvis = self.pelvis[ti] + DVec3::Y * lift;
        place_joints(
            &lay.tree,
            &self.offsets,
            pelvis,
            &self.out_global,
            &mut self.positions,
        );
    }

    /// Holds each foot where it touched down while the input's foot is in contact (low
    /// and slow at the tap), by two-bone IK on the output, blending out after.
    fn plant_feet(&mut self, lay: &V2Layout, o: usize, ti: usize, rec: &[Joint]) {
        let n = lay.n;
        let floor = self.floor.iter().copied().fold(f64::INFINITY, f64::min);
        for (k, leg) in lay.legs.iter().take(2).enumerate() {
            let a = self.ankles[ti][k];
            let speed = if o >= 1 {
                let next = self.ankles[self.index_back(n, o - 1)][k];
                let prev = self.ankles[self.index_back(n, o + 1)][k];
                horizontal(next - prev) * lay.rate_hz * 0.5
            } else {
                horizontal(a - self.ankles[self.index_back(n, 1)][k]) * lay.rate_hz
            };
            let on = rec[leg.ankle].is_reliable()
                && a.y - floor <= CONTACT_HEIGHT_M
                && speed <= CONTACT_SPEED_M_S;
            let state = &mut self.feet[k];
            let w = if on {
                if !state.on {
                    state.pin = self.positions[leg.ankle];
                }
                state.on = true;
                state.since_off = 0;
                1.0
            } else {
                if state.on {
                    state.on = false;
                    state.since_off = 0;
                }
                state.since_off = state.since_off.saturating_add(1);
                if state.since_off > FOOT_BLEND_SAMPLES {
                    continue;
                }
                1.0 - state.since_off as f64 / (FOOT_BLEND_SAMPLES + 1) as f64
            };
            pull_ankle(&mut self.positions, leg, state.pin, w);
        }
    }
}

fn horizontal(v: DVec3) -> f64 {
    (v.x * v.x + v.z * v.z).sqrt()
}
