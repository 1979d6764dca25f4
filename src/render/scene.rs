//! Drawing the parts of a preview: a clip's header (title and style line) and one figure
//! cell (ground line with distance ticks, the bodies of one frame, the view name and a
//! counter), all panels sharing one [`Camera`].

use super::camera::{Camera, View};
use super::canvas::{self, Area};
use super::figure::{FigureRig, FigureStyle, Shot};
use super::panel::Panel;
use super::text::{self, LEGIBLE};
use super::theme::{BACKGROUND, GRID, GROUND, MUTED, TEXT};
use super::{RenderError, RenderOptions};
use tiny_skia::Pixmap;

/// Spacing of the ground's distance ticks, metres.
const TICK_SPACING_M: f64 = 0.5;
/// Padding around text, pixels.
pub const PAD: u32 = 6;
/// Height of one line of legible text plus its spacing, pixels.
pub const LINE: u32 = 8 * LEGIBLE + 4;
/// Height of the counter strip under the figure, pixels.
pub const COUNTER_H: u32 = LINE + PAD;

/// Everything needed to draw figure cells of a set of panels.
pub struct Scene<'p, 'a> {
    pub panels: &'p [Panel<'a>],
    pub views: Vec<View>,
    pub camera: Camera,
    grounds: Vec<f64>,
    tagged: Vec<bool>,
    rigs: Vec<FigureRig>,
    style: FigureStyle,
    /// Per panel and view, the following camera's centre at every frame.
    follow: Vec<Vec<f64>>,
    /// The figure cell being drawn (reused).
    pub cell: Pixmap,
}

impl<'p, 'a> Scene<'p, 'a> {
    /// A scene of `cell_w` × `cell_h` pixel figure cells (the figure above a
    /// [`COUNTER_H`] strip for the counter).
    pub fn new(
        panels: &'p [Panel<'a>],
        options: &RenderOptions,
        cell_w: u32,
        cell_h: u32,
    ) -> Result<Self, RenderError> {
        if cell_h < COUNTER_H + 40 {
            return Err(RenderError::BadOptions(format!(
                "figure cells {cell_w}x{cell_h} pixels are too small (at least {} pixels tall)",
                COUNTER_H + 40
            )));
        }
        super::check_inputs(panels)?;
        let views = options.views.list().to_vec();
        let clips: Vec<_> = panels.iter().map(|p| p.clip).collect();
        let fitted = Camera::fit(&clips, &views, cell_w, cell_h - COUNTER_H, options.follow)?;
        Ok(Scene {
            tagged: panels.iter().map(|p| p.has_style_tags()).collect(),
            rigs: clips.iter().map(|c| FigureRig::new(&c.skeleton)).collect(),
            style: FigureStyle::for_height(cell_h as f32),
            follow: fitted.follow_tracks,
            cell: canvas::new_pixmap(cell_w, cell_h, BACKGROUND)?,
            panels,
            views,
            camera: fitted.camera,
            grounds: fitted.grounds,
        })
    }

    /// The style line of panel `p` while its frame `index` is shown.
    pub fn style_at(&self, p: usize, index: usize) -> String {
        self.panels[p].style_line(index, self.tagged[p])
    }

    /// Draws frame `index` of panel `p` in view `v` (an index into `views`) into
    /// [`Scene::cell`], with `counter` at the bottom and the view's name at the top when
    /// `show_view`.
    pub fn draw_cell(
        &mut self,
        p: usize,
        v: usize,
        index: usize,
        counter: &[String],
        show_view: bool,
    ) {
        let view = self.views[v];
        let (w, h) = (self.cell.width() as f32, self.cell.height() as f32);
        self.cell.fill(BACKGROUND.to_skia());
        let area = Area::new(0.0, 0.0, w, h - COUNTER_H as f32);
        let clip = self.panels[p].clip;
        let index = index.min(clip.frames.len() - 1);
        let frame = &clip.frames[index];
        let slot = p * self.views.len() + v;
        let follow_u = self.follow[slot]
            .get(index)
            .copied()
            .unwrap_or(self.camera.centre_u);
        // Ground line and distance ticks (world-fixed, so they scroll as the camera follows).
        let (_, gy) = self.camera.screen(area, 0.0, self.grounds[p], follow_u);
        let gy = gy.round();
        canvas::fill_rect(&mut self.cell, Area::new(0.0, gy - 1.0, w, 2.0), GROUND);
        let half_m = 0.5 * w as f64 / self.camera.scale;
        let centre = if self.camera.follow {
            follow_u
        } else {
            self.camera.centre_u
        };
        let first = ((centre - half_m) / TICK_SPACING_M).floor() as i64;
        let last = ((centre + half_m) / TICK_SPACING_M).ceil() as i64;
        for k in first..=last.min(first + 200) {
            let (tx, _) = self
                .camera
                .screen(area, k as f64 * TICK_SPACING_M, 0.0, follow_u);
            canvas::line(&mut self.cell, tx, gy, tx - 5.0, gy + 6.0, 1.5, GROUND);
        }
        let shot = Shot {
            area,
            camera: &self.camera,
            view,
            follow_u,
        };
        for body in &frame.bodies {
            self.rigs[p].draw(&mut self.cell, &shot, body, self.style);
        }
        if show_view {
            text::draw_text(
                &mut self.cell,
                PAD as i32,
                PAD as i32,
                view.name(),
                LEGIBLE,
                MUTED,
            );
        }
        if let Some(c) = fit(counter, self.cell.width().saturating_sub(2 * PAD)) {
            let y = self.cell.height() as i32 - (PAD + 8 * c.1) as i32;
            text::draw_text(&mut self.cell, PAD as i32, y, c.0, c.1, MUTED);
        }
    }
}

