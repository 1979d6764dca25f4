//! Drawing helpers over tiny-skia: anti-aliased lines, polylines, dots and rectangles in
//! pixel coordinates (x right, y down), and copying one pixmap into another.

use super::RenderError;
use super::theme::Rgb;
use tiny_skia::{FillRule, LineCap, LineJoin, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

/// A rectangle in pixels (x right, y down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Area {
    pub x: f32,
    pub y: f32,
    pub w: f32,
    pub h: f32,
}

impl Area {
    pub fn new(x: f32, y: f32, w: f32, h: f32) -> Area {
        Area { x, y, w, h }
    }

    pub fn right(&self) -> f32 {
        self.x + self.w
    }

    pub fn bottom(&self) -> f32 {
        self.y + self.h
    }

    /// True when (`px`, `py`) lies inside (edges included).
    pub fn contains(&self, px: f32, py: f32) -> bool {
        px >= self.x && px <= self.right() && py >= self.y && py <= self.bottom()
    }
}

/// A new pixmap filled with `background`; an error (not a panic) when a side is zero or
/// the area overflows.
pub fn new_pixmap(width: u32, height: u32, background: Rgb) -> Result<Pixmap, RenderError> {
    let mut p = Pixmap::new(width, height).ok_or(RenderError::BadOptions(format!(
        "cannot make a {width}x{height} pixel image (sides must be 1 or more pixels)"
    )))?;
    p.fill(background.to_skia());
    Ok(p)
}

fn paint(color: Rgb) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(color.0, color.1, color.2, 255);
    p.anti_alias = true;
    p
}

fn stroke(width: f32) -> Stroke {
    Stroke {
        width,
        line_cap: LineCap::Round,
        line_join: LineJoin::Round,
        ..Stroke::default()
    }
}

/// A straight line from (`x0`, `y0`) to (`x1`, `y1`), `width` pixels wide, round caps.
/// Non-finite coordinates draw nothing.
pub fn line(pixmap: &mut Pixmap, x0: f32, y0: f32, x1: f32, y1: f32, width: f32, color: Rgb) {
    polyline(pixmap, &[(x0, y0), (x1, y1)], width, color);
}

/// A polyline through `points`; a non-finite point breaks the line there.
pub fn polyline(pixmap: &mut Pixmap, points: &[(f32, f32)], width: f32, color: Rgb) {
    let mut pb = PathBuilder::new();
    let mut pen_down = false;
    for &(x, y) in points {
        if !(x.is_finite() && y.is_finite()) {
            pen_down = false;
            continue;
        }
        if pen_down {
            pb.line_to(x, y);
        } else {
            pb.move_to(x, y);
            pen_down = true;
        }
    }
    if let Some(path) = pb.finish() {
        pixmap.stroke_path(
            &path,
            &paint(color),
            &stroke(width),
            Transform::identity(),
            None,
        );
    }
}

/// The circle of radius `r` around (`x`, `y`); `None` (nothing to draw) for a non-finite
/// centre or a radius that is not above 0.
fn circle(x: f32, y: f32, r: f32) -> Option<tiny_skia::Path> {
    if !(x.is_finite() && y.is_finite() && r > 0.0) {
        return None;
    }
    PathBuilder::from_circle(x, y, r)
}

/// A filled disc of radius `r` pixels.
pub fn dot(pixmap: &mut Pixmap, x: f32, y: f32, r: f32, color: Rgb) {
    if let Some(path) = circle(x, y, r) {
        pixmap.fill_path(
            &path,
            &paint(color),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }
}

/// A circle outline of radius `r` pixels.
pub fn ring(pixmap: &mut Pixmap, x: f32, y: f32, r: f32, width: f32, color: Rgb) {
    if let Some(path) = circle(x, y, r) {
        pixmap.stroke_path(
            &path,
            &paint(color),
            &stroke(width),
            Transform::identity(),
            None,
        );
    }
}

/// A filled axis-aligned rectangle (not anti-aliased, so edges stay crisp).
pub fn fill_rect(pixmap: &mut Pixmap, area: Area, color: Rgb) {
    if let Some(r) = Rect::from_xywh(area.x, area.y, area.w, area.h) {
        let mut p = paint(color);
        p.anti_alias = false;
        pixmap.fill_rect(r, &p, Transform::identity(), None);
    }
}

/// Copies `src` into `dst` with its top-left corner at (`x`, `y`), clipped to `dst`.
pub fn blit(dst: &mut Pixmap, src: &Pixmap, x: i32, y: i32) {
    let (dw, dh) = (dst.width() as i64, dst.height() as i64);
    let (sw, sh) = (src.width() as i64, src.height() as i64);
    let x0 = (x as i64).max(0);
    let x1 = (x as i64 + sw).min(dw);
    if x1 <= x0 {
        return;
    }
    let src_data = src.data();
    let dst_data = dst.data_mut();
    for sy in 0..sh {
        let dy = y as i64 + sy;
        if dy < 0 || dy >= dh {
            continue;
        }
        let s = ((sy * sw + (x0 - x as i64)) * 4) as usize;
        let d = ((dy * dw + x0) * 4) as usize;
        let n = ((x1 - x0) * 4) as usize;
        dst_data[d..d + n].copy_from_slice(&src_data[s..s + n]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drawing_marks_pixels_where_asked_and_blit_clips() {
        let mut p = new_pixmap(40, 30, Rgb(255, 255, 255)).unwrap();
        line(&mut p, 5.0, 10.0, 35.0, 10.0, 3.0, Rgb(0, 0, 0));
        let at = |p: &Pixmap, x, y| p.pixel(x, y).unwrap();
        assert_eq!(at(&p, 20, 10).red(), 0);
        assert_eq!(at(&p, 20, 20).red(), 255);
        dot(&mut p, 20.0, 22.0, 3.0, Rgb(0, 0, 0));
        assert_eq!(at(&p, 20, 22).red(), 0);
        line(&mut p, f32::NAN, 0.0, 1.0, 1.0, 3.0, Rgb(0, 0, 0));
        let mut big = new_pixmap(50, 50, Rgb(9, 9, 9)).unwrap();
        blit(&mut big, &p, 30, -5);
        assert_eq!(
            at(&big, 35, 5).red(),
            0,
            "line row 10 of src lands at row 5"
        );
        assert_eq!(at(&big, 29, 5).red(), 9);
        blit(&mut big, &p, 100, 100);
        assert!(new_pixmap(0, 10, Rgb(0, 0, 0)).is_err());
    }
}
