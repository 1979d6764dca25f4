//! Calibrate and recentre, per body, on demand: what the performer's controls ask for
//! ([`PerformerControls`]: keys, the OSC control port, the monitor page), what the process
//! thread measures and applies to the frames' world positions ([`Calibrator`]), and what
//! it publishes for the sinks, the status line and the page ([`BodyCalibration`]).
//!
//! - A calibration takes the next [`CALIBRATION_S`] of each body in view as its standing
//!   (or T-) pose: the floor is the median of its lowest foot (ankles and feet, tracked or
//!   inferred: the performer said they stand), the standing hip height the median of the
//!   pelvis above it, both as the tracker gives them (before the style stage, which holds
//!   a joint the tracker only infers where it was last tracked). From then on the world
//!   is lifted so that the floor is at y = 0.
//! - A recentre moves the origin under the pelvis where it is now (x and z).
//! - Both are cross-faded over [`FADE_S`] (smoothstep: no frame moves more than 1.5 ×
//!   the change × the frame period / the fade).
//!
//! Before the first command nothing is changed (the frames are left bit for bit as they
//! are), and the sinks keep their own floor and origin (measured over a body's first
//! frames); at the first calibration (recentre) their floor (origin) fades to the
//! world's, with the same fade as the world's, so that the avatar's hips move from the
//! old height to the new smoothly.

use super::smoothing::LiveSmoothing;
use crate::skeleton::{Body, KinectJoint, Skeleton};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering::Relaxed};

/// How long a calibration measures, seconds.
pub const CALIBRATION_S: f64 = 1.0;
/// How long a calibration's or recentre's change is cross-faded, seconds.
pub const FADE_S: f64 = 0.5;
/// Bodies followed at once (Kinect v2 tracks six).
pub const MAX_BODIES: usize = 8;
/// The most samples one calibration keeps (1 s at up to 128 Hz).
const MAX_SAMPLES: usize = 128;

/// The pose the performer holds while calibrating.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CalibrationPose {
    /// Standing straight, arms down.
    #[default]
    Stand,
    /// T-pose: arms out sideways.
    TPose,
}

impl CalibrationPose {
    /// `stand` or `tpose` (also `t-pose`, `t`), any case.
    pub fn from_name(name: &str) -> Option<CalibrationPose> {
        match name.trim().to_ascii_lowercase().as_str() {
            "stand" | "straight" | "a" => Some(CalibrationPose::Stand),
            "tpose" | "t-pose" | "t" => Some(CalibrationPose::TPose),
            _ => None,
        }
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            CalibrationPose::Stand => "stand",
            CalibrationPose::TPose => "tpose",
        }
    }
}

/// What a kept calibration holds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Kept {
    /// `stand` or `tpose`.
    #[serde(with = "pose_name")]
    pub pose: CalibrationPose,
    /// The floor, metres, in the tracker's world (y up).
    pub floor_y: f64,
    /// The pelvis above the floor standing, metres.
    pub hip_height_m: f64,
    /// The recentre's horizontal shift (x, z), metres; `None` without a recentre.
    pub shift: Option<[f64; 2]>,
}

mod pose_name {
    use super::CalibrationPose;
    pub fn serialize<S: serde::Serializer>(p: &CalibrationPose, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(p.name())
    }
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(
        d: D,
    ) -> Result<CalibrationPose, D::Error> {
        let name = <String as serde::Deserialize>::deserialize(d)?;
        CalibrationPose::from_name(&name).ok_or_else(|| {
            serde::de::Error::custom(format!("pose {name:?}: expected stand or tpose"))
        })
    }
}

/// A live request of the performer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PerformerCommand {
    /// Calibrate every body in view, holding this pose.
    Calibrate(CalibrationPose),
    /// Put the origin under every body in view.
    Recentre,
    /// Mirror on (true) or off.
    Mirror(bool),
    /// The smoothing knob, 0..1, for every target.
    Smoothing(f64),
    /// The One Euro filter's minimum cutoff, Hz, for every target.
    SmoothingCutoff(f64),
    /// The One Euro filter's beta, for every target.
    SmoothingBeta(f64),
}

impl std::fmt::Display for PerformerCommand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PerformerCommand::Calibrate(p) => write!(f, "calibrate ({})", p.name()),
            PerformerCommand::Recentre => f.write_str("recentre"),
            PerformerCommand::Mirror(true) => f.write_str("mirror on"),
            PerformerCommand::Mirror(false) => f.write_str("mirror off"),
            PerformerCommand::Smoothing(k) => write!(f, "smoothing {k:.2}"),
            PerformerCommand::SmoothingCutoff(hz) => write!(f, "smoothing min cutoff {hz} Hz"),
            PerformerCommand::SmoothingBeta(b) => write!(f, "smoothing beta {b}"),
        }
    }
}

