//! Animated GIF previews: the panels side by side (each clip one column, or two with the
//! front and side views), each with its header, played in real time and looped forever
//! (see [`super::timing`] for how frame delays are chosen).

use super::canvas::{self, Area};
use super::gif_writer::{GifWriter, Palette};
use super::panel::Panel;
use super::scene::{self, Scene};
use super::theme::{self, BACKGROUND, GRID};
use super::timing::{self, Schedule};
use super::{RenderError, RenderOptions, RenderSummary};
use std::io::Write;
use std::path::Path;

/// Mix levels per ink colour in the GIF palette.
const PALETTE_LEVELS: usize = 16;

/// Renders `panels` side by side as an animated GIF into `out`; `name` names the output in
/// errors and in the summary.
pub fn animate_gif_to<W: Write>(
    panels: &[Panel],
    options: &RenderOptions,
    out: W,
    name: &str,
) -> Result<RenderSummary, RenderError> {
    options.validate()?;
    let first = panels.first().ok_or(RenderError::NoPanels)?;
    let views = options.views.list();
    let (cw, ch) = (options.cell_width, options.cell_height);
    let group_w = cw * views.len() as u32;
    let width = group_w as u64 * panels.len() as u64;
    if width > u16::MAX as u64 || ch > u16::MAX as u32 {
        return Err(RenderError::BadOptions(format!(
            "a {width}x{ch} pixel GIF is too large: GIF sides are at most 65535 pixels (use a smaller --size)"
        )));
    }
    let width = width as u32;
    // Header: the title on up to 2 lines plus the style line; every panel the same height.
    let title_lines = panels
        .iter()
        .map(|p| scene::header_lines(&p.title, "", group_w, 2).len().max(1))
        .max()
        .unwrap_or(1);
    let header_h = scene::header_height(title_lines + 1);
    let fig_h = ch.checked_sub(header_h).filter(|&h| h >= 80).ok_or_else(|| {
        RenderError::BadOptions(format!(
            "panels {cw}x{ch} pixels leave no room for the figure under a {header_h} pixel header (use at least {cw}x{})",
            header_h + 80
        ))
    })?;
    let mut scene = Scene::new(panels, options, cw, fig_h)?;

    let fps = timing::playback_fps(first.clip.effective_rate_hz(), options.fps)?;
    let duration = panels
        .iter()
        .map(|p| p.clip.duration_s())
        .fold(0.0f64, f64::max)
        .min(options.seconds.unwrap_or(f64::INFINITY));
    let schedule = Schedule::new(duration, fps);

    let inks: Vec<_> = theme::preview_colors().into_iter().skip(1).collect();
    let palette = Palette::mixes(BACKGROUND, &inks, PALETTE_LEVELS);
    let encode = |e: gif::EncodingError| RenderError::Encode {
        path: name.to_string(),
        message: e.to_string(),
    };
    let mut gif = GifWriter::new(out, width as u16, ch as u16, palette).map_err(encode)?;
    let mut canvas = canvas::new_pixmap(width, ch, BACKGROUND)?;
    let show_view = views.len() > 1;
    for (t, &delay) in schedule.times_s.iter().zip(&schedule.delays_cs) {
        for (p, panel) in panels.iter().enumerate() {
            let index = timing::frame_at(panel.clip, *t);
            let x0 = p as u32 * group_w;
            let lines = scene::header_lines(
                &panel.title,
                &scene.style_at(p, index),
                group_w,
                title_lines,
            );
            scene::draw_header(
                &mut canvas,
                Area::new(x0 as f32, 0.0, group_w as f32, header_h as f32),
                &lines,
            );
            let frame = &panel.clip.frames[index];
            let shown_s = (frame.time_us - panel.clip.frames[0].time_us) as f64 * 1e-6;
            let n = panel.clip.frames.len();
            let counter = [
                format!("t {shown_s:.2} s  frame {}/{n}", index + 1),
                format!("{shown_s:.2} s  {}/{n}", index + 1),
                format!("{shown_s:.2}s {}/{n}", index + 1),
                format!("{shown_s:.2}s f{}", index + 1),
                format!("{shown_s:.2}s"),
            ];
            for v in 0..views.len() {
                scene.draw_cell(p, v, index, &counter, show_view);
                canvas::blit(
                    &mut canvas,
                    &scene.cell,
                    (x0 + v as u32 * cw) as i32,
                    header_h as i32,
                );
            }
            if p > 0 {
                canvas::fill_rect(&mut canvas, Area::new(x0 as f32, 0.0, 1.0, ch as f32), GRID);
            }
        }
        gif.write(&canvas, delay).map_err(encode)?;
    }
    let frames = gif.frames();
    let mut out = gif.finish().map_err(|e| RenderError::Io {
        path: name.to_string(),
        error: e,
    })?;
    out.flush().map_err(|e| RenderError::Io {
        path: name.to_string(),
        error: e,
    })?;
    Ok(RenderSummary {
        path: name.to_string(),
        width,
        height: ch,
        frames,
        panels: panels.len(),
        fps,
    })
}

/// Renders `panels` side by side as an animated GIF file at `path`.
pub fn animate_gif(
    panels: &[Panel],
    options: &RenderOptions,
    path: &Path,
) -> Result<RenderSummary, RenderError> {
    super::write_preview_file(panels, options, path, |p, o, out, name| {
        animate_gif_to(p, o, out, name)
    })
}
