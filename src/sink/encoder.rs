//! Turning frames into one target's datagrams: the [`SchemaEncoder`] trait each schema
//! implements, what it sees of a frame ([`FrameView`]), and the [`FrameEncoder`] that puts
//! the rate limit, body selection and body events in front of it.

use super::bodies::BodyTracker;
use super::config::Resolved;
use super::osc::{Packets, Timetag};
use super::rate::RateLimiter;
use super::{BodySelection, Coordinates, Schema, SinkConfig, SinkError};
use super::{moodcast, nimate, osceleton, vmc, vrchat};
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
    /// The target's coordinate preset.
    pub coordinates: Coordinates,
}

/// One schema: turns a frame into OSC messages pushed onto `out`.
pub trait SchemaEncoder: Send {
    /// Encodes one frame. `out` has been started with the frame's timetag.
    fn encode(&mut self, view: &FrameView<'_>, out: &mut Packets);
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
        }
    }

    /// The schema this encoder speaks.
    pub fn schema(&self) -> Schema {
        self.schema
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
        let timetag = frame
            .captured
            .map_or(Timetag::IMMEDIATE, |c| Timetag::from_unix_us(c.unix_us));
        self.select(frame);
        self.tracker.update(frame, &self.selected);
        self.packets.begin(timetag);
        let view = FrameView {
            frame,
            skeleton,
            bodies: &self.selected,
            appeared: &self.tracker.appeared,
            lost: &self.tracker.lost,
            coordinates: self.coordinates,
        };
        self.encoder.encode(&view, &mut self.packets);
        self.packets.finish();
        Some(&self.packets)
    }
}
