//! BVH out, through the positions-to-rotations retargeting of [`crate::post::retarget`].
//!
//! What is written (Blender's, MotionBuilder's and most BVH readers' expectations):
//! - the rig's 32-joint hierarchy with CMU-style names (`Hips`, `LHipJoint`,
//!   `LeftUpLeg`, ..., `LThumb`, plus `LThumbJoint`/`RThumbJoint`; moodcast's reader
//!   recognises it by those and maps it back through `config/joint_maps/moodcast-bvh.toml`,
//!   in centimetres), an End Site after every leaf;
//! - `OFFSET`s from the performer's measured bone lengths (medians over the clip) laid
//!   out in a T-pose, Y up, facing +Z, as BVH files usually are: Blender's importer
//!   (forward −Z, up Y) turns that into a character facing its front view (−Y). A
//!   performer facing −Z (a Kinect recording: facing the sensor) is turned by 180° about
//!   the vertical so that the motion faces +Z too ([`BvhWriteReport::turned`]);
//! - no bone of zero length (Blender warns about those): the neck base (`Neck`) sits
//!   halfway up the neck, and `Spine1`, where the neck and both clavicles start, turns
//!   with the neck;
//! - every joint with `Xposition Yposition Zposition` and three rotation channels,
//!   `Zrotation Xrotation Yrotation` (default) or `Xrotation Yrotation Zrotation`, in
//!   degrees, the local rotations from the T-pose;
//! - lengths in **centimetres** by default (as motion capture BVH usually are; import into
//!   Blender with scale 0.01) or metres ([`BvhUnit::Metres`]);
//! - the floor (the median lowest foot) at y = 0 unless `floor = false`;
//! - frames resampled onto a uniform grid at the clip's nominal rate (BVH has one
//!   `Frame Time`; Kinect recordings drop frames), positions interpolated linearly
//!   between the recorded frames before solving; a clip already on the grid keeps
//!   every frame, the last one included;
//! - `Frame Time` with 10 decimals (`0.0333333333`): Blender's importer, with "Update
//!   Scene FPS" ticked, sets 30 fps from it (from `0.033333` it set 30.0003).
//!
//! A joint's position channels carry its exact local translation that frame (readers,
//! Blender's, bvhio's and moodcast's included, take a joint's position channels in
//! place of its `OFFSET`), so the file reproduces every recorded position: Kinect v2's
//! bone lengths are not constant (in `fixtures/kinect-v2/Ges01_wavehand.csv` the shin
//! varies by 9 cm within 5 s), and rigid bones would be off by that. Retargeting tools
//! that use only rotations and the root's position see a rigid skeleton with the median
//! lengths. `rigid = true` writes rotations only (position channels on the root alone):
//! a classic rigid BVH, whose joints are then off by how much each frame's bone lengths
//! differ from the medians (on that fixture: median 1.0 cm, worst 8.3 cm).

use super::FormatError;
use crate::post::retarget::{
    self, KinectPositions, RIG_JOINT_COUNT, RestEstimator, RestPose, RigJoint,
};
use crate::skeleton::{Body, Clip, Joint};
use glam::{DQuat, DVec3, EulerRot};
use std::io::Write;
use std::path::Path;

/// The length unit of a written BVH.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BvhUnit {
    /// 1 unit = 1 cm (the default).
    #[default]
    Centimetres,
    /// 1 unit = 1 m.
    Metres,
}

impl BvhUnit {
    /// File units per metre.
    pub fn per_metre(self) -> f64 {
        match self {
            BvhUnit::Centimetres => 100.0,
            BvhUnit::Metres => 1.0,
        }
    }
}

/// The rotation channel order of a written BVH.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RotationOrder {
    /// `Zrotation Xrotation Yrotation` (rotation = Rz·Rx·Ry), the common mocap order.
    #[default]
    Zxy,
    /// `Xrotation Yrotation Zrotation` (rotation = Rx·Ry·Rz).
    Xyz,
}

