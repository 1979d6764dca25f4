//! The rest pose measured from the performer ([`RestEstimator`]), the legs held in it,
//! and whether they are tracked.

use super::positions::KinectPositions;
use super::rig::{RIG, RIG_JOINT_COUNT, Rest, RestPose, RigJoint};
use super::solve::{RigPose, solve};
use crate::skeleton::KinectJoint as K;
use glam::{DQuat, DVec3};

/// Leg joints of the rig (thighs, shins, feet, toes), left then right.
pub const LEG_JOINTS: [usize; 8] = [2, 3, 4, 5, 7, 8, 9, 10];

/// True when at least 3 of the 4 knees and ankles are tracked (not inferred) this frame.
pub fn legs_tracked(positions: &KinectPositions) -> bool {
    [K::KneeLeft, K::KneeRight, K::AnkleLeft, K::AnkleRight]
        .iter()
        .filter(|&&k| positions.tracked(k))
        .count()
        >= 3
}

/// True when the pelvis is tracked (not inferred) this frame: SpineBase, or both hips
/// (a skeleton without SpineBase derives it from them).
pub fn pelvis_tracked(positions: &KinectPositions) -> bool {
    positions.is_reliable(K::SpineBase)
}

/// Frames the legs must be tracked in a row before a held rest pose lets go of them
/// (0.5 s of Kinect v2).
pub const LEGS_TRACKED_FRAMES: u32 = 15;

/// Puts the legs of `pose` in their rest pose below the pelvis: straight down, turned
/// with the pelvis' heading (its yaw alone, so that a performer leaning forward does not
/// swing the legs back).
pub fn hold_legs(pose: &mut RigPose) {
    let right = pose.global[0] * DVec3::X;
    let yaw = if right.x.abs() + right.z.abs() > 1e-9 {
        // The heading that takes +X (the hip line at rest) onto the hip line's horizontal part.
        DQuat::from_rotation_y((-right.z).atan2(right.x))
    } else {
        DQuat::IDENTITY
    };
    for j in LEG_JOINTS {
        pose.global[j] = yaw;
    }
    pose.recompute_locals();
}

/// Height of the pelvis above the soles in the rest pose (legs straight), metres.
pub fn rest_hip_height(rest: &RestPose) -> f64 {
    -rest.positions().iter().map(|q| q.y).fold(0.0, f64::min)
}

/// Collects bone lengths, measured rest directions and the floor over frames, and gives
/// their medians ([`RestEstimator::estimate`]).
#[derive(Debug, Clone)]
pub struct RestEstimator {
    capacity: usize,
    /// Per joint: segment length samples (tracked endpoints only).
    lengths: Vec<Vec<f64>>,
    /// Same, with inferred endpoints (used when a segment was never seen tracked).
    lengths_any: Vec<Vec<f64>>,
    /// Per measured joint: the segment in its parent's frame, x/y/z samples.
    directions: Vec<[Vec<f64>; 3]>,
    floor: Vec<f64>,
    frames: usize,
    scratch: Vec<f64>,
}

impl RestEstimator {
    /// An estimator that keeps at most `max_frames` frames of samples (later frames are
    /// ignored, so live streams settle after their first seconds).
    pub fn new(max_frames: usize) -> RestEstimator {
        let cap = max_frames.clamp(1, 1 << 20);
        let pre = cap.min(512);
        let mk = || Vec::with_capacity(pre);
        RestEstimator {
            capacity: cap,
            lengths: (0..RIG_JOINT_COUNT).map(|_| mk()).collect(),
            lengths_any: (0..RIG_JOINT_COUNT).map(|_| mk()).collect(),
            directions: (0..RIG_JOINT_COUNT).map(|_| [mk(), mk(), mk()]).collect(),
            floor: mk(),
            frames: 0,
            scratch: Vec::with_capacity(pre),
        }
    }

    /// Forgets every sample (keeping the buffers: no allocation).
    pub fn clear(&mut self) {
        for v in self.lengths.iter_mut().chain(self.lengths_any.iter_mut()) {
            v.clear();
        }
        for d in self.directions.iter_mut() {
            for v in d.iter_mut() {
                v.clear();
            }
        }
        self.floor.clear();
        self.frames = 0;
    }

    /// Frames taken so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// True once `max_frames` frames have been taken.
    pub fn is_full(&self) -> bool {
        self.frames >= self.capacity
    }

    /// Takes one frame's measurements (ignored once full).
    pub fn add(&mut self, positions: &KinectPositions) {
        if self.is_full() {
            return;
        }
        self.frames += 1;
        let pose = solve(positions, &RestPose::default());
        for j in RigJoint::all() {
            let def = &RIG[j.0];
            let (Some(a), Some(b)) = (j.segment_start(), def.aim) else {
                continue;
            };
            let Some(seg) = positions.segment(a, b) else {
                continue;
            };
            let tracked = positions.tracked(a) && positions.tracked(b);
            self.lengths_any[j.0].push(seg.length());
            if tracked {
                self.lengths[j.0].push(seg.length());
                if let (Rest::Measured(_), Some(p)) = (def.rest, j.parent()) {
                    let local = pose.global[p.0].inverse() * seg.normalize();
                    for (axis, samples) in self.directions[j.0].iter_mut().enumerate() {
                        samples.push(local[axis]);
                    }
                }
            }
        }
        let feet = [K::FootLeft, K::FootRight, K::AnkleLeft, K::AnkleRight];
        let lowest = feet
            .iter()
            .filter_map(|&k| {
                positions
                    .get(k)
                    .filter(|_| positions.tracked(k))
                    .map(|p| p.y)
            })
            .fold(f64::INFINITY, f64::min);
        if lowest.is_finite() {
            self.floor.push(lowest);
        }
    }

    fn median(scratch: &mut Vec<f64>, samples: &[f64]) -> Option<f64> {
        if samples.is_empty() {
            return None;
        }
        scratch.clear();
        scratch.extend_from_slice(samples);
        let mid = scratch.len() / 2;
        let (_, m, _) = scratch.select_nth_unstable_by(mid, f64::total_cmp);
        Some(*m)
    }

    /// The rest pose from the medians so far (defaults where nothing was measured).
    pub fn estimate(&mut self) -> RestPose {
        let mut rest = RestPose::default();
        let scratch = &mut self.scratch;
        for (j, def) in RIG.iter().enumerate() {
            let tracked = &self.lengths[j];
            let samples = if tracked.len() >= 5 {
                tracked
            } else {
                &self.lengths_any[j]
            };
            if let Some(l) = Self::median(scratch, samples) {
                rest.lengths[j] = l;
            }
            if let Rest::Measured(_) = def.rest {
                let [x, y, z] = &self.directions[j];
                if let (Some(x), Some(y), Some(z)) = (
                    Self::median(scratch, x),
                    Self::median(scratch, y),
                    Self::median(scratch, z),
                ) {
                    let d = DVec3::new(x, y, z);
                    if d.length() > 1e-6 {
                        rest.directions[j] = d.normalize();
                    }
                }
            }
        }
        rest.floor_y = Self::median(scratch, &self.floor);
        rest
    }
}

/// Rest pose of the first body of a whole clip: medians over every frame.
pub fn rest_of_clip(clip: &crate::skeleton::Clip) -> RestPose {
    let mut est = RestEstimator::new(clip.frames.len().max(1));
    for f in &clip.frames {
        if let Some(b) = f.bodies.first() {
            est.add(&KinectPositions::of(&clip.skeleton, b));
        }
    }
    est.estimate()
}
