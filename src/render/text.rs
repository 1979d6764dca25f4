//! Bitmap text from the public-domain `font8x8` font: 8×8 pixel glyphs, drawn at an
//! integer scale (2 for everything a person must read: 16 px per character), horizontal
//! or rotated a quarter turn (y-axis labels). Only ASCII is drawn; other characters show
//! as `?`.

use super::theme::Rgb;
use tiny_skia::{Pixmap, PremultipliedColorU8};

/// Glyph size at scale 1, pixels.
pub const GLYPH_PX: u32 = 8;

/// The scale used for labels a person must read (16 px per character).
pub const LEGIBLE: u32 = 2;

fn glyph(c: char) -> [u8; 8] {
    let i = c as u32;
    let i = if (32..127).contains(&i) {
        i
    } else {
        '?' as u32
    };
    font8x8::legacy::BASIC_LEGACY[i as usize]
}

/// Width of `text` drawn at `scale`, pixels.
pub fn text_width(text: &str, scale: u32) -> u32 {
    text.chars().count() as u32 * GLYPH_PX * scale
}

/// Height of one line at `scale`, pixels.
pub fn line_height(scale: u32) -> u32 {
    GLYPH_PX * scale
}

/// How many characters fit in `width` pixels at `scale`.
pub fn chars_that_fit(width: u32, scale: u32) -> usize {
    (width / (GLYPH_PX * scale.max(1))) as usize
}

fn put(pixmap: &mut Pixmap, x: i64, y: i64, color: PremultipliedColorU8) {
    let (w, h) = (pixmap.width() as i64, pixmap.height() as i64);
    if x >= 0 && y >= 0 && x < w && y < h {
        pixmap.pixels_mut()[(y * w + x) as usize] = color;
    }
}

fn premultiplied(color: Rgb) -> PremultipliedColorU8 {
    // Opaque colours are their own premultiplied form, so this never fails.
    PremultipliedColorU8::from_rgba(color.0, color.1, color.2, 255)
        .unwrap_or(PremultipliedColorU8::TRANSPARENT)
}

/// Draws `text` with its top-left corner at (`x`, `y`), `scale` pixels per font pixel.
/// Whatever falls outside the pixmap is clipped.
pub fn draw_text(pixmap: &mut Pixmap, x: i32, y: i32, text: &str, scale: u32, color: Rgb) {
    let px = premultiplied(color);
    let s = scale.max(1) as i64;
    for (i, c) in text.chars().enumerate() {
        let g = glyph(c);
        let x0 = x as i64 + i as i64 * 8 * s;
        for (gy, row) in g.iter().enumerate() {
            for gx in 0..8 {
                if row & (1 << gx) == 0 {
                    continue;
                }
                for dy in 0..s {
                    for dx in 0..s {
                        put(pixmap, x0 + gx * s + dx, y as i64 + gy as i64 * s + dy, px);
                    }
                }
            }
        }
    }
}

/// Draws `text` rotated a quarter turn counter-clockwise (reading bottom to top) inside
/// the box whose top-left corner is (`x`, `y`): the box is one glyph wide and
/// [`text_width`] tall.
pub fn draw_text_vertical(pixmap: &mut Pixmap, x: i32, y: i32, text: &str, scale: u32, color: Rgb) {
    let px = premultiplied(color);
    let s = scale.max(1) as i64;
    let height = text_width(text, scale) as i64;
    for (i, c) in text.chars().enumerate() {
        let g = glyph(c);
        for (gy, row) in g.iter().enumerate() {
            for gx in 0..8i64 {
                if row & (1 << gx) == 0 {
                    continue;
                }
                let along = (i as i64 * 8 + gx) * s;
                for dy in 0..s {
                    for dx in 0..s {
                        let bx = gy as i64 * s + dx;
                        let by = height - 1 - (along + dy);
                        put(pixmap, x as i64 + bx, y as i64 + by, px);
                    }
                }
            }
        }
    }
}

