//! Mirror: the performer's left and right swapped and the scene flipped about the
//! sensor's vertical plane (world x → −x), as a webcam preview looks. Done on the frame's
//! world positions after the style, so every schema gets it and a style applied to the
//! performer's left hand ends on the mirrored left (the avatar's right) with that hand.

use crate::skeleton::{Body, Skeleton};
use glam::DQuat;

/// For each joint of a skeleton, the joint it swaps with (itself for a joint on the
/// middle line): names that differ only by `Left`/`Right` (or `left`/`right`, `L`/`R`
/// as a first letter before an upper-case one: BVH's `LThumb`, `RHipJoint`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MirrorMap {
    partner: Vec<usize>,
}

/// The name on the other side, if `name` names a side.
fn other_side(name: &str) -> Option<String> {
    for (a, b) in [
        ("Left", "Right"),
        ("Right", "Left"),
        ("left", "right"),
        ("right", "left"),
    ] {
        if name.contains(a) {
            return Some(name.replacen(a, b, 1));
        }
    }
    let mut chars = name.chars();
    match (chars.next(), chars.next()) {
        (Some('L'), Some(c)) if c.is_ascii_uppercase() => Some(format!("R{}", &name[1..])),
        (Some('R'), Some(c)) if c.is_ascii_uppercase() => Some(format!("L{}", &name[1..])),
        _ => None,
    }
}

impl MirrorMap {
    /// The map of `skeleton`'s joints (allocates: once per skeleton).
    pub fn of(skeleton: &Skeleton) -> MirrorMap {
        let names: Vec<&str> = skeleton.joint_names().collect();
        let partner = names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                other_side(n)
                    .and_then(|o| names.iter().position(|m| *m == o))
                    .unwrap_or(i)
            })
            .collect();
        MirrorMap { partner }
    }

    /// The joint `i` swaps with.
    pub fn partner(&self, i: usize) -> usize {
        self.partner.get(i).copied().unwrap_or(i)
    }

    /// Mirrors `body` in place: every joint flipped (x → −x, its orientation with it) and
    /// each left joint swapped with its right. Allocation-free.
    pub fn apply(&self, body: &mut Body) {
        for j in body.joints.iter_mut() {
            j.position.x = -j.position.x;
            j.orientation = j.orientation.map(mirror_rotation);
        }
        for (i, &p) in self.partner.iter().enumerate() {
            if p > i && p < body.joints.len() {
                body.joints.swap(i, p);
            }
        }
    }
}

/// A rotation seen in the mirror x → −x: `(x, −y, −z, w)`.
pub fn mirror_rotation(q: DQuat) -> DQuat {
    DQuat::from_xyzw(q.x, -q.y, -q.z, q.w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Joint, KinectJoint};
    use glam::DVec3;

    #[test]
    fn kinect_and_nite_sides_pair_up_and_mirroring_twice_is_the_identity() {
        for sk in [Skeleton::kinect_v2(), Skeleton::nite2()] {
            let map = MirrorMap::of(&sk);
            let names: Vec<&str> = sk.joint_names().collect();
            for (i, n) in names.iter().enumerate() {
                let p = map.partner(i);
                assert_eq!(map.partner(p), i, "{n}");
                if n.contains("Left") {
                    assert_eq!(names[p], n.replace("Left", "Right"));
                }
            }
        }
        let sk = Skeleton::kinect_v2();
        let map = MirrorMap::of(&sk);
        let hl = sk.kinect_index(KinectJoint::HandLeft).unwrap();
        let hr = sk.kinect_index(KinectJoint::HandRight).unwrap();
        assert_eq!(map.partner(hl), hr);
        let head = sk.kinect_index(KinectJoint::Head).unwrap();
        assert_eq!(map.partner(head), head);
        let mut body = Body {
            id: 1,
            joints: (0..sk.len())
                .map(|i| Joint::tracked(DVec3::new(i as f64, 1.0, 2.0)))
                .collect(),
        };
        let before = body.clone();
        map.apply(&mut body);
        assert_eq!(body.joints[hl].position, DVec3::new(-(hr as f64), 1.0, 2.0));
        map.apply(&mut body);
        assert_eq!(body, before);
        assert_eq!(other_side("LThumb").as_deref(), Some("RThumb"));
        assert_eq!(other_side("Lower"), None);
    }
}
