//! The rotation representation of one body (DESIGN.md "Engine v2", Representation): its
//! Kinect-mapped joints as a tree of segments, each with a global orientation per frame,
//! the heading removed from the pelvis, and every joint of the clip's own skeleton
//! carried by a segment at an offset measured in that segment's frame, frame by frame.
//!
//! # Segments
//!
//! A segment stands at every joint the skeleton maps onto a Kinect v2 joint; its parent
//! is the segment of the nearest mapped Kinect ancestor (so a Bandai `Chest` hangs under
//! `Hips` whatever lies between them). The root is the pelvis: SpineBase, or the middle
//! of the hips when the skeleton has none (NiTE2). Orientations come from positions, the
//! same way for every skeleton, so one model speaks to BVH, Kinect and NiTE2 clips:
//! - the pelvis and every trunk joint with segments on both sides (SpineShoulder between
//!   the shoulders) build a frame from their centre child (Y) and the line from the left
//!   to the right child (X);
//! - any other joint with children swings its parent's frame so that the segment's rest
//!   direction (a fixed T-pose direction in the parent's frame, [`rest_direction`])
//!   turns onto the measured direction to its main child (the one with most segments
//!   below it): no twist of its own where positions cannot see one;
//! - a leaf takes its parent's orientation.
//!
//! # Exactness
//!
//! Every joint `u` of the skeleton is carried by a segment `a` (the nearest mapped joint
//! above it, itself excluded) with the offset `o_u(t) = Q_a(t)ᵀ (p_u(t) − p_a(t))`,
//! kept per frame: forward kinematics with unchanged orientations gives the input back
//! to rounding (the round trip test), and with changed orientations each joint moves
//! rigidly with its carrier, with the input's own bone vectors (bone lengths exact by
//! construction). Joints with no mapped joint above them (a BVH's `joint_Root` above the
//! hips) pass through unchanged.

use crate::skeleton::{Body, BodyPart, Clip, KinectJoint, Skeleton};
use crate::style::analysis::tracks::TrackError;
use glam::{DMat3, DQuat, DVec3};

/// Why a body has no rotation representation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// The skeleton lacks the joints a pelvis frame needs.
    #[error(
        "{source_name}: skeleton '{skeleton}' maps no {missing} onto Kinect v2 joints, so it has no pelvis frame or heading; give a joint map (--joint-map) that names them"
    )]
    MissingJoints {
        source_name: String,
        skeleton: String,
        missing: String,
    },
    /// A joint is never finite.
    #[error(
        "{source_name}: body {body_id}: joint '{joint}' is never a finite position; expected metres in at least one frame"
    )]
    NeverFinite {
        source_name: String,
        body_id: u32,
        joint: String,
    },
    /// The frames do not make a track (no body, joint counts, times out of order).
    #[error(transparent)]
    Track(#[from] TrackError),
}

/// How a segment's orientation is found from positions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrameRule {
    /// Y toward `centre`, X along `left → right` (joint indices of the skeleton).
    Built {
        centre: usize,
        left: usize,
        right: usize,
    },
    /// The parent's frame swung so the rest direction meets the direction to `child`.
    Swing { child: usize },
    /// The parent's orientation.
    Leaf,
}

/// One segment of the tree.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// The Kinect joint it stands at (the key of a model's data).
    pub kinect: KinectJoint,
    /// Its joint in the clip's skeleton; `None` for a virtual pelvis (the middle of the
    /// hips).
    pub joint: Option<usize>,
    /// The parent segment (index into [`SegmentTree::segments`]); `None` for the root.
    pub parent: Option<usize>,
    /// How its orientation is found.
    pub rule: FrameRule,
}

/// The segments of a skeleton, parent first (segment 0 is the pelvis).
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentTree {
    /// Parent-first: every parent comes before its children.
    pub segments: Vec<Segment>,
    /// Per skeleton joint: the segment that carries it (`None`: passes through).
    pub carriers: Vec<Option<usize>>,
    /// The hips (skeleton joint indices), for the pelvis frame and the virtual pelvis.
    pub hips: (usize, usize),
    /// Per skeleton joint: the segment standing at it.
    pub segment_at: Vec<Option<usize>>,
    /// The skeleton's joints, parent first (the order joints are placed in).
    pub order: Vec<usize>,
}

fn index_of(sk: &Skeleton, k: KinectJoint) -> Option<usize> {
    sk.kinect_index(k)
}

