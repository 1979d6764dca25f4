//! Feet stay planted (DESIGN.md "Engine v2", Feet): a posture change and a time warp make
//! feet slide. Contacts are found on the input (an ankle low and slow), and after the
//! transfer each contact's ankle is held at one place (the output's mean position over
//! the contact) by two-bone IK of hip, knee and ankle, blended in and out over a few
//! frames; the foot below the ankle moves with it. Targets out of reach are clamped to
//! the leg's length, so the result is never NaN.

use crate::skeleton::{KinectJoint, Skeleton};
use glam::DVec3;

/// An ankle no higher than this above its lowest point over the clip may be in contact,
/// metres.
pub const CONTACT_HEIGHT_M: f64 = 0.06;
/// An ankle slower than this (horizontal) may be in contact, m/s.
pub const CONTACT_SPEED_M_S: f64 = 0.4;
/// Shorter runs of contact frames are ignored.
const MIN_CONTACT_FRAMES: usize = 3;
/// Frames over which a pin is blended in before and out after a contact.
const BLEND_FRAMES: usize = 3;

/// The joints of one leg (skeleton indices).
#[derive(Debug, Clone)]
pub struct Leg {
    pub hip: usize,
    pub knee: usize,
    pub ankle: usize,
    /// The ankle's descendants in the skeleton (they move with it).
    pub below_ankle: Vec<usize>,
}

impl Leg {
    /// Both legs of `skeleton` that have hip, knee and ankle mapped.
    pub fn of(skeleton: &Skeleton) -> Vec<Leg> {
        use KinectJoint as K;
        [
            (K::HipLeft, K::KneeLeft, K::AnkleLeft),
            (K::HipRight, K::KneeRight, K::AnkleRight),
        ]
        .iter()
        .filter_map(|&(h, k, a)| Leg::chain(skeleton, h, k, a))
        .collect()
    }

    /// The two-bone chain `root → middle → end` of `skeleton` (Kinect joints), with every
    /// joint below `end`; `None` when one of the three is not mapped.
    pub fn chain(
        skeleton: &Skeleton,
        root: KinectJoint,
        middle: KinectJoint,
        end: KinectJoint,
    ) -> Option<Leg> {
        let (hip, knee, ankle) = (
            skeleton.kinect_index(root)?,
            skeleton.kinect_index(middle)?,
            skeleton.kinect_index(end)?,
        );
        let below_ankle = (0..skeleton.len())
            .filter(|&u| {
                let mut cur = skeleton.joints()[u].parent;
                while let Some(p) = cur {
                    if p == ankle {
                        return true;
                    }
                    cur = skeleton.joints()[p].parent;
                }
                false
            })
            .collect();
        Some(Leg {
            hip,
            knee,
            ankle,
            below_ankle,
        })
    }
}