impl RotationOrder {
    fn channels(self) -> &'static str {
        match self {
            RotationOrder::Zxy => "Zrotation Xrotation Yrotation",
            RotationOrder::Xyz => "Xrotation Yrotation Zrotation",
        }
    }

    /// The three channel values (degrees) of a local rotation, in channel order.
    pub fn angles_deg(self, q: DQuat) -> [f64; 3] {
        let (a, b, c) = match self {
            RotationOrder::Zxy => q.to_euler(EulerRot::ZXY),
            RotationOrder::Xyz => q.to_euler(EulerRot::XYZ),
        };
        [a.to_degrees(), b.to_degrees(), c.to_degrees()]
    }
}

/// How to write a BVH.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BvhWriteOptions {
    /// Length unit (default centimetres).
    pub unit: BvhUnit,
    /// Rotation channel order (default ZXY).
    pub order: RotationOrder,
    /// Keep the input's height as is instead of putting the floor at y = 0.
    pub keep_height: bool,
    /// Rotations only, positions on the root alone (rigid bones of the median lengths)
    /// instead of exact positions on every joint.
    pub rigid: bool,
    /// The body to write (default: the first body of the clip).
    pub body: Option<u32>,
}

/// What was written.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhWriteReport {
    /// Frames written (after resampling).
    pub frames: usize,
    /// Frame time, seconds.
    pub frame_time_s: f64,
    /// The body written.
    pub body: u32,
    /// Metres subtracted from every height (the floor), 0 with `keep_height`.
    pub floor_offset_m: f64,
    /// Output frames for which the body was in neither neighbouring input frame (the
    /// nearest frame with the body was used).
    pub frames_without_body: usize,
    /// The rest pose the file's offsets come from.
    pub rest: RestPose,
    /// True when the motion was turned 180° about the vertical so that the performer
    /// faces +Z (a Kinect recording, whose performer faces the sensor, −Z): positions
    /// in the file are `(−x, y − floor, −z)` of the input's.
    pub turned: bool,
}

/// Writes `clip` as BVH to `path` (created or truncated).
pub fn write_file(
    path: &Path,
    clip: &Clip,
    options: &BvhWriteOptions,
) -> Result<BvhWriteReport, FormatError> {
    let label = path.display().to_string();
    let mut text = String::new();
    let report = render(clip, options, &mut text).map_err(|m| FormatError::invalid(&label, m))?;
    let mut file = std::fs::File::create(path).map_err(|e| FormatError::io(&label, e))?;
    file.write_all(text.as_bytes())
        .and_then(|_| file.sync_all())
        .map_err(|e| FormatError::io(&label, e))?;
    Ok(report)
}

/// The body `id` of frame `k`, if present.
fn body_of(clip: &Clip, k: usize, id: u32) -> Option<&Body> {
    clip.frames.get(k)?.body(id)
}

