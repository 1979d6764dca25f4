//! Plots of moodcast's analyses, as PNG images:
//!
//! - [`plot_spectrum`]: the single-sided amplitude spectrum `R[w]` of one joint's
//!   coordinate in the body-local frame, on a Hz axis (thesis Figure 3.2), one line per
//!   clip. Each clip is analysed on its own bins (`k·fs/N`), so clips of different lengths
//!   and rates share the axis. DC (the mean, i.e. the posture) is left out unless asked
//!   for: it is usually far larger than the motion's harmonics.
//! - [`plot_style`]: what a style model adds (`delta = R^s − R^r`) for one joint, one
//!   chart per axis and body-part class, with the neutral amplitude for scale.
//! - [`plot_features`]: the kinematic cues of `style::analysis::features`, one small bar chart per
//!   cue, clips side by side.
//!
//! Amplitudes are shown in centimetres.

use super::canvas::{self, Area};
use super::chart::{self, Bar, BarChart, ChartLayout, LineChart, Series};
use super::png_writer;
use super::text::{self, LEGIBLE};
use super::theme::{self, BACKGROUND, MUTED, TEXT};
use super::{RenderError, write_file};
use crate::skeleton::{Clip, KinectJoint, Skeleton};
use crate::style::analysis::classes::BodyClass;
use crate::style::analysis::features::{self, Cue};
use crate::style::analysis::spectrum::{self, FftPlan};
use crate::style::analysis::tracks::LocalTracks;
use crate::style::model::{Axis, StyleModel};
use std::io::Write;
use std::path::Path;

/// Centimetres per metre (plots show amplitudes in cm).
const CM: f64 = 100.0;

/// What a plot wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotSummary {
    /// The output file (or the name given for an in-memory writer).
    pub path: String,
    /// Image size, pixels.
    pub width: u32,
    pub height: u32,
    /// Where each chart's data went, in drawing order.
    pub charts: Vec<ChartLayout>,
}

/// The name of an axis as the plots write it.
pub fn axis_name(axis: Axis) -> &'static str {
    match axis {
        Axis::X => "x (hip line)",
        Axis::Y => "y (up)",
        Axis::Z => "z (forward-back)",
    }
}

/// The index of the joint called `name` in `skeleton`: its own name, or the Kinect v2
/// joint it stands for (both case-insensitive). The error lists the valid names.
pub fn resolve_joint(skeleton: &Skeleton, name: &str, source: &str) -> Result<usize, RenderError> {
    if let Some(i) = skeleton.index_of(name) {
        return Ok(i);
    }
    if let Some(i) = skeleton
        .joint_names()
        .position(|n| n.eq_ignore_ascii_case(name))
    {
        return Ok(i);
    }
    if let Some(i) = KinectJoint::ALL
        .iter()
        .find(|k| k.name().eq_ignore_ascii_case(name))
        .and_then(|&k| skeleton.kinect_index(k))
    {
        return Ok(i);
    }
    let valid: Vec<String> = skeleton
        .joints()
        .iter()
        .map(|j| match j.kinect {
            Some(k) if k.name() != j.name => format!("{} ({})", j.name, k.name()),
            _ => j.name.clone(),
        })
        .collect();
    Err(RenderError::UnknownJoint {
        clip: source.to_string(),
        name: name.to_string(),
        valid: valid.join(", "),
    })
}

/// A single-sided amplitude spectrum of one channel.
#[derive(Debug, Clone, PartialEq)]
pub struct AmplitudeSpectrum {
    /// Bin frequencies `k·fs/N`, Hz, k = 0..=N/2.
    pub freqs_hz: Vec<f64>,
    /// `R[k]`, metres.
    pub amplitude_m: Vec<f64>,
    /// Samples N analysed.
    pub samples: usize,
    /// Sample rate fs, Hz.
    pub rate_hz: f64,
}

