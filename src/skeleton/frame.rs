//! Per-instant data: a [`Frame`] holds the [`Body`]s seen at one capture instant, each
//! with its [`Joint`]s in the order of the skeleton they speak. A [`Clip`] is a whole
//! recording in memory (offline work: stylize, learn, render, inspect).

use super::Skeleton;
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;

/// How a tracker rates a joint, as the Kinect v2 SDK does (NiTE2 gives a confidence
/// instead; both are kept on [`Joint`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrackingState {
    /// Not seen at all: the position is meaningless.
    NotTracked,
    /// Estimated from the joints around it.
    Inferred,
    /// Seen.
    #[default]
    Tracked,
}

impl TrackingState {
    /// Kinect v2 `TrackingState` value (0 not tracked, 1 inferred, 2 tracked).
    pub fn from_kinect(v: i64) -> Option<TrackingState> {
        match v {
            0 => Some(TrackingState::NotTracked),
            1 => Some(TrackingState::Inferred),
            2 => Some(TrackingState::Tracked),
            _ => None,
        }
    }

    /// Kinect v2 `TrackingState` value.
    pub fn to_kinect(self) -> u8 {
        match self {
            TrackingState::NotTracked => 0,
            TrackingState::Inferred => 1,
            TrackingState::Tracked => 2,
        }
    }
}

/// One joint of one body at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Joint {
    /// Position in world space, metres (right-handed, Y up, Kinect camera convention).
    pub position: DVec3,
    /// Orientation in world space, when the source gives one.
    pub orientation: Option<DQuat>,
    /// Confidence 0..1 (NiTE2's position confidence; 1 for motion capture).
    pub confidence: f32,
    /// Tracking state (Kinect v2's; `Tracked` for motion capture).
    pub state: TrackingState,
}

impl Joint {
    /// A tracked joint at `position` with full confidence and no orientation.
    pub fn tracked(position: DVec3) -> Joint {
        Joint {
            position,
            orientation: None,
            confidence: 1.0,
            state: TrackingState::Tracked,
        }
    }

    /// True when the joint can be trusted as measured: tracked, confidence at least 0.5
    /// and a finite position.
    pub fn is_reliable(&self) -> bool {
        self.state == TrackingState::Tracked && self.confidence >= 0.5 && self.position.is_finite()
    }
}

impl Default for Joint {
    fn default() -> Joint {
        Joint {
            position: DVec3::ZERO,
            orientation: None,
            confidence: 0.0,
            state: TrackingState::NotTracked,
        }
    }
}

/// One tracked person at one instant.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Body {
    /// Stable id while the person stays tracked (Kinect tracking slot, NiTE user id, 0 for
    /// single-performer files).
    pub id: u32,
    /// Joints in the order of the skeleton's joints.
    pub joints: Vec<Joint>,
}

/// When and where (in wall-clock terms) a frame entered the pipeline. Used for the OSC
/// bundle timetag (NTP time of the capture instant) and for capture-to-send latency.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CaptureStamp {
    /// Monotonic instant of capture.
    pub instant: Instant,
    /// Wall-clock time of capture, microseconds since the Unix epoch.
    pub unix_us: u64,
}

impl CaptureStamp {
    /// The stamp for "now".
    pub fn now() -> CaptureStamp {
        let unix_us = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_micros() as u64)
            .unwrap_or(0);
        CaptureStamp {
            instant: Instant::now(),
            unix_us,
        }
    }
}

/// The style the frame was processed with: what OSC schemas report (the native schema's
/// emotion and intensity, VMC face blendshapes).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StyleTag {
    /// The style's name ("angry"); `None` for unstyled (pass-through) frames.
    pub emotion: Option<Arc<str>>,
    /// The intensity α in effect, 0..2 (0 for pass-through).
    pub intensity: f32,
    /// During a cross-fade between two styles, the weaker one still in effect and its
    /// coefficient (its intensity times what is left of its fade); `None` when one style
    /// (or none) is in effect. A receiver can show both (VMC face blendshapes).
    pub fading: Option<(Arc<str>, f32)>,
}

/// One capture instant.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Frame {
    /// Microseconds since the session (or file) start; monotonic.
    pub time_us: i64,
    /// Frame counter from the source (0, 1, 2, ... for files; gaps mean dropped frames).
    pub seq: u64,
    /// The bodies seen at this instant.
    pub bodies: Vec<Body>,
    /// Set by the capture thread when the frame enters the pipeline.
    pub captured: Option<CaptureStamp>,
    /// Set by the process stage: the style applied to this frame.
    pub style: StyleTag,
}

