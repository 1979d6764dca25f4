//! Engine v2 live (DESIGN.md "Engine v2", Streaming): the streaming stage's transfer in
//! joint rotations, per body and frame, allocation-free.
//!
//! Per body ([`crate::style::v2::live::track::V2Track`], one per slot of the stage):
//! 1. Every grid sample the body's joints (unreliable ones held by the slot, as in the
//!    positional stage) become segment orientations by the retargeting rig of
//!    [`crate::style::v2::pose`] (swing from a fixed T-pose rest direction, frames
//!    built where a side reference exists). The heading (yaw of the hip line) is removed
//!    from the pelvis with a causal moving average over [`HEADING_SMOOTHING_S`].
//! 2. Each segment's local rotations of the last `n` samples are kept in a ring (their
//!    chordal mean, the rotation nearest to the sum of their matrices,
//!    [`crate::style::v2::live::math::nearest_rotation`], is made at each choice, for the descriptor's posture).
//!    The deviation channels (three per segment, radians; and the pelvis height, metres) are
//!    log-maps about a reference rotation that follows the segment's 10 s mean
//!    ([`DESCRIPTOR_MEMORY_S`]): when that mean has moved more than [`REREFERENCE_RAD`]
//!    from it, that segment's rings are re-expressed about it (one segment per frame at
//!    most), so the log-map stays in its linear range; the slower mean re-expresses less
//!    often than the window's own (jerk ratio 0.93 against 0.99 at d = 0).
//! 3. Every [`CHOICE_EVERY_S`] the body's last seconds are compared with every training
//!    action's neutral clip, as offline ([`choice`]); the chosen actions' pairs give per
//!    channel and bin a log gain at the body's cadence (shrunk over the pairs,
//!    |ℓ| ≤ ln 4), per segment a posture delta, and a pelvis-height offset. A change of
//!    the chosen actions cross-fades over `crossfade_s`.
//! 4. The output tap, `d` samples before the newest ([`output`]): each styled channel's
//!    window is analysed with the stage's predictive window and the change
//!    `Σ_k (e^{αℓ[k]} − 1)·Re(U[k]·T[k])` read at the tap (phase kept, DC untouched);
//!    the segment's rotation is its mean turned by the posture delta (in the body frame)
//!    times the changed deviation; forward kinematics puts the joints back with the
//!    performer's bone lengths (a running median per bone over about a second); feet
//!    in contact in the input (low and slow) are held where they touched down by
//!    two-bone IK.
//!
//! Reliability: a segment whose joints are unreliable (inferred, not tracked) fades to
//! pass-through (its own rotation as the input's, under its styled parent) over
//! `crossfade_s`, and back; a body whose hips are unreliable fades entirely to
//! pass-through until they are tracked again. A body whose bone lengths jump by more
//! than [`BONE_JUMP`] (most bones, [`BONE_JUMP_FRAMES`] samples in a row: a Kinect id
//! taken over by another performer) starts afresh: bone medians, windows and the choice
//! of pairs.

pub mod choice;
pub mod math;
pub mod output;
pub mod prepared;
pub mod track;

use crate::skeleton::{KinectJoint, Skeleton};
use crate::style::v2::feet::Leg;
use crate::style::v2::pose::{FrameRule, PoseError, SegmentTree, rest_direction};
use glam::DVec3;

/// Seconds of the ankles' separation the cadence is read from (several strides: a
/// 2 s window holds fewer than two at a slow walk).
pub const CADENCE_HISTORY_S: f64 = 6.0;
/// Seconds between two choices of pairs for a body.
pub const CHOICE_EVERY_S: f64 = 0.5;
/// Seconds the live descriptor remembers: each choice's window spectra, posture and
/// cadence are averaged with the earlier ones (equally while the body is younger than
/// this, then with weight `CHOICE_EVERY_S / DESCRIPTOR_MEMORY_S`), so that a body doing
/// one action converges to the whole-clip descriptor the offline transfer uses.
pub const DESCRIPTOR_MEMORY_S: f64 = 10.0;
/// Seconds over which the heading is averaged (causally).
pub const HEADING_SMOOTHING_S: f64 = 1.0;
/// A segment's deviations are re-expressed about its 10 s mean once that mean has
/// moved this far from their reference, radians (about 6°).
pub const REREFERENCE_RAD: f64 = 0.1;
/// A bone length this far from its running median (a fraction) counts as a jump.
pub const BONE_JUMP: f64 = 0.2;
/// Samples in a row with most bones jumping before a body starts afresh.
pub const BONE_JUMP_FRAMES: usize = 3;
/// Measurements a bone median needs before its jumps count.
pub const BONE_JUMP_MIN_SAMPLES: usize = 10;
/// The most nearest actions a live body uses (`pairs_k`).
pub const MAX_PAIRS_K: usize = 4;

/// One channel of the live v2 stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum V2Channel {
    /// Axis (0..3) of a segment's deviation (index into the segment tree).
    Segment { segment: usize, axis: usize },
    /// The pelvis height.
    Height,
}

