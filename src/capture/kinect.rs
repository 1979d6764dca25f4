//! The `kinect` source: skeletons from a depth camera through OpenNI2 + NiTE2.
//!
//! - OpenNI2 (linked, `openni2-sys`) checks that a device is there and, when
//!   `capture.device_uri` names one, opens it; NiTE2 (loaded at run time, [`super::nite`])
//!   tracks users on it (`niteInitializeUserTrackerByDevice`), or on the first device when
//!   no URI is given (`niteInitializeUserTracker`).
//! - Every new user gets `niteStartSkeletonTracking` at once (NiTE 2 calibrates without a
//!   pose). User and skeleton changes (new, calibrating, calibration failed, tracked,
//!   tracking lost, lost) are logged, counted in [`KinectStats`] and queued as
//!   [`UserEvent`]s.
//! - A frame holds the users whose skeleton is tracked, in [`Skeleton::nite2`] (15 joints):
//!   NiTE's millimetres become metres with the axes unchanged (OpenNI2's real-world space:
//!   Y up, Z away from the sensor, X to the sensor's left for the default mirrored depth —
//!   moodcast's world space); the position confidence is kept, and gives the tracking
//!   state (> 0.5 tracked, > 0 inferred, else not tracked); the orientation is kept when
//!   its confidence is above 0.
//! - Losing the device or the tracker (read errors in a row, or no frame for
//!   [`KinectOptions::stall_timeout`]) is reported and the tracker is re-created with
//!   exponential back-off, for as long as it takes; the `stop` flag ends it within 50 ms.
//!
//! Without the `kinect` cargo feature, [`KinectSource::open`] exists too and returns an
//! error saying how to get a build with it ([`NOT_BUILT`]).

#[cfg(feature = "kinect")]
pub use live::*;
#[cfg(not(feature = "kinect"))]
pub use unavailable::*;

/// What to do when this build has no Kinect support (`devices`, `--source kinect`).
pub const NOT_BUILT: &str = "\
this moodcast was built without Kinect support (the `kinect` cargo feature).
Rebuild it with the feature: `cargo install --path . --features kinect` (or `cargo build --release --features kinect`).
Building it needs OpenNI2's headers and libclang (bindgen): `sudo apt install libopenni2-dev libclang-dev clang pkg-config`.
Running it needs NiTE2 (PrimeSense's skeleton tracker; `moodcast devices` in that build says how to install it)
and an OpenNI2 driver for the camera (Kinect v1: libfreenect, Kinect v2: libfreenect2, Orbbec: Orbbec's OpenNI2 SDK).
This build can take skeletons from other trackers over OSC instead: `--source osc:7110` (OSCeleton, KinectV2-OSC).";

#[cfg(not(feature = "kinect"))]
mod unavailable {
    use crate::capture::{CaptureConfig, CaptureError, Source};
    use crate::skeleton::{Frame, Skeleton};
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;

    /// The Kinect source of builds without the `kinect` feature: it cannot be opened.
    #[derive(Debug)]
    pub enum KinectSource {}

    impl KinectSource {
        /// Always fails with [`super::NOT_BUILT`].
        pub fn open(_config: &CaptureConfig) -> Result<KinectSource, CaptureError> {
            Err(CaptureError::Device(super::NOT_BUILT.to_string()))
        }
    }

    impl Source for KinectSource {
        fn skeleton(&self) -> Arc<Skeleton> {
            match *self {}
        }
        fn nominal_rate_hz(&self) -> f64 {
            match *self {}
        }
        fn describe(&self) -> String {
            match *self {}
        }
        fn next_frame_into(
            &mut self,
            _stop: &AtomicBool,
            _frame: &mut Frame,
        ) -> Result<bool, CaptureError> {
            match *self {}
        }
    }
}

#[cfg(feature = "kinect")]
mod live;