/// Is `k` on the performer's left (−1), right (+1) or neither (0)?
fn side(k: KinectJoint) -> i32 {
    match k.part() {
        BodyPart::ArmLeft | BodyPart::LegLeft => -1,
        BodyPart::ArmRight | BodyPart::LegRight => 1,
        BodyPart::Trunk | BodyPart::Head => 0,
    }
}

impl SegmentTree {
    /// The tree of `skeleton`; names the missing joints when it has no pelvis frame
    /// (both hips, and a spine joint above them, must be mapped).
    pub fn of(skeleton: &Skeleton, source_name: &str) -> Result<SegmentTree, PoseError> {
        use KinectJoint as K;
        let missing = |what: &str| PoseError::MissingJoints {
            source_name: source_name.to_string(),
            skeleton: skeleton.name().to_string(),
            missing: what.to_string(),
        };
        let (hl, hr) = match (
            index_of(skeleton, K::HipLeft),
            index_of(skeleton, K::HipRight),
        ) {
            (Some(l), Some(r)) => (l, r),
            (None, None) => return Err(missing("hip joints (HipLeft, HipRight)")),
            (None, _) => return Err(missing("HipLeft")),
            (_, None) => return Err(missing("HipRight")),
        };
        if [K::SpineMid, K::SpineShoulder, K::Neck, K::Head]
            .iter()
            .all(|&k| index_of(skeleton, k).is_none())
        {
            return Err(missing(
                "spine joint above the hips (SpineMid, SpineShoulder, Neck or Head)",
            ));
        }
        // The mapped Kinect joints in parent-first Kinect order, the pelvis first.
        let mapped: Vec<KinectJoint> = kinect_parent_first()
            .into_iter()
            .filter(|&k| k == K::SpineBase || index_of(skeleton, k).is_some())
            .collect();
        let seg_of = |k: KinectJoint| mapped.iter().position(|&m| m == k);
        // Canonical parent: the nearest mapped Kinect ancestor (the pelvis at the top).
        let parent_of = |k: KinectJoint| -> Option<usize> {
            let mut cur = k.parent();
            while let Some(p) = cur {
                if let Some(s) = seg_of(p) {
                    return Some(s);
                }
                cur = p.parent();
            }
            (k != K::SpineBase).then_some(0)
        };
        let parents: Vec<Option<usize>> = mapped.iter().map(|&k| parent_of(k)).collect();
        let children = |s: usize| -> Vec<usize> {
            (0..mapped.len())
                .filter(|&c| parents[c] == Some(s))
                .collect()
        };
        let descendants = |s: usize| -> usize {
            (0..mapped.len())
                .filter(|&c| {
                    let mut cur = parents[c];
                    while let Some(p) = cur {
                        if p == s {
                            return true;
                        }
                        cur = parents[p];
                    }
                    false
                })
                .count()
        };
        let joint = |s: usize| index_of(skeleton, mapped[s]);
        let mut segments = Vec::with_capacity(mapped.len());
        for (s, &k) in mapped.iter().enumerate() {
            let kids = children(s);
            let centre: Vec<usize> = kids
                .iter()
                .copied()
                .filter(|&c| side(mapped[c]) == 0)
                .collect();
            let left = kids.iter().copied().find(|&c| side(mapped[c]) < 0);
            let right = kids.iter().copied().find(|&c| side(mapped[c]) > 0);
            let rule = if k == K::SpineBase {
                let centre = centre
                    .first()
                    .and_then(|&c| joint(c))
                    .ok_or_else(|| missing("spine joint above the hips"))?;
                FrameRule::Built {
                    centre,
                    left: hl,
                    right: hr,
                }
            } else if let (Some(c), Some(l), Some(r)) = (
                centre.first().and_then(|&c| joint(c)),
                left.and_then(joint),
                right.and_then(joint),
            ) {
                FrameRule::Built {
                    centre: c,
                    left: l,
                    right: r,
                }
            } else if let Some(&main) = kids
                .iter()
                .max_by_key(|&&c| (descendants(c), usize::MAX - c))
            {
                match joint(main) {
                    Some(child) => FrameRule::Swing { child },
                    None => FrameRule::Leaf,
                }
            } else {
                FrameRule::Leaf
            };
            segments.push(Segment {
                kinect: k,
                joint: joint(s),
                parent: parents[s],
                rule,
            });
        }
        // Carriers: the nearest mapped ancestor in the skeleton's own hierarchy.
        let seg_at_joint = |j: usize| segments.iter().position(|s| s.joint == Some(j));
        let carriers = (0..skeleton.len())
            .map(|u| {
                if seg_at_joint(u) == Some(0) {
                    return None;
                }
                let mut cur = skeleton.joints()[u].parent;
                while let Some(p) = cur {
                    if let Some(s) = seg_at_joint(p) {
                        return Some(s);
                    }
                    cur = skeleton.joints()[p].parent;
                }
                // A mapped joint whose skeleton ancestors are unmapped (NiTE2's hips under
                // its torso) hangs from the pelvis, as in the Kinect tree.
                let mapped_here = seg_at_joint(u).is_some();
                mapped_here.then_some(0)
            })
            .collect::<Vec<_>>();
        let segment_at = (0..skeleton.len()).map(seg_at_joint).collect();
        Ok(SegmentTree {
            segments,
            carriers,
            hips: (hl, hr),
            segment_at,
            order: skeleton.order().to_vec(),
        })
    }

