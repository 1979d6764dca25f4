//! Motion file formats. Readers never panic: every problem is a [`FormatError`] that names
//! the file and, where it has one, the line.
//!
//! - [`bvh`]: BVH motion capture (any channel layout and Euler order), forward kinematics
//!   to world positions in metres.
//! - [`kinect_csv`]: Kinect v2 body frames as written by Microsoft's KinectReader (and,
//!   by the first line, moodcast's own CSV export read back).
//! - [`recording`]: moodcast's own `.mcr` recordings (JSON Lines, crash-safe).
//! - [`csv_export`]: the wide CSV export (one row per body per frame).
//!
//! Writers: [`write_clip`] writes a whole clip by extension; [`FrameWriter`] streams frames
//! (`.mcr` or `.csv`, flushed every frame) for `stream --out` and `record`.

pub mod bvh;
pub mod bvh_write;
pub mod csv_export;
pub mod files;
pub mod kinect_csv;
pub mod recording;

use crate::skeleton::{Frame, JointMap};
use std::path::Path;

pub use csv_export::CsvWriter;
pub use files::{FrameWriter, create_output, read_clip, write_clip, write_via_temp};
pub use recording::{RecordingHeader, RecordingWriter};

/// Highest frame rate a motion file may declare, Hz (BVH `Frame Time:` at least 0.1 ms,
/// `.mcr` `rate_hz`): motion capture runs at up to a few hundred Hz, and the windows and
/// buffers sized from the rate must stay small.
pub const MAX_RATE_HZ: f64 = 10_000.0;

/// Most bodies one frame of a motion file may hold (a Kinect tracks 6, the OSC source
/// takes 16): every step after the reader works per body.
pub const MAX_BODIES: usize = 64;

pub use crate::settings::number_text;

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
    /// BVH length unit in metres (overrides the joint map's; default: the map's `unit_m`,
    /// else a guess from the figure's size, see [`bvh::guess_unit_m`]).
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

impl ReadReport {
    /// Records a warning and logs it.
    pub fn warn(&mut self, message: String) {
        tracing::warn!("{message}");
        self.warnings.push(message);
    }
}

/// Reads a text file, with a clear error for a file that is not UTF-8 text (a binary
/// file given by mistake): the byte offset and line of the first bad byte.
pub(crate) fn read_text(path: &Path) -> Result<String, FormatError> {
    let label = path.display().to_string();
    let bytes =
        crate::file_limits::read_motion_file(path).map_err(|e| FormatError::io(&label, e))?;
    text_of(bytes, &label)
}

/// `bytes` as text, or a [`FormatError::Parse`] at the line of the first invalid byte.
pub(crate) fn text_of(bytes: Vec<u8>, label: &str) -> Result<String, FormatError> {
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let line = bytes[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        FormatError::parse(
            label,
            line,
            format!(
                "not a text file: byte {at} (0x{:02x}) is not UTF-8",
                bytes[at]
            ),
        )
    })
}

/// The lines of `text` (LF or CRLF) as (1-based line number, the line without its `\r`).
pub(crate) fn numbered_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.split('\n')
        .enumerate()
        .map(|(k, raw)| (k + 1, raw.strip_suffix('\r').unwrap_or(raw)))
}

/// A [`FormatError::Invalid`] about `label` for the first body of `frame` whose joint
/// count is not `joint_count`, the count `what` has (a writer's header); `Ok` when all fit.
pub(crate) fn check_joint_count(
    frame: &Frame,
    joint_count: usize,
    label: &str,
    what: &str,
) -> Result<(), FormatError> {
    match frame.bodies.iter().find(|b| b.joints.len() != joint_count) {
        None => Ok(()),
        Some(b) => Err(FormatError::invalid(
            label,
            format!(
                "frame {} (t = {} µs), body {}: {} joints, but {what} has {joint_count}",
                frame.seq,
                frame.time_us,
                b.id,
                b.joints.len(),
            ),
        )),
    }
}

/// Flushes `out` and syncs its file to disk; `label` names the file in errors.
pub(crate) fn sync_file(
    out: std::io::BufWriter<std::fs::File>,
    label: &str,
) -> Result<(), FormatError> {
    let file = out
        .into_inner()
        .map_err(|e| FormatError::io(label, e.into_error()))?;
    file.sync_all().map_err(|e| FormatError::io(label, e))
}
