//! The UDP sink: an [`OscSink`] is a [`FrameEncoder`] feeding a [`UdpSender`], with its
//! counters; [`build`] and [`build_all`] make them from `[[sink]]` entries.

use super::encoder::FrameEncoder;
use super::udp::UdpSender;
use super::{Sink, SinkConfig, SinkError, SinkStats};
use crate::skeleton::{Frame, Skeleton};

/// An OSC target: a [`FrameEncoder`] feeding a [`UdpSender`].
pub struct OscSink {
    label: String,
    encoder: FrameEncoder,
    sender: UdpSender,
    stats: SinkStats,
}

impl OscSink {
    /// Validates `config`, resolves its host and opens the socket (keys in errors start
    /// with `prefix`, e.g. `sink[1]`).
    pub fn new(config: &SinkConfig, prefix: &str) -> Result<OscSink, SinkError> {
        let resolved = config.resolve(prefix)?;
        let sender = UdpSender::connect(&resolved.target)?;
        let label = format!("{} {}", resolved.target, resolved.schema.name());
        Ok(OscSink {
            label,
            encoder: FrameEncoder::resolved(config, resolved),
            sender,
            stats: SinkStats::default(),
        })
    }

    /// Where datagrams go.
    pub fn peer(&self) -> std::net::SocketAddr {
        self.sender.peer()
    }
}

impl Sink for OscSink {
    fn label(&self) -> String {
        self.label.clone()
    }

    fn send(&mut self, frame: &Frame, skeleton: &Skeleton) {
        self.stats.frames += 1;
        let Some(packets) = self.encoder.encode(frame, skeleton) else {
            self.stats.rate_limited += 1;
            return;
        };
        for datagram in packets.iter() {
            match self.sender.send(datagram) {
                Ok(()) => {
                    self.stats.datagrams += 1;
                    self.stats.bytes += datagram.len() as u64;
                }
                Err(_) => self.stats.send_errors += 1,
            }
        }
    }

    fn finish(&mut self, skeleton: &Skeleton) {
        let Some(packets) = self.encoder.finish(skeleton) else {
            return;
        };
        for datagram in packets.iter() {
            match self.sender.send(datagram) {
                Ok(()) => {
                    self.stats.datagrams += 1;
                    self.stats.bytes += datagram.len() as u64;
                }
                Err(_) => self.stats.send_errors += 1,
            }
        }
    }

    fn attach_performer(
        &mut self,
        controls: &std::sync::Arc<crate::post::calibration::PerformerControls>,
    ) {
        self.encoder.attach_performer(controls.clone());
    }

    fn stats(&self) -> SinkStats {
        SinkStats {
            problem: self.sender.problem(),
            ..self.stats
        }
    }
}

/// Builds the sink for one `[[sink]]` entry (or `--osc` flag): validates it, resolves the
/// host (an unresolvable host is an error naming it) and opens a non-blocking UDP socket.
pub fn build(config: &SinkConfig) -> Result<Box<dyn Sink>, SinkError> {
    Ok(Box::new(OscSink::new(config, "sink")?))
}

/// Builds every sink, naming the entry (`sink[2]`) in errors.
pub fn build_all(configs: &[SinkConfig]) -> Result<Vec<Box<dyn Sink>>, SinkError> {
    configs
        .iter()
        .enumerate()
        .map(|(i, c)| OscSink::new(c, &format!("sink[{i}]")).map(|s| Box::new(s) as Box<dyn Sink>))
        .collect()
}
