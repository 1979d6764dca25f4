//! Where skeletons come from. A [`Source`] yields [`Frame`]s one at a time, paced as they
//! happen (live) or by their own timestamps (replay); the capture thread of
//! [`crate::pipeline`] drives it.
//!
//! - [`replay`]: plays any motion file at a speed factor, optionally looped and trimmed.

pub mod kinect;
#[cfg(feature = "kinect")]
pub mod nite;
#[cfg(feature = "kinect")]
pub mod nite_abi;
pub mod open;
#[cfg(feature = "kinect")]
pub mod openni;
pub mod osc_in;
pub mod replay;

use crate::skeleton::{Frame, Skeleton, TrackingState};
pub use open::{open_live_source, open_source};
use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// At most this many user events wait in a live source's queue; older ones are dropped.
const EVENT_QUEUE: usize = 256;

/// The tracking state a tracker's joint confidence (0..1) stands for, as NiTE2 and
/// OSCeleton rate joints: above 0.5 tracked, above 0 inferred, else not tracked.
pub(crate) fn state_of_confidence(confidence: f32) -> TrackingState {
    if confidence > 0.5 {
        TrackingState::Tracked
    } else if confidence > 0.0 {
        TrackingState::Inferred
    } else {
        TrackingState::NotTracked
    }
}

/// Queues `event`, dropping the oldest when [`EVENT_QUEUE`] are already waiting.
pub(crate) fn push_event<T>(events: &mut VecDeque<T>, event: T) {
    if events.len() >= EVENT_QUEUE {
        events.pop_front();
    }
    events.push_back(event);
}

/// An error from a source. Live sources retry on their own; what reaches the pipeline
/// ends the capture.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// Opening or reading a file failed.
    #[error(transparent)]
    Format(#[from] crate::formats::FormatError),
    /// A device, library or socket problem, with what to do about it.
    #[error("{0}")]
    Device(String),
    /// A bad setting for the source.
    #[error("{0}")]
    Config(String),
}

/// A producer of skeleton frames.
pub trait Source: Send {
    /// The joint set every body of every frame speaks.
    fn skeleton(&self) -> Arc<Skeleton>;

    /// The nominal frame rate, Hz.
    fn nominal_rate_hz(&self) -> f64;

    /// A short description for the status line and logs ("Ges01_wavehand.csv at 1x").
    fn describe(&self) -> String;

    /// Blocks until the next frame is due and fills `frame` with it in place (reusing its
    /// buffers, so that a recycled frame costs no allocation); `Ok(false)` at the end of
    /// input. Must return within about 100 ms once `stop` is set (then `Ok(false)`). The
    /// pipeline calls this with recycled frames.
    fn next_frame_into(
        &mut self,
        stop: &AtomicBool,
        frame: &mut Frame,
    ) -> Result<bool, CaptureError>;

    /// Like [`Source::next_frame_into`], into a new frame; `Ok(None)` at the end of input.
    fn next_frame(&mut self, stop: &AtomicBool) -> Result<Option<Frame>, CaptureError> {
        let mut frame = Frame::default();
        Ok(self.next_frame_into(stop, &mut frame)?.then_some(frame))
    }

    /// True for sources that produce frames in real time whether or not anyone keeps up
    /// (Kinect, OSC in, paced replay): the pipeline then drops the oldest frame when a
    /// queue is full. False for files replayed as fast as possible, where the pipeline
    /// applies backpressure instead so that no frame is lost.
    fn is_live(&self) -> bool {
        true
    }

    /// The source's own counters (what it dropped and why), shared so that they can be
    /// read while and after the pipeline runs it; `None` for sources without any.
    fn counters(&self) -> Option<Arc<SourceCounters>> {
        None
    }

    /// Where to report the hand states the source gives itself (KinectV2-OSC's); sources
    /// without any ignore it.
    fn report_hands_to(&mut self, _hands: Arc<crate::post::fingers::SourceHands>) {}
}

/// Counters a source keeps of what it received and dropped (the OSC source: see
/// [`osc_in::OscStats`]), published as it runs; relaxed atomics, read at any time.
#[derive(Debug, Default)]
pub struct SourceCounters {
    /// Datagrams that did not decode, messages with wrong arguments: dropped.
    pub malformed: std::sync::atomic::AtomicU64,
    /// Messages for addresses or joints the source does not use.
    pub ignored: std::sync::atomic::AtomicU64,
    /// Bodies with too few joints in a frame, left out.
    pub fragments: std::sync::atomic::AtomicU64,
    /// Empty frames made while the sender was silent.
    pub idle_frames: std::sync::atomic::AtomicU64,
    /// Complete frames dropped because nobody took them in time.
    pub dropped_frames: std::sync::atomic::AtomicU64,
    /// Socket errors other than time-outs.
    pub socket_errors: std::sync::atomic::AtomicU64,
}

impl SourceCounters {
    /// The counters by name, in a fixed order.
    pub fn snapshot(&self) -> Vec<(&'static str, u64)> {
        use std::sync::atomic::Ordering::Relaxed;
        vec![
            ("malformed", self.malformed.load(Relaxed)),
            ("ignored", self.ignored.load(Relaxed)),
            ("fragments", self.fragments.load(Relaxed)),
            ("idle_frames", self.idle_frames.load(Relaxed)),
            ("dropped_frames", self.dropped_frames.load(Relaxed)),
            ("socket_errors", self.socket_errors.load(Relaxed)),
        ]
    }

    /// "12 malformed, 3 ignored, ..." (the counters that are not 0; "nothing dropped").
    pub fn report(&self) -> String {
        let parts: Vec<String> = self
            .snapshot()
            .into_iter()
            .filter(|(_, v)| *v > 0)
            .map(|(k, v)| format!("{v} {}", k.replace('_', " ")))
            .collect();
        if parts.is_empty() {
            "nothing dropped".into()
        } else {
            parts.join(", ")
        }
    }
}

use crate::settings::KeyError;
use serde::{Deserialize, Serialize};

/// `[capture]`: live sources.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CaptureConfig {
    /// Path to `libNiTE2.so` (or its folder); empty = `NITE2_REDIST64`, then the library
    /// search path.
    pub nite2_path: String,
    /// OpenNI2 device URI to open; empty = the first device.
    pub device_uri: String,
    /// Address the `osc:PORT` source binds to (127.0.0.1 unless you need other machines).
    pub osc_bind: String,
    /// The frame rate the `osc:PORT` sender sends at, Hz: the streaming style stage's
    /// sample grid (its frequency bins) assumes it. 30 for Kinect-based senders.
    pub osc_rate_hz: f64,
}

impl Default for CaptureConfig {
    fn default() -> CaptureConfig {
        CaptureConfig {
            nite2_path: String::new(),
            device_uri: String::new(),
            osc_bind: "127.0.0.1".into(),
            osc_rate_hz: 30.0,
        }
    }
}

impl CaptureConfig {
    pub(crate) fn validate(&self) -> Result<(), KeyError> {
        KeyError::check_ip("capture.osc_bind", &self.osc_bind)?;
        if !(self.osc_rate_hz.is_finite() && (1.0..=1000.0).contains(&self.osc_rate_hz)) {
            return Err(KeyError::new(
                "capture.osc_rate_hz",
                self.osc_rate_hz,
                "the sender's frame rate in Hz, 1..=1000 (30 for a Kinect)",
            ));
        }
        Ok(())
    }
}
