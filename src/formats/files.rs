//! Any motion file by its kind (the extension): [`read_clip`] reads one, [`write_clip`]
//! writes a whole clip, [`FrameWriter`] streams frames (`.mcr` or `.csv`) for `stream
//! --out` and `record`. Apart from `formats/mod.rs` so that the readers and writers of
//! each format, which use its errors and options, and this choice among them import
//! one way.

use super::{CsvWriter, RecordingHeader, RecordingWriter};
use super::{
    FileKind, FormatError, ReadOptions, ReadReport, bvh, bvh_write, csv_export, kinect_csv,
    recording,
};
use crate::skeleton::{Clip, Frame};
use std::path::Path;

/// A streaming writer for any format moodcast writes frame by frame, chosen by the
/// output's extension: `.mcr`/`.jsonl` (recording) or `.csv` (wide export). Every
/// [`FrameWriter::write_frame`] writes and flushes one frame.
pub enum FrameWriter {
    Recording(RecordingWriter),
    Csv(CsvWriter),
}

/// Opens `path` for writing a live output: a new file, or with `overwrite` an existing one
/// truncated. An existing file without `overwrite` is a [`FormatError::Invalid`] and is
/// left as it was (the check and the creation are one step: `O_EXCL`).
pub fn create_output(path: &Path, overwrite: bool) -> Result<std::fs::File, FormatError> {
    let label = path.display().to_string();
    let mut options = std::fs::OpenOptions::new();
    options.write(true);
    if overwrite {
        options.create(true).truncate(true);
    } else {
        options.create_new(true);
    }
    options.open(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::AlreadyExists {
            FormatError::invalid(
                &label,
                "already exists; a recording never replaces a file unless asked (--force replaces it), pick another name",
            )
        } else {
            FormatError::io(&label, e)
        }
    })
}

impl FrameWriter {
    /// Creates `path` (see [`create_output`]: an existing file only with `overwrite`) and
    /// writes its header (a CSV export uses only the header's skeleton). `.bvh` is a
    /// [`FormatError::Invalid`]: the retargeting BVH writer needs the whole clip (bone
    /// lengths are medians over it).
    pub fn create(
        path: &Path,
        header: &RecordingHeader,
        overwrite: bool,
    ) -> Result<FrameWriter, FormatError> {
        let kind = FileKind::of(path)?;
        if kind == FileKind::Bvh {
            return Err(bvh_out_refused(path));
        }
        let label = path.display().to_string();
        let out = std::io::BufWriter::with_capacity(1 << 16, create_output(path, overwrite)?);
        Ok(match kind {
            FileKind::Recording => {
                FrameWriter::Recording(RecordingWriter::new(out, header, &label)?)
            }
            _ => FrameWriter::Csv(CsvWriter::new(out, &header.skeleton, &label)?),
        })
    }

    /// Writes one frame and flushes it.
    pub fn write_frame(&mut self, frame: &Frame) -> Result<(), FormatError> {
        match self {
            FrameWriter::Recording(w) => w.write_frame(frame),
            FrameWriter::Csv(w) => w.write_frame(frame),
        }
    }

    /// Flushes and syncs the file to disk.
    pub fn finish(self) -> Result<(), FormatError> {
        match self {
            FrameWriter::Recording(w) => w.finish(),
            FrameWriter::Csv(w) => w.finish(),
        }
    }
}

fn bvh_out_refused(path: &Path) -> FormatError {
    FormatError::invalid(
        &path.display().to_string(),
        "BVH cannot be written frame by frame: the retargeting BVH writer (formats::bvh_write, used by write_clip and `convert`) needs the whole clip; stream to .mcr or .csv and convert that to .bvh afterwards",
    )
}

/// Writes a whole clip, chosen by extension: `.mcr`/`.jsonl` (recording, see
/// [`recording::write_file`]), `.csv` (wide export, see [`csv_export::write_file`]) or
/// `.bvh` (rotations retargeted from the positions, see [`bvh_write`]: centimetres, ZXY,
/// CMU-style joint names, floor at y = 0).
///
/// The clip is written to a temporary file beside `path` and renamed to `path` once
/// complete and synced, so a failure (a full disk, a clip the writer refuses) leaves no
/// truncated `path` behind, and an existing `path` as it was.
///
/// Returns the number of frames written: the clip's for a recording or a CSV; for a BVH,
/// those of its fixed frame grid, which fills the input's gaps (dropped frames) by
/// interpolation, so it can be more than the clip's (the Kinect fixture
/// `Ges01_wavehand.csv`: 154 frames in, 156 written).
pub fn write_clip(path: &Path, clip: &Clip) -> Result<usize, FormatError> {
    let kind = FileKind::of(path)?;
    write_via_temp(path, |tmp| match kind {
        FileKind::Recording => recording::write_file(tmp, clip).map(|()| clip.frames.len()),
        FileKind::KinectCsv => csv_export::write_file(tmp, clip).map(|()| clip.frames.len()),
        FileKind::Bvh => bvh_write::write_file(tmp, clip, &bvh_write::BvhWriteOptions::default())
            .map(|r| r.frames),
    })
}

/// Runs `write` on a temporary path beside `path` (same folder, so the rename is atomic),
/// then renames it to `path`; on failure removes the temporary file. Errors name `path`.
pub fn write_via_temp<T>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<T, FormatError>,
) -> Result<T, FormatError> {
    let label = path.display().to_string();
    if path.file_name().is_none() {
        return Err(FormatError::invalid(&label, "not a file name"));
    }
    let tmp = crate::file_out::temp_path(path);
    let tmp_label = tmp.display().to_string();
    let renamed = |e: FormatError| match e {
        FormatError::Io { path, error } if path == tmp_label => FormatError::Io {
            path: label.clone(),
            error,
        },
        FormatError::Parse {
            path,
            line,
            message,
        } if path == tmp_label => FormatError::Parse {
            path: label.clone(),
            line,
            message,
        },
        FormatError::Invalid { path, message } if path == tmp_label => FormatError::Invalid {
            path: label.clone(),
            message,
        },
        other => other,
    };
    let result = write(&tmp).map_err(renamed).and_then(|v| {
        std::fs::rename(&tmp, path)
            .map(|()| v)
            .map_err(|e| FormatError::io(&label, e))
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Reads any motion file moodcast knows, chosen by extension.
pub fn read_clip(path: &Path, options: &ReadOptions) -> Result<(Clip, ReadReport), FormatError> {
    match FileKind::of(path)? {
        FileKind::Bvh => bvh::read_file(path, options),
        FileKind::KinectCsv => kinect_csv::read_file(path),
        FileKind::Recording => recording::read_file(path),
    }
}
