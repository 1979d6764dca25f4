//! BVH reader (being written).
use super::{FormatError, ReadOptions, ReadReport};
use crate::skeleton::Clip;
use std::path::Path;

/// Reads a BVH file into a clip of world positions in metres.
pub fn read_file(path: &Path, _options: &ReadOptions) -> Result<(Clip, ReadReport), FormatError> {
    Err(FormatError::invalid(&path.display().to_string(), "BVH reader not built yet"))
}
