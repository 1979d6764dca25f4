//! `.mcr` recordings (being written).
use super::{FormatError, ReadReport};
use crate::skeleton::Clip;
use std::path::Path;

/// Reads a recording.
pub fn read_file(path: &Path) -> Result<(Clip, ReadReport), FormatError> {
    Err(FormatError::invalid(&path.display().to_string(), "recording reader not built yet"))
}
