//! Turning frames into one target's datagrams: the [`SchemaEncoder`] trait each schema
//! implements, what it sees of a frame ([`FrameView`]), and the [`FrameEncoder`] that puts
//! the rate limit, body selection and body events in front of it.

use super::bodies::BodyTracker;
use super::config::Resolved;
use super::osc::{Packets, Timetag};
use super::rate::RateLimiter;
use super::{BodySelection, Coordinates, Schema, SinkConfig, SinkError};
use super::{moodcast, nimate, osceleton, vmc, vrchat};
use crate::post::calibration::PerformerControls;
use crate::skeleton::{Frame, Skeleton};

/// What a schema encoder sees of one frame.
pub struct FrameView<'a> {
    /// The frame (time, seq, style, all bodies).
    pub frame: &'a Frame,
    /// The joint set of every body.
    pub skeleton: &'a Skeleton,
    /// Indices into `frame.bodies` of the bodies this target gets, in frame order.
    pub bodies: &'a [usize],
    /// Ids of selected bodies that were not in the previous sent frame.
    pub appeared: &'a [u32],
    /// Ids of bodies sent in the previous sent frame that are gone (or deselected) now.
    pub lost: &'a [u32],
    /// True when every selected body is to be announced again as if new (the periodic
    /// re-announcement, `announce_s`, for receivers started after the body appeared).
    pub announce: bool,
    /// True for the stream's end ([`FrameEncoder::finish`]): no body, and schemas send
    /// only their lost events (no frame of their own).
    pub end: bool,
    /// The target's coordinate preset.
    pub coordinates: Coordinates,
    /// The smoothing knob this frame was smoothed with (`None`: not smoothed).
    pub smoothing: Option<f32>,
}

/// One schema: turns a frame into OSC messages pushed onto `out`.
pub trait SchemaEncoder: Send {
    /// Encodes one frame. `out` has been started with the frame's timetag.
    fn encode(&mut self, view: &FrameView<'_>, out: &mut Packets);

    /// True when the schema has something to say at the stream's end even if no body was
    /// being sent (VMC: tracking lost, the face neutral); otherwise the end is encoded
    /// only when there are bodies to report lost.
    fn reports_end(&self) -> bool {
        false
    }

    /// Follows the performer's calibrations and recentres (VMC and VRChat: their floor,
    /// origin and standing hip height); others need not, their positions are the world's.
    fn attach_performer(&mut self, _controls: std::sync::Arc<PerformerControls>) {}
}

/// Everything of a target but the socket: rate limit, body selection, body events, the
/// schema's encoder and the reusable datagram buffer. Usable on its own (tests,
/// benchmarks, writing datagrams elsewhere).
pub struct FrameEncoder {
    schema: Schema,
    encoder: Box<dyn SchemaEncoder>,
    packets: Packets,
    rate: RateLimiter,
    selection: BodySelection,
    sticky: Option<u32>,
    /// Indices into the frame's bodies of those selected for the current frame.
    pub(super) selected: Vec<usize>,
    /// The body events of the current frame.
    pub(super) tracker: BodyTracker,
    coordinates: Coordinates,
    /// Re-announcement period, µs (0 = never), and when the next one is due.
    announce_us: i64,
    next_announce_us: Option<i64>,
    /// Time and style of the last frame encoded.
    last_time_us: i64,
    last_style: crate::skeleton::StyleTag,
    /// An empty frame, for [`FrameEncoder::finish`].
    empty: Frame,
    /// True once a frame has been encoded (the end is reported only after one).
    encoded_any: bool,
    /// `smoothing =` of the target; the live setting is in `performer`.
    smoothing: f64,
    smoother: crate::post::smoothing::Smoother,
    /// The frame as smoothed (reused: no allocation once its buffers have the size).
    smoothed: Frame,
    performer: Option<std::sync::Arc<PerformerControls>>,
}

impl FrameEncoder {
    /// Builds the encoder for `config` (validated with keys starting `sink`).
    pub fn new(config: &SinkConfig) -> Result<FrameEncoder, SinkError> {
        Ok(Self::resolved(config, config.resolve("sink")?))
    }

    /// The encoder for `config`, whose settings in effect are `resolved`.
    pub(super) fn resolved(config: &SinkConfig, resolved: Resolved) -> FrameEncoder {
        let Resolved {
            schema,
            coordinates,
            bodies,
            ..
        } = resolved;
        let encoder: Box<dyn SchemaEncoder> = match schema {
            Schema::Moodcast => Box::new(moodcast::MoodcastEncoder::new()),
            Schema::Osceleton => Box::new(osceleton::OsceletonEncoder::new(&config.osceleton)),
            Schema::Vmc => Box::new(vmc::VmcEncoder::new(&config.vmc)),
            Schema::Vrchat => Box::new(vrchat::VrchatEncoder::new(&config.vrchat)),
            Schema::Nimate => Box::new(nimate::NimateEncoder::new(&config.nimate)),
        };
        FrameEncoder {
            schema,
            encoder,
            packets: Packets::new(config.packing()),
            rate: RateLimiter::new(config.every, config.max_rate_hz),
            selection: bodies,
            sticky: None,
            selected: Vec::with_capacity(16),
            tracker: BodyTracker::new(),
            coordinates,
            announce_us: (config.announce_s.max(0.0) * 1e6).round() as i64,
            next_announce_us: None,
            last_time_us: 0,
            last_style: crate::skeleton::StyleTag::default(),
            empty: Frame::default(),
            encoded_any: false,
            smoothing: config.smoothing,
            smoother: crate::post::smoothing::Smoother::default(),
            smoothed: Frame::default(),
            performer: None,
        }
    }

