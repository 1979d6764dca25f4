//! Counters and the status line (being written).
