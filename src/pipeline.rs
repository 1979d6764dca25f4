//! Threads and channels (being written).