    /// The segment standing at Kinect joint `k`.
    pub fn segment_of(&self, k: KinectJoint) -> Option<usize> {
        self.segments.iter().position(|s| s.kinect == k)
    }
}

/// The Kinect joints ordered parent first (SpineBase first).
fn kinect_parent_first() -> Vec<KinectJoint> {
    let depth = |k: KinectJoint| {
        let mut d = 0;
        let mut cur = k.parent();
        while let Some(p) = cur {
            d += 1;
            cur = p.parent();
        }
        d
    };
    let mut all = KinectJoint::ALL.to_vec();
    all.sort_by_key(|&k| (depth(k), k.index()));
    all
}

/// The pelvis position of a body: SpineBase, or the middle of the hips.
pub fn pelvis_of(tree: &SegmentTree, joints: &[DVec3]) -> DVec3 {
    match tree.segments[0].joint {
        Some(j) => joints[j],
        None => (joints[tree.hips.0] + joints[tree.hips.1]) * 0.5,
    }
}

/// A right-handed orientation whose Y axis points along `y` and whose X axis lies in the
/// plane of `y` and `x_hint`. `None` when either is degenerate or they are parallel.
pub fn frame_from(y: DVec3, x_hint: DVec3) -> Option<DQuat> {
    let y = y.try_normalize()?;
    let x = (x_hint - y * x_hint.dot(y)).try_normalize()?;
    let z = x.cross(y);
    Some(DQuat::from_mat3(&DMat3::from_cols(x, y, z)).normalize())
}

/// The rotation vector (axis × angle, radians, angle ≤ π) of `q`.
pub fn log(q: DQuat) -> DVec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let v = q.xyz();
    let s = v.length();
    if s < 1e-12 {
        return v * 2.0;
    }
    v * (2.0 * s.atan2(q.w) / s)
}

/// The rotation of rotation vector `v` (radians).
pub fn exp(v: DVec3) -> DQuat {
    DQuat::from_scaled_axis(v)
}

/// The chordal mean of rotations: the rotation nearest (Frobenius) to the sum of their
/// matrices, its orthogonal polar factor. The first rotation when the sum is degenerate.
pub fn chordal_mean(rotations: impl IntoIterator<Item = DQuat>) -> DQuat {
    let mut sum = DMat3::ZERO;
    let mut first = None;
    for q in rotations {
        first.get_or_insert(q);
        sum += DMat3::from_quat(q);
    }
    let Some(first) = first else {
        return DQuat::IDENTITY;
    };
    if sum.determinant().is_nan() || sum.determinant() <= 1e-9 {
        return first;
    }
    // Polar factor by Newton's iteration X ← (X + X⁻ᵀ)/2 (quadratic convergence).
    let mut x = sum;
    for _ in 0..30 {
        let next = (x + x.inverse().transpose()) * 0.5;
        let done = (next - x).abs_diff_eq(DMat3::ZERO, 1e-13);
        x = next;
        if done {
            break;
        }
    }
    DQuat::from_mat3(&x).normalize()
}

/// Heading angle (radians about world Y) of a pelvis orientation: the yaw of its X axis
/// (the hip line) on the floor.
pub fn heading_of(pelvis: DQuat) -> f64 {
    let x = pelvis * DVec3::X;
    (-x.z).atan2(x.x)
}