/// A cross-fade in frame time (µs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fade {
    pub start_us: i64,
    pub duration_us: i64,
}

impl Fade {
    /// A fade starting at `start_us` over [`FADE_S`].
    pub fn from(start_us: i64) -> Fade {
        Fade {
            start_us,
            duration_us: (FADE_S * 1e6) as i64,
        }
    }

    /// How far it is at `t_us`, 0..1 (smoothstep).
    pub fn progress(&self, t_us: i64) -> f64 {
        if self.duration_us <= 0 {
            return if t_us >= self.start_us { 1.0 } else { 0.0 };
        }
        let s = ((t_us - self.start_us) as f64 / self.duration_us as f64).clamp(0.0, 1.0);
        s * s * (3.0 - 2.0 * s)
    }
}

/// One body's calibration as published for the sinks, the status line and the page.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyCalibration {
    pub body: u32,
    /// While measuring: the frame times it started and ends, µs.
    pub measuring: Option<(i64, i64)>,
    /// The pose of the last calibration asked for.
    pub pose: CalibrationPose,
    /// The world's first floor fade (the sinks' own floor fades out with it).
    pub floor_since: Option<Fade>,
    /// The world's first recentre fade (the sinks' own origin fades out with it).
    pub origin_since: Option<Fade>,
    /// The last calibration's fade, with the standing hip height before and after it
    /// (metres above the floor; before the first: `None`, the sink's own).
    pub hips: Option<(Fade, Option<f64>, f64)>,
    /// The floor the last calibration found, metres in the input's world.
    pub floor_y: Option<f64>,
    /// Calibrations done.
    pub done: u32,
}

impl BodyCalibration {
    /// How much of the sink's own floor is left at `t_us` (1 before the first
    /// calibration, 0 once its fade is over).
    pub fn own_floor_weight(&self, t_us: i64) -> f64 {
        self.floor_since.map_or(1.0, |f| 1.0 - f.progress(t_us))
    }

    /// How much of the sink's own origin is left at `t_us`.
    pub fn own_origin_weight(&self, t_us: i64) -> f64 {
        self.origin_since.map_or(1.0, |f| 1.0 - f.progress(t_us))
    }

    /// The standing hip height at `t_us`, metres: `own` (the sink's rest pose's) faded
    /// into the calibrated one; `own` before any calibration.
    pub fn hip_height(&self, own: f64, t_us: i64) -> f64 {
        match self.hips {
            None => own,
            Some((fade, before, after)) => {
                let before = before.unwrap_or(own);
                before + (after - before) * fade.progress(t_us)
            }
        }
    }
}

/// The performer's live controls, shared by whoever steers (keys, OSC, the page: they
/// set it, lock-free) and whoever applies them (the process thread's [`Calibrator`] and
/// mirror, the sinks: they read it each frame). The board is a small fixed table behind
/// a lock held only to copy a record in or out.
#[derive(Debug, Default)]
pub struct PerformerControls {
    calibrate: AtomicU64,
    pose: AtomicU8,
    recentre: AtomicU64,
    mirror: AtomicBool,
    board: Mutex<Board>,
    /// What every new body starts with (a kept calibration), if anything.
    start: Option<Kept>,
    /// The calibration to keep (the last one done, with the last recentre), and how many
    /// times it changed.
    latest: Mutex<Option<(u64, Kept)>>,
    /// The smoothing set live.
    pub smoothing: LiveSmoothing,
    /// The hands' states of the bodies in view.
    pub hands: super::fingers::HandBoard,
    /// The hand states the source reports itself (KinectV2-OSC's), if it does.
    pub source_hands: std::sync::Arc<super::fingers::SourceHands>,
    /// The targets' own `smoothing=` (the largest), before any live setting.
    configured_smoothing: f64,
}

/// What the process thread publishes.
#[derive(Debug, Clone, Copy, Default)]
pub struct Board {
    pub bodies: [Option<BodyCalibration>; MAX_BODIES],
    /// The time of the last frame processed, µs.
    pub now_us: i64,
}

impl PerformerControls {
    /// Controls with mirroring `mirror` at the start.
    pub fn new(mirror: bool) -> PerformerControls {
        let c = PerformerControls::default();
        c.mirror.store(mirror, Relaxed);
        c
    }