    /// The schema this encoder speaks.
    pub fn schema(&self) -> Schema {
        self.schema
    }

    /// See [`SchemaEncoder::attach_performer`].
    pub fn attach_performer(&mut self, controls: std::sync::Arc<PerformerControls>) {
        self.performer = Some(controls.clone());
        self.encoder.attach_performer(controls);
    }

    /// The smoothing in effect: the knob and the filter's parameters (`None`: off).
    fn smoothing(&self) -> (f64, Option<crate::post::one_euro::OneEuroParams>) {
        match &self.performer {
            Some(p) => p.smoothing.params(self.smoothing),
            None => (
                self.smoothing,
                crate::post::smoothing::knob_params(self.smoothing),
            ),
        }
    }

    fn select(&mut self, frame: &Frame) {
        self.selected.clear();
        match &self.selection {
            BodySelection::All => self.selected.extend(0..frame.bodies.len()),
            BodySelection::Ids(ids) => self.selected.extend(
                frame
                    .bodies
                    .iter()
                    .enumerate()
                    .filter(|(_, b)| ids.contains(&b.id))
                    .map(|(i, _)| i),
            ),
            BodySelection::First => {
                let keep = self
                    .sticky
                    .and_then(|id| frame.bodies.iter().position(|b| b.id == id));
                if let Some(i) = keep.or(if frame.bodies.is_empty() {
                    None
                } else {
                    Some(0)
                }) {
                    self.sticky = Some(frame.bodies[i].id);
                    self.selected.push(i);
                }
            }
        }
    }

    /// Encodes `frame` into datagrams, or returns `None` when the rate limit skips it.
    pub fn encode(&mut self, frame: &Frame, skeleton: &Skeleton) -> Option<&Packets> {
        if !self.rate.admit(frame.time_us) {
            return None;
        }
        let (knob, params) = self.smoothing();
        if params.is_none() && !self.smoother.is_on() {
            self.select(frame);
            let announce = self.announce_due(frame.time_us);
            return Some(self.encode_selected(frame, skeleton, announce, false, None));
        }
        // Smoothed (or just turned off: the smoother forgets): a copy, filtered.
        let mut smoothed = std::mem::take(&mut self.smoothed);
        smoothed.copy_from(frame);
        self.smoother
            .apply(&mut smoothed.bodies, frame.time_us, params);
        if let Some(p) = &self.performer {
            p.smoothing.publish_lag(self.smoother.lag_ms());
        }
        self.select(&smoothed);
        let announce = self.announce_due(smoothed.time_us);
        let shown = params.map(|_| knob as f32);
        self.encode_selected(&smoothed, skeleton, announce, false, shown);
        self.smoothed = smoothed;
        Some(&self.packets)
    }

    /// The end of the stream (the file ended, Ctrl-C, the source stopped): datagrams that
    /// report every body sent last as lost (`/lost_user`, `/moodcast/body/lost`; VMC:
    /// tracking lost and the face neutral), or `None` when there is nothing to report
    /// (no body was being sent, or nothing at all). Not rate limited.
    pub fn finish(&mut self, skeleton: &Skeleton) -> Option<&Packets> {
        let reports = self.tracker.has_bodies() || (self.encoder.reports_end() && self.encoded_any);
        if !reports {
            return None;
        }
        let mut empty = std::mem::take(&mut self.empty);
        empty.time_us = self.last_time_us;
        empty.style.clone_from(&self.last_style);
        empty.bodies.clear();
        self.selected.clear();
        self.encode_selected(&empty, skeleton, false, true, None);
        self.empty = empty;
        (!self.packets.is_empty()).then_some(&self.packets)
    }

    /// True when the periodic re-announcement is due at `time_us` (a clock that jumps
    /// back restarts the schedule).
    fn announce_due(&mut self, time_us: i64) -> bool {
        if self.announce_us <= 0 || self.selected.is_empty() {
            return false;
        }
        match self.next_announce_us {
            Some(next) if time_us < next && time_us >= next - self.announce_us => false,
            Some(_) | None => {
                // The first frame with bodies announces them as new anyway.
                let first = self.next_announce_us.is_none();
                self.next_announce_us = Some(time_us + self.announce_us);
                !first
            }
        }
    }

    fn encode_selected(
        &mut self,
        frame: &Frame,
        skeleton: &Skeleton,
        announce: bool,
        end: bool,
        smoothing: Option<f32>,
    ) -> &Packets {
        self.last_time_us = frame.time_us;
        self.last_style.clone_from(&frame.style);
        self.encoded_any |= !end;
        let timetag = frame
            .captured
            .map_or(Timetag::IMMEDIATE, |c| Timetag::from_unix_us(c.unix_us));
        self.tracker.update(frame, &self.selected);
        self.packets.begin(timetag);
        let view = FrameView {
            frame,
            skeleton,
            bodies: &self.selected,
            appeared: &self.tracker.appeared,
            lost: &self.tracker.lost,
            announce,
            end,
            coordinates: self.coordinates,
            smoothing,
        };
        self.encoder.encode(&view, &mut self.packets);
        self.packets.finish();
        &self.packets
    }
}