/// The amplitude spectrum of joint `joint`'s `axis` coordinate in the body-local frame,
/// for the clip's first body, on a uniform grid at the clip's rate (the whole clip, no
/// window, as the transfer sees it).
pub fn joint_spectrum(
    clip: &Clip,
    joint: &str,
    axis: Axis,
) -> Result<AmplitudeSpectrum, RenderError> {
    if clip.frames.is_empty() {
        return Err(RenderError::EmptyClip(clip.source.clone()));
    }
    let j = resolve_joint(&clip.skeleton, joint, &clip.source)?;
    let body = clip
        .body_ids()
        .first()
        .copied()
        .ok_or_else(|| RenderError::Data(format!("{}: no frame has a body", clip.source)))?;
    let tracks =
        LocalTracks::from_clip(clip, body, None).map_err(|e| RenderError::Data(e.to_string()))?;
    let signal = tracks.channel(j, axis.index());
    let n = signal.len();
    let plan = FftPlan::new(n).map_err(|e| RenderError::Data(format!("{}: {e}", clip.source)))?;
    let mut scratch = plan.make_scratch();
    let mut bins = plan.make_spectrum();
    let mut amplitude = vec![0.0; plan.bins()];
    plan.forward(&signal, &mut bins, &mut scratch)
        .and_then(|_| spectrum::amplitude(&bins, n, &mut amplitude))
        .map_err(|e| RenderError::Data(format!("{}: {e}", clip.source)))?;
    Ok(AmplitudeSpectrum {
        freqs_hz: (0..plan.bins())
            .map(|k| spectrum::bin_hz(k, n, tracks.rate_hz))
            .collect(),
        amplitude_m: amplitude,
        samples: n,
        rate_hz: tracks.rate_hz,
    })
}

/// What [`plot_spectrum`] draws.
#[derive(Debug, Clone, PartialEq)]
pub struct SpectrumPlot {
    /// Joint name (the clip's own or a Kinect v2 name).
    pub joint: String,
    pub axis: Axis,
    /// Highest frequency shown, Hz (default: the highest Nyquist frequency of the clips).
    pub max_hz: Option<f64>,
    /// Show bin 0 (the mean) too.
    pub include_dc: bool,
    /// Image size, pixels.
    pub width: u32,
    pub height: u32,
}

impl SpectrumPlot {
    /// An 800×500 plot of `joint`'s `axis`, DC left out, up to Nyquist.
    pub fn new(joint: impl Into<String>, axis: Axis) -> SpectrumPlot {
        SpectrumPlot {
            joint: joint.into(),
            axis,
            max_hz: None,
            include_dc: false,
            width: 800,
            height: 500,
        }
    }
}

fn check_size(width: u32, height: u32) -> Result<(), RenderError> {
    if !(200..=8192).contains(&width) || !(150..=8192).contains(&height) {
        return Err(RenderError::BadOptions(format!(
            "plot size {width}x{height} pixels: expected a width in 200..=8192 and a height in 150..=8192"
        )));
    }
    Ok(())
}

/// The chart of [`plot_spectrum`], without drawing it.
pub fn spectrum_chart(
    clips: &[(&Clip, String)],
    plot: &SpectrumPlot,
) -> Result<LineChart, RenderError> {
    if clips.is_empty() {
        return Err(RenderError::NoPanels);
    }
    if let Some(m) = plot.max_hz
        && !(m.is_finite() && m > 0.0)
    {
        return Err(RenderError::BadOptions(format!(
            "--max-hz {}: expected a frequency above 0 Hz",
            crate::settings::number_text(m)
        )));
    }
    let mut series = Vec::new();
    let mut nyquist: f64 = 0.0;
    for (i, (clip, label)) in clips.iter().enumerate() {
        let s = joint_spectrum(clip, &plot.joint, plot.axis)?;
        nyquist = nyquist.max(0.5 * s.rate_hz);
        let first = if plot.include_dc { 0 } else { 1 };
        let points = s
            .freqs_hz
            .iter()
            .zip(&s.amplitude_m)
            .skip(first)
            .map(|(&f, &a)| (f, a * CM))
            .collect();
        series.push(Series::new(label.clone(), theme::series_color(i), points));
    }
    let joint = &plot.joint;
    let dc = if plot.include_dc { "" } else { ", DC left out" };
    Ok(LineChart {
        title: format!("{joint} {}, body-local", axis_name(plot.axis)),
        x_label: format!("frequency (Hz){dc}"),
        y_label: "amplitude (cm)".into(),
        series,
        x_range: Some((0.0, plot.max_hz.unwrap_or(nyquist))),
        y_range: None,
        y_from_zero: true,
        legend: true,
    })
}