/// What the live v2 stage knows about the skeleton and the window, shared by every body.
#[derive(Debug, Clone)]
pub struct V2Layout {
    /// The segments (the retargeting rig).
    pub tree: SegmentTree,
    /// Per segment, the swing rest direction in its parent's frame.
    pub rest: Vec<DVec3>,
    /// Segments with a rotation of their own (not leaves), in tree order: the segments
    /// whose deviations are channels.
    pub styled_segments: Vec<usize>,
    /// Their Kinect joints (what a model knows them as).
    pub styled_kinect: Vec<KinectJoint>,
    /// Per segment of the tree: its index in `styled_segments`.
    pub styled_index: Vec<Option<usize>>,
    /// Channels: three per styled segment, then the pelvis height.
    pub channels: Vec<V2Channel>,
    /// Per segment: the skeleton joints whose reliability its rotation depends on.
    pub depends: Vec<[Option<usize>; 4]>,
    /// Per skeleton joint with a carrier: the carrier's skeleton joint (`None` for the
    /// virtual pelvis: the middle of the hips).
    pub carrier_joint: Vec<Option<Option<usize>>>,
    /// Per skeleton joint: whether it hangs directly from its carrier's joint (a bone
    /// of constant length, kept at its running median; other joints keep their offsets
    /// as measured).
    pub rigid_bone: Vec<bool>,
    /// The legs (for the feet).
    pub legs: Vec<Leg>,
    /// The arms (shoulder, elbow, wrist chains: the action kept).
    pub arms: Vec<Leg>,
    /// Window length, samples.
    pub n: usize,
    /// Algorithmic delay, samples.
    pub d: usize,
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Analysis transform length and bins.
    pub fft_len: usize,
    pub bins: usize,
    /// Samples between two choices of pairs.
    pub choice_every: usize,
    /// Choices the descriptor averages over ([`DESCRIPTOR_MEMORY_S`]).
    pub descriptor_memory: usize,
    /// Samples the long mean posture averages over ([`DESCRIPTOR_MEMORY_S`]).
    pub long_mean_samples: usize,
    /// Samples the heading is averaged over.
    pub heading_samples: usize,
    /// Samples of the ankles' separation the cadence is read from.
    pub cadence_samples: usize,
    /// Per-sample step of the reliability fades (1 / (crossfade_s · rate)).
    pub fade_step: f64,
    /// Pairs used per body (the `k` nearest actions).
    pub pairs_k: usize,
}

impl V2Layout {
    /// The layout of `skeleton` for windows of `n` samples, delay `d`, at `rate_hz`,
    /// analysed by transforms of `fft_len`.
    pub fn new(
        skeleton: &Skeleton,
        n: usize,
        d: usize,
        rate_hz: f64,
        fft_len: usize,
        crossfade_s: f64,
        pairs_k: usize,
    ) -> Result<V2Layout, PoseError> {
        let tree = SegmentTree::of(skeleton, skeleton.name())?;
        let rest = tree
            .segments
            .iter()
            .map(|seg| match seg.rule {
                FrameRule::Swing { child } => rest_direction(skeleton, child),
                _ => DVec3::Y,
            })
            .collect();
        let styled_segments: Vec<usize> = (0..tree.segments.len())
            .filter(|&s| tree.segments[s].rule != FrameRule::Leaf)
            .collect();
        let mut styled_index = vec![None; tree.segments.len()];
        for (i, &s) in styled_segments.iter().enumerate() {
            styled_index[s] = Some(i);
        }
        let mut channels = Vec::with_capacity(styled_segments.len() * 3 + 1);
        for &s in &styled_segments {
            for axis in 0..3 {
                channels.push(V2Channel::Segment { segment: s, axis });
            }
        }
        channels.push(V2Channel::Height);
        let depends = tree
            .segments
            .iter()
            .map(|seg| {
                let own = seg.joint;
                match seg.rule {
                    FrameRule::Built {
                        centre,
                        left,
                        right,
                    } => [own, Some(centre), Some(left), Some(right)],
                    FrameRule::Swing { child } => [own, Some(child), None, None],
                    FrameRule::Leaf => [own, None, None, None],
                }
            })
            .collect();
        let carrier_joint = tree
            .carriers
            .iter()
            .map(|c| c.map(|a| tree.segments[a].joint))
            .collect();
        let rigid_bone = (0..skeleton.len())
            .map(|u| match tree.carriers[u].map(|a| tree.segments[a].joint) {
                Some(Some(cj)) => skeleton.joints()[u].parent == Some(cj),
                Some(None) => tree.hips.0 == u || tree.hips.1 == u,
                None => false,
            })
            .collect();
        Ok(V2Layout {
            rigid_bone,
            styled_kinect: styled_segments
                .iter()
                .map(|&s| tree.segments[s].kinect)
                .collect(),
            rest,
            styled_segments,
            styled_index,
            channels,
            depends,
            carrier_joint,
            legs: Leg::of(skeleton),
            arms: crate::style::v2::arms::arms_of(skeleton),
            tree,
            n,
            d,
            rate_hz,
            fft_len,
            bins: fft_len / 2 + 1,
            choice_every: ((CHOICE_EVERY_S * rate_hz).round() as usize).max(1),
            descriptor_memory: ((DESCRIPTOR_MEMORY_S / CHOICE_EVERY_S).round() as usize).max(1),
            cadence_samples: ((CADENCE_HISTORY_S * rate_hz).round() as usize).max(n),
            long_mean_samples: ((DESCRIPTOR_MEMORY_S * rate_hz).round() as usize).max(1),
            heading_samples: ((HEADING_SMOOTHING_S * rate_hz).round() as usize).clamp(1, n),
            fade_step: if crossfade_s > 0.0 {
                1.0 / (crossfade_s * rate_hz)
            } else {
                1.0
            },
            pairs_k: pairs_k.clamp(1, MAX_PAIRS_K),
        })
    }

    /// Segments of the tree.
    pub fn segments(&self) -> usize {
        self.tree.segments.len()
    }

    /// Joints of the skeleton.
    pub fn joints(&self) -> usize {
        self.tree.carriers.len()
    }

    /// Channels (three per styled segment, then the height).
    pub fn channel_count(&self) -> usize {
        self.channels.len()
    }

    /// The height channel's index.
    pub fn height_channel(&self) -> usize {
        self.channels.len() - 1
    }
}
