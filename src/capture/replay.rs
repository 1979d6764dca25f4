//! Replay source (being written).