/// One body of a clip in the rotation representation, at its own frames (no grid).
#[derive(Debug, Clone)]
pub struct BodyPose {
    /// The segments.
    pub tree: SegmentTree,
    /// The body.
    pub body_id: u32,
    /// Per frame: (index into the clip's frames, index of the body in that frame).
    pub source: Vec<(usize, usize)>,
    /// Per frame: time, µs.
    pub times_us: Vec<i64>,
    /// Per frame and segment: the global orientation (world), `global[f * S + s]`.
    pub global: Vec<DQuat>,
    /// Per frame: the pelvis position (world, metres).
    pub pelvis: Vec<DVec3>,
    /// Per frame: the smoothed heading, radians about world Y.
    pub heading: Vec<f64>,
    /// Per frame and skeleton joint: the offset in its carrier's frame (metres), or the
    /// world position for joints that pass through; `offsets[f * J + u]`.
    pub offsets: Vec<DVec3>,
    /// The input's world positions (non-finite samples held), `positions[f * J + u]`.
    pub positions: Vec<DVec3>,
}

/// Seconds over which the heading is smoothed (a moving average).
pub const HEADING_SMOOTHING_S: f64 = 1.0;

impl BodyPose {
    /// The representation of body `body_id` of `clip`. Non-finite joint samples are held
    /// at the joint's last finite position (the first one before it appears).
    pub fn from_clip(clip: &Clip, body_id: u32) -> Result<BodyPose, PoseError> {
        let sk = &clip.skeleton;
        let tree = SegmentTree::of(sk, &clip.source)?;
        let (source, positions, times_us) = held_positions(clip, body_id)?;
        let frames = source.len();
        let joints = sk.len();
        let segs = tree.segments.len();
        let rest: Vec<DVec3> = tree
            .segments
            .iter()
            .map(|seg| match seg.rule {
                FrameRule::Swing { child } => rest_direction(sk, child),
                _ => DVec3::Y,
            })
            .collect();
        let mut global = vec![DQuat::IDENTITY; frames * segs];
        for f in 0..frames {
            let p = &positions[f * joints..(f + 1) * joints];
            let (done, todo) = global.split_at_mut(f * segs);
            let prev = (f > 0).then(|| &done[(f - 1) * segs..]);
            let row = orientations(&tree, p, &rest, prev);
            todo[..segs].copy_from_slice(&row);
        }
        let mut pelvis = Vec::with_capacity(frames);
        let mut raw_heading = Vec::with_capacity(frames);
        for f in 0..frames {
            pelvis.push(pelvis_of(&tree, &positions[f * joints..(f + 1) * joints]));
            raw_heading.push(heading_of(global[f * segs]));
        }
        let heading = smooth_heading(&raw_heading, &times_us, HEADING_SMOOTHING_S);
        let mut offsets = vec![DVec3::ZERO; frames * joints];
        for f in 0..frames {
            let p = &positions[f * joints..(f + 1) * joints];
            for u in 0..joints {
                offsets[f * joints + u] = match tree.carriers[u] {
                    Some(a) => {
                        let at = joint_or_pelvis(&tree, a, p);
                        global[f * segs + a].inverse() * (p[u] - at)
                    }
                    None => p[u],
                };
            }
        }
        Ok(BodyPose {
            tree,
            body_id,
            source,
            times_us,
            global,
            pelvis,
            heading,
            offsets,
            positions,
        })
    }

    /// Frames.
    pub fn frames(&self) -> usize {
        self.times_us.len()
    }

    /// Segments.
    pub fn segments(&self) -> usize {
        self.tree.segments.len()
    }

    /// Joints of the skeleton.
    pub fn joints(&self) -> usize {
        self.tree.carriers.len()
    }

    /// The heading rotation of frame `f` (about world Y).
    pub fn heading_rotation(&self, f: usize) -> DQuat {
        DQuat::from_rotation_y(self.heading[f])
    }

    /// The local rotation of segment `s` in frame `f`: relative to its parent, or for the
    /// pelvis relative to the heading.
    pub fn local(&self, f: usize, s: usize) -> DQuat {
        let segs = self.segments();
        let g = self.global[f * segs + s];
        match self.tree.segments[s].parent {
            Some(p) => self.global[f * segs + p].inverse() * g,
            None => self.heading_rotation(f).inverse() * g,
        }
    }