impl Frame {
    /// Makes `self` equal to `other`, reusing `self`'s body and joint buffers so that a
    /// recycled frame costs no allocation once its buffers are large enough.
    pub fn copy_from(&mut self, other: &Frame) {
        self.time_us = other.time_us;
        self.seq = other.seq;
        self.captured = other.captured;
        self.style.clone_from(&other.style);
        self.bodies.truncate(other.bodies.len());
        for (dst, src) in self.bodies.iter_mut().zip(&other.bodies) {
            dst.id = src.id;
            dst.joints.clear();
            dst.joints.extend_from_slice(&src.joints);
        }
        for src in &other.bodies[self.bodies.len()..] {
            self.bodies.push(src.clone());
        }
    }

    /// True when some joint's position is not finite.
    pub fn has_non_finite(&self) -> bool {
        self.bodies
            .iter()
            .any(|b| b.joints.iter().any(|j| !j.position.is_finite()))
    }

    /// Marks every joint whose position is not finite as the sinks send it: at (0, 0, 0),
    /// not tracked, confidence 0.
    pub fn mark_non_finite_missing(&mut self) {
        for j in self.bodies.iter_mut().flat_map(|b| b.joints.iter_mut()) {
            if !j.position.is_finite() {
                j.position = glam::DVec3::ZERO;
                j.orientation = None;
                j.state = TrackingState::NotTracked;
                j.confidence = 0.0;
            }
        }
    }

    /// Time in seconds since the session start.
    pub fn time_s(&self) -> f64 {
        self.time_us as f64 * 1e-6
    }

    /// The body with this id.
    pub fn body(&self, id: u32) -> Option<&Body> {
        self.bodies.iter().find(|b| b.id == id)
    }
}

/// Most seconds the gaps between a body's frames may add up to (beyond one sample per
/// frame) before [`Clip::gap_problem`]: resampled tracks stay proportional to the input.
pub const MAX_TOTAL_GAP_S: f64 = 600.0;

/// A whole recording in memory: one skeleton, frames in time order.
#[derive(Debug, Clone)]
pub struct Clip {
    /// The joint set every body in every frame speaks.
    pub skeleton: Arc<Skeleton>,
    /// Frames in time order.
    pub frames: Vec<Frame>,
    /// Nominal frame rate, Hz (from the file, or estimated from timestamps).
    pub rate_hz: f64,
    /// Where the clip came from (a path, or "kinect", "osc:7110").
    pub source: String,
}

impl Clip {
    /// A clip of one body with id `id`, from `(time_us, joints)` per frame, sequence
    /// numbers counting from 0: synthetic motion for tests, benchmarks and examples.
    pub fn single_body(
        skeleton: Arc<Skeleton>,
        rate_hz: f64,
        id: u32,
        source: impl Into<String>,
        poses: impl IntoIterator<Item = (i64, Vec<Joint>)>,
    ) -> Clip {
        let frames = poses
            .into_iter()
            .enumerate()
            .map(|(i, (time_us, joints))| Frame {
                time_us,
                seq: i as u64,
                bodies: vec![Body { id, joints }],
                ..Frame::default()
            })
            .collect();
        Clip {
            skeleton,
            frames,
            rate_hz,
            source: source.into(),
        }
    }

    /// Duration from the first to the last frame, seconds.
    pub fn duration_s(&self) -> f64 {
        match (self.frames.first(), self.frames.last()) {
            (Some(a), Some(b)) => (b.time_us - a.time_us) as f64 * 1e-6,
            _ => 0.0,
        }
    }

    /// Why body `body_id`'s frames cannot be resampled onto a uniform grid at `rate_hz`
    /// with memory proportional to the clip: its time span holds more samples than twice
    /// its frames plus [`MAX_TOTAL_GAP_S`] of gaps (an hour-long gap, a wrong timestamp).
    /// `None` when it can. The text names the widest gap.
    pub fn gap_problem(&self, body_id: u32, rate_hz: f64) -> Option<String> {
        let times: Vec<i64> = self
            .frames
            .iter()
            .filter(|f| f.body(body_id).is_some())
            .map(|f| f.time_us)
            .collect();
        let (first, last) = (*times.first()?, *times.last()?);
        let samples = ((last - first) as f64 * 1e-6 * rate_hz + 1e-3).floor() + 1.0;
        if samples <= 2.0 * times.len() as f64 + MAX_TOTAL_GAP_S * rate_hz {
            return None;
        }
        let (k, gap) = times
            .windows(2)
            .enumerate()
            .map(|(k, w)| (k, w[1] - w[0]))
            .max_by_key(|&(_, g)| g)
            .unwrap_or((0, 0));
        use crate::settings::number_text;
        Some(format!(
            "its frames {k} and {} are {} s apart, which makes {} samples at {} Hz from {} frames; expected gaps that add up to at most {MAX_TOTAL_GAP_S} s (fix the timestamps or cut the clip at the gap)",
            k + 1,
            number_text(gap as f64 * 1e-6),
            number_text(samples),
            number_text(rate_hz),
            times.len()
        ))
    }