/// Splits `text` into at most `max_lines` lines of at most `max_chars` characters,
/// breaking after `_`, `-`, `/`, `.` or a space where it can and mid-word where it must.
/// Text that still does not fit ends in `..`.
pub fn wrap(text: &str, max_chars: usize, max_lines: usize) -> Vec<String> {
    let chars: Vec<char> = text.chars().collect();
    let mut lines = Vec::new();
    if max_chars == 0 || max_lines == 0 {
        return lines;
    }
    let mut start = 0;
    while start < chars.len() && lines.len() < max_lines {
        let rest = chars.len() - start;
        if rest <= max_chars {
            lines.push(chars[start..].iter().collect::<String>().trim().to_string());
            start = chars.len();
            break;
        }
        let window = &chars[start..start + max_chars];
        let cut = window
            .iter()
            .rposition(|c| matches!(c, '_' | '-' | '/' | '.' | ' '))
            .filter(|&p| p + 1 >= max_chars / 2)
            .map(|p| p + 1)
            .unwrap_or(max_chars);
        lines.push(
            chars[start..start + cut]
                .iter()
                .collect::<String>()
                .trim()
                .to_string(),
        );
        start += cut;
    }
    if start < chars.len()
        && let Some(last) = lines.last_mut()
    {
        let keep = max_chars.saturating_sub(2);
        let mut l: String = last.chars().take(keep).collect();
        l.push_str("..");
        *last = l;
    }
    lines
}

/// `text` cut to at most `max_chars` characters by replacing its middle with `..`
/// (file names keep their distinctive ends: `dataset-1_w..angry_001.bvh`).
pub fn shorten(text: &str, max_chars: usize) -> String {
    let chars: Vec<char> = text.chars().collect();
    if chars.len() <= max_chars {
        return text.to_string();
    }
    if max_chars <= 2 {
        return chars[..max_chars].iter().collect();
    }
    let keep = max_chars - 2;
    let tail = (keep * 2).div_ceil(3);
    let head = keep - tail;
    let mut s: String = chars[..head].iter().collect();
    s.push_str("..");
    s.extend(&chars[chars.len() - tail..]);
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(p: &Pixmap, c: Rgb) -> usize {
        p.pixels()
            .iter()
            .filter(|px| {
                px.red() == c.0 && px.green() == c.1 && px.blue() == c.2 && px.alpha() == 255
            })
            .count()
    }

    #[test]
    fn text_is_drawn_at_scale_and_clipped() {
        let mut p = Pixmap::new(64, 32).unwrap();
        let ink = Rgb(10, 20, 30);
        draw_text(&mut p, 0, 0, "I", 1, ink);
        let one = count(&p, ink);
        assert!(one > 5, "{one}");
        let mut p2 = Pixmap::new(64, 32).unwrap();
        draw_text(&mut p2, 0, 0, "I", 2, ink);
        assert_eq!(count(&p2, ink), 4 * one);
        // Every lit pixel of a glyph at (0,0), scale 2 is within 16x16.
        for (i, px) in p2.pixels().iter().enumerate() {
            if px.alpha() == 255 {
                assert!(i % 64 < 16 && i / 64 < 16);
            }
        }
        // Off-canvas text neither panics nor draws.
        let mut p3 = Pixmap::new(8, 8).unwrap();
        draw_text(&mut p3, -100, 50, "hello", 2, ink);
        draw_text_vertical(&mut p3, 100, -3, "hello", 2, ink);
        assert_eq!(count(&p3, ink), 0);
        let mut p4 = Pixmap::new(32, 64).unwrap();
        draw_text_vertical(&mut p4, 0, 0, "I", 2, ink);
        assert_eq!(count(&p4, ink), 4 * one);
        assert_eq!(text_width("abc", 2), 48);
    }

    #[test]
    fn wrap_breaks_at_separators_and_marks_truncation() {
        assert_eq!(wrap("short", 10, 2), vec!["short"]);
        assert_eq!(
            wrap("dataset-1_walk-left_normal_001.bvh", 20, 2),
            vec!["dataset-1_walk-left_", "normal_001.bvh"]
        );
        let w = wrap("aaaaaaaaaaaaaaaaaaaaaaaaaaaaaa", 10, 2);
        assert_eq!(w, vec!["aaaaaaaaaa", "aaaaaaaa.."]);
        assert!(wrap("x", 0, 2).is_empty());
        assert_eq!(
            shorten("dataset-1_walk-left_angry_001.bvh", 20),
            "datase..ngry_001.bvh"
        );
        assert_eq!(
            shorten("dataset-1_walk-left_angry_001.bvh", 20)
                .chars()
                .count(),
            20
        );
        assert_eq!(shorten("short", 20), "short");
        assert_eq!(shorten("abcdef", 2), "ab");
        for line in wrap("dataset-1_walk-left_normal_001.bvh", 7, 3) {
            assert!(line.chars().count() <= 7, "{line}");
        }
    }
}
