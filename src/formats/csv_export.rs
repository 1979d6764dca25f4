//! Wide CSV export (being written).
