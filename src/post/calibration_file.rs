//! A calibration kept across sessions (`moodcast stream --calibration FILE`): the last
//! calibration's floor and standing hip height and the last recentre's origin, as JSON,
//! written atomically (a temporary file renamed over it) each time one is done, and
//! loaded at the next start, when it is applied to every body from its first frame.

pub use super::calibration::Kept;
use super::calibration::PerformerControls;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file's `format`.
pub const FORMAT: &str = "moodcast-calibration";

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    format: String,
    version: u32,
    calibration: Kept,
}

/// Why a kept calibration could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationFileError {
    #[error("--calibration {path}: {error}")]
    Io { path: String, error: std::io::Error },
    #[error(
        "--calibration {path}: {message}; expected a moodcast calibration (JSON with format \"moodcast-calibration\", version 1, calibration {{pose, floor_y, hip_height_m, shift}}) as `moodcast stream --calibration` writes it"
    )]
    Invalid { path: String, message: String },
}

/// The calibration kept in `path`, `None` when there is no such file yet.
pub fn load(path: &Path) -> Result<Option<Kept>, CalibrationFileError> {
    let shown = path.display().to_string();
    let text = match crate::file_limits::read_small_text(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(error) => return Err(CalibrationFileError::Io { path: shown, error }),
    };
    let invalid = |message: String| CalibrationFileError::Invalid {
        path: shown.clone(),
        message,
    };
    let file: File = serde_json::from_str(&text).map_err(|e| invalid(e.to_string()))?;
    if file.format != FORMAT || file.version != 1 {
        return Err(invalid(format!(
            "format {:?} version {}",
            file.format, file.version
        )));
    }
    let k = file.calibration;
    let finite = k.floor_y.is_finite()
        && k.hip_height_m.is_finite()
        && (0.2..=2.0).contains(&k.hip_height_m)
        && k.shift.is_none_or(|s| s.iter().all(|v| v.is_finite()));
    if !finite {
        return Err(invalid(format!(
            "floor_y {}, hip_height_m {} (0.2..2 m), shift {:?}",
            k.floor_y, k.hip_height_m, k.shift
        )));
    }
    Ok(Some(k))
}

/// Writes `kept` to `path` atomically.
pub fn save(path: &Path, kept: &Kept) -> Result<(), CalibrationFileError> {
    let file = File {
        format: FORMAT.into(),
        version: 1,
        calibration: *kept,
    };
    let text = serde_json::to_string_pretty(&file).expect("plain numbers") + "\n";
    crate::file_out::write_bytes_atomically(path, text.as_bytes()).map_err(|error| {
        CalibrationFileError::Io {
            path: path.display().to_string(),
            error,
        }
    })
}

/// Writes the calibration `controls` kept last to `path` when it is newer than
/// `written` (its version), warning (not failing) when it cannot. For the thread that
/// prints the status, never the process thread.
pub fn save_if_new(controls: &PerformerControls, path: &Path, written: &mut u64) {
    let Some((version, kept)) = controls.latest() else {
        return;
    };
    if version == *written {
        return;
    }
    *written = version;
    match save(path, &kept) {
        Ok(()) => tracing::info!("calibration kept in {}", path.display()),
        Err(e) => tracing::warn!("{e}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::post::calibration::CalibrationPose;

    #[test]
    fn a_kept_calibration_round_trips_and_bad_files_say_what_is_expected() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("me.json");
        assert_eq!(load(&path).unwrap(), None);
        let kept = Kept {
            pose: CalibrationPose::TPose,
            floor_y: -1.27,
            hip_height_m: 0.8,
            shift: Some([-0.07, -1.3]),
        };
        save(&path, &kept).unwrap();
        assert_eq!(load(&path).unwrap(), Some(kept));
        std::fs::write(&path, "{\"format\": \"x\"}").unwrap();
        let e = load(&path).unwrap_err().to_string();
        assert!(
            e.starts_with("--calibration ") && e.contains("expected a moodcast calibration"),
            "{e}"
        );
        std::fs::write(
            &path,
            r#"{"format":"moodcast-calibration","version":1,"calibration":{"pose":"sit","floor_y":0,"hip_height_m":0.8,"shift":null}}"#,
        )
        .unwrap();
        let e = load(&path).unwrap_err().to_string();
        assert!(e.contains("stand or tpose"), "{e}");
    }
}