    /// The distinct body ids, in order of first appearance.
    pub fn body_ids(&self) -> Vec<u32> {
        let mut ids = Vec::new();
        for f in &self.frames {
            for b in &f.bodies {
                if !ids.contains(&b.id) {
                    ids.push(b.id);
                }
            }
        }
        ids
    }

    /// Intervals between consecutive frames longer than 1.5 nominal frame periods, as
    /// (index of the frame after the gap, gap length in seconds).
    pub fn gaps(&self) -> Vec<(usize, f64)> {
        let period = if self.rate_hz > 0.0 {
            1.0 / self.rate_hz
        } else {
            return Vec::new();
        };
        self.frames
            .windows(2)
            .enumerate()
            .filter_map(|(i, w)| {
                let dt = (w[1].time_us - w[0].time_us) as f64 * 1e-6;
                (dt > 1.5 * period).then_some((i + 1, dt))
            })
            .collect()
    }

    /// The frame rate to play the clip at, Hz: the nominal rate when it is a positive
    /// number, else the one its timestamps show ([`Clip::estimate_rate`]), else 30.
    pub fn effective_rate_hz(&self) -> f64 {
        if self.rate_hz.is_finite() && self.rate_hz > 0.0 {
            self.rate_hz
        } else {
            Clip::estimate_rate(&self.frames).unwrap_or(30.0)
        }
    }

    /// Estimates the frame rate from the median frame interval (Hz); `None` with fewer than
    /// two frames or non-increasing times.
    pub fn estimate_rate(frames: &[Frame]) -> Option<f64> {
        let mut dts: Vec<i64> = frames
            .windows(2)
            .map(|w| w[1].time_us - w[0].time_us)
            .filter(|&d| d > 0)
            .collect();
        if dts.is_empty() {
            return None;
        }
        dts.sort_unstable();
        Some(1e6 / dts[dts.len() / 2] as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(t: i64) -> Frame {
        Frame {
            time_us: t,
            seq: 0,
            bodies: vec![Body {
                id: 3,
                joints: vec![Joint::tracked(DVec3::ONE)],
            }],
            captured: None,
            style: StyleTag::default(),
        }
    }

    #[test]
    fn gaps_and_rate_come_from_real_timestamps() {
        let frames = vec![frame(0), frame(33_333), frame(66_666), frame(133_333)];
        let rate = Clip::estimate_rate(&frames).unwrap();
        assert!((rate - 30.0).abs() < 0.01);
        let clip = Clip {
            skeleton: Skeleton::kinect_v2_arc(),
            frames,
            rate_hz: rate,
            source: "test".into(),
        };
        assert_eq!(clip.gaps().len(), 1);
        assert_eq!(clip.gaps()[0].0, 3);
        assert_eq!(clip.body_ids(), vec![3]);
        assert!((clip.duration_s() - 0.133333).abs() < 1e-6);
    }

    #[test]
    fn copy_from_makes_an_equal_frame() {
        let mut a = Frame::default();
        let mut b = frame(5);
        b.bodies.push(b.bodies[0].clone());
        a.copy_from(&b);
        assert_eq!(a, b);
        let c = frame(9);
        a.copy_from(&c);
        assert_eq!(a, c);
    }

    #[test]
    fn reliability_needs_tracked_confident_finite() {
        let mut j = Joint::tracked(DVec3::ZERO);
        assert!(j.is_reliable());
        j.confidence = 0.4;
        assert!(!j.is_reliable());
        j.confidence = 1.0;
        j.position.x = f64::NAN;
        assert!(!j.is_reliable());
        j.position.x = 0.0;
        j.state = TrackingState::Inferred;
        assert!(!j.is_reliable());
    }
}