/// Per frame, whether the ankle at `ankle` (one position per frame, world metres, times
/// in µs) is in contact with the floor: low and slow, in runs of at least 3 frames.
pub fn contacts(ankle: &[DVec3], times_us: &[i64]) -> Vec<bool> {
    let n = ankle.len();
    if n < 2 {
        return vec![false; n];
    }
    let mut heights: Vec<f64> = ankle.iter().map(|p| p.y).collect();
    heights.sort_by(f64::total_cmp);
    let floor = heights[(n as f64 * 0.02) as usize];
    let speed = |i: usize| {
        let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
        let dt = (times_us[b] - times_us[a]) as f64 * 1e-6;
        let d = ankle[b] - ankle[a];
        if dt > 0.0 {
            (d.x * d.x + d.z * d.z).sqrt() / dt
        } else {
            0.0
        }
    };
    let mut on: Vec<bool> = (0..n)
        .map(|i| ankle[i].y - floor <= CONTACT_HEIGHT_M && speed(i) <= CONTACT_SPEED_M_S)
        .collect();
    let mut i = 0;
    while i < n {
        if !on[i] {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && on[i] {
            i += 1;
        }
        if i - start < MIN_CONTACT_FRAMES {
            on[start..i].fill(false);
        }
    }
    on
}

/// Places the knee and ankle of a two-bone chain so the ankle reaches `target` (clamped
/// to what the bones can reach), the knee bending toward where it was. Returns the new
/// (knee, ankle).
pub fn two_bone_ik(hip: DVec3, knee: DVec3, ankle: DVec3, target: DVec3) -> (DVec3, DVec3) {
    let l1 = hip.distance(knee);
    let l2 = knee.distance(ankle);
    let to = target - hip;
    let Some(u) = to.try_normalize() else {
        return (knee, ankle);
    };
    if !(l1 > 1e-9 && l2 > 1e-9 && l1.is_finite() && l2.is_finite()) {
        return (knee, ankle);
    }
    // The reachable band. With one bone millions of times the other the two ends cross in
    // floating point; the chain is then straight, at its full length.
    let longest = (l1 + l2) * (1.0 - 1e-6);
    let shortest = ((l1 - l2).abs() + 1e-6).min(longest);
    let reach = to.length().clamp(shortest, longest);
    let cos_a = ((l1 * l1 + reach * reach - l2 * l2) / (2.0 * l1 * reach)).clamp(-1.0, 1.0);
    let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
    let bend = knee - hip;
    let pole = (bend - u * bend.dot(u))
        .try_normalize()
        .or_else(|| u.any_orthonormal_vector().try_normalize())
        .unwrap_or(DVec3::Z);
    let new_knee = hip + (u * cos_a + pole * sin_a) * l1;
    let new_ankle = hip + u * reach;
    (new_knee, new_ankle)
}

/// Holds each contact of `leg` in the output: `frames[k]` are the output's joint
/// positions, `contact[k]` whether output frame k is in a contact of the input. Returns
/// the number of contacts held.
pub fn hold_contacts(frames: &mut [Vec<DVec3>], leg: &Leg, contact: &[bool]) -> usize {
    let n = frames.len().min(contact.len());
    // Runs of contact frames, each with its pin (the mean ankle position over it).
    let mut runs: Vec<(usize, usize, DVec3)> = Vec::new();
    let mut i = 0;
    while i < n {
        if !contact[i] {
            i += 1;
            continue;
        }
        let start = i;
        let mut sum = DVec3::ZERO;
        while i < n && contact[i] {
            sum += frames[i][leg.ankle];
            i += 1;
        }
        runs.push((start, i, sum / (i - start) as f64));
    }
    for (k, f) in frames.iter_mut().enumerate().take(n) {
        // The weight and pin of the nearest run within the blend distance.
        let mut best: Option<(f64, DVec3)> = None;
        for &(a, b, pin) in &runs {
            let w = if k >= a && k < b {
                1.0
            } else {
                let gap = if k < a { a - k } else { k + 1 - b };
                if gap > BLEND_FRAMES {
                    continue;
                }
                1.0 - gap as f64 / (BLEND_FRAMES + 1) as f64
            };
            if best.is_none_or(|(bw, _)| w > bw) {
                best = Some((w, pin));
            }
        }
        let Some((w, pin)) = best else {
            continue;
        };
        pull_ankle(f, leg, pin, w);
    }
    runs.len()
}

/// Moves the ankle of `leg` in the joint positions `p` the fraction `w` of the way to
/// `pin` by two-bone IK (hip fixed, the knee bending as it did), the joints below the
/// ankle moved with it.
pub fn pull_ankle(p: &mut [DVec3], leg: &Leg, pin: DVec3, w: f64) {
    let target = p[leg.ankle].lerp(pin, w);
    let (knee, ankle) = two_bone_ik(p[leg.hip], p[leg.knee], p[leg.ankle], target);
    let shift = ankle - p[leg.ankle];
    p[leg.knee] = knee;
    p[leg.ankle] = ankle;
    for &u in &leg.below_ankle {
        p[u] += shift;
    }
}

/// The median horizontal ankle speed (m/s) over the frames marked in `contact`, from
/// per-frame ankle positions and times (µs); `None` without such frames.
pub fn median_contact_speed(ankle: &[DVec3], times_us: &[i64], contact: &[bool]) -> Option<f64> {
    let n = ankle.len();
    let mut speeds: Vec<f64> = (0..n)
        .filter(|&i| contact.get(i).copied().unwrap_or(false))
        .filter_map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let dt = (times_us[b] - times_us[a]) as f64 * 1e-6;
            let d = ankle[b] - ankle[a];
            (dt > 0.0).then(|| (d.x * d.x + d.z * d.z).sqrt() / dt)
        })
        .collect();
    if speeds.is_empty() {
        return None;
    }
    speeds.sort_by(f64::total_cmp);
    Some(speeds[speeds.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ik_reaches_a_reachable_target_with_the_bone_lengths_kept() {
        let hip = DVec3::new(0.0, 1.0, 0.0);
        let knee = DVec3::new(0.0, 0.55, -0.05);
        let ankle = DVec3::new(0.0, 0.1, 0.0);
        let target = DVec3::new(0.1, 0.15, 0.1);
        let (k, a) = two_bone_ik(hip, knee, ankle, target);
        assert!(a.distance(target) < 1e-9);
        assert!((k.distance(hip) - knee.distance(hip)).abs() < 1e-9);
        assert!((k.distance(a) - knee.distance(ankle)).abs() < 1e-9);
        // The knee still bends forward (−Z), as it did.
        assert!(k.z < 0.0);
    }

    #[test]
    fn ik_clamps_out_of_reach_targets_and_never_gives_nan() {
        let hip = DVec3::new(0.0, 1.0, 0.0);
        let knee = DVec3::new(0.0, 0.55, 0.0);
        let ankle = DVec3::new(0.0, 0.1, 0.0);
        for target in [DVec3::new(0.0, -5.0, 0.0), hip, DVec3::new(3.0, 1.0, 0.0)] {
            let (k, a) = two_bone_ik(hip, knee, ankle, target);
            assert!(k.is_finite() && a.is_finite(), "{target}");
            assert!(a.distance(hip) <= 0.9 + 1e-6);
        }
    }

    #[test]
    fn ik_with_one_bone_millions_of_times_the_other_stays_finite() {
        // The fuzzer's crash: bones of 5.1e6 m and 2 m, where the reachable band's ends
        // cross in floating point (min 5132748.9 > max 5132744.2).
        let hip = DVec3::new(0.0, 0.0, 0.0);
        let knee = DVec3::new(5_132_746.0, 0.0, 0.0);
        let ankle = DVec3::new(5_132_746.0, 2.0, 0.0);
        for target in [DVec3::new(1.0, 1.0, 0.0), DVec3::new(9e6, 0.0, 0.0)] {
            let (k, a) = two_bone_ik(hip, knee, ankle, target);
            assert!(k.is_finite() && a.is_finite(), "{target}: {k} {a}");
        }
        let nan = DVec3::splat(f64::NAN);
        let (k, a) = two_bone_ik(hip, nan, ankle, DVec3::ONE);
        assert!(k.is_nan() && a == ankle, "a NaN bone is left as it was");
    }

    #[test]
    fn contacts_are_low_slow_runs() {
        let times: Vec<i64> = (0..20).map(|i| i * 33_333).collect();
        // Standing for 8 frames, swinging for 6, standing again.
        let ankle: Vec<DVec3> = (0..20)
            .map(|i| match i {
                0..8 => DVec3::new(0.0, 0.1, 0.0),
                8..14 => DVec3::new(0.1 * (i - 7) as f64, 0.25, 0.0),
                _ => DVec3::new(0.6, 0.1, 0.0),
            })
            .collect();
        let c = contacts(&ankle, &times);
        assert!(c[..7].iter().all(|&x| x));
        assert!(c[9..13].iter().all(|&x| !x));
        assert!(c[15..].iter().all(|&x| x));
    }
}
