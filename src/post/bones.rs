//! Bone-length restoration after the spectral stage (DESIGN.md: "After the transfer, bone
//! lengths are restored from the input, root outward").
//!
//! The transfer moves every joint on its own, so bones stretch and shrink a little. Going
//! from the pelvis outward (parent before child), each child is put back at the
//! reference bone length along the direction the styled pose gives the bone:
//! `child' = parent' + |ref_child − ref_parent| · unit(styled_child − styled_parent)`.
//! Bone directions (the style) are kept; lengths come from the reference (the input
//! frame). When the styled bone has no direction (zero length), the reference bone's
//! direction is used.
//!
//! The pass is anchored at the pelvis (the joint mapped to Kinect SpineBase, else the
//! skeleton's roots). Joints above the pelvis in the hierarchy (a BVH `joint_Root` that
//! carries the ground trajectory) and the "bones" between them and the pelvis carry the
//! trajectory, not a rigid limb: they are left as they are.
//!
//! Made once per skeleton ([`BoneRestorer::new`]); [`BoneRestorer::restore`] allocates
//! nothing, so the streaming stage calls it per frame.

use crate::skeleton::{Joint, KinectJoint, Skeleton};
use glam::DVec3;

/// The reference and styled joint slices do not fit the skeleton.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "bone restoration for skeleton '{skeleton}' ({joints} joints) got {reference} reference and {styled} styled joints"
)]
pub struct BoneError {
    pub skeleton: String,
    pub joints: usize,
    pub reference: usize,
    pub styled: usize,
}

/// Restores bone lengths root outward; made once per skeleton.
#[derive(Debug, Clone)]
pub struct BoneRestorer {
    skeleton_name: String,
    joints: usize,
    /// (parent, child) in parent-first order: the bones that are restored.
    bones: Vec<(usize, usize)>,
    /// The styled positions before restoration (directions come from these).
    styled: Vec<DVec3>,
}

impl BoneRestorer {
    /// Plans the pass for `skeleton`.
    pub fn new(skeleton: &Skeleton) -> BoneRestorer {
        let n = skeleton.len();
        // Joints on the path from a root down to the pelvis (pelvis included) are not
        // the children of restored bones.
        let mut above_pelvis = vec![false; n];
        if let Some(p) = skeleton.kinect_index(KinectJoint::SpineBase) {
            let mut cur = Some(p);
            while let Some(c) = cur {
                above_pelvis[c] = true;
                cur = skeleton.joints()[c].parent;
            }
        }
        let bones = skeleton
            .order()
            .iter()
            .filter_map(|&c| {
                let p = skeleton.joints()[c].parent?;
                (!above_pelvis[c]).then_some((p, c))
            })
            .collect();
        BoneRestorer {
            skeleton_name: skeleton.name().to_string(),
            joints: n,
            bones,
            styled: vec![DVec3::ZERO; n],
        }
    }

    /// The bones the pass restores, (parent, child), parent-first.
    pub fn bones(&self) -> &[(usize, usize)] {
        &self.bones
    }

    /// Puts `styled` back at the bone lengths of `reference` (both in the skeleton's
    /// joint order, same space). Joints whose reference or styled position is not
    /// finite keep their styled position.
    pub fn restore(&mut self, reference: &[Joint], styled: &mut [Joint]) -> Result<(), BoneError> {
        if reference.len() != self.joints || styled.len() != self.joints {
            return Err(BoneError {
                skeleton: self.skeleton_name.clone(),
                joints: self.joints,
                reference: reference.len(),
                styled: styled.len(),
            });
        }
        for (s, j) in self.styled.iter_mut().zip(styled.iter()) {
            *s = j.position;
        }
        for &(p, c) in &self.bones {
            let (rp, rc) = (reference[p].position, reference[c].position);
            let (sp, sc) = (self.styled[p], self.styled[c]);
            let parent = styled[p].position;
            if !(rp.is_finite()
                && rc.is_finite()
                && sp.is_finite()
                && sc.is_finite()
                && parent.is_finite())
            {
                continue;
            }
            let length = rp.distance(rc);
            let dir = sc - sp;
            let dir_len = dir.length();
            styled[c].position = if dir_len > 1e-12 {
                parent + dir * (length / dir_len)
            } else {
                parent + (rc - rp)
            };
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{JointInfo, SkeletonKind};

    #[test]
    fn lengths_come_back_and_directions_stay() {
        let sk = Skeleton::kinect_v2();
        let reference: Vec<Joint> = (0..25)
            .map(|i| {
                Joint::tracked(DVec3::new(
                    i as f64 * 0.1,
                    (i as f64 * 0.7).sin(),
                    2.0 + 0.05 * i as f64,
                ))
            })
            .collect();
        let mut styled = reference.clone();
        for (i, j) in styled.iter_mut().enumerate() {
            j.position += DVec3::new(0.03 * (i as f64).cos(), 0.02, -0.01 * i as f64);
        }
        let before = styled.clone();
        let mut r = BoneRestorer::new(&sk);
        assert_eq!(r.bones().len(), 24);
        r.restore(&reference, &mut styled).unwrap();
        assert_eq!(styled[0].position, before[0].position, "the pelvis stays");
        for (p, c) in sk.bones() {
            let want = reference[p].position.distance(reference[c].position);
            let got = styled[p].position.distance(styled[c].position);
            assert!(
                (got - want).abs() <= 1e-12 * want,
                "{p}->{c}: {got} vs {want}"
            );
            let d0 = (before[c].position - before[p].position).normalize();
            let d1 = (styled[c].position - styled[p].position).normalize();
            assert!((d0 - d1).length() < 1e-12);
        }
        assert!(r.restore(&reference[..3], &mut styled).is_err());
    }

    #[test]
    fn joints_above_the_pelvis_are_left_alone() {
        let j = |name: &str, parent, kinect| JointInfo {
            name: name.into(),
            parent,
            kinect,
        };
        let sk = Skeleton::new(
            SkeletonKind::Bvh,
            "bvh",
            vec![
                j("joint_Root", None, None),
                j("Hips", Some(0), Some(KinectJoint::SpineBase)),
                j("Spine", Some(1), None),
            ],
        )
        .unwrap();
        let r = BoneRestorer::new(&sk);
        assert_eq!(r.bones(), &[(1, 2)]);
        let reference = vec![
            Joint::tracked(DVec3::ZERO),
            Joint::tracked(DVec3::Y),
            Joint::tracked(DVec3::new(0.0, 1.2, 0.0)),
        ];
        // Styled: the pelvis bounced up, the spine collapsed onto it.
        let mut styled = reference.clone();
        styled[1].position.y = 1.1;
        styled[2].position = styled[1].position;
        let mut r = r;
        r.restore(&reference, &mut styled).unwrap();
        assert_eq!(styled[0].position, DVec3::ZERO);
        assert_eq!(styled[1].position.y, 1.1);
        assert!((styled[2].position - DVec3::new(0.0, 1.3, 0.0)).length() < 1e-12);
    }
}