    /// The same controls, starting every new body with `kept` (`--calibration FILE`).
    pub fn with_start(mut self, kept: Option<Kept>) -> PerformerControls {
        self.start = kept;
        if let (Some(k), Ok(mut latest)) = (kept, self.latest.lock()) {
            *latest = Some((0, k));
        }
        self
    }

    /// The same controls, the targets being configured with `smoothing = k` (the largest).
    pub fn with_smoothing(mut self, k: f64) -> PerformerControls {
        self.configured_smoothing = k;
        self
    }

    /// The smoothing knob in effect (the live one, else the targets' own).
    pub fn smoothing_knob(&self) -> f64 {
        self.smoothing.knob().unwrap_or(self.configured_smoothing)
    }

    /// What the status line and the page say of the smoothing (nothing while off).
    pub fn smoothing_status(&self) -> String {
        self.smoothing.status(self.configured_smoothing)
    }

    /// The calibration to keep and its version (0: the one loaded at the start).
    pub fn latest(&self) -> Option<(u64, Kept)> {
        self.latest.lock().ok().and_then(|l| *l)
    }

    fn keep(&self, update: impl FnOnce(Option<Kept>) -> Option<Kept>) {
        if let Ok(mut latest) = self.latest.lock() {
            let version = latest.map_or(0, |(v, _)| v) + 1;
            if let Some(k) = update(latest.map(|(_, k)| k)) {
                *latest = Some((version, k));
            }
        }
    }

    /// Applies a command (from any of the three places).
    pub fn apply(&self, command: PerformerCommand) {
        match command {
            PerformerCommand::Calibrate(pose) => {
                self.pose.store(pose as u8, Relaxed);
                self.calibrate.fetch_add(1, Relaxed);
            }
            PerformerCommand::Recentre => {
                self.recentre.fetch_add(1, Relaxed);
            }
            PerformerCommand::Mirror(on) => self.mirror.store(on, Relaxed),
            PerformerCommand::Smoothing(k) => self.smoothing.set_knob(k),
            PerformerCommand::SmoothingCutoff(hz) => self.smoothing.set_min_cutoff(hz),
            PerformerCommand::SmoothingBeta(b) => self.smoothing.set_beta(b),
        }
    }

    /// Whether mirroring is on.
    pub fn mirrored(&self) -> bool {
        self.mirror.load(Relaxed)
    }

    /// Calibrations and recentres asked for so far, and the pose last asked for.
    fn requests(&self) -> (u64, u64, CalibrationPose) {
        let pose = if self.pose.load(Relaxed) == CalibrationPose::TPose as u8 {
            CalibrationPose::TPose
        } else {
            CalibrationPose::Stand
        };
        (
            self.calibrate.load(Relaxed),
            self.recentre.load(Relaxed),
            pose,
        )
    }

    /// A copy of the board.
    pub fn board(&self) -> Board {
        self.board.lock().map(|b| *b).unwrap_or_default()
    }

    /// The calibration of body `id`, if it has one.
    pub fn body(&self, id: u32) -> Option<BodyCalibration> {
        let board = self.board.lock().ok()?;
        board
            .bodies
            .iter()
            .flatten()
            .find(|b| b.body == id)
            .copied()
    }

    fn publish(&self, board: &Board) {
        if let Ok(mut b) = self.board.lock() {
            *b = *board;
        }
    }

    /// What the status line and the page say: `calibrating 0.6 s`, `calibrated: hips
    /// 0.80 m`, or nothing before any calibration.
    pub fn status(&self) -> String {
        let board = self.board();
        let mut measuring: Option<i64> = None;
        let mut done: Option<&BodyCalibration> = None;
        for b in board.bodies.iter().flatten() {
            if let Some((_, end)) = b.measuring {
                measuring = Some(measuring.map_or(end, |m: i64| m.max(end)));
            } else if b.done > 0 {
                done = Some(b);
            }
        }
        let mirror = if self.mirrored() { "mirrored" } else { "" };
        let calibration = match (measuring, done) {
            (Some(end), _) => format!(
                "calibrating {:.1} s",
                ((end - board.now_us) as f64 / 1e6).max(0.0)
            ),
            (None, Some(b)) => match b.hips {
                Some((_, _, h)) => format!("calibrated: hips {h:.2} m"),
                None => "calibrated".to_string(),
            },
            (None, None) => String::new(),
        };
        match (calibration.is_empty(), mirror.is_empty()) {
            (true, _) => mirror.to_string(),
            (false, true) => calibration,
            (false, false) => format!("{calibration}, {mirror}"),
        }
    }
}

