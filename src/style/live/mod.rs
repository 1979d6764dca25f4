//! The live machinery both engines run on in `moodcast stream` (DESIGN.md "Streaming"):
//! per body slot the grid of samples, held and derived joints, the delay line and rings
//! ([`body`], [`layout`], [`derive`](mod@derive)), what it asks of an engine ([`engine`]), the analysis window and the inverse DFT at the output tap
//! ([`window`]), linear prediction past the newest sample ([`predict`]), the tap as one
//! dot product per channel ([`tap_kernel`]) and the limit on how fast a style may turn a
//! bone ([`turn_limit`]). Allocation-free per frame; the stage that composes it with the
//! engines is `style::stream`.

pub mod body;
pub mod derive;
pub mod engine;
pub mod layout;
pub mod predict;
pub mod tap_kernel;
pub mod turn_limit;
pub mod window;
