//! Following one body of a live stream ([`BodyRetargeter`]).

use super::limits::{GuessLimit, TwistShare};
use super::positions::KinectPositions;
use super::rest::{LEGS_TRACKED_FRAMES, RestEstimator, legs_tracked, pelvis_tracked};
use super::rig::RestPose;
use super::solve::{RigPose, solve};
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
        }
    }

    /// Solves `body` (of `skeleton`), updating the rest pose while it is being measured.
    pub fn update(&mut self, skeleton: &Skeleton, body: &Body) -> &RigPose {
        if self.body_id != Some(body.id) {
            self.body_id = Some(body.id);
            self.estimator.clear();
            self.twist.reset();
            self.guess.reset();
            self.legs = None;
        }
        let positions = KinectPositions::of(skeleton, body);
        if !self.estimator.is_full() {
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

    /// True once the rest pose is frozen.
    pub fn is_calibrated(&self) -> bool {
        self.estimator.is_full()
    }
}
