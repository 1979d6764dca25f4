//! Hands and fingers: each hand's state (open, closed, lasso) and the finger curls a VMC
//! receiver poses the avatar's fingers with (`LeftThumbProximal` … `RightLittleDistal`,
//! Unity's HumanBodyBones).
//!
//! The state comes from the tracker's joints as the stage gets them (before the style: a
//! style never changes a hand's state): where Kinect tracks the hand and its tip, a hand
//! whose tip comes within [`CLOSE_BELOW_M`] of the hand's centre closes (a fist) and opens
//! again beyond [`OPEN_ABOVE_M`] (open hands measure 7–9 cm on the bundled recordings,
//! fists 3–4.5 cm); while the tip is not tracked, the last state holds. Lasso (index and
//! middle out) is a state only a source that reports hand states gives. The curls follow
//! the state at most [`CURL_STEP`] a frame (open to closed in 4 frames).

use crate::skeleton::{Body, KinectJoint, Skeleton, TrackingState};
use glam::{DQuat, DVec3};
use std::sync::Mutex;

/// Which sources give hand states, as `moodcast devices` says it.
pub const SOURCES_OF_HAND_STATES: &str = "hand states (VMC fingers, vmc.fingers = true): KinectV2-OSC sends them (/bodies/{id}/hands/...); Kinect v2 CSV and .mcr recordings give HandTip, from which open and closed are read; NiTE2 (--source kinect) and BVH give neither, so their hands stay open";

/// A hand closes when its tip comes this near the hand's centre, metres.
pub const CLOSE_BELOW_M: f64 = 0.045;
/// A closed hand opens when its tip is this far from the hand's centre, metres.
pub const OPEN_ABOVE_M: f64 = 0.06;
/// The largest change of a finger's curl per frame (0 open .. 1 closed).
pub const CURL_STEP: f64 = 0.25;
/// Bodies followed at once.
const BODIES: usize = 8;

/// What a hand does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HandState {
    #[default]
    Open,
    /// A fist.
    Closed,
    /// Index and middle finger out, the others closed.
    Lasso,
}

impl HandState {
    /// The curl of each finger (thumb, index, middle, ring, little), 0 open .. 1 closed.
    pub fn curls(self) -> [f64; 5] {
        match self {
            HandState::Open => [0.0; 5],
            HandState::Closed => [1.0; 5],
            HandState::Lasso => [1.0, 0.0, 0.0, 1.0, 1.0],
        }
    }
}

/// The fingers, thumb first, and their three segments, as HumanBodyBones names them.
pub const FINGERS: [&str; 5] = ["Thumb", "Index", "Middle", "Ring", "Little"];
/// The segments of a finger, from the hand out.
pub const SEGMENTS: [&str; 3] = ["Proximal", "Intermediate", "Distal"];

/// The 30 finger bones' names, left hand first (`LeftThumbProximal`, ...).
pub fn bone_names() -> Vec<String> {
    let mut out = Vec::with_capacity(30);
    for side in ["Left", "Right"] {
        for f in FINGERS {
            for s in SEGMENTS {
                out.push(format!("{side}{f}{s}"));
            }
        }
    }
    out
}

/// Each segment's bend when closed, radians (fingers; the thumb's are smaller).
const FINGER_BEND: [f64; 3] = [75.0, 95.0, 65.0];
const THUMB_BEND: [f64; 3] = [35.0, 30.0, 45.0];

/// The local rotations (Unity axes, relative to the T-pose, palms down) of one hand's 15
/// finger bones (`side` 0 left, 1 right) for `curls`: the fingers bend down about the
/// forward axis, the thumb folds under the palm about the arm's axis; the right hand is
/// the left one mirrored.
pub fn finger_rotations(side: usize, curls: &[f64; 5]) -> [DQuat; 15] {
    let mut out = [DQuat::IDENTITY; 15];
    let out_x = if side == 0 { 1.0 } else { -1.0 };
    for (f, curl) in curls.iter().enumerate() {
        let (axis, bends) = if f == 0 {
            (DVec3::X, THUMB_BEND)
        } else {
            (DVec3::Z * out_x, FINGER_BEND)
        };
        for (s, bend) in bends.iter().enumerate() {
            out[f * 3 + s] = DQuat::from_axis_angle(axis, curl.clamp(0.0, 1.0) * bend.to_radians());
        }
    }
    out
}

/// The local positions (Unity axes, metres) of one hand's 15 finger bones: proximals
/// spread across the hand's end, each next segment further along the finger.
pub fn finger_positions(side: usize) -> [DVec3; 15] {
    let along = if side == 0 { -1.0 } else { 1.0 };
    // Across the hand (+Z: the thumb's side for a palm-down T-pose).
    let spread = [0.03, 0.025, 0.008, -0.01, -0.027];
    let reach = [0.03, 0.085, 0.09, 0.085, 0.075];
    let lengths = [
        [0.0, 0.035, 0.03],
        [0.0, 0.04, 0.025],
        [0.0, 0.045, 0.028],
        [0.0, 0.04, 0.026],
        [0.0, 0.03, 0.022],
    ];
    let mut out = [DVec3::ZERO; 15];
    for f in 0..5 {
        out[f * 3] = DVec3::new(along * reach[f], -0.01, spread[f]);
        for s in 1..3 {
            out[f * 3 + s] = DVec3::new(along * lengths[f][s], 0.0, 0.0);
        }
    }
    out
}

