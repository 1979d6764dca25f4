//! What the live machinery asks of an engine: [`BodyEngine`], the per-body part a slot
//! carries (engine v2's `style::v2::live::track::V2Track`), and [`TapTools`], what its
//! output tap works with. The machinery names no engine; the stage picks the one it runs.

use crate::skeleton::Joint;
use crate::style::live::tap_kernel::KernelTools;
use crate::style::live::window::{WindowPlan, WindowScratch};

/// What the output tap works with, shared by the stage's bodies: the window plan, its
/// buffers and the tap kernels' transform (`None`: the window is transformed per frame).
pub struct TapTools<'a> {
    pub plan: &'a WindowPlan,
    pub scratch: &'a mut WindowScratch,
    pub kernels: Option<&'a mut KernelTools>,
}

/// The per-body part of an engine that a slot carries beside the machinery (engine v2's
/// `style::v2::live::track::V2Track`): it sees every record the slot keeps (grid sample,
/// held and derived joints, in world coordinates) and styles the output from them. The
/// machinery names no engine; the stage picks the one it runs. The positional modes run
/// without one, on the slot's own channel rings ([`crate::style::live::body::BodySlot::output`]).
pub trait BodyEngine {
    /// What the engines of every slot share, made once by the stage.
    type Layout;
    /// A free engine for one slot.
    fn new(layout: &Self::Layout) -> Self;
    /// Takes in the body's newest record (`start`: the body starts afresh). True when the
    /// engine started afresh on its own (the body's bone lengths jumped).
    fn push(&mut self, layout: &Self::Layout, record: &[Joint], start: bool) -> bool;
    /// The styled output of `record`, the sample `o` before the newest, into `out` (the
    /// slot then limits its turns and filters it).
    fn output(
        &mut self,
        layout: &Self::Layout,
        tools: TapTools<'_>,
        o: usize,
        record: &[Joint],
        out: &mut [Joint],
    );
    /// Corrects `out` once more after the slot has limited its turns (engine v2 keeps
    /// a wrist the limit left too far from `record`'s).
    fn after_turn_limit(&mut self, layout: &Self::Layout, record: &[Joint], out: &mut [Joint]);
    /// Forgets the body: the slot is freed.
    fn release(&mut self);
}