/// Joints of body `id` at time `t_us`, interpolated between the recorded frames around it
/// (`None` when no frame has the body).
fn sample(clip: &Clip, id: u32, t_us: i64, cursor: &mut usize) -> (Option<Body>, bool) {
    let frames = &clip.frames;
    while *cursor + 1 < frames.len() && frames[*cursor + 1].time_us <= t_us {
        *cursor += 1;
    }
    let i = *cursor;
    let (a, b) = (body_of(clip, i, id), body_of(clip, i + 1, id));
    match (a, b) {
        (Some(a), Some(b)) => {
            let (ta, tb) = (frames[i].time_us, frames[i + 1].time_us);
            let w = if tb > ta {
                ((t_us - ta) as f64 / (tb - ta) as f64).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let joints = a
                .joints
                .iter()
                .zip(&b.joints)
                .map(|(ja, jb)| {
                    let usable = |j: &Joint| {
                        j.position.is_finite()
                            && j.state != crate::skeleton::TrackingState::NotTracked
                    };
                    match (usable(ja), usable(jb)) {
                        (true, true) => Joint {
                            position: ja.position.lerp(jb.position, w),
                            state: if w < 0.5 { ja.state } else { jb.state },
                            ..*ja
                        },
                        (true, false) => *ja,
                        (false, true) => *jb,
                        (false, false) => *ja,
                    }
                })
                .collect();
            (Some(Body { id, joints }), true)
        }
        (Some(a), None) => (Some(a.clone()), true),
        (None, Some(b)) => (Some(b.clone()), true),
        (None, None) => {
            // Nearest frame that has the body.
            let nearest = (0..frames.len())
                .filter(|&k| body_of(clip, k, id).is_some())
                .min_by_key(|&k| (frames[k].time_us - t_us).abs());
            (nearest.and_then(|k| body_of(clip, k, id)).cloned(), false)
        }
    }
}

fn push_vec(out: &mut String, v: DVec3) {
    out.push_str(&format!("{:.6} {:.6} {:.6}", v.x, v.y, v.z));
}

/// Whether the performer of body `id` mostly faces −Z (a sensor's camera space): the
/// median over the frames of the z of the facing direction (up × the hip line, or the
/// shoulder line without hips) is below −0.3.
fn faces_negative_z(clip: &Clip, id: u32) -> bool {
    use crate::skeleton::KinectJoint as K;
    let mut z: Vec<f64> = clip
        .frames
        .iter()
        .filter_map(|f| {
            let p = KinectPositions::of(&clip.skeleton, f.body(id)?);
            let right = match (p.get(K::HipLeft), p.get(K::HipRight)) {
                (Some(l), Some(r)) => r - l,
                _ => p.get(K::ShoulderRight)? - p.get(K::ShoulderLeft)?,
            };
            DVec3::Y.cross(right).try_normalize().map(|d| d.z)
        })
        .collect();
    if z.is_empty() {
        return false;
    }
    let mid = z.len() / 2;
    *z.select_nth_unstable_by(mid, f64::total_cmp).1 < -0.3
}

/// A rate within 0.01 % of a whole number of frames per second is that number (a BVH
/// read with `Frame Time: 0.0333333` is 30 fps, not 30.00003).
fn whole_rate(rate_hz: f64) -> f64 {
    let whole = rate_hz.round();
    if whole >= 1.0 && ((rate_hz - whole) / whole).abs() < 1e-4 {
        whole
    } else {
        rate_hz
    }
}

/// 180° about Y: `(x, y, z) -> (−x, y, −z)`.
const HALF_TURN: DQuat = DQuat::from_xyzw(0.0, 1.0, 0.0, 0.0);

/// The rig's rotations as written: the forearm twist shared with the hand
/// ([`retarget::TwistShare`]), and Spine1 (a joint of no length of its own, whose
/// children the neck base and the clavicles all start where it is) aimed along the
/// neck, so that the neck joint can sit halfway up the neck and no bone has zero length.
fn bvh_pose(pose: &mut retarget::RigPose, rest: &RestPose, twist: &mut retarget::TwistShare) {
    twist.apply(pose, rest);
    let (spine1, neck) = (RigJoint::from_name("Spine1"), RigJoint::from_name("Neck"));
    if let (Some(s), Some(n)) = (spine1, neck) {
        pose.global[s.0] = pose.global[n.0];
        pose.recompute_locals();
    }
}

/// The hierarchy's offsets: the rest pose's, the neck base ("Neck") halfway up the neck.
fn bvh_offsets(rest: &RestPose) -> [DVec3; RIG_JOINT_COUNT] {
    let mut offsets = rest.offsets();
    if let (Some(n), Some(n1)) = (RigJoint::from_name("Neck"), RigJoint::from_name("Neck1")) {
        let half = rest.directions[n.0] * rest.lengths[n.0] * 0.5;
        offsets[n.0] = half;
        offsets[n1.0] = half;
    }
    offsets
}

/// The whole BVH text of `clip`, appended to `out`.
pub fn render(
    clip: &Clip,
    options: &BvhWriteOptions,
    out: &mut String,
) -> Result<BvhWriteReport, String> {
    let Some(id) = options.body.or_else(|| clip.body_ids().first().copied()) else {
        return Err("no body in any frame: nothing to write".into());
    };
    if !clip.frames.iter().any(|f| f.body(id).is_some()) {
        return Err(format!(
            "body {id} is in no frame (bodies: {:?})",
            clip.body_ids()
        ));
    }
    if !clip.skeleton.has_body_frame() {
        return Err(format!(
            "skeleton '{}' maps no Kinect hips: positions cannot be turned into rotations",
            clip.skeleton.name()
        ));
    }
    let rate = whole_rate(clip.effective_rate_hz());
    // Rest pose from every frame with the body.
    let mut est = RestEstimator::new(clip.frames.len().max(1));
    for f in &clip.frames {
        if let Some(b) = f.body(id) {
            est.add(&KinectPositions::of(&clip.skeleton, b));
        }
    }
    let rest = est.estimate();
    let floor = if options.keep_height {
        0.0
    } else {
        rest.floor_y.unwrap_or(0.0)
    };
    let unit = options.unit.per_metre();

    // Resampled poses.
    let (t0, t1) = match (clip.frames.first(), clip.frames.last()) {
        (Some(a), Some(b)) => (a.time_us, b.time_us.max(a.time_us)),
        _ => return Err("the clip has no frames".into()),
    };
    let step_us = 1e6 / rate;
    // Frame times are whole microseconds: a last frame at 134 × 33 333.33 µs, rounded
    // down, is still frame 134 (a tolerance of a thousandth of a frame).
    let count = ((t1 - t0) as f64 / step_us + 1e-3).floor() as usize + 1;
    let mut cursor = 0;
    let mut frames_without_body = 0;
    let mut poses = Vec::with_capacity(count);
    let mut last: Option<(retarget::RigPose, [DVec3; RIG_JOINT_COUNT])> = None;
    let mut twist = retarget::TwistShare::default();
    for k in 0..count {
        let t = t0 + (k as f64 * step_us).round() as i64;
        let (body, near) = sample(clip, id, t, &mut cursor);
        if !near {
            frames_without_body += 1;
        }
        let entry = match body {
            Some(b) => {
                let positions = KinectPositions::of(&clip.skeleton, &b);
                let mut pose = retarget::solve(&positions, &rest);
                bvh_pose(&mut pose, &rest, &mut twist);
                let world = joint_world_positions(&positions, &pose, &rest);
                (pose, world)
            }
            None => match &last {
                Some(l) => *l,
                None => return Err("no frame has the body".into()),
            },
        };
        last = Some(entry);
        poses.push(entry);
    }

    // HIERARCHY, in a T-pose facing +Z (BVH's and Blender's importer's convention: the
    // rig's rest faces −Z, so it is turned by a half turn Q); the motion turned by R
    // (a half turn too when the performer faces −Z): locals become Q·l·Q⁻¹, positions
    // in a parent's frame Q·t, the root's position R·p, the root's rotation R·g·Q⁻¹.
    let turned = faces_negative_z(clip, id);
    let motion_turn = if turned { HALF_TURN } else { DQuat::IDENTITY };
    let offsets = bvh_offsets(&rest).map(|o| HALF_TURN * o);
    out.push_str("HIERARCHY\n");
    write_joint(out, RigJoint(0), 0, &offsets, &rest, options, unit);
    // MOTION: the frame time with enough digits that 1 / it rounds back to the rate
    // (0.033333 would be 30.0003 fps).
    out.push_str(&format!(
        "MOTION\nFrames: {}\nFrame Time: {:.10}\n",
        poses.len(),
        1.0 / rate
    ));
    let mut previous: Option<[[f64; 3]; RIG_JOINT_COUNT]> = None;
    let lift = DVec3::new(0.0, floor, 0.0);
    for (pose, world) in &poses {
        let mut angles = [[0.0; 3]; RIG_JOINT_COUNT];
        for j in RigJoint::all() {
            let local = match j.parent() {
                None => motion_turn * pose.local[j.0] * HALF_TURN.inverse(),
                Some(_) => HALF_TURN * pose.local[j.0] * HALF_TURN.inverse(),
            };
            let mut a = options.order.angles_deg(local.normalize());
            if let Some(prev) = &previous {
                for (x, p) in a.iter_mut().zip(prev[j.0]) {
                    *x += 360.0 * ((p - *x) / 360.0).round();
                }
            }
            angles[j.0] = a;
        }
        let mut line = String::with_capacity(RIG_JOINT_COUNT * 40);
        for j in RigJoint::all() {
            let translation = match j.parent() {
                None => Some(motion_turn * (pose.root - lift) * unit),
                Some(p) if !options.rigid => Some(
                    HALF_TURN * (pose.global[p.0].inverse() * (world[j.0] - world[p.0])) * unit,
                ),
                Some(_) => None,
            };
            if let Some(t) = translation {
                push_vec(&mut line, t);
                line.push(' ');
            }
            let a = angles[j.0];
            line.push_str(&format!("{:.5} {:.5} {:.5} ", a[0], a[1], a[2]));
        }
        previous = Some(angles);
        out.push_str(line.trim_end());
        out.push('\n');
    }
    Ok(BvhWriteReport {
        frames: poses.len(),
        frame_time_s: 1.0 / rate,
        body: id,
        floor_offset_m: floor,
        frames_without_body,
        rest,
        turned,
    })
}

/// World positions of every rig joint for the position channels: the measured Kinect joint
/// where the rig joint has one, else (virtual joints) the parent's; the rigid forward
/// kinematics where the Kinect joint is missing.
fn joint_world_positions(
    positions: &KinectPositions,
    pose: &retarget::RigPose,
    rest: &RestPose,
) -> [DVec3; RIG_JOINT_COUNT] {
    let rigid = pose.positions(rest);
    let mut out = [DVec3::ZERO; RIG_JOINT_COUNT];
    for j in RigJoint::all() {
        out[j.0] = match (j.kinect().and_then(|k| positions.get(k)), j.parent()) {
            (Some(p), _) => p,
            (None, Some(parent)) if j.is_virtual() => out[parent.0],
            (None, Some(parent)) => out[parent.0] + (rigid[j.0] - rigid[parent.0]),
            (None, None) => pose.root,
        };
    }
    // The neck base sits halfway up the neck (see `bvh_offsets`).
    if let (Some(n), Some(n1)) = (RigJoint::from_name("Neck"), RigJoint::from_name("Neck1")) {
        out[n.0] = out[n.0].lerp(out[n1.0], 0.5);
    }
    out
}

/// End Site offsets of the leaves, metres: where the last segment would end.
fn end_site(j: RigJoint, rest: &RestPose) -> DVec3 {
    let dir = match j.parent() {
        Some(p) => rest.directions[p.0],
        None => DVec3::Y,
    };
    let length = match j.name() {
        "Head" => 0.10,
        "LeftToeBase" | "RightToeBase" => 0.05,
        _ => 0.02,
    };
    dir * length
}

fn write_joint(
    out: &mut String,
    j: RigJoint,
    depth: usize,
    offsets: &[DVec3; RIG_JOINT_COUNT],
    rest: &RestPose,
    options: &BvhWriteOptions,
    unit: f64,
) {
    let pad = "  ".repeat(depth);
    let kind = if j.parent().is_none() {
        "ROOT"
    } else {
        "JOINT"
    };
    out.push_str(&format!(
        "{pad}{kind} {}\n{pad}{{\n{pad}  OFFSET ",
        j.name()
    ));
    push_vec(out, offsets[j.0] * unit);
    let positions = j.parent().is_none() || !options.rigid;
    let channels = if positions {
        format!(
            "6 Xposition Yposition Zposition {}",
            options.order.channels()
        )
    } else {
        format!("3 {}", options.order.channels())
    };
    out.push_str(&format!("\n{pad}  CHANNELS {channels}\n"));
    let children: Vec<RigJoint> = RigJoint::all().filter(|c| c.parent() == Some(j)).collect();
    if children.is_empty() {
        out.push_str(&format!("{pad}  End Site\n{pad}  {{\n{pad}    OFFSET "));
        push_vec(out, HALF_TURN * end_site(j, rest) * unit);
        out.push_str(&format!("\n{pad}  }}\n"));
    }
    for c in children {
        write_joint(out, c, depth + 1, offsets, rest, options, unit);
    }
    out.push_str(&format!("{pad}}}\n"));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Skeleton;

    fn clip(frames: usize) -> Clip {
        let sk = Skeleton::kinect_v2_arc();
        let frames: Vec<(i64, Vec<Joint>)> = (0..frames)
            .map(|k| {
                let t = k as f64 / 30.0;
                let joints = crate::skeleton::KinectJoint::ALL
                    .iter()
                    .map(|kj| {
                        let base = DVec3::new(0.0, 0.0, 2.0);
                        Joint::tracked(
                            base + DVec3::new(
                                0.01 * kj.index() as f64,
                                0.03 * (kj.index() as f64 + t).sin(),
                                0.0,
                            ),
                        )
                    })
                    .collect();
                ((t * 1e6) as i64, joints)
            })
            .collect();
        Clip::single_body(sk, 30.0, 2, "test", frames)
    }

    #[test]
    fn the_text_has_a_balanced_hierarchy_and_one_value_per_channel() {
        for rigid in [false, true] {
            let mut s = String::new();
            let options = BvhWriteOptions {
                rigid,
                ..BvhWriteOptions::default()
            };
            let r = render(&clip(10), &options, &mut s).unwrap();
            assert_eq!((r.frames, r.body), (10, 2));
            assert_eq!(s.matches('{').count(), s.matches('}').count());
            let channels: usize = s
                .lines()
                .filter_map(|l| l.trim().strip_prefix("CHANNELS "))
                .map(|l| {
                    l.split_whitespace()
                        .next()
                        .unwrap()
                        .parse::<usize>()
                        .unwrap()
                })
                .sum();
            let motion = s.split("Frame Time:").nth(1).unwrap();
            for line in motion.lines().skip(1) {
                assert_eq!(line.split_whitespace().count(), channels);
            }
            assert_eq!(s.matches("JOINT ").count() + 1, RIG_JOINT_COUNT);
        }
    }

    #[test]
    fn euler_channels_rebuild_the_rotation() {
        let q = DQuat::from_axis_angle(DVec3::new(0.2, 0.9, -0.4).normalize(), 2.1);
        let [z, x, y] = RotationOrder::Zxy.angles_deg(q);
        let r = DQuat::from_rotation_z(z.to_radians())
            * DQuat::from_rotation_x(x.to_radians())
            * DQuat::from_rotation_y(y.to_radians());
        assert!(r.angle_between(q) < 1e-6);
        let [x, y, z] = RotationOrder::Xyz.angles_deg(q);
        let r = DQuat::from_rotation_x(x.to_radians())
            * DQuat::from_rotation_y(y.to_radians())
            * DQuat::from_rotation_z(z.to_radians());
        assert!(r.angle_between(q) < 1e-6);
    }

    #[test]
    fn a_clip_without_bodies_is_an_error_not_a_panic() {
        let mut c = clip(3);
        for f in &mut c.frames {
            f.bodies.clear();
        }
        let mut s = String::new();
        assert!(
            render(&c, &BvhWriteOptions::default(), &mut s)
                .unwrap_err()
                .contains("no body")
        );
        let c = clip(3);
        let e = render(
            &c,
            &BvhWriteOptions {
                body: Some(9),
                ..BvhWriteOptions::default()
            },
            &mut s,
        )
        .unwrap_err();
        assert!(e.contains("body 9"), "{e}");
    }
}
