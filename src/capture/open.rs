//! Opening a source by its name on the command line: `kinect`, `osc:PORT` or a motion
//! file replayed. Apart from `capture/mod.rs` so that the sources, which use its trait and
//! errors, and this choice among them import one way.

use super::{CaptureConfig, CaptureError, Source, kinect, osc_in, replay};

/// Opens a live source: `kinect` (OpenNI2 + NiTE2) or `osc:PORT` (another tracker's OSC
/// output). `None` when `spec` names neither.
pub fn open_live_source(
    spec: &str,
    capture: &CaptureConfig,
) -> Option<Result<Box<dyn Source>, CaptureError>> {
    let spec = spec.trim();
    if spec == "kinect" {
        return Some(kinect::KinectSource::open(capture).map(|s| Box::new(s) as Box<dyn Source>));
    }
    let port = spec.strip_prefix("osc:")?;
    Some(
        port.parse::<u16>()
            .ok()
            .filter(|&p| p != 0)
            .ok_or_else(|| {
                CaptureError::Config(format!(
                    "osc:{port}: expected a UDP port number (1..65535), e.g. osc:7110"
                ))
            })
            .and_then(|port| osc_in::OscSource::bind(port, capture))
            .map(|s| Box::new(s) as Box<dyn Source>),
    )
}

/// Opens the source named by `spec`: `kinect`, `osc:PORT`, or a motion file path
/// (replayed with `replay`).
pub fn open_source(
    spec: &str,
    replay: replay::ReplayOptions,
    read: &crate::formats::ReadOptions,
    capture: &CaptureConfig,
) -> Result<Box<dyn Source>, CaptureError> {
    if let Some(live) = open_live_source(spec, capture) {
        return live;
    }
    let path = crate::settings::resolve_data_path(spec.trim());
    let (clip, report) = crate::formats::read_clip(&path, read)?;
    for w in &report.warnings {
        tracing::warn!("{w}");
    }
    Ok(Box::new(replay::ReplaySource::new(clip, replay)?))
}
