//! The performer's controls on the process thread: before the stage (the style), each
//! body's hands are read ([`HandReader`]) and a calibration samples it; after it, the
//! frame's bodies are calibrated and recentred ([`Calibrator`]) and mirrored
//! ([`MirrorMap`]) as [`PerformerControls`] asks. Before any request, and with mirroring
//! off, frames pass bit for bit unchanged.

use crate::post::calibration::{Calibrator, PerformerControls};
use crate::post::fingers::HandReader;
use crate::post::mirror::MirrorMap;
use crate::skeleton::{Frame, Skeleton};
use crate::stage::{ControlCommand, Stage};
use std::sync::Arc;

/// A stage followed by the performer's calibration, recentre and mirror.
pub struct PerformerStage {
    inner: Box<dyn Stage>,
    controls: Arc<PerformerControls>,
    calibrator: Calibrator,
    mirror: MirrorMap,
    hands: HandReader,
}

impl PerformerStage {
    /// `inner`, then the performer's controls for bodies of `skeleton`.
    pub fn new(
        inner: Box<dyn Stage>,
        skeleton: &Skeleton,
        controls: Arc<PerformerControls>,
    ) -> PerformerStage {
        let delay = inner.latency_frames();
        PerformerStage {
            inner,
            controls,
            calibrator: Calibrator::new(skeleton),
            mirror: MirrorMap::of(skeleton),
            hands: HandReader::new(skeleton, delay),
        }
    }
}

impl Stage for PerformerStage {
    fn process(&mut self, frame: &mut Frame) {
        self.calibrator
            .observe(&self.controls, frame.time_us, &frame.bodies);
        // Before the style: a style never changes a hand's state.
        self.hands.read(&frame.bodies, &self.controls.source_hands);
        self.inner.process(frame);
        self.hands.publish(&self.controls.hands, frame.time_us);
        self.calibrator
            .apply(&self.controls, frame.time_us, &mut frame.bodies);
        if self.controls.mirrored() {
            for body in frame.bodies.iter_mut() {
                self.mirror.apply(body);
            }
        }
    }

    fn describe(&self) -> String {
        self.inner.describe()
    }

    fn latency_frames(&self) -> usize {
        self.inner.latency_frames()
    }

    fn control(&mut self, command: &ControlCommand) {
        self.inner.control(command);
    }
}
