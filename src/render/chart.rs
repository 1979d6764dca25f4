//! Charts: line charts (spectra on a Hz axis) and bar charts (cues side by side) with
//! "nice" axis ticks (steps of 1, 2 or 5 × 10^k), tick labels, axis labels, a title and a
//! legend, all in legible 2× bitmap text. Drawing returns the [`ChartLayout`] (the plot
//! rectangle and the ranges it shows) so that callers and tests can map data to pixels.

use super::canvas::{self, Area};
use super::text::{self, LEGIBLE};
use super::theme::{BACKGROUND, GRID, GROUND, MUTED, Rgb, TEXT};
use tiny_skia::Pixmap;

const PAD: f32 = 8.0;
const CHAR: f32 = 16.0;

/// One line of a line chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    pub color: Rgb,
    /// Points in data units, x ascending; non-finite points break the line.
    pub points: Vec<(f64, f64)>,
    /// Draw a dot at every point (when there are not too many).
    pub markers: bool,
    /// Line width, pixels.
    pub width: f32,
}

impl Series {
    pub fn new(label: impl Into<String>, color: Rgb, points: Vec<(f64, f64)>) -> Series {
        Series {
            label: label.into(),
            color,
            points,
            markers: true,
            width: 2.0,
        }
    }
}

/// A line chart.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LineChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// The x range to show exactly (default: the data's range).
    pub x_range: Option<(f64, f64)>,
    /// The y range to cover (default: the data's range, widened to whole ticks).
    pub y_range: Option<(f64, f64)>,
    /// Widen the y range to include 0.
    pub y_from_zero: bool,
    /// Draw a legend of the series.
    pub legend: bool,
}

/// Where a chart's data went on the image.
#[derive(Debug, Clone, PartialEq)]
pub struct ChartLayout {
    /// The plot rectangle (inside the axes), pixels.
    pub plot: Area,
    /// The x range shown, data units (left edge, right edge).
    pub x_range: (f64, f64),
    /// The y range shown, data units (bottom edge, top edge).
    pub y_range: (f64, f64),
    /// Tick positions, data units.
    pub x_ticks: Vec<f64>,
    pub y_ticks: Vec<f64>,
}

impl ChartLayout {
    /// The pixel at data point (`x`, `y`).
    pub fn px(&self, x: f64, y: f64) -> (f32, f32) {
        let (x0, x1) = self.x_range;
        let (y0, y1) = self.y_range;
        let fx = (x - x0) / (x1 - x0);
        let fy = (y - y0) / (y1 - y0);
        (
            self.plot.x + (fx * self.plot.w as f64) as f32,
            self.plot.bottom() - (fy * self.plot.h as f64) as f32,
        )
    }
}

/// A tick step of 1, 2 or 5 × 10^k giving about `target` intervals over `span`.
pub fn nice_step(span: f64, target: usize) -> f64 {
    let span = if span.is_finite() && span > 0.0 {
        span
    } else {
        1.0
    };
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let nice = if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

/// The ticks (multiples of `step`) inside [`lo`, `hi`].
pub fn ticks(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    if !(step > 0.0 && lo.is_finite() && hi.is_finite()) {
        return Vec::new();
    }
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last.min(first + 1000))
        .map(|k| k as f64 * step)
        .collect()
}