fn finish_png<W: Write>(
    out: W,
    pixmap: &tiny_skia::Pixmap,
    name: &str,
    charts: Vec<ChartLayout>,
) -> Result<PlotSummary, RenderError> {
    png_writer::write_png(out, pixmap, name)?;
    Ok(PlotSummary {
        path: name.to_string(),
        width: pixmap.width(),
        height: pixmap.height(),
        charts,
    })
}

/// Draws the spectrum plot of `clips` (each with its legend label) into `out` (PNG).
pub fn plot_spectrum_to<W: Write>(
    clips: &[(&Clip, String)],
    plot: &SpectrumPlot,
    out: W,
    name: &str,
) -> Result<PlotSummary, RenderError> {
    check_size(plot.width, plot.height)?;
    let chart = spectrum_chart(clips, plot)?;
    draw_spectrum(&chart, plot, out, name)
}

/// Draws the [`spectrum_chart`] `chart` of `plot` into `out` (PNG).
fn draw_spectrum<W: Write>(
    chart: &LineChart,
    plot: &SpectrumPlot,
    out: W,
    name: &str,
) -> Result<PlotSummary, RenderError> {
    let mut pixmap = canvas::new_pixmap(plot.width, plot.height, BACKGROUND)?;
    let area = Area::new(0.0, 0.0, plot.width as f32, plot.height as f32);
    let layout = chart::draw_line_chart(&mut pixmap, area, chart);
    finish_png(out, &pixmap, name, vec![layout])
}

/// Writes the spectrum plot of `clips` to the PNG file `path`.
pub fn plot_spectrum(
    clips: &[(&Clip, String)],
    plot: &SpectrumPlot,
    path: &Path,
) -> Result<PlotSummary, RenderError> {
    // Analyse first, so a bad joint or clip leaves no file behind.
    let chart = spectrum_chart(clips, plot)?;
    check_size(plot.width, plot.height)?;
    write_file(path, |out, name| draw_spectrum(&chart, plot, out, name))
}

/// Draws a title line across the top of `pixmap`, `height` pixels tall.
fn draw_title(pixmap: &mut tiny_skia::Pixmap, title: &str, height: f32) {
    let chars = text::chars_that_fit(pixmap.width().saturating_sub(16), LEGIBLE);
    let t = text::wrap(title, chars, 1)
        .into_iter()
        .next()
        .unwrap_or_default();
    let w = text::text_width(&t, LEGIBLE) as f32;
    let x = (pixmap.width() as f32 - w) * 0.5;
    text::draw_text(
        pixmap,
        x as i32,
        ((height - 16.0) * 0.5) as i32,
        &t,
        LEGIBLE,
        TEXT,
    );
}

/// Height of the title strip of multi-chart images, pixels.
const TITLE_H: f32 = 40.0;

/// What [`plot_style_to`] draws: the joint, the classes that have it and the image size,
/// after every check that needs no drawing.
struct StylePlan {
    joint: KinectJoint,
    classes: Vec<BodyClass>,
    width: u32,
    height: u32,
}

