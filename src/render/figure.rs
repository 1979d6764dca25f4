//! The stick figure: bones and joints of one body, coloured by body part, drawn far to
//! near so that the nearer limbs cover the farther ones. In the side view the far side
//! (the performer's left) is drawn paler.

use super::camera::{Camera, View, drawable, shown_joints};
use super::canvas::{self, Area};
use super::theme::{self, BACKGROUND};
use crate::skeleton::{Body, BodyPart, KinectJoint, Skeleton};
use tiny_skia::Pixmap;

/// Line widths of the figure, pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FigureStyle {
    /// Bone stroke width.
    pub bone_width: f32,
    /// Joint dot radius.
    pub joint_radius: f32,
}

impl FigureStyle {
    /// Widths that suit a figure area `height` pixels tall.
    pub fn for_height(height: f32) -> FigureStyle {
        let bone_width = (height / 90.0).clamp(1.5, 8.0);
        FigureStyle {
            bone_width,
            joint_radius: bone_width * 0.85,
        }
    }
}

/// Where a figure goes: the area of the pixmap, the camera and view, and the following
/// camera's centre (the horizontal screen coordinate it keeps centred, m).
#[derive(Debug, Clone, Copy)]
pub struct Shot<'c> {
    pub area: Area,
    pub camera: &'c Camera,
    pub view: View,
    pub follow_u: f64,
}

/// The joint drawn as the head: Kinect's Head, else the end of the head's chain (a head
/// joint without children, such as a BVH head End Site), else the neck.
fn head_joint(skeleton: &Skeleton) -> Option<usize> {
    skeleton.kinect_index(KinectJoint::Head).or_else(|| {
        let has_child = |i: usize| skeleton.joints().iter().any(|j| j.parent == Some(i));
        (0..skeleton.len())
            .find(|&i| skeleton.part(i) == BodyPart::Head && !has_child(i))
            .or_else(|| skeleton.kinect_index(KinectJoint::Neck))
    })
}

/// What a skeleton needs for drawing, computed once per clip.
#[derive(Debug, Clone)]
pub struct FigureRig {
    /// Bones as (parent, child, the child's body part).
    bones: Vec<(usize, usize, BodyPart)>,
    /// Which joints are drawn ([`shown_joints`]).
    shown: Vec<bool>,
    /// Joints without a parent (no bone draws their dot).
    roots: Vec<usize>,
    /// The head joint (drawn as a larger dot), if mapped.
    head: Option<usize>,
    /// Scratch: projected joints (pixel x, pixel y, depth m), reused every frame.
    points: Vec<Option<(f32, f32, f64)>>,
    /// Scratch: bone indices in drawing order.
    order: Vec<(f64, usize)>,
}

impl FigureRig {
    pub fn new(skeleton: &Skeleton) -> FigureRig {
        let shown = shown_joints(skeleton);
        let bones: Vec<_> = skeleton
            .bones()
            .filter(|&(p, c)| shown[p] && shown[c])
            .map(|(p, c)| (p, c, skeleton.part(c)))
            .collect();
        FigureRig {
            order: Vec::with_capacity(bones.len()),
            bones,
            roots: (0..skeleton.len())
                .filter(|&i| shown[i] && skeleton.joints()[i].parent.is_none_or(|p| !shown[p]))
                .collect(),
            shown,
            head: head_joint(skeleton),
            points: vec![None; skeleton.len()],
        }
    }

    /// Draws `body` into `pixmap` as `shot` frames it.
    pub fn draw(&mut self, pixmap: &mut Pixmap, shot: &Shot, body: &Body, style: FigureStyle) {
        let Shot {
            area,
            camera,
            view,
            follow_u,
        } = *shot;
        for (i, slot) in self.points.iter_mut().enumerate() {
            *slot = body
                .joints
                .get(i)
                .filter(|j| self.shown[i] && drawable(j))
                .map(|j| {
                    let (u, depth) = camera.project(view, j.position);
                    let (x, y) = camera.screen(area, u, j.position.y, follow_u);
                    (x, y, depth)
                });
        }
        self.order.clear();
        for (k, &(p, c, _)) in self.bones.iter().enumerate() {
            if let (Some(a), Some(b)) = (self.points[p], self.points[c]) {
                self.order.push((0.5 * (a.2 + b.2), k));
            }
        }
        // Farthest first.
        self.order.sort_by(|a, b| b.0.total_cmp(&a.0));
        let pale = |part: BodyPart| {
            let c = theme::part_color(part);
            if view == View::Side && matches!(part, BodyPart::ArmLeft | BodyPart::LegLeft) {
                c.mix(BACKGROUND, 0.45)
            } else {
                c
            }
        };
        for &(_, k) in &self.order {
            let (p, c, part) = self.bones[k];
            if let (Some(a), Some(b)) = (self.points[p], self.points[c]) {
                let color = pale(part);
                canvas::line(pixmap, a.0, a.1, b.0, b.1, style.bone_width, color);
                canvas::dot(pixmap, b.0, b.1, style.joint_radius, color);
            }
        }
        // Roots (no parent bone drawn their dot) and the head.
        for &r in &self.roots {
            if let Some((x, y, _)) = self.points[r] {
                canvas::dot(
                    pixmap,
                    x,
                    y,
                    style.joint_radius * 1.2,
                    theme::part_color(BodyPart::Trunk),
                );
            }
        }
        if let Some((x, y, _)) = self
            .head
            .and_then(|h| self.points.get(h).copied().flatten())
        {
            canvas::dot(
                pixmap,
                x,
                y,
                style.joint_radius * 2.4,
                theme::part_color(BodyPart::Head),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{JointInfo, SkeletonKind};

    #[test]
    fn the_head_is_kinects_head_or_the_end_of_the_head_chain() {
        assert_eq!(
            head_joint(&Skeleton::kinect_v2()),
            Some(KinectJoint::Head.index())
        );
        let j = |name: &str, parent, kinect| JointInfo {
            name: name.into(),
            parent,
            kinect,
        };
        // A BVH whose head End Site is unmapped: the End Site is the head.
        let sk = Skeleton::new(
            SkeletonKind::Bvh,
            "b",
            vec![
                j("Hips", None, Some(KinectJoint::SpineBase)),
                j("Neck", Some(0), Some(KinectJoint::SpineShoulder)),
                j("Head", Some(1), Some(KinectJoint::Neck)),
                j("Head_End", Some(2), None),
            ],
        )
        .unwrap();
        assert_eq!(head_joint(&sk), Some(3));
        let rig = FigureRig::new(&sk);
        assert_eq!(rig.bones.len(), 3);
        assert_eq!(rig.roots, vec![0]);
    }
}
