//! Where stylized skeletons go: OSC over UDP, one schema per file.

use crate::skeleton::{Frame, Skeleton};

/// Counters of one sink (one target).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SinkStats {
    /// Frames handed to the sink.
    pub frames: u64,
    /// Datagrams sent without error.
    pub datagrams: u64,
    /// Bytes sent.
    pub bytes: u64,
    /// Send errors (e.g. ECONNREFUSED when nobody listens), counted, never fatal.
    pub send_errors: u64,
    /// Frames skipped by the rate limit.
    pub rate_limited: u64,
}

/// A destination for frames. `send` must never block for long or fail the pipeline: a
/// receiver that is down is counted in [`SinkStats::send_errors`].
pub trait Sink: Send {
    /// A label for logs and the summary ("127.0.0.1:9000 moodcast").
    fn label(&self) -> String;

    /// Encodes and sends one frame.
    fn send(&mut self, frame: &Frame, skeleton: &Skeleton);

    /// The counters so far.
    fn stats(&self) -> SinkStats;
}
