//! Motion file formats. Readers never panic: every problem is a [`FormatError`] that names
//! the file and, where it has one, the line.
//!
//! - [`bvh`]: BVH motion capture (any channel layout and Euler order), forward kinematics
//!   to world positions in metres; also BVH out.
//! - [`kinect_csv`]: Kinect v2 body frames as written by Microsoft's KinectReader.
//! - [`recording`]: moodcast's own `.mcr` recordings (JSON Lines, crash-safe).
//! - [`csv_export`]: the wide CSV export (one row per body per frame).

pub mod bvh;
pub mod csv_export;
pub mod kinect_csv;
pub mod recording;

use crate::skeleton::{Clip, JointMap};
use std::path::Path;

/// An error reading or writing a motion file.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// The file could not be opened, read or written.
    #[error("{path}: {error}")]
    Io { path: String, error: std::io::Error },
    /// A problem at a line of the file (1-based).
    #[error("{path}:{line}: {message}")]
    Parse {
        path: String,
        line: usize,
        message: String,
    },
    /// A problem with the file as a whole (no frames, inconsistent header, ...).
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

impl FormatError {
    /// A [`FormatError::Parse`] at `line` of `path`.
    pub fn parse(path: &str, line: usize, message: impl Into<String>) -> FormatError {
        FormatError::Parse {
            path: path.to_string(),
            line,
            message: message.into(),
        }
    }

    /// A [`FormatError::Invalid`] about `path`.
    pub fn invalid(path: &str, message: impl Into<String>) -> FormatError {
        FormatError::Invalid {
            path: path.to_string(),
            message: message.into(),
        }
    }

    /// A [`FormatError::Io`] about `path`.
    pub fn io(path: &str, error: std::io::Error) -> FormatError {
        FormatError::Io {
            path: path.to_string(),
            error,
        }
    }
}

/// The kinds of motion file moodcast reads, chosen by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// `.bvh`
    Bvh,
    /// `.csv`: Kinect v2 body frames (KinectReader's format).
    KinectCsv,
    /// `.mcr`: a moodcast recording.
    Recording,
}

impl FileKind {
    /// The kind of `path` from its extension (case-insensitive).
    pub fn of(path: &Path) -> Result<FileKind, FormatError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("bvh") => Ok(FileKind::Bvh),
            Some("csv") => Ok(FileKind::KinectCsv),
            Some("mcr") | Some("jsonl") => Ok(FileKind::Recording),
            _ => Err(FormatError::invalid(
                &path.display().to_string(),
                "unknown file type; expected .bvh (motion capture), .csv (Kinect v2 body frames) or .mcr (moodcast recording)",
            )),
        }
    }
}

/// Options for reading any motion file.
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    /// BVH length unit in metres (overrides the joint map's; default: the detected map's
    /// unit, else centimetres when the hips stand above 3 units, else metres).
    pub bvh_unit_m: Option<f64>,
    /// Joint map onto Kinect v2 for BVH files (default: the shipped map that fits).
    pub joint_map: Option<JointMap>,
}

/// What a reader noticed that is not an error: a recording cut off mid-line, skipped
/// lines, and so on. Each is also logged.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadReport {
    /// Human-readable notes ("cut off at byte 12345 (line 40): replaying the 38 complete
    /// frames before it").
    pub warnings: Vec<String>,
}

/// Reads any motion file moodcast knows, chosen by extension.
pub fn read_clip(path: &Path, options: &ReadOptions) -> Result<(Clip, ReadReport), FormatError> {
    match FileKind::of(path)? {
        FileKind::Bvh => bvh::read_file(path, options),
        FileKind::KinectCsv => kinect_csv::read_file(path),
        FileKind::Recording => recording::read_file(path),
    }
}