/// Checks the options of [`plot_style_to`] and finds what it draws.
fn style_plan(
    model: &StyleModel,
    joint: &str,
    cell: (u32, u32),
    max_hz: Option<f64>,
) -> Result<StylePlan, RenderError> {
    check_size(cell.0, cell.1)?;
    if let Some(m) = max_hz
        && !(m.is_finite() && m > 0.0)
    {
        return Err(RenderError::BadOptions(format!(
            "--max-hz {}: expected a frequency above 0 Hz",
            crate::settings::number_text(m)
        )));
    }
    let known: Vec<KinectJoint> = KinectJoint::ALL
        .iter()
        .copied()
        .filter(|&k| {
            BodyClass::ALL
                .iter()
                .any(|&c| model.channel(c, k, Axis::X).is_some())
        })
        .collect();
    let k = KinectJoint::ALL
        .iter()
        .copied()
        .find(|k| k.name().eq_ignore_ascii_case(joint))
        .filter(|k| known.contains(k))
        .ok_or_else(|| RenderError::UnknownJoint {
            clip: format!("style model '{}'", model.name),
            name: joint.to_string(),
            valid: known
                .iter()
                .map(|k| k.name())
                .collect::<Vec<_>>()
                .join(", "),
        })?;
    let classes: Vec<BodyClass> = model
        .available_classes()
        .into_iter()
        .filter(|&c| model.channel(c, k, Axis::X).is_some())
        .collect();
    if classes.is_empty() {
        return Err(RenderError::Data(format!(
            "style model '{}' has no class with joint {}",
            model.name,
            k.name()
        )));
    }
    let width = cell.0 * 3;
    let height = (TITLE_H as u32).saturating_add(cell.1.saturating_mul(classes.len() as u32));
    check_size(width, height)?;
    Ok(StylePlan {
        joint: k,
        classes,
        width,
        height,
    })
}

/// Draws what `model` adds for `joint` (a Kinect v2 name): one row per body-part class
/// the model has, one column per axis, `delta` (the style's amplitude minus neutral) with
/// the neutral amplitude for scale, in cm, up to `max_hz` (default: the model's whole
/// axis). Each chart's title gives the signed posture (mean) offset. `cell` is the size of
/// one chart.
pub fn plot_style_to<W: Write>(
    model: &StyleModel,
    joint: &str,
    cell: (u32, u32),
    max_hz: Option<f64>,
    out: W,
    name: &str,
) -> Result<PlotSummary, RenderError> {
    let StylePlan {
        joint: k,
        classes,
        width,
        height,
    } = style_plan(model, joint, cell, max_hz)?;
    let mut pixmap = canvas::new_pixmap(width, height, BACKGROUND)?;
    draw_title(
        &mut pixmap,
        &format!(
            "style '{}' adds to {} (cm; x hip line, y up, z forward-back)",
            model.name,
            k.name()
        ),
        TITLE_H,
    );
    let freqs = &model.frequencies_hz;
    let mut layouts = Vec::new();
    for (row, &class) in classes.iter().enumerate() {
        for (col, axis) in Axis::ALL.into_iter().enumerate() {
            let Some(ch) = model.channel(class, k, axis) else {
                continue;
            };
            let pts = |v: &[f64]| {
                freqs
                    .iter()
                    .zip(v)
                    .map(|(&f, &a)| (f, a * CM))
                    .collect::<Vec<_>>()
            };
            let mut neutral = Series::new("neutral", MUTED.mix(BACKGROUND, 0.3), pts(&ch.neutral));
            neutral.markers = false;
            let delta = Series::new("added", theme::series_color(1), pts(&ch.delta));
            let chart = LineChart {
                title: format!(
                    "{} {:?}: mean {:+.1}",
                    class.name(),
                    axis,
                    ch.mean_offset_m * CM
                )
                .to_lowercase(),
                x_label: "frequency (Hz)".into(),
                y_label: "cm".into(),
                series: vec![neutral, delta],
                x_range: max_hz.map(|m| (0.0, m)),
                y_range: None,
                y_from_zero: true,
                legend: row == 0 && col == 2,
            };
            let area = Area::new(
                (col as u32 * cell.0) as f32,
                TITLE_H + (row as u32 * cell.1) as f32,
                cell.0 as f32,
                cell.1 as f32,
            );
            layouts.push(chart::draw_line_chart(&mut pixmap, area, &chart));
        }
    }
    finish_png(out, &pixmap, name, layouts)
}

