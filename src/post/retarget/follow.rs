//! Following one body of a live stream ([`BodyRetargeter`]).

use super::limits::{GuessLimit, TwistShare};
use super::positions::KinectPositions;
use super::rest::{LEGS_TRACKED_FRAMES, RestEstimator, legs_tracked, pelvis_tracked};
use super::rig::RestPose;
use super::solve::{RigPose, solve};
use crate::post::calibration::{BodyCalibration, Fade};
use crate::skeleton::{Body, Skeleton};

/// Follows one body of a live stream: measures its rest pose over its first frames (the
/// estimate is refreshed every frame until then, then frozen), solves every frame, and
/// starts over when another body id takes its place.
#[derive(Debug, Clone)]
pub struct BodyRetargeter {
    estimator: RestEstimator,
    rest: RestPose,
    body_id: Option<u32>,
    pose: RigPose,
    twist: TwistShare,
    guess: GuessLimit,
    /// Whether the legs are followed (tracked), with the run of frames so far.
    legs: Option<bool>,
    legs_run: u32,
    /// The rest pose a performer's calibration is measuring (its second's frames).
    recalibration: RestEstimator,
    /// True while `recalibration` is being fed.
    recalibrating: bool,
    /// A calibration's rest pose being faded in: from, to, and the fade.
    adopting: Option<(RestPose, RestPose, Fade)>,
    /// True once a calibration set the rest pose: the first frames' estimate is over.
    rest_from_calibration: bool,
}

/// `from` turned `w` (0..1) of the way to `to`: directions along the great circle (a
/// normalised blend), lengths and floor linearly.
fn blend_rest(from: &RestPose, to: &RestPose, w: f64) -> RestPose {
    let mut out = to.clone();
    for (o, (a, b)) in out
        .directions
        .iter_mut()
        .zip(from.directions.iter().zip(&to.directions))
    {
        *o = a.lerp(*b, w).try_normalize().unwrap_or(*b);
    }
    for (o, (a, b)) in out
        .lengths
        .iter_mut()
        .zip(from.lengths.iter().zip(&to.lengths))
    {
        *o = a + (b - a) * w;
    }
    out.floor_y = match (from.floor_y, to.floor_y) {
        (Some(a), Some(b)) => Some(a + (b - a) * w),
        (a, b) => b.or(a),
    };
    out
}

impl BodyRetargeter {
    /// Measures the rest pose over the first `calibration_frames` frames of each body
    /// (60 frames: 2 s of Kinect v2).
    pub fn new(calibration_frames: usize) -> BodyRetargeter {
        BodyRetargeter {
            estimator: RestEstimator::new(calibration_frames),
            rest: RestPose::default(),
            body_id: None,
            pose: RigPose::default(),
            twist: TwistShare::default(),
            guess: GuessLimit::default(),
            legs: None,
            legs_run: 0,
            recalibration: RestEstimator::new(calibration_frames),
            recalibrating: false,
            adopting: None,
            rest_from_calibration: false,
        }
    }

    /// Follows the performer's calibration of this body (`calibration`, at frame time
    /// `t_us`; call before [`BodyRetargeter::update`]): while it measures, its frames are
    /// the new rest pose's (bone lengths, measured rest directions, floor); when it ends,
    /// that rest pose fades in with the calibration's own fade, and is kept.
    pub fn follow_calibration(
        &mut self,
        skeleton: &Skeleton,
        body: &Body,
        calibration: Option<&BodyCalibration>,
        t_us: i64,
    ) {
        if self.body_id != Some(body.id) {
            return;
        }
        let measuring = calibration
            .and_then(|c| c.measuring)
            .is_some_and(|(start, end)| (start..=end).contains(&t_us));
        if measuring {
            if !self.recalibrating {
                self.recalibration.clear();
                self.recalibrating = true;
            }
            self.recalibration.add(&KinectPositions::of(skeleton, body));
        } else if self.recalibrating {
            self.recalibrating = false;
            if self.recalibration.frames() > 0 {
                let fade = calibration
                    .and_then(|c| c.hips.map(|h| h.0))
                    .unwrap_or(Fade::from(t_us));
                self.adopting = Some((self.rest.clone(), self.recalibration.estimate(), fade));
                self.rest_from_calibration = true;
            }
        }
        if let Some((from, to, fade)) = &self.adopting {
            let w = fade.progress(t_us);
            self.rest = blend_rest(from, to, w);
            if w >= 1.0 {
                self.adopting = None;
            }
        }
    }

    /// [`BodyRetargeter::follow_calibration`], then [`BodyRetargeter::update`]: what a
    /// sink that follows the performer's calibrations calls each frame.
    pub fn update_calibrated(
        &mut self,
        skeleton: &Skeleton,
        body: &Body,
        calibration: Option<&BodyCalibration>,
        t_us: i64,
    ) -> &RigPose {
        self.follow_calibration(skeleton, body, calibration, t_us);
        self.update(skeleton, body)
    }

