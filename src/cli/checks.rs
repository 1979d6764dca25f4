//! Shared pieces of several commands' flags (the reading flags are in
//! [`input`](super::input)): image sizes, the analysis window and rate, output files.
//! Apart from `cli/mod.rs`, which dispatches to every command, so that the commands that
//! use these and the dispatch import one way.

use std::path::Path;

/// Parses `WIDTHxHEIGHT` (pixels): the image size flags of `render` and `plot`.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("'{s}': expected WIDTHxHEIGHT in pixels, e.g. 320x400"))?;
    let n = |v: &str| {
        v.trim()
            .parse::<u32>()
            .map_err(|_| format!("'{s}': expected WIDTHxHEIGHT in pixels, e.g. 320x400"))
    };
    Ok((n(w)?, n(h)?))
}

/// Highest rate `learn` and `evaluate` resample clips to before analysis, Hz (human
/// motion has nothing above 15 Hz; the shipped models use 30).
pub const MAX_ANALYSIS_RATE_HZ: f64 = 1000.0;

/// Checks `--window-s` and the analysis rate (`--rate` when `rate_flag` names it) as the
/// streaming stage checks its window: a rate in (0, [`MAX_ANALYSIS_RATE_HZ`]] and a
/// window of 4 to [`MAX_WINDOW_SAMPLES`](crate::style::stream::MAX_WINDOW_SAMPLES)
/// samples, so that no value makes a buffer grow without bound.
pub(crate) fn check_analysis(
    window_s: f64,
    rate_hz: f64,
    rate_flag: Option<&str>,
) -> anyhow::Result<()> {
    use crate::settings::number_text;
    use crate::style::stream::MAX_WINDOW_SAMPLES;
    if let Some(flag) = rate_flag
        && !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= MAX_ANALYSIS_RATE_HZ)
    {
        anyhow::bail!(
            "{flag} {}: expected a rate in Hz above 0 and at most {MAX_ANALYSIS_RATE_HZ} (30 is what the shipped styles use)",
            number_text(rate_hz)
        );
    }
    let samples = window_s * rate_hz;
    if !(window_s.is_finite() && window_s > 0.0 && samples.round() >= 4.0) {
        anyhow::bail!(
            "--window-s {}: expected seconds > 0 that hold at least 4 samples at {} Hz",
            number_text(window_s),
            number_text(rate_hz)
        );
    }
    if samples.round() > MAX_WINDOW_SAMPLES as f64 {
        anyhow::bail!(
            "--window-s {} at {} Hz is {} samples; expected a window of at most {MAX_WINDOW_SAMPLES} samples (at most {} s at this rate)",
            number_text(window_s),
            number_text(rate_hz),
            number_text(samples.round()),
            number_text((MAX_WINDOW_SAMPLES as f64 / rate_hz * 10.0).floor() / 10.0)
        );
    }
    Ok(())
}

/// Checks an output file before any work ([`crate::file_out::check_output`]: an
/// existing file only with `force`, never one of `inputs`); the error names `flag`.
pub(crate) fn check_out(
    flag: &str,
    path: &Path,
    inputs: &[&Path],
    force: bool,
) -> anyhow::Result<()> {
    use anyhow::Context;
    crate::file_out::check_output(path, inputs, force).with_context(|| flag.to_string())
}