/// Samples of one calibration (fixed size: no allocation).
#[derive(Debug, Clone, Copy)]
struct Samples {
    floor: [f64; MAX_SAMPLES],
    hips: [f64; MAX_SAMPLES],
    n: usize,
}

impl Default for Samples {
    fn default() -> Samples {
        Samples {
            floor: [0.0; MAX_SAMPLES],
            hips: [0.0; MAX_SAMPLES],
            n: 0,
        }
    }
}

/// The median of `v` (sorted in place).
fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_unstable_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// An offset moving from `from` to `to` over `fade`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Moving {
    from: DVec3,
    to: DVec3,
    fade: Fade,
}

impl Moving {
    fn at(&self, t_us: i64) -> DVec3 {
        self.from + (self.to - self.from) * self.fade.progress(t_us)
    }
}

/// One body's state on the process thread.
#[derive(Debug, Clone, Copy)]
struct Slot {
    record: BodyCalibration,
    samples: Samples,
    /// Vertical and horizontal world offsets.
    lift: Option<Moving>,
    shift: Option<Moving>,
    last_seen_us: i64,
}

/// Measures and applies calibrations and recentres (the process thread's part).
#[derive(Debug)]
pub struct Calibrator {
    pelvis: Option<usize>,
    feet: [Option<usize>; 4],
    slots: [Option<Slot>; MAX_BODIES],
    seen: (u64, u64),
    recentre_pending: bool,
    changed: bool,
    board: Board,
}

impl Calibrator {
    /// A calibrator for bodies of `skeleton`, starting from the requests `controls` has
    /// seen (a request made before the stream started is carried out at the first frame).
    pub fn new(skeleton: &Skeleton) -> Calibrator {
        let k = |j: KinectJoint| skeleton.kinect_index(j);
        Calibrator {
            pelvis: k(KinectJoint::SpineBase),
            feet: [
                k(KinectJoint::FootLeft),
                k(KinectJoint::FootRight),
                k(KinectJoint::AnkleLeft),
                k(KinectJoint::AnkleRight),
            ],
            slots: [None; MAX_BODIES],
            seen: (0, 0),
            recentre_pending: false,
            changed: false,
            board: Board::default(),
        }
    }

    /// The slot of body `id`, taking a free one (or the one seen longest ago) for a new
    /// body; `None` only with no slots at all.
    fn slot(&mut self, id: u32, now_us: i64, start: Option<Kept>) -> &mut Slot {
        let found = self
            .slots
            .iter()
            .position(|s| s.is_some_and(|s| s.record.body == id));
        let i = found.unwrap_or_else(|| {
            self.slots
                .iter()
                .position(Option::is_none)
                .unwrap_or_else(|| {
                    (0..MAX_BODIES)
                        .min_by_key(|&i| self.slots[i].map_or(i64::MIN, |s| s.last_seen_us))
                        .unwrap_or(0)
                })
        });
        if found.is_none() {
            // A new body (or one with a kept calibration) is published at once.
            self.changed |= start.is_some();
            let mut slot = Slot {
                record: BodyCalibration {
                    body: id,
                    ..BodyCalibration::default()
                },
                samples: Samples::default(),
                lift: None,
                shift: None,
                last_seen_us: now_us,
            };
            if let Some(k) = start {
                Self::start_with(&mut slot, &k, now_us);
            }
            self.slots[i] = Some(slot);
        }
        self.slots[i].as_mut().expect("filled above")
    }

    /// A new body starting with a kept calibration: in effect at once (no fade).
    fn start_with(slot: &mut Slot, k: &Kept, now_us: i64) {
        let done = Fade {
            start_us: now_us,
            duration_us: 0,
        };
        let held = |v: DVec3| Moving {
            from: v,
            to: v,
            fade: done,
        };
        slot.lift = Some(held(DVec3::new(0.0, -k.floor_y, 0.0)));
        let r = &mut slot.record;
        (r.floor_since, r.floor_y, r.pose, r.done) = (Some(done), Some(k.floor_y), k.pose, 1);
        r.hips = Some((done, None, k.hip_height_m));
        if let Some([x, z]) = k.shift {
            slot.shift = Some(held(DVec3::new(x, 0.0, z)));
            slot.record.origin_since = Some(done);
        }
    }