/// Each finger's curl, following a hand's state at most [`CURL_STEP`] a frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Curls(pub [f64; 5]);

impl Curls {
    /// One frame toward `state`.
    pub fn follow(&mut self, state: HandState) {
        for (c, want) in self.0.iter_mut().zip(state.curls()) {
            *c += (want - *c).clamp(-CURL_STEP, CURL_STEP);
        }
    }
}

/// The hands' joints of a skeleton (left, right): hand, tip.
#[derive(Debug, Clone, Copy)]
struct HandJoints {
    hand: [Option<usize>; 2],
    tip: [Option<usize>; 2],
}

/// What a source said of a body's hands (left, right), if anything.
type Reported = [Option<HandState>; 2];

/// Hand states a source reports itself (KinectV2-OSC's `/bodies/{id}/hands/{Left|Right}
/// s state s confidence`), by body: the capture thread writes them as they come, the
/// process thread reads them (the lock only copies a record). They take precedence over
/// what the joints show.
#[derive(Debug, Default)]
pub struct SourceHands {
    states: Mutex<[Option<(u32, Reported)>; BODIES]>,
}

impl SourceHands {
    /// Body `id`'s `side` (0 left, 1 right) is in `state` (as the source names it: its
    /// left is the performer's left).
    pub fn report(&self, id: u32, side: usize, state: HandState) {
        let Ok(mut states) = self.states.lock() else {
            return;
        };
        let i = states
            .iter()
            .position(|s| s.is_some_and(|(b, _)| b == id))
            .or_else(|| states.iter().position(Option::is_none))
            .unwrap_or(0);
        let mut hands = match states[i] {
            Some((b, h)) if b == id => h,
            _ => [None; 2],
        };
        if let Some(h) = hands.get_mut(side) {
            *h = Some(state);
        }
        states[i] = Some((id, hands));
    }

    /// What the source last said of body `id`'s hands.
    pub fn of(&self, id: u32) -> [Option<HandState>; 2] {
        self.states
            .lock()
            .ok()
            .and_then(|s| s.iter().flatten().find(|(b, _)| *b == id).map(|(_, h)| *h))
            .unwrap_or([None; 2])
    }
}

/// Frames of hand states the board keeps (the sinks run up to a queue behind the
/// process thread: 8 frames by default).
const HISTORY: usize = 64;

/// The hands' states of the bodies in view, by frame time, as read from the tracker's
/// joints (the process thread writes them, the sinks read the entry of the frame they
/// send; the lock only copies a record).
#[derive(Debug)]
pub struct HandBoard {
    /// A ring of (frame time, the table of that frame), and where the next one goes.
    frames: Mutex<([(i64, Table); HISTORY], usize)>,
}

impl Default for HandBoard {
    fn default() -> HandBoard {
        HandBoard {
            frames: Mutex::new(([(i64::MIN, [None; BODIES]); HISTORY], 0)),
        }
    }
}

impl HandBoard {
    /// The states (left, right) of body `id` in the frame of `time_us` (the latest one
    /// published at or before it; the oldest kept if all are later), if it was seen.
    pub fn of(&self, id: u32, time_us: i64) -> Option<[HandState; 2]> {
        let frames = self.frames.lock().ok()?;
        let ring = &frames.0;
        let known = || ring.iter().filter(|(t, _)| *t != i64::MIN);
        let (_, table) = known()
            .filter(|(t, _)| *t <= time_us)
            .max_by_key(|(t, _)| *t)
            .or_else(|| known().min_by_key(|(t, _)| *t))?;
        table
            .iter()
            .flatten()
            .find(|(b, _)| *b == id)
            .map(|(_, s)| *s)
    }

    fn publish(&self, time_us: i64, table: &Table) {
        if let Ok(mut frames) = self.frames.lock() {
            let (ring, next) = &mut *frames;
            ring[*next] = (time_us, *table);
            *next = (*next + 1) % HISTORY;
        }
    }
}

/// The hands of every body in view in one frame.
type Table = [Option<(u32, [HandState; 2])>; BODIES];

/// Reads the hands' states from the bodies' joints (allocation-free after the start).
#[derive(Debug, Clone)]
pub struct HandReader {
    joints: HandJoints,
    last: Table,
    /// The last `delay + 1` frames' tables (a ring), so that the states published go with
    /// the motion the stage sends (it shows the motion of `delay` frames ago).
    history: Vec<Table>,
    next: usize,
}