    /// Solves `body` (of `skeleton`), updating the rest pose while it is being measured.
    pub fn update(&mut self, skeleton: &Skeleton, body: &Body) -> &RigPose {
        if self.body_id != Some(body.id) {
            self.body_id = Some(body.id);
            self.estimator.clear();
            self.twist.reset();
            self.guess.reset();
            self.legs = None;
            self.recalibrating = false;
            self.adopting = None;
            self.rest_from_calibration = false;
        }
        let positions = KinectPositions::of(skeleton, body);
        if !self.estimator.is_full() && !self.rest_from_calibration {
            self.estimator.add(&positions);
            self.rest = self.estimator.estimate();
        }
        self.pose = solve(&positions, &self.rest);
        // Guesses limited first, so that the forearm's twist is shared out of what is sent.
        self.guess.apply(&mut self.pose, &positions, &self.rest);
        self.twist.apply(&mut self.pose, &self.rest);
        self.follow_legs(legs_tracked(&positions), pelvis_tracked(&positions));
        &self.pose
    }

    /// Legs inferred this frame are not followed from that frame on; tracked again, they
    /// are followed after [`LEGS_TRACKED_FRAMES`] tracked frames in a row. Following
    /// starts only from a tracked pelvis: legs that hang off a pelvis Kinect only guesses
    /// (a seated performer's first frame: `Rec01_joints` infers SpineBase 9 cm low but
    /// tracks the knees) would put the hips through the floor, then flip when held.
    fn follow_legs(&mut self, legs: bool, pelvis: bool) {
        let was = self.legs;
        let counts = legs && (pelvis || was == Some(true));
        self.legs_run = if counts { self.legs_run + 1 } else { 0 };
        self.legs = Some(match was {
            None => counts,
            Some(_) if !legs => false,
            Some(was) => was || self.legs_run >= LEGS_TRACKED_FRAMES,
        });
    }

    /// True while the legs are tracked well enough to follow (see
    /// [`BodyRetargeter::update`]); false while they are inferred (a seated or
    /// upper-body performer, legs out of view).
    pub fn legs_followed(&self) -> bool {
        self.legs.unwrap_or(true)
    }

    /// The rest pose in use.
    pub fn rest(&self) -> &RestPose {
        &self.rest
    }

    /// The last solved pose.
    pub fn pose(&self) -> &RigPose {
        &self.pose
    }

    /// True once the rest pose is frozen (its first frames measured, or a performer's
    /// calibration taken) and no calibration is measuring it.
    pub fn is_calibrated(&self) -> bool {
        (self.estimator.is_full() || self.rest_from_calibration) && !self.recalibrating
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::{ReadOptions, read_clip};
    use crate::skeleton::KinectJoint;

    /// `body` shrunk by `scale` about its pelvis (a performer measured crouched or far).
    fn scaled(skeleton: &Skeleton, body: &Body, scale: f64) -> Body {
        let mut b = body.clone();
        let pelvis = skeleton
            .kinect_index(KinectJoint::SpineBase)
            .map(|i| body.joints[i].position)
            .unwrap();
        for j in &mut b.joints {
            j.position = pelvis + (j.position - pelvis) * scale;
        }
        b
    }

    #[test]
    fn a_calibration_measures_the_rest_pose_anew_and_fades_it_in() {
        let path = crate::testdata::fixtures().join("kinect-v2/Ges01_wavehand.csv");
        let (clip, _) = read_clip(&path, &ReadOptions::default()).unwrap();
        let sk = &clip.skeleton;
        let body = |f: usize| &clip.frames[f].bodies[0];
        let time = |f: usize| clip.frames[f].time_us;
        let mut follower = BodyRetargeter::new(60);
        // The first 60 frames measure a body 20 % too small.
        for f in 0..60 {
            follower.follow_calibration(sk, &scaled(sk, body(f), 0.8), None, time(f));
            follower.update(sk, &scaled(sk, body(f), 0.8));
        }
        assert!(follower.is_calibrated());
        let before = follower.rest().clone();
        // What the calibration's frames (60..90, the body as it is) measure on their own.
        let mut own = RestEstimator::new(60);
        for f in 60..=90 {
            own.add(&KinectPositions::of(sk, body(f)));
        }
        let expected = own.estimate();
        let (start, end) = (time(60), time(90));
        let measuring = BodyCalibration {
            measuring: Some((start, end)),
            ..BodyCalibration::default()
        };
        for f in 60..=90 {
            follower.follow_calibration(sk, body(f), Some(&measuring), time(f));
            follower.update(sk, body(f));
            assert!(!follower.is_calibrated(), "frame {f}: measuring");
            assert_eq!(follower.rest(), &before, "frame {f}: kept while measuring");
        }
        let done = BodyCalibration {
            hips: Some((Fade::from(end), None, 1.0)),
            done: 1,
            ..BodyCalibration::default()
        };
        let spine = 11; // the rig's Spine: SpineMid to SpineShoulder, 25 % longer now
        let mut last = before.lengths[spine];
        let total = expected.lengths[spine] - before.lengths[spine];
        assert!(total > 0.01, "{total}");
        for f in 91..clip.frames.len() {
            follower.follow_calibration(sk, body(f), Some(&done), time(f));
            follower.update(sk, body(f));
            assert!(follower.is_calibrated());
            let now = follower.rest().lengths[spine];
            // Smoothstep over FADE_S: at most 1.5 × the change × dt / FADE_S a frame.
            let dt_s = (time(f) - time(f - 1)) as f64 * 1e-6;
            let most = 1.5 * total * dt_s / crate::post::calibration::FADE_S;
            assert!(
                (now - last).abs() <= most + 1e-9,
                "frame {f}: {now} after {last}"
            );
            last = now;
        }
        for (a, b) in follower.rest().lengths.iter().zip(&expected.lengths) {
            assert!((a - b).abs() < 1e-12, "{a} {b}");
        }
    }
}
