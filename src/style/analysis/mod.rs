//! What both engines, the live stage and the evaluations measure on motion: the real FFT
//! and amplitude spectra ([`spectrum`]), an action's period and looping ([`period`]),
//! body-part classes ([`classes`]), kinematic emotion cues ([`features`]), a clip's
//! bodies in the body-local frame on a uniform grid ([`tracks`]), how joints that are
//! not styled themselves follow those that are ([`follow`]), and the median of a set's
//! finite values ([`median`]).

pub mod classes;
pub mod features;
pub mod follow;
pub mod median;
pub mod period;
pub mod spectrum;
pub mod tracks;
