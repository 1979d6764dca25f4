//! Body-part classes of actions (thesis Table 4.1): upper-body actions (waving, bowing,
//! pointing), lower-body actions (kicking) and whole-body actions (walking, running,
//! dancing). A style model keeps its pairs per class, and the transfer uses the class that
//! matches the input, because an angry wave and an angry walk differ in where the anger
//! shows.
//!
//! A clip (or a streaming window) is classified by where its motion energy sits. The
//! energy of a joint is the variance of its pelvis-relative body-local position, m²
//! (summed over x, y, z). The upper energy is the mean over the arm joints
//! [`UPPER_JOINTS`] (elbows, wrists, hands), the lower energy the mean over the leg joints
//! [`LOWER_JOINTS`] (knees, ankles, feet); shoulders and hips are left out because they
//! move rigidly with the trunk. With `f = lower / (upper + lower)`:
//! `f < upper_below` is upper-body, `f > lower_above` is lower-body, otherwise whole-body
//! (see [`ClassThresholds`] for the values and the data they were read from).

use crate::skeleton::KinectJoint;
use serde::{Deserialize, Serialize};

/// The body-part class of an action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BodyClass {
    /// The arms move, the legs stay (waving, bowing, pointing, calling).
    UpperBody,
    /// The legs move, the arms stay (kicking, stepping on the spot).
    LowerBody,
    /// Both move (walking, running, dancing).
    WholeBody,
}

impl BodyClass {
    /// All classes, in the order models list them.
    pub const ALL: [BodyClass; 3] = [
        BodyClass::UpperBody,
        BodyClass::LowerBody,
        BodyClass::WholeBody,
    ];

    /// The name used in model files and on the command line (`upper-body`, ...).
    pub fn name(self) -> &'static str {
        match self {
            BodyClass::UpperBody => "upper-body",
            BodyClass::LowerBody => "lower-body",
            BodyClass::WholeBody => "whole-body",
        }
    }

    /// The class named `name` (`upper-body`, `lower-body`, `whole-body`; also `upper`,
    /// `lower`, `whole`).
    pub fn from_name(name: &str) -> Option<BodyClass> {
        match name {
            "upper-body" | "upper" => Some(BodyClass::UpperBody),
            "lower-body" | "lower" => Some(BodyClass::LowerBody),
            "whole-body" | "whole" => Some(BodyClass::WholeBody),
            _ => None,
        }
    }

    /// Index 0..3 in [`BodyClass::ALL`] order.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The classes to try, in order, when a model has no pairs of this class: the class
    /// itself, then whole-body (it holds both halves' style), then the rest.
    pub fn fallbacks(self) -> [BodyClass; 3] {
        match self {
            BodyClass::UpperBody => [
                BodyClass::UpperBody,
                BodyClass::WholeBody,
                BodyClass::LowerBody,
            ],
            BodyClass::LowerBody => [
                BodyClass::LowerBody,
                BodyClass::WholeBody,
                BodyClass::UpperBody,
            ],
            BodyClass::WholeBody => [
                BodyClass::WholeBody,
                BodyClass::UpperBody,
                BodyClass::LowerBody,
            ],
        }
    }
}

impl std::fmt::Display for BodyClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for BodyClass {
    type Err = String;
    fn from_str(s: &str) -> Result<BodyClass, String> {
        BodyClass::from_name(s).ok_or_else(|| {
            format!("'{s}' is not a body-part class; expected upper-body, lower-body or whole-body")
        })
    }
}

/// The arm joints whose motion energy makes the upper energy.
pub const UPPER_JOINTS: [KinectJoint; 6] = [
    KinectJoint::ElbowLeft,
    KinectJoint::WristLeft,
    KinectJoint::HandLeft,
    KinectJoint::ElbowRight,
    KinectJoint::WristRight,
    KinectJoint::HandRight,
];

/// The leg joints whose motion energy makes the lower energy.
pub const LOWER_JOINTS: [KinectJoint; 6] = [
    KinectJoint::KneeLeft,
    KinectJoint::AnkleLeft,
    KinectJoint::FootLeft,
    KinectJoint::KneeRight,
    KinectJoint::AnkleRight,
    KinectJoint::FootRight,
];

/// Thresholds on the lower-body energy fraction `f = lower / (upper + lower)`.
///
/// The defaults were read off the real data (`moodcast learn` prints each pair's fraction;
/// the README lists them all). Bandai Namco neutral clips: the arm gestures bow 0.10,
/// bye 0.02, byebye 0.07, guide 0.10, call 0.04/0.08, respond 0.03, slash 0.17/0.37;
/// locomotion walk-left 0.51, walk-right 0.51, run 0.64, dash 0.58; kick 0.52 and punch
/// 0.41/0.59 (the arms balance, the feet step); dance 0.41; walk-back 0.996 (walking
/// backwards without swinging the arms). The Kinect v2 gesture recordings sit at
/// 0.003..0.015; the seated Kinect `Rec01_joints` recording at 0.79 from its noisy
/// inferred legs when every joint counts, 0 with the legs left out because Kinect tracks
/// them in 2–10 % of its frames ([`crate::style::analysis::tracks::LocalTracks::classify`] counts
/// only joints tracked in at least half the frames).
/// `upper_below = 0.25` sits in the gap above every neutral gesture but the second slash,
/// `lower_above = 0.8` above every clip whose arms move with its legs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClassThresholds {
    /// Below this fraction the action is upper-body.
    pub upper_below: f64,
    /// Above this fraction the action is lower-body.
    pub lower_above: f64,
    /// Below this total energy (m², upper + lower) nothing moves enough to tell; the
    /// action counts as whole-body.
    pub still_below_m2: f64,
}

