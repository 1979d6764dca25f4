//! How joints that are not transformed themselves move, in the offline transfer
//! (`style::positional::transfer`) and the stream (`style::stream`) alike: a joint between styled
//! joints moves by the mean displacement of its nearest styled ancestor and nearest
//! styled descendants, a leaf follows its nearest styled ancestor rigidly, and joints
//! above the pelvis (a BVH `joint_Root`) or with nothing styled around them stay.

use crate::skeleton::{KinectJoint, Skeleton};

/// How one joint moves.
#[derive(Debug, Clone, PartialEq)]
pub enum Follow {
    /// Transformed itself.
    Styled,
    /// Passes through.
    Still,
    /// Moves by the mean displacement of these (styled) joints.
    Mean(Vec<usize>),
}

/// The plan for `skeleton` when the joints marked in `styled` are transformed.
pub fn follow_plan(skeleton: &Skeleton, styled: &[bool]) -> Vec<Follow> {
    let n = skeleton.len();
    let mut children = vec![Vec::new(); n];
    for (p, c) in skeleton.bones() {
        children[p].push(c);
    }
    let mut above_pelvis = vec![false; n];
    if let Some(p) = skeleton.kinect_index(KinectJoint::SpineBase) {
        let mut cur = skeleton.joints()[p].parent;
        while let Some(c) = cur {
            above_pelvis[c] = true;
            cur = skeleton.joints()[c].parent;
        }
    }
    (0..n)
        .map(|j| {
            if styled.get(j).copied().unwrap_or(false) {
                return Follow::Styled;
            }
            if above_pelvis[j] {
                return Follow::Still;
            }
            let mut from = Vec::new();
            let mut cur = skeleton.joints()[j].parent;
            while let Some(a) = cur {
                if styled[a] {
                    from.push(a);
                    break;
                }
                cur = skeleton.joints()[a].parent;
            }
            let mut stack = children[j].clone();
            while let Some(c) = stack.pop() {
                if styled[c] {
                    from.push(c);
                } else {
                    stack.extend(children[c].iter().copied());
                }
            }
            if from.is_empty() {
                Follow::Still
            } else {
                Follow::Mean(from)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_tips_follow_the_hands_and_styled_joints_stay_styled() {
        let sk = Skeleton::kinect_v2();
        let mut styled = vec![true; 25];
        for k in [
            KinectJoint::HandTipLeft,
            KinectJoint::ThumbLeft,
            KinectJoint::SpineMid,
        ] {
            styled[k.index()] = false;
        }
        let plan = follow_plan(&sk, &styled);
        assert_eq!(
            plan[KinectJoint::HandTipLeft.index()],
            Follow::Mean(vec![KinectJoint::HandLeft.index()])
        );
        assert_eq!(plan[KinectJoint::Head.index()], Follow::Styled);
        // SpineMid sits between SpineBase and SpineShoulder: the mean of both.
        let Follow::Mean(from) = &plan[KinectJoint::SpineMid.index()] else {
            panic!("{plan:?}")
        };
        assert!(
            from.contains(&KinectJoint::SpineBase.index())
                && from.contains(&KinectJoint::SpineShoulder.index())
        );
        assert!(
            follow_plan(&sk, &[false; 25])
                .iter()
                .all(|f| *f == Follow::Still)
        );
    }
}