/// The first of `choices` that fits in `width` pixels at the legible scale, else the last
/// one at scale 1 (if that fits); with its scale.
pub fn fit(choices: &[String], width: u32) -> Option<(&str, u32)> {
    if let Some(c) = choices
        .iter()
        .find(|c| text::text_width(c, LEGIBLE) <= width)
    {
        return Some((c, LEGIBLE));
    }
    choices
        .last()
        .filter(|c| text::text_width(c, 1) <= width)
        .map(|c| (c.as_str(), 1))
}

/// Header lines for a clip: its title wrapped onto at most `title_lines` lines of
/// `width` pixels, then the style line.
pub fn header_lines(title: &str, style: &str, width: u32, title_lines: usize) -> Vec<String> {
    let chars = text::chars_that_fit(width.saturating_sub(2 * PAD), LEGIBLE);
    let mut lines = text::wrap(title, chars, title_lines);
    if lines.last().is_some_and(|l| l.ends_with("..")) && !title.ends_with("..") && chars > 0 {
        // Too long even wrapped: lose the middle, not the end (file names differ at the
        // end: "..._angry_001.bvh"), and fill the lines character by character.
        let short: Vec<char> = text::shorten(title, chars * title_lines).chars().collect();
        lines = short.chunks(chars).map(|c| c.iter().collect()).collect();
    }
    lines.extend(text::wrap(style, chars, 1));
    lines
}

/// Draws `lines` (the first ones in the text colour, the last one, the style line, too)
/// starting at the top-left of `area`, and a separator line under them.
pub fn draw_header(pixmap: &mut Pixmap, area: Area, lines: &[String]) {
    canvas::fill_rect(pixmap, area, BACKGROUND);
    for (i, l) in lines.iter().enumerate() {
        let y = area.y as i32 + (PAD + i as u32 * LINE) as i32;
        let color = if i + 1 == lines.len() {
            MUTED.mix(TEXT, 0.5)
        } else {
            TEXT
        };
        text::draw_text(pixmap, area.x as i32 + PAD as i32, y, l, LEGIBLE, color);
    }
    canvas::fill_rect(
        pixmap,
        Area::new(area.x, area.bottom() - 1.0, area.w, 1.0),
        GRID,
    );
}

/// Header height for `lines` lines, pixels.
pub fn header_height(lines: usize) -> u32 {
    2 * PAD + lines as u32 * LINE - 4
}