    /// The pelvis and the lowest foot of `body`, if both are there (any tracking state
    /// but "not tracked").
    fn measure(&self, body: &Body) -> Option<(DVec3, f64)> {
        let usable = |i: Option<usize>| {
            let j = body.joints.get(i?)?;
            (j.position.is_finite() && j.state != crate::skeleton::TrackingState::NotTracked)
                .then_some(j.position)
        };
        let pelvis = usable(self.pelvis)?;
        let lowest = self
            .feet
            .iter()
            .filter_map(|&f| usable(f).map(|p| p.y))
            .fold(f64::INFINITY, f64::min);
        lowest.is_finite().then_some((pelvis, lowest))
    }

    /// Takes the requests of `controls` and, while calibrating, samples the bodies as the
    /// stage gets them (the tracker's own feet, tracked or inferred: a stage may hold a
    /// joint it only infers where it was last tracked). Call before the stage, then
    /// [`Calibrator::apply`] after it. Allocation-free.
    pub fn observe(&mut self, controls: &PerformerControls, time_us: i64, bodies: &[Body]) {
        let (calibrate, recentre, pose) = controls.requests();
        let new_calibration = calibrate != self.seen.0;
        self.recentre_pending |= recentre != self.seen.1;
        self.seen = (calibrate, recentre);
        self.changed |= new_calibration;
        for body in bodies {
            let measured = self.measure(body);
            let slot = self.slot(body.id, time_us, controls.start);
            slot.last_seen_us = time_us;
            if new_calibration {
                slot.samples.n = 0;
                slot.record.pose = pose;
                slot.record.measuring = Some((time_us, time_us + (CALIBRATION_S * 1e6) as i64));
            }
            let finished = Self::sample(slot, measured, time_us).then_some(slot.record);
            if let Some(r) = finished {
                self.changed = true;
                if let (Some(floor_y), Some((_, _, hip_height_m))) = (r.floor_y, r.hips) {
                    controls.keep(|old| {
                        Some(Kept {
                            pose: r.pose,
                            floor_y,
                            hip_height_m,
                            shift: old.and_then(|o| o.shift),
                        })
                    });
                }
            }
        }
    }

    /// Carries out a pending recentre (under the pelvis as the stage made it) and applies
    /// the offsets to every body of the frame (in place, allocation-free; bodies without a
    /// calibration or recentre are left bit for bit), then publishes the board to
    /// `controls` when it changed.
    pub fn apply(&mut self, controls: &PerformerControls, time_us: i64, bodies: &mut [Body]) {
        let recentre = std::mem::take(&mut self.recentre_pending);
        self.changed |= recentre;
        for body in bodies.iter_mut() {
            let pelvis = self.measure(body).map(|(p, _)| p);
            let slot = self.slot(body.id, time_us, controls.start);
            if recentre && let Some(pelvis) = pelvis {
                let now = slot.shift.map_or(DVec3::ZERO, |m| m.at(time_us));
                let fade = Fade::from(time_us);
                slot.record.origin_since.get_or_insert(fade);
                let to = DVec3::new(-pelvis.x, 0.0, -pelvis.z);
                slot.shift = Some(Moving {
                    from: now,
                    to,
                    fade,
                });
                // Kept with the calibration it goes with (alone, it is not kept).
                controls.keep(|old| {
                    old.map(|o| Kept {
                        shift: Some([to.x, to.z]),
                        ..o
                    })
                });
            }
            let offset = slot.lift.map_or(DVec3::ZERO, |m| m.at(time_us))
                + slot.shift.map_or(DVec3::ZERO, |m| m.at(time_us));
            if slot.lift.is_some() || slot.shift.is_some() {
                for j in body.joints.iter_mut() {
                    j.position += offset;
                }
            }
        }
        self.board.now_us = time_us;
        let measuring = self
            .board
            .bodies
            .iter()
            .flatten()
            .any(|b| b.measuring.is_some());
        if std::mem::take(&mut self.changed) || measuring {
            for (out, slot) in self.board.bodies.iter_mut().zip(&self.slots) {
                *out = slot.map(|s| s.record);
            }
            controls.publish(&self.board);
        }
    }