/// Writes [`plot_style_to`] to the PNG file `path`.
pub fn plot_style(
    model: &StyleModel,
    joint: &str,
    cell: (u32, u32),
    max_hz: Option<f64>,
    path: &Path,
) -> Result<PlotSummary, RenderError> {
    // Check the joint before creating the file.
    style_plan(model, joint, cell, max_hz)?;
    write_file(path, |out, name| {
        plot_style_to(model, joint, cell, max_hz, out, name)
    })
}

/// Columns of the features grid.
const FEATURE_COLUMNS: u32 = 3;

/// Draws the kinematic cues of `clips` (each with its label): one bar chart per cue,
/// bars numbered by clip, and a key of the numbers in the last cell. `cell` is the size
/// of one chart.
pub fn plot_features_to<W: Write>(
    clips: &[(&Clip, String)],
    cell: (u32, u32),
    out: W,
    name: &str,
) -> Result<PlotSummary, RenderError> {
    check_size(cell.0, cell.1)?;
    if clips.is_empty() {
        return Err(RenderError::NoPanels);
    }
    let measured = clips
        .iter()
        .map(|(c, _)| {
            if c.frames.is_empty() {
                return Err(RenderError::EmptyClip(c.source.clone()));
            }
            features::compute(c).map_err(|e| RenderError::Data(e.to_string()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let slots = Cue::ALL.len() as u32 + 1;
    let rows = slots.div_ceil(FEATURE_COLUMNS);
    let width = cell.0 * FEATURE_COLUMNS;
    let height = TITLE_H as u32 + rows * cell.1;
    check_size(width, height)?;
    let mut pixmap = canvas::new_pixmap(width, height, BACKGROUND)?;
    draw_title(&mut pixmap, "kinematic cues", TITLE_H);
    let at = |slot: u32| {
        Area::new(
            ((slot % FEATURE_COLUMNS) * cell.0) as f32,
            TITLE_H + ((slot / FEATURE_COLUMNS) * cell.1) as f32,
            cell.0 as f32,
            cell.1 as f32,
        )
    };
    let mut layouts = Vec::new();
    for (slot, cue) in Cue::ALL.into_iter().enumerate() {
        let bars = measured
            .iter()
            .enumerate()
            .map(|(i, f)| Bar {
                label: (i + 1).to_string(),
                value: f.get(cue),
                color: theme::series_color(i),
            })
            .collect();
        let chart = BarChart {
            title: cue.name().to_string(),
            y_label: cue.unit().to_string(),
            bars,
        };
        layouts.push(chart::draw_bar_chart(&mut pixmap, at(slot as u32), &chart));
    }
    // The key.
    let key = at(slots - 1);
    let chars = text::chars_that_fit((key.w - 60.0).max(16.0) as u32, LEGIBLE);
    for (i, (_, label)) in clips.iter().enumerate() {
        let y = key.y + 24.0 + i as f32 * 26.0;
        if y + 20.0 > key.bottom() {
            break;
        }
        canvas::fill_rect(
            &mut pixmap,
            Area::new(key.x + 16.0, y, 14.0, 14.0),
            theme::series_color(i),
        );
        let line = text::shorten(&format!("{} {}", i + 1, label), chars);
        text::draw_text(
            &mut pixmap,
            (key.x + 38.0) as i32,
            y as i32,
            &line,
            LEGIBLE,
            TEXT,
        );
    }
    finish_png(out, &pixmap, name, layouts)
}

/// Writes [`plot_features_to`] to the PNG file `path`.
pub fn plot_features(
    clips: &[(&Clip, String)],
    cell: (u32, u32),
    path: &Path,
) -> Result<PlotSummary, RenderError> {
    for (c, _) in clips {
        if c.frames.is_empty() {
            return Err(RenderError::EmptyClip(c.source.clone()));
        }
    }
    write_file(path, |out, name| plot_features_to(clips, cell, out, name))
}

/// Pixels per cell of the confusion matrix.
const CONFUSION_CELL: u32 = 34;
/// Room for the row labels (left) and column labels (top), pixels.
const CONFUSION_LABELS: u32 = 224;

/// Draws a confusion matrix: a row per style given (`rows`), a column per real clip that
/// came out nearest (`columns`), each cell shaded by its share of the row and labelled
/// with its count; the diagonal (recognised) is outlined.
pub fn plot_confusion_to<W: Write>(
    title: &str,
    rows: &[String],
    columns: &[String],
    counts: &[Vec<usize>],
    out: W,
    name: &str,
) -> Result<PlotSummary, RenderError> {
    if rows.is_empty() || columns.is_empty() || counts.len() != rows.len() {
        return Err(RenderError::Data(format!(
            "a confusion matrix needs a row of counts per style: {} rows, {} counts",
            rows.len(),
            counts.len()
        )));
    }
    let cell = CONFUSION_CELL;
    let width = CONFUSION_LABELS + cell * columns.len() as u32 + 16;
    let height = TITLE_H as u32 + CONFUSION_LABELS + cell * rows.len() as u32 + 16;
    check_size(width, height)?;
    let mut pixmap = canvas::new_pixmap(width, height, BACKGROUND)?;
    draw_title(&mut pixmap, title, TITLE_H);
    let (x0, y0) = (CONFUSION_LABELS as f32, TITLE_H + CONFUSION_LABELS as f32);
    let strong = theme::series_color(0);
    for (c, label) in columns.iter().enumerate() {
        let x = x0 + (c as u32 * cell) as f32 + cell as f32 * 0.5 - 8.0;
        let label = text::shorten(label, 13);
        // The box's top-left corner: the label ends just above the matrix.
        let top = y0 - 8.0 - text::text_width(&label, LEGIBLE) as f32;
        text::draw_text_vertical(&mut pixmap, x as i32, top as i32, &label, LEGIBLE, TEXT);
    }
    for (r, label) in rows.iter().enumerate() {
        let y = y0 + (r as u32 * cell) as f32;
        let label = text::shorten(label, 13);
        text::draw_text(&mut pixmap, 6, (y + 9.0) as i32, &label, LEGIBLE, TEXT);
        let total: usize = counts[r].iter().sum();
        for (c, &n) in counts[r].iter().enumerate().take(columns.len()) {
            let x = x0 + (c as u32 * cell) as f32;
            let share = if total > 0 {
                n as f32 / total as f32
            } else {
                0.0
            };
            let area = Area::new(x + 1.0, y + 1.0, cell as f32 - 2.0, cell as f32 - 2.0);
            canvas::fill_rect(&mut pixmap, area, BACKGROUND.mix(strong, share));
            if r == c {
                let (l, t, rr, b) = (
                    x + 1.0,
                    y + 1.0,
                    x + cell as f32 - 1.0,
                    y + cell as f32 - 1.0,
                );
                canvas::polyline(
                    &mut pixmap,
                    &[(l, t), (rr, t), (rr, b), (l, b), (l, t)],
                    2.0,
                    TEXT,
                );
            }
            if n > 0 {
                let s = n.to_string();
                let tw = text::text_width(&s, LEGIBLE) as f32;
                let color = if share > 0.5 { BACKGROUND } else { TEXT };
                text::draw_text(
                    &mut pixmap,
                    (x + (cell as f32 - tw) * 0.5) as i32,
                    (y + 9.0) as i32,
                    &s,
                    LEGIBLE,
                    color,
                );
            }
        }
    }
    finish_png(out, &pixmap, name, Vec::new())
}

/// Writes [`plot_confusion_to`] to the PNG file `path`.
pub fn plot_confusion(
    title: &str,
    rows: &[String],
    columns: &[String],
    counts: &[Vec<usize>],
    path: &Path,
) -> Result<PlotSummary, RenderError> {
    write_file(path, |out, name| {
        plot_confusion_to(title, rows, columns, counts, out, name)
    })
}