    /// Forward kinematics of frame `f` with the segments' local rotations `local` (as
    /// [`BodyPose::local`] gives them), the pelvis at `pelvis`: world positions of every
    /// skeleton joint into `out`, and the globals into `global_out` (one per segment).
    pub fn forward(
        &self,
        f: usize,
        local: &[DQuat],
        pelvis: DVec3,
        global_out: &mut [DQuat],
        out: &mut [DVec3],
    ) {
        let joints = self.joints();
        let offsets = &self.offsets[f * joints..(f + 1) * joints];
        for (s, seg) in self.tree.segments.iter().enumerate() {
            global_out[s] = match seg.parent {
                Some(p) => global_out[p] * local[s],
                None => self.heading_rotation(f) * local[s],
            };
        }
        self.place(offsets, pelvis, global_out, out);
    }

    /// World positions of every joint from segment globals, the pelvis and offsets.
    pub fn place(&self, offsets: &[DVec3], pelvis: DVec3, global: &[DQuat], out: &mut [DVec3]) {
        place_joints(&self.tree, offsets, pelvis, global, out);
    }
}

/// World positions of every joint of `tree` from segment globals, the pelvis and each
/// joint's offset in its carrier's frame (the world position for joints that pass
/// through), parent first. Allocates nothing.
pub fn place_joints(
    tree: &SegmentTree,
    offsets: &[DVec3],
    pelvis: DVec3,
    global: &[DQuat],
    out: &mut [DVec3],
) {
    let mut seg_pos = [DVec3::ZERO; crate::skeleton::KINECT_JOINT_COUNT];
    seg_pos[0] = pelvis;
    for &u in &tree.order {
        let at = tree.segment_at[u];
        let p = if at == Some(0) {
            pelvis
        } else {
            match tree.carriers[u] {
                Some(a) => seg_pos[a] + global[a] * offsets[u],
                None => offsets[u],
            }
        };
        out[u] = p;
        if let Some(s) = at {
            seg_pos[s] = p;
        }
    }
}

/// The rest direction of a swing segment toward `child` (a skeleton joint), in its
/// parent's frame: the T-pose of the body frame (X to the performer's right, Y up, Z to
/// the back). Spine and head point up, arms out to their side, legs down, feet forward.
/// Fixed, not measured per clip, so that every clip's mean local rotations are relative
/// to the same pose and a posture learned on one clip means the same on another.
pub fn rest_direction(skeleton: &Skeleton, child: usize) -> DVec3 {
    use KinectJoint as K;
    let Some(k) = skeleton.joints()[child].kinect else {
        return DVec3::Y;
    };
    match k.part() {
        BodyPart::Trunk | BodyPart::Head => DVec3::Y,
        BodyPart::ArmLeft => DVec3::NEG_X,
        BodyPart::ArmRight => DVec3::X,
        BodyPart::LegLeft | BodyPart::LegRight => match k {
            K::FootLeft | K::FootRight => DVec3::NEG_Z,
            _ => DVec3::NEG_Y,
        },
    }
}

/// The position of segment `s` in a frame's joint positions (the virtual pelvis: the
/// middle of the hips).
pub fn joint_or_pelvis(tree: &SegmentTree, s: usize, p: &[DVec3]) -> DVec3 {
    match tree.segments[s].joint {
        Some(j) => p[j],
        None => pelvis_of(tree, p),
    }
}

/// Global orientations of every segment in one frame of positions `p`, with swing rest
/// directions `rest` (in the parent's frame). A frame whose rule is degenerate (joints on
/// top of each other) keeps `previous`'s orientation relative to its parent, or its
/// parent's orientation on the first frame.
pub fn orientations(
    tree: &SegmentTree,
    p: &[DVec3],
    rest: &[DVec3],
    previous: Option<&[DQuat]>,
) -> Vec<DQuat> {
    let mut g = vec![DQuat::IDENTITY; tree.segments.len()];
    orientations_into(tree, p, rest, previous, &mut g);
    g
}

