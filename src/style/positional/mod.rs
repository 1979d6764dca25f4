//! The positional engine (`--mode positions|thesis|ratio`): per joint and axis of the
//! body-local frame, the style's amplitude spectrum differences (or ratios) added to the
//! input's, the input's phase kept (Deb 2017, Algorithm 1; DESIGN.md "The spectral
//! transfer"). Offline: [`transfer`], a whole clip. Live: [`live`], the same per body and
//! frame on a body slot's channel rings (`style::live::body`), from the stage's per-class
//! tables (`style::stream::effects`).

pub mod live;
pub mod transfer;
