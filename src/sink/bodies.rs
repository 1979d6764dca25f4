//! Which bodies a target saw in its last sent frame, so that schemas can report bodies
//! that appear and are lost.

use crate::skeleton::Frame;

/// Which body ids a target saw in its last sent frame, to report appearances and losses.
#[derive(Debug, Clone, Default)]
pub(super) struct BodyTracker {
    last: Vec<u32>,
    now: Vec<u32>,
    /// Ids selected now that were not in the last sent frame.
    pub(super) appeared: Vec<u32>,
    /// Ids of the last sent frame that are not selected now.
    pub(super) lost: Vec<u32>,
}

impl BodyTracker {
    pub(super) fn new() -> BodyTracker {
        BodyTracker {
            last: Vec::with_capacity(16),
            now: Vec::with_capacity(16),
            appeared: Vec::with_capacity(16),
            lost: Vec::with_capacity(16),
        }
    }

    /// True when the last sent frame had bodies.
    pub(super) fn has_bodies(&self) -> bool {
        !self.last.is_empty()
    }

    /// Records the bodies `selected` (indices into `frame.bodies`) as sent now.
    pub(super) fn update(&mut self, frame: &Frame, selected: &[usize]) {
        self.now.clear();
        self.now
            .extend(selected.iter().map(|&i| frame.bodies[i].id));
        self.appeared.clear();
        self.appeared.extend(
            self.now
                .iter()
                .copied()
                .filter(|id| !self.last.contains(id)),
        );
        self.lost.clear();
        self.lost.extend(
            self.last
                .iter()
                .copied()
                .filter(|id| !self.now.contains(id)),
        );
        std::mem::swap(&mut self.last, &mut self.now);
    }
}