    /// Takes one sample while measuring and finishes the calibration at its end; true
    /// when it finished.
    fn sample(slot: &mut Slot, measured: Option<(DVec3, f64)>, time_us: i64) -> bool {
        let Some((_, end)) = slot.record.measuring else {
            return false;
        };
        if let Some((pelvis, lowest)) = measured
            && slot.samples.n < MAX_SAMPLES
        {
            let n = slot.samples.n;
            slot.samples.floor[n] = lowest;
            slot.samples.hips[n] = pelvis.y - lowest;
            slot.samples.n += 1;
        }
        if time_us < end {
            return false;
        }
        slot.record.measuring = None;
        let n = slot.samples.n;
        let (Some(floor), Some(hips)) = (
            median(&mut slot.samples.floor[..n]),
            median(&mut slot.samples.hips[..n]),
        ) else {
            tracing::warn!(
                "calibrate: body {} showed no pelvis and foot during the calibration; nothing changed",
                slot.record.body
            );
            return true;
        };
        let fade = Fade::from(time_us);
        let now = slot.lift.map_or(DVec3::ZERO, |m| m.at(time_us));
        slot.lift = Some(Moving {
            from: now,
            to: DVec3::new(0.0, -floor, 0.0),
            fade,
        });
        let before = slot
            .record
            .hips
            .map(|(f, b, a)| b.map_or(a, |b| b + (a - b) * f.progress(time_us)));
        slot.record.hips = Some((fade, before, hips));
        slot.record.floor_since.get_or_insert(fade);
        slot.record.floor_y = Some(floor);
        slot.record.done += 1;
        tracing::info!(
            "calibrate: body {} done: floor at {floor:.3} m, hips {hips:.3} m above it ({} samples, {})",
            slot.record.body,
            n,
            slot.record.pose.name()
        );
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    fn body(id: u32, sk: &Skeleton, pelvis_y: f64, foot_y: f64, x: f64) -> Body {
        let mut joints = vec![Joint::tracked(DVec3::new(x, 0.0, 2.0)); sk.len()];
        let at = |k| sk.kinect_index(k).unwrap();
        joints[at(KinectJoint::SpineBase)].position.y = pelvis_y;
        for k in [KinectJoint::FootLeft, KinectJoint::FootRight] {
            joints[at(k)].position.y = foot_y;
        }
        Body { id, joints }
    }

    #[test]
    fn a_calibration_measures_a_second_then_fades_the_floor_to_zero() {
        let sk = Skeleton::kinect_v2();
        let controls = PerformerControls::new(false);
        let mut cal = Calibrator::new(&sk);
        let pelvis = sk.kinect_index(KinectJoint::SpineBase).unwrap();
        let mut bodies = vec![body(3, &sk, -0.47, -1.27, 0.3)];
        // Nothing asked: nothing changes, bit for bit.
        cal.observe(&controls, 0, &bodies);
        cal.apply(&controls, 0, &mut bodies);
        assert_eq!(bodies[0], body(3, &sk, -0.47, -1.27, 0.3));
        assert!(controls.status().is_empty());
        controls.apply(PerformerCommand::Calibrate(CalibrationPose::Stand));
        let mut last = None::<f64>;
        let mut max_step: f64 = 0.0;
        for k in 1..=60 {
            let t = k * 33_333;
            let mut b = vec![body(3, &sk, -0.47, -1.27, 0.3)];
            cal.observe(&controls, t, &b);
            cal.apply(&controls, t, &mut b);
            let y = b[0].joints[pelvis].position.y;
            if let Some(l) = last {
                max_step = max_step.max((y - l).abs());
            }
            last = Some(y);
            if k == 10 {
                assert!(
                    controls.status().starts_with("calibrating 0."),
                    "{}",
                    controls.status()
                );
            }
        }
        assert!((last.unwrap() - 0.80).abs() < 1e-9, "{last:?}");
        // 1.27 m over 0.5 s of smoothstep: at most 1.5 × 1.27 × (1/30) / 0.5 a frame.
        assert!(max_step <= 1.5 * 1.27 / 15.0 + 1e-9, "{max_step}");
        let rec = controls.body(3).unwrap();
        assert_eq!(rec.done, 1);
        assert!((rec.hip_height(0.9, 2_000_000) - 0.80).abs() < 1e-9);
        assert_eq!(controls.status(), "calibrated: hips 0.80 m");
        // A recentre puts the pelvis at the origin.
        controls.apply(PerformerCommand::Recentre);
        for k in 61..=90 {
            let mut b = vec![body(3, &sk, -0.47, -1.27, 0.3)];
            cal.observe(&controls, k * 33_333, &b);
            cal.apply(&controls, k * 33_333, &mut b);
            last = Some(b[0].joints[pelvis].position.x);
        }
        assert!(last.unwrap().abs() < 1e-9);
        assert!(controls.body(3).unwrap().origin_since.is_some());
    }
}
