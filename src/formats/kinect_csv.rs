//! Kinect v2 CSV reader (being written).
use super::{FormatError, ReadReport};
use crate::skeleton::Clip;
use std::path::Path;

/// Reads a Kinect v2 CSV file.
pub fn read_file(path: &Path) -> Result<(Clip, ReadReport), FormatError> {
    Err(FormatError::invalid(&path.display().to_string(), "Kinect CSV reader not built yet"))
}