impl Default for ClassThresholds {
    fn default() -> ClassThresholds {
        ClassThresholds {
            upper_below: 0.25,
            lower_above: 0.8,
            still_below_m2: 1e-6,
        }
    }
}

/// The outcome of classifying a clip or a window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Classification {
    /// The class.
    pub class: BodyClass,
    /// Mean motion energy of the available [`UPPER_JOINTS`], m².
    pub upper_energy_m2: f64,
    /// Mean motion energy of the available [`LOWER_JOINTS`], m².
    pub lower_energy_m2: f64,
    /// `lower / (upper + lower)`; 0.5 when nothing moves.
    pub lower_fraction: f64,
}

/// Classifies from per-region mean energies (m²).
pub fn classify_energies(
    upper_energy_m2: f64,
    lower_energy_m2: f64,
    t: &ClassThresholds,
) -> Classification {
    let total = upper_energy_m2 + lower_energy_m2;
    let (class, lower_fraction) = if total.is_nan() || total < t.still_below_m2 {
        (BodyClass::WholeBody, 0.5)
    } else {
        let f = lower_energy_m2 / total;
        let class = if f < t.upper_below {
            BodyClass::UpperBody
        } else if f > t.lower_above {
            BodyClass::LowerBody
        } else {
            BodyClass::WholeBody
        };
        (class, f)
    };
    Classification {
        class,
        upper_energy_m2,
        lower_energy_m2,
        lower_fraction,
    }
}

/// Classifies a window of `len` samples. `sample(joint, axis, t)` gives the
/// pelvis-relative body-local coordinate (metres) of `joint` on `axis` (0 = x, 1 = y,
/// 2 = z) at sample `t`, or `None` when the skeleton lacks the joint. Allocates nothing, so
/// the streaming stage can call it on its ring buffers. `None` when `len < 2` or the
/// skeleton has none of the arm and leg joints.
pub fn classify_samples<F>(len: usize, mut sample: F, t: &ClassThresholds) -> Option<Classification>
where
    F: FnMut(KinectJoint, usize, usize) -> Option<f64>,
{
    if len < 2 {
        return None;
    }
    let mut region = |joints: &[KinectJoint]| -> Option<f64> {
        let mut sum = 0.0;
        let mut count = 0usize;
        'joint: for &j in joints {
            let mut energy = 0.0;
            for axis in 0..3 {
                // Two-pass variance: mean, then mean squared deviation.
                let mut mean = 0.0;
                for i in 0..len {
                    match sample(j, axis, i) {
                        Some(v) => mean += v,
                        None => continue 'joint,
                    }
                }
                mean /= len as f64;
                let mut var = 0.0;
                for i in 0..len {
                    let d = sample(j, axis, i).unwrap_or(mean) - mean;
                    var += d * d;
                }
                energy += var / len as f64;
            }
            if energy.is_finite() {
                sum += energy;
                count += 1;
            }
        }
        (count > 0).then(|| sum / count as f64)
    };
    let upper = region(&UPPER_JOINTS);
    let lower = region(&LOWER_JOINTS);
    match (upper, lower) {
        (None, None) => None,
        (u, l) => Some(classify_energies(u.unwrap_or(0.0), l.unwrap_or(0.0), t)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_fallbacks_start_with_the_class() {
        for c in BodyClass::ALL {
            assert_eq!(BodyClass::from_name(c.name()), Some(c));
            assert_eq!(c.name().parse::<BodyClass>(), Ok(c));
            assert_eq!(c.fallbacks()[0], c);
            assert_eq!(BodyClass::ALL[c.index()], c);
        }
        assert!(
            "legs"
                .parse::<BodyClass>()
                .unwrap_err()
                .contains("upper-body")
        );
        assert_eq!(
            serde_json::to_string(&BodyClass::WholeBody).unwrap(),
            "\"whole-body\""
        );
    }

    #[test]
    fn energy_decides_the_class() {
        let t = ClassThresholds::default();
        let wave = |j: KinectJoint, axis: usize, i: usize| -> Option<f64> {
            let arm = UPPER_JOINTS.contains(&j);
            Some(if arm && axis == 0 {
                (i as f64 * 0.5).sin() * 0.3
            } else {
                0.001 * i as f64 / 60.0
            })
        };
        assert_eq!(
            classify_samples(60, wave, &t).unwrap().class,
            BodyClass::UpperBody
        );
        let kick = |j: KinectJoint, axis: usize, i: usize| -> Option<f64> {
            let leg = LOWER_JOINTS.contains(&j);
            Some(if leg && axis == 2 {
                (i as f64 * 0.5).sin() * 0.4
            } else {
                0.0
            })
        };
        assert_eq!(
            classify_samples(60, kick, &t).unwrap().class,
            BodyClass::LowerBody
        );
        let walk = |_: KinectJoint, axis: usize, i: usize| -> Option<f64> {
            Some(if axis == 2 {
                (i as f64 * 0.5).sin() * 0.3
            } else {
                0.0
            })
        };
        let c = classify_samples(60, walk, &t).unwrap();
        assert_eq!(c.class, BodyClass::WholeBody);
        assert!((c.lower_fraction - 0.5).abs() < 1e-12);
        let still = |_: KinectJoint, _: usize, _: usize| Some(1.0);
        assert_eq!(
            classify_samples(60, still, &t).unwrap().class,
            BodyClass::WholeBody
        );
        assert!(classify_samples(1, still, &t).is_none());
        assert!(classify_samples(60, |_, _, _| None, &t).is_none());
    }
}