impl HandReader {
    /// A reader for bodies of `skeleton` (without hand tips: every hand stays open),
    /// publishing each state `delay` frames after it read it (the stage's delay).
    pub fn new(skeleton: &Skeleton, delay: usize) -> HandReader {
        let k = |j: KinectJoint| skeleton.kinect_index(j);
        HandReader {
            joints: HandJoints {
                hand: [k(KinectJoint::HandLeft), k(KinectJoint::HandRight)],
                tip: [k(KinectJoint::HandTipLeft), k(KinectJoint::HandTipRight)],
            },
            last: [None; BODIES],
            history: vec![[None; BODIES]; delay.min(1024) + 1],
            next: 0,
        }
    }

    /// The tip's distance from the hand's centre on `side`, when both are tracked.
    fn reach(&self, body: &Body, side: usize) -> Option<f64> {
        let tracked = |i: Option<usize>| {
            let j = body.joints.get(i?)?;
            (j.state == TrackingState::Tracked && j.position.is_finite()).then_some(j.position)
        };
        Some((tracked(self.joints.tip[side])? - tracked(self.joints.hand[side])?).length())
    }

    /// Reads every body's hands (call before the stage): what `reported` says (the
    /// source's own states), else what the joints show.
    pub fn read(&mut self, bodies: &[Body], reported: &SourceHands) {
        for body in bodies {
            let i = self
                .last
                .iter()
                .position(|s| s.is_some_and(|(b, _)| b == body.id))
                .or_else(|| self.last.iter().position(Option::is_none))
                .unwrap_or(0);
            let mut hands = match self.last[i] {
                Some((b, h)) if b == body.id => h,
                _ => [HandState::Open; 2],
            };
            let said = reported.of(body.id);
            for (side, hand) in hands.iter_mut().enumerate() {
                if let Some(state) = said[side] {
                    *hand = state;
                    continue;
                }
                *hand = match (self.reach(body, side), *hand) {
                    (Some(d), HandState::Open) if d < CLOSE_BELOW_M => HandState::Closed,
                    (Some(d), HandState::Closed) if d > OPEN_ABOVE_M => HandState::Open,
                    (_, held) => held,
                };
            }
            self.last[i] = Some((body.id, hands));
        }
    }

    /// Publishes to `board`, for the frame of `time_us` the stage just made, the hands
    /// read `delay` frames before (the motion that frame shows).
    pub fn publish(&mut self, board: &HandBoard, time_us: i64) {
        let n = self.history.len();
        self.history[self.next] = self.last;
        let then = self.history[(self.next + 1) % n];
        self.next = (self.next + 1) % n;
        board.publish(time_us, &then);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    #[test]
    fn a_hand_closes_and_opens_with_hysteresis_and_the_curls_follow_in_four_frames() {
        let sk = Skeleton::kinect_v2();
        let (left_tip, tip) = (
            sk.kinect_index(KinectJoint::HandTipLeft).unwrap(),
            sk.kinect_index(KinectJoint::HandTipRight).unwrap(),
        );
        let body = |reach: f64| {
            let mut joints = vec![Joint::tracked(DVec3::ZERO); sk.len()];
            joints[tip].position = DVec3::new(reach, 0.0, 0.0);
            joints[left_tip].position = DVec3::new(0.08, 0.0, 0.0);
            Body { id: 4, joints }
        };
        let board = HandBoard::default();
        let mut reader = HandReader::new(&sk, 0);
        let mut seen = Vec::new();
        for reach in [0.08, 0.05, 0.04, 0.05, 0.059, 0.07, 0.08] {
            reader.read(&[body(reach)], &SourceHands::default());
            let t = seen.len() as i64;
            reader.publish(&board, t);
            seen.push(board.of(4, t).unwrap()[1]);
        }
        use HandState::{Closed, Open};
        assert_eq!(seen, [Open, Open, Closed, Closed, Closed, Open, Open]);
        assert_eq!(board.of(4, 6).unwrap()[0], Open);
        // An earlier frame's entry is still there.
        assert_eq!(board.of(4, 2).unwrap()[1], Closed);
        let mut c = Curls::default();
        for _ in 0..4 {
            c.follow(Closed);
        }
        assert_eq!(c.0, [1.0; 5]);
        c.follow(HandState::Lasso);
        assert_eq!(c.0, [1.0, 0.75, 0.75, 1.0, 1.0]);
        let names = bone_names();
        assert_eq!(
            (names[0].as_str(), names[29].as_str()),
            ("LeftThumbProximal", "RightLittleDistal")
        );
        // The right hand is the left one mirrored: (x, -y, -z, w).
        let (l, r) = (
            finger_rotations(0, &[0.7; 5]),
            finger_rotations(1, &[0.7; 5]),
        );
        for (a, b) in l.iter().zip(&r) {
            assert!((a.length() - 1.0).abs() < 1e-12);
            assert!((*b - DQuat::from_xyzw(a.x, -a.y, -a.z, a.w)).length() < 1e-12);
        }
    }
}
