//! Contact sheets (PNG): one row per clip (and view), one column per key frame, the key
//! frames evenly spread over each clip (its first to its last frame), so that rows of a
//! clip and its stylized versions compare like the thesis' figures 4.1–4.4. A legend of the body-part colours runs along the bottom.

use super::canvas::{self, Area};
use super::panel::Panel;
use super::png_writer;
use super::scene::{self, LINE, PAD, Scene};
use super::text::{self, LEGIBLE};
use super::theme::{self, BACKGROUND, GRID, TEXT};
use super::timing;
use super::{RenderError, RenderOptions, RenderSummary};
use crate::skeleton::BodyPart;
use std::io::Write;
use std::path::Path;

fn part_name(part: BodyPart) -> &'static str {
    match part {
        BodyPart::Trunk => "trunk",
        BodyPart::Head => "head",
        BodyPart::ArmLeft => "left arm",
        BodyPart::ArmRight => "right arm",
        BodyPart::LegLeft => "left leg",
        BodyPart::LegRight => "right leg",
    }
}

/// Width of one legend item, pixels.
fn legend_item_width(part: BodyPart) -> f32 {
    28.0 + text::text_width(part_name(part), LEGIBLE) as f32 + 18.0
}

/// The legend's items, line by line, for a sheet `width` pixels wide.
fn legend_lines(width: f32) -> Vec<Vec<BodyPart>> {
    let mut lines: Vec<Vec<BodyPart>> = vec![Vec::new()];
    let mut x = PAD as f32;
    for part in theme::PARTS {
        let w = legend_item_width(part);
        if x + w > width
            && let Some(last) = lines.last()
            && !last.is_empty()
        {
            lines.push(Vec::new());
            x = PAD as f32;
        }
        if let Some(last) = lines.last_mut() {
            last.push(part);
        }
        x += w;
    }
    lines
}

/// Draws the body-part legend (wrapped onto as many lines as it needs) from `top`.
fn draw_legend(pixmap: &mut tiny_skia::Pixmap, top: f32) {
    for (row, parts) in legend_lines(pixmap.width() as f32).iter().enumerate() {
        let y = top + PAD as f32 + row as f32 * LINE as f32 + 8.0;
        let mut x = PAD as f32;
        for &part in parts {
            canvas::line(pixmap, x, y, x + 20.0, y, 5.0, theme::part_color(part));
            text::draw_text(
                pixmap,
                (x + 28.0) as i32,
                (y - 8.0) as i32,
                part_name(part),
                LEGIBLE,
                TEXT,
            );
            x += legend_item_width(part);
        }
    }
}

/// Renders `panels` as a contact sheet into `out` (PNG); `name` names it in errors.
pub fn contact_sheet_png_to<W: Write>(
    panels: &[Panel],
    options: &RenderOptions,
    out: W,
    name: &str,
) -> Result<RenderSummary, RenderError> {
    options.validate()?;
    if panels.is_empty() {
        return Err(RenderError::NoPanels);
    }
    let views = options.views.list();
    let (cw, ch) = (options.cell_width, options.cell_height);
    let columns = options.key_frames.max(1);
    let width = cw as u64 * columns as u64;
    let rows = panels.len() * views.len();
    let mut scene = Scene::new(panels, options, cw, ch)?;
    let width = u32::try_from(width)
        .ok()
        .filter(|&w| w <= 16_384)
        .ok_or_else(|| {
            RenderError::BadOptions(format!(
                "a contact sheet {width} pixels wide is too large (at most 16384)"
            ))
        })?;
    let row_titles: Vec<Vec<String>> = panels
        .iter()
        .enumerate()
        .flat_map(|(p, panel)| {
            views.iter().map(move |v| {
                let style = panel.style_summary();
                let style = if views.len() > 1 {
                    format!("{style}, {} view", v.name())
                } else {
                    style
                };
                (p, style)
            })
        })
        .map(|(p, style)| scene::header_lines(&panels[p].title, &style, width, 2))
        .collect();
    let header_lines = row_titles.iter().map(Vec::len).max().unwrap_or(1);
    let header_h = scene::header_height(header_lines);
    let row_h = header_h + ch;
    let legend_h = legend_lines(width as f32).len() as u32 * LINE + 2 * PAD;
    let height = u32::try_from(row_h as u64 * rows as u64 + legend_h as u64)
        .ok()
        .filter(|&h| h <= 16_384)
        .ok_or_else(|| {
            RenderError::BadOptions(format!(
                "a contact sheet with {rows} rows of {row_h} pixels is too tall"
            ))
        })?;
    let mut sheet = canvas::new_pixmap(width, height, BACKGROUND)?;

    for (r, lines) in row_titles.iter().enumerate() {
        let (p, v) = (r / views.len(), r % views.len());
        let y0 = r as u32 * row_h;
        scene::draw_header(
            &mut sheet,
            Area::new(0.0, y0 as f32, width as f32, header_h as f32),
            lines,
        );
        let clip = panels[p].clip;
        let duration = clip
            .duration_s()
            .min(options.seconds.unwrap_or(f64::INFINITY));
        let times = (0..columns).map(|k| {
            if columns > 1 {
                duration * k as f64 / (columns - 1) as f64
            } else {
                0.0
            }
        });
        for (k, t) in times.enumerate() {
            let index = timing::frame_at(clip, t);
            let shown_s = (clip.frames[index].time_us - clip.frames[0].time_us) as f64 * 1e-6;
            let counter = [
                format!("t {shown_s:.2} s  frame {}", index + 1),
                format!("t {shown_s:.2} s"),
                format!("{shown_s:.2}s"),
            ];
            scene.draw_cell(p, v, index, &counter, false);
            canvas::blit(
                &mut sheet,
                &scene.cell,
                (k as u32 * cw) as i32,
                (y0 + header_h) as i32,
            );
            if k > 0 {
                canvas::fill_rect(
                    &mut sheet,
                    Area::new(
                        (k as u32 * cw) as f32,
                        (y0 + header_h) as f32,
                        1.0,
                        ch as f32,
                    ),
                    GRID,
                );
            }
        }
    }
    draw_legend(&mut sheet, (height - legend_h) as f32);
    png_writer::write_png(out, &sheet, name)?;
    Ok(RenderSummary {
        path: name.to_string(),
        width,
        height,
        frames: columns,
        panels: panels.len(),
        fps: 0.0,
    })
}

/// Renders `panels` as a contact sheet PNG file at `path`.
pub fn contact_sheet_png(
    panels: &[Panel],
    options: &RenderOptions,
    path: &Path,
) -> Result<RenderSummary, RenderError> {
    super::write_preview_file(panels, options, path, |p, o, out, name| {
        contact_sheet_png_to(p, o, out, name)
    })
}