/// [`orientations`] into `g` (one per segment), allocating nothing: the live stage's.
pub fn orientations_into(
    tree: &SegmentTree,
    p: &[DVec3],
    rest: &[DVec3],
    previous: Option<&[DQuat]>,
    g: &mut [DQuat],
) {
    for (s, seg) in tree.segments.iter().enumerate() {
        let parent = seg.parent.map(|q| g[q]);
        let keep = || match (previous, seg.parent) {
            (Some(prev), Some(q)) => g[q] * (prev[q].inverse() * prev[s]),
            (Some(prev), None) => prev[s],
            (None, Some(q)) => g[q],
            (None, None) => DQuat::IDENTITY,
        };
        let at = joint_or_pelvis(tree, s, p);
        g[s] = match seg.rule {
            FrameRule::Built {
                centre,
                left,
                right,
            } => frame_from(p[centre] - at, p[right] - p[left]).unwrap_or_else(keep),
            FrameRule::Swing { child } => {
                let base = parent.unwrap_or(DQuat::IDENTITY);
                match (p[child] - at).try_normalize() {
                    Some(d) => {
                        let u = base * rest[s];
                        (DQuat::from_rotation_arc(u, d) * base).normalize()
                    }
                    None => keep(),
                }
            }
            FrameRule::Leaf => parent.unwrap_or(DQuat::IDENTITY),
        };
    }
}

/// Heading angles unwrapped (no 2π jumps) and smoothed by a centred moving average of
/// `window_s` seconds (shorter at the ends).
pub fn smooth_heading(raw: &[f64], times_us: &[i64], window_s: f64) -> Vec<f64> {
    let mut unwrapped = Vec::with_capacity(raw.len());
    let tau = std::f64::consts::TAU;
    for (i, &a) in raw.iter().enumerate() {
        let a = if i == 0 {
            a
        } else {
            let prev: f64 = unwrapped[i - 1];
            a + tau * ((prev - a) / tau).round()
        };
        unwrapped.push(a);
    }
    let half_us = (window_s * 0.5e6) as i64;
    let (mut lo, mut hi) = (0usize, 0usize);
    let mut sum = 0.0;
    let mut out = Vec::with_capacity(raw.len());
    for (i, &t) in times_us.iter().enumerate() {
        while hi < times_us.len() && times_us[hi] <= t + half_us {
            sum += unwrapped[hi];
            hi += 1;
        }
        while times_us[lo] < t - half_us {
            sum -= unwrapped[lo];
            lo += 1;
        }
        // Symmetric at the ends: as many samples after as before.
        let before = i - lo;
        let after = hi - 1 - i;
        if before == after {
            out.push(sum / (hi - lo) as f64);
        } else {
            let k = before.min(after);
            let w = &unwrapped[i - k..=i + k];
            out.push(w.iter().sum::<f64>() / w.len() as f64);
        }
    }
    out
}

type Held = (Vec<(usize, usize)>, Vec<DVec3>, Vec<i64>);

/// The frames holding body `body_id`, its positions with non-finite samples held, and the
/// frame times.
fn held_positions(clip: &Clip, body_id: u32) -> Result<Held, PoseError> {
    let sk = &clip.skeleton;
    let joints = sk.len();
    let source_name = || clip.source.clone();
    let mut source = Vec::new();
    let mut times = Vec::new();
    let mut positions = Vec::new();
    for (fi, f) in clip.frames.iter().enumerate() {
        let Some(bi) = f.bodies.iter().position(|b| b.id == body_id) else {
            continue;
        };
        let body: &Body = &f.bodies[bi];
        if body.joints.len() != joints {
            return Err(TrackError::JointCount {
                source_name: source_name(),
                frame: fi,
                body_id,
                found: body.joints.len(),
                expected: joints,
                skeleton: sk.name().to_string(),
            }
            .into());
        }
        if let Some(&prev) = times.last()
            && f.time_us <= prev
        {
            return Err(TrackError::TimeOrder {
                source_name: source_name(),
                frame: fi,
                time_us: f.time_us,
                previous_us: prev,
            }
            .into());
        }
        source.push((fi, bi));
        times.push(f.time_us);
        positions.extend(body.joints.iter().map(|j| j.position));
    }
    if source.is_empty() {
        return Err(TrackError::NoBody {
            source_name: source_name(),
            body_id,
        }
        .into());
    }
    let frames = source.len();
    for u in 0..joints {
        let Some(first) = (0..frames).find(|&f| positions[f * joints + u].is_finite()) else {
            return Err(PoseError::NeverFinite {
                source_name: source_name(),
                body_id,
                joint: sk.joints()[u].name.clone(),
            });
        };
        let mut last = positions[first * joints + u];
        for f in 0..frames {
            let p = &mut positions[f * joints + u];
            if p.is_finite() {
                last = *p;
            } else {
                *p = last;
            }
        }
    }
    Ok((source, positions, times))
}