/// Tick label text with as many decimals as `step` needs.
pub fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10()).ceil().clamp(0.0, 6.0) as usize
    };
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// The data range, widened to whole ticks (and to 0 when asked); never empty.
fn y_extent(lo: f64, hi: f64, from_zero: bool) -> (f64, f64, f64) {
    let (mut lo, mut hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    if from_zero {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    if hi - lo < 1e-12 {
        let d = if hi.abs() > 1e-12 {
            hi.abs() * 0.1
        } else {
            1.0
        };
        lo -= d;
        hi += d;
    }
    let step = nice_step(hi - lo, 5);
    let (lo2, hi2) = (
        (lo / step + 1e-9).floor() * step,
        (hi / step - 1e-9).ceil() * step,
    );
    (lo2, hi2, step)
}

fn title_height(has_title: bool) -> f32 {
    if has_title { CHAR + 2.0 * PAD } else { 0.0 }
}

/// Height of the plot rectangle inside `area`, pixels.
fn plot_height(area: Area, has_title: bool, has_x_label: bool) -> f32 {
    let top = title_height(has_title) + PAD;
    let bottom = PAD + if has_x_label { CHAR + PAD } else { 0.0 } + CHAR + PAD;
    area.h - top - bottom
}

/// Height of a legend box of `n` entries, pixels.
fn legend_height(n: usize) -> f32 {
    n as f32 * 22.0 + 8.0
}

/// The axes: the left and bottom edges of `plot`.
fn draw_axes(pixmap: &mut Pixmap, plot: Area) {
    canvas::line(pixmap, plot.x, plot.y, plot.x, plot.bottom(), 1.5, GROUND);
    canvas::line(
        pixmap,
        plot.x,
        plot.bottom(),
        plot.right(),
        plot.bottom(),
        1.5,
        GROUND,
    );
}

/// Lays out title, axes and labels in `area` for the given ranges and draws them.
#[allow(clippy::too_many_arguments)]
fn draw_frame(
    pixmap: &mut Pixmap,
    area: Area,
    title: &str,
    x_label: &str,
    y_label: &str,
    x_range: (f64, f64),
    y_range: (f64, f64, f64),
    x_ticks_labels: Option<&[(f64, String)]>,
) -> ChartLayout {
    let (y_lo, y_hi, y_step) = y_range;
    let y_ticks = ticks(y_lo, y_hi, y_step);
    let y_labels: Vec<String> = y_ticks.iter().map(|&v| tick_label(v, y_step)).collect();
    let label_w = y_labels
        .iter()
        .map(|l| text::text_width(l, LEGIBLE))
        .max()
        .unwrap_or(0) as f32;
    let left = area.x + PAD + if y_label.is_empty() { 0.0 } else { CHAR + PAD } + label_w + PAD;
    let top = area.y + title_height(!title.is_empty()) + PAD;
    let bottom = top + plot_height(area, !title.is_empty(), !x_label.is_empty());
    let right = area.right() - 2.0 * PAD;
    let plot = Area::new(
        left,
        top,
        (right - left).max(10.0),
        (bottom - top).max(10.0),
    );
    let x_span = x_range.1 - x_range.0;
    let x_step = nice_step(x_span, ((plot.w / 90.0) as usize).clamp(2, 12));
    let x_ticks = ticks(x_range.0, x_range.1, x_step);
    let layout = ChartLayout {
        plot,
        x_range,
        y_range: (y_lo, y_hi),
        x_ticks: x_ticks.clone(),
        y_ticks: y_ticks.clone(),
    };
    // Title, centred.
    if !title.is_empty() {
        let chars = text::chars_that_fit((area.w - 2.0 * PAD).max(0.0) as u32, LEGIBLE);
        let t = text::shorten(title, chars);
        let tw = text::text_width(&t, LEGIBLE) as f32;
        text::draw_text(
            pixmap,
            (area.x + (area.w - tw) * 0.5) as i32,
            (area.y + PAD) as i32,
            &t,
            LEGIBLE,
            TEXT,
        );
    }
    // Grid.
    for &v in &y_ticks {
        let (_, y) = layout.px(x_range.0, v);
        canvas::line(pixmap, plot.x, y, plot.right(), y, 1.0, GRID);
    }
    if x_ticks_labels.is_none() {
        for &v in &x_ticks {
            let (x, _) = layout.px(v, y_lo);
            canvas::line(pixmap, x, plot.y, x, plot.bottom(), 1.0, GRID);
        }
    }
    draw_axes(pixmap, plot);
    if y_lo < 0.0 && y_hi > 0.0 {
        let (_, y0) = layout.px(x_range.0, 0.0);
        canvas::line(pixmap, plot.x, y0, plot.right(), y0, 1.5, GROUND);
    }
    // Tick labels.
    for (&v, l) in y_ticks.iter().zip(&y_labels) {
        let (_, y) = layout.px(x_range.0, v);
        canvas::line(pixmap, plot.x - 5.0, y, plot.x, y, 1.5, GROUND);
        let w = text::text_width(l, LEGIBLE) as f32;
        text::draw_text(
            pixmap,
            (plot.x - 8.0 - w) as i32,
            (y - 8.0) as i32,
            l,
            LEGIBLE,
            TEXT,
        );
    }
    let owned: Vec<(f64, String)>;
    let x_labels: &[(f64, String)] = match x_ticks_labels {
        Some(l) => l,
        None => {
            owned = x_ticks
                .iter()
                .map(|&v| (v, tick_label(v, x_step)))
                .collect();
            &owned
        }
    };
    for (v, l) in x_labels {
        let (x, _) = layout.px(*v, y_lo);
        canvas::line(
            pixmap,
            x,
            plot.bottom(),
            x,
            plot.bottom() + 5.0,
            1.5,
            GROUND,
        );
        let w = text::text_width(l, LEGIBLE) as f32;
        text::draw_text(
            pixmap,
            (x - w * 0.5) as i32,
            (plot.bottom() + 8.0) as i32,
            l,
            LEGIBLE,
            TEXT,
        );
    }
    // Axis labels.
    if !x_label.is_empty() {
        let w = text::text_width(x_label, LEGIBLE) as f32;
        let y = plot.bottom() + 8.0 + CHAR + PAD;
        text::draw_text(
            pixmap,
            (plot.x + (plot.w - w) * 0.5) as i32,
            y as i32,
            x_label,
            LEGIBLE,
            TEXT,
        );
    }
    if !y_label.is_empty() {
        let h = text::text_width(y_label, LEGIBLE) as f32;
        let y = plot.y + (plot.h - h) * 0.5;
        text::draw_text_vertical(
            pixmap,
            (area.x + PAD) as i32,
            y.max(area.y) as i32,
            y_label,
            LEGIBLE,
            TEXT,
        );
    }
    layout
}

/// Draws a legend box of (`label`, `color`) entries at the top-right of `plot`.
pub fn draw_legend(pixmap: &mut Pixmap, plot: Area, entries: &[(String, Rgb)]) {
    if entries.is_empty() {
        return;
    }
    let max_chars = text::chars_that_fit((plot.w * 0.7 - 40.0).max(16.0) as u32, LEGIBLE);
    let labels: Vec<String> = entries
        .iter()
        .map(|(l, _)| text::shorten(l, max_chars))
        .collect();
    let text_w = labels
        .iter()
        .map(|l| text::text_width(l, LEGIBLE))
        .max()
        .unwrap_or(0) as f32;
    let (w, h) = (text_w + 46.0, legend_height(entries.len()));
    let x = plot.right() - w - 6.0;
    let y = plot.y + 6.0;
    canvas::fill_rect(pixmap, Area::new(x, y, w, h), GRID);
    canvas::fill_rect(
        pixmap,
        Area::new(x + 1.0, y + 1.0, w - 2.0, h - 2.0),
        BACKGROUND,
    );
    for (i, (l, (_, c))) in labels.iter().zip(entries).enumerate() {
        let ly = y + 4.0 + i as f32 * 22.0 + 11.0;
        canvas::line(pixmap, x + 8.0, ly, x + 32.0, ly, 3.0, *c);
        text::draw_text(
            pixmap,
            (x + 38.0) as i32,
            (ly - 8.0) as i32,
            l,
            LEGIBLE,
            TEXT,
        );
    }
}

/// Draws `chart` in `area` of `pixmap`.
pub fn draw_line_chart(pixmap: &mut Pixmap, area: Area, chart: &LineChart) -> ChartLayout {
    let finite = || {
        chart
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite())
    };
    let (mut x_lo, mut x_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in finite() {
        x_lo = x_lo.min(p.0);
        x_hi = x_hi.max(p.0);
    }
    let x_range = match chart.x_range {
        Some(r) if r.1 > r.0 => r,
        _ if x_hi > x_lo => (x_lo, x_hi),
        _ => (0.0, 1.0),
    };
    let (mut y_lo, mut y_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in finite().filter(|p| p.0 >= x_range.0 && p.0 <= x_range.1) {
        y_lo = y_lo.min(p.1);
        y_hi = y_hi.max(p.1);
    }
    if let Some((a, b)) = chart.y_range {
        y_lo = y_lo.min(a);
        y_hi = y_hi.max(b);
    }
    if chart.legend && y_lo.is_finite() && y_hi.is_finite() {
        // Head room so that the data stays below the legend box at the top of the plot.
        let plot_h = plot_height(area, !chart.title.is_empty(), !chart.x_label.is_empty());
        let legend_h = legend_height(chart.series.len()) + 12.0;
        if plot_h > 2.0 * legend_h {
            let lo = if chart.y_from_zero {
                y_lo.min(0.0)
            } else {
                y_lo
            };
            y_hi = lo + (y_hi - lo) * (plot_h / (plot_h - legend_h)) as f64;
        }
    }
    let y = y_extent(y_lo, y_hi, chart.y_from_zero);
    let layout = draw_frame(
        pixmap,
        area,
        &chart.title,
        &chart.x_label,
        &chart.y_label,
        x_range,
        y,
        None,
    );
    // Series, clipped to the plot rectangle by drawing them on a plot-sized layer.
    let plot = layout.plot;
    let (pw, ph) = (plot.w.ceil() as u32 + 1, plot.h.ceil() as u32 + 1);
    let (ox, oy) = (plot.x.floor(), plot.y.floor());
    // The layer starts as a copy of what is under the plot (the grid).
    let layer = tiny_skia::IntRect::from_xywh(ox as i32, oy as i32, pw, ph)
        .and_then(|r| pixmap.clone_rect(r))
        .filter(|u| u.width() == pw && u.height() == ph);
    if let Some(mut layer) = layer {
        for s in &chart.series {
            let pts: Vec<(f32, f32)> = s
                .points
                .iter()
                .map(|&(x, y)| {
                    if x.is_finite() && y.is_finite() {
                        let (px, py) = layout.px(x, y);
                        (px - ox, py - oy)
                    } else {
                        (f32::NAN, f32::NAN)
                    }
                })
                .collect();
            canvas::polyline(&mut layer, &pts, s.width, s.color);
            let visible = pts
                .iter()
                .filter(|p| p.0 >= 0.0 && p.0 <= pw as f32)
                .count();
            if s.markers && visible <= 160 {
                for &(x, y) in &pts {
                    canvas::dot(&mut layer, x, y, s.width + 0.8, s.color);
                }
            }
        }
        canvas::blit(pixmap, &layer, ox as i32, oy as i32);
        // Axes again, over the layer's edge.
        draw_axes(pixmap, plot);
    }
    if chart.legend {
        let entries: Vec<_> = chart
            .series
            .iter()
            .map(|s| (s.label.clone(), s.color))
            .collect();
        draw_legend(pixmap, plot, &entries);
    }
    layout
}

/// One bar of a bar chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Bar {
    /// Text under the bar.
    pub label: String,
    /// The value, or `None` (drawn as "n/a").
    pub value: Option<f64>,
    pub color: Rgb,
}

/// A bar chart: bars side by side, one y axis.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BarChart {
    pub title: String,
    pub y_label: String,
    pub bars: Vec<Bar>,
}

/// Draws `chart` in `area` of `pixmap`; the y range always includes 0. In the layout the
/// x range is (0, number of bars) with bar `i` centred on `i + 0.5`.
pub fn draw_bar_chart(pixmap: &mut Pixmap, area: Area, chart: &BarChart) -> ChartLayout {
    let n = chart.bars.len().max(1);
    let values = chart
        .bars
        .iter()
        .filter_map(|b| b.value)
        .filter(|v| v.is_finite());
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let y = y_extent(lo, hi, true);
    let labels: Vec<(f64, String)> = chart
        .bars
        .iter()
        .enumerate()
        .map(|(i, b)| (i as f64 + 0.5, b.label.clone()))
        .collect();
    let layout = draw_frame(
        pixmap,
        area,
        &chart.title,
        "",
        &chart.y_label,
        (0.0, n as f64),
        y,
        Some(&labels),
    );
    for (i, b) in chart.bars.iter().enumerate() {
        let (x0, _) = layout.px(i as f64 + 0.18, 0.0);
        let (x1, zero) = layout.px(i as f64 + 0.82, 0.0);
        match b.value.filter(|v| v.is_finite()) {
            Some(v) => {
                let (_, top) = layout.px(i as f64, v);
                let (y0, y1) = if top < zero { (top, zero) } else { (zero, top) };
                canvas::fill_rect(
                    pixmap,
                    Area::new(x0, y0, x1 - x0, (y1 - y0).max(1.0)),
                    b.color,
                );
            }
            None => {
                let w = text::text_width("n/a", 1) as f32;
                text::draw_text(
                    pixmap,
                    ((x0 + x1 - w) * 0.5) as i32,
                    (zero - 12.0) as i32,
                    "n/a",
                    1,
                    MUTED,
                );
            }
        }
    }
    layout
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_steps_and_labels() {
        assert_eq!(nice_step(15.0, 5), 5.0);
        assert_eq!(nice_step(1.0, 5), 0.2);
        assert_eq!(nice_step(0.07, 5), 0.02);
        assert_eq!(ticks(0.0, 15.0, 5.0), vec![0.0, 5.0, 10.0, 15.0]);
        assert_eq!(ticks(0.1, 0.95, 0.2).len(), 4);
        assert_eq!(tick_label(0.4, 0.2), "0.4");
        assert_eq!(tick_label(-0.0, 0.5), "0.0");
        assert_eq!(tick_label(10.0, 5.0), "10");
        let (lo, hi, step) = y_extent(0.013, 0.96, true);
        assert_eq!((lo, hi, step), (0.0, 1.0, 0.2));
    }

    #[test]
    fn line_chart_covers_the_asked_range_and_draws_the_series_there() {
        let mut p = canvas::new_pixmap(600, 400, BACKGROUND).unwrap();
        let red = Rgb(220, 0, 0);
        let chart = LineChart {
            title: "t".into(),
            x_label: "frequency (Hz)".into(),
            y_label: "amplitude".into(),
            series: vec![Series::new(
                "a",
                red,
                vec![(0.0, 0.0), (2.0, 3.0), (4.0, 0.0), (30.0, 99.0)],
            )],
            x_range: Some((0.0, 5.0)),
            y_from_zero: true,
            legend: false,
            ..LineChart::default()
        };
        let l = draw_line_chart(&mut p, Area::new(0.0, 0.0, 600.0, 400.0), &chart);
        assert_eq!(l.x_range, (0.0, 5.0));
        assert!(l.y_range.0 <= 0.0 && l.y_range.1 >= 3.0 && l.y_range.1 < 99.0);
        let (x, y) = l.px(2.0, 3.0);
        let px = p.pixel(x.round() as u32, y.round() as u32).unwrap();
        assert_eq!((px.red(), px.green()), (220, 0));
        // Nothing of the series outside the plot (the point at 30 Hz is clipped).
        for yy in 0..400 {
            for xx in (l.plot.right() as u32 + 3)..600 {
                let q = p.pixel(xx, yy).unwrap();
                assert!(!(q.red() > 200 && q.green() < 50), "red at {xx},{yy}");
            }
        }
    }

    #[test]
    fn bar_chart_includes_zero_and_negative_bars() {
        let mut p = canvas::new_pixmap(300, 300, BACKGROUND).unwrap();
        let chart = BarChart {
            title: "cue".into(),
            y_label: "deg".into(),
            bars: vec![
                Bar {
                    label: "1".into(),
                    value: Some(-4.0),
                    color: Rgb(0, 0, 200),
                },
                Bar {
                    label: "2".into(),
                    value: Some(9.0),
                    color: Rgb(0, 200, 0),
                },
                Bar {
                    label: "3".into(),
                    value: None,
                    color: Rgb(200, 0, 0),
                },
            ],
        };
        let l = draw_bar_chart(&mut p, Area::new(0.0, 0.0, 300.0, 300.0), &chart);
        assert!(l.y_range.0 <= -4.0 && l.y_range.1 >= 9.0);
        let (x, y) = l.px(0.5, -2.0);
        assert_eq!(p.pixel(x as u32, y as u32).unwrap().blue(), 200);
        let (x, y) = l.px(1.5, 4.0);
        assert_eq!(p.pixel(x as u32, y as u32).unwrap().green(), 200);
    }
}
