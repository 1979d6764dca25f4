//! Engine v2 (DESIGN.md "Engine v2: content-aware transfer in joint rotations"): the
//! style applied to joint rotations rather than positions, with the training pairs
//! picked for their likeness to the input.
//!
//! - [`pose`]: bodies as segment orientations, heading removed, forward kinematics back;
//! - [`analysis`]: mean posture, deviations, descriptors (spectra, cadence, speed);
//! - [`model`]: what a style model keeps per training action;
//! - [`pairs`]: which training actions are like the input;
//! - [`change`]: log gains, posture deltas, tempo, combined with shrinkage;
//! - [`feet`]: contacts and two-bone IK;
//! - [`transfer`]: the whole clip, offline;
//! - [`live`]: the same per body and frame in the streaming stage, allocation-free.

pub mod analysis;
pub mod arms;
pub mod change;
pub mod feet;
pub mod live;
pub mod model;
pub mod pairs;
pub mod pose;
pub mod transfer;
