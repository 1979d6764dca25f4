//! Animated GIF output with one fixed palette and frame differencing.
//!
//! Every preview is drawn from a handful of colours ([`super::theme`]) and their
//! anti-aliased mixes with the background, so a fixed palette of those mixes (no per-frame
//! colour quantisation) looks right and is fast: each pixel maps through a 32 768-entry
//! lookup table filled on first use. After the first frame only the rectangle that changed
//! is stored, with unchanged pixels transparent, which keeps files small.

use super::theme::Rgb;
use std::io::Write;
use tiny_skia::Pixmap;

/// The palette index that means "unchanged since the previous frame".
pub const TRANSPARENT: u8 = 255;
const UNSET: u8 = 255;

/// A palette of at most 255 colours (index 255 is reserved for transparency) and the
/// lookup from 15-bit RGB to the nearest entry.
#[derive(Debug, Clone)]
pub struct Palette {
    colors: Vec<Rgb>,
    lut: Vec<u8>,
}

impl Palette {
    /// `background` and every colour of `inks` mixed with it in `levels` steps
    /// (`levels` is lowered so that the palette holds at most 255 colours).
    pub fn mixes(background: Rgb, inks: &[Rgb], levels: usize) -> Palette {
        let levels = levels.min(254 / inks.len().max(1)).max(1);
        let mut colors = vec![background];
        for &ink in inks {
            for k in 0..levels {
                let c = ink.mix(background, k as f32 / levels as f32);
                if !colors.contains(&c) {
                    colors.push(c);
                }
            }
        }
        colors.truncate(255);
        let mut palette = Palette {
            colors,
            lut: vec![UNSET; 1 << 15],
        };
        // Every palette colour owns its own bucket, the pure inks and the background last
        // so that they win a bucket they share with a mix: drawn colours stay exact.
        let pure: Vec<Rgb> = std::iter::once(background)
            .chain(inks.iter().copied())
            .collect();
        let order = (0..palette.colors.len())
            .filter(|&i| !pure.contains(&palette.colors[i]))
            .chain((0..palette.colors.len()).filter(|&i| pure.contains(&palette.colors[i])));
        for i in order.collect::<Vec<_>>() {
            let c = palette.colors[i];
            palette.lut[Self::key(c.0, c.1, c.2)] = i as u8;
        }
        palette
    }

    fn key(r: u8, g: u8, b: u8) -> usize {
        ((r as usize >> 3) << 10) | ((g as usize >> 3) << 5) | (b as usize >> 3)
    }

    /// The palette's colours.
    pub fn colors(&self) -> &[Rgb] {
        &self.colors
    }

    /// The global colour table for the GIF header: 256 RGB triples.
    pub fn table(&self) -> Vec<u8> {
        let mut t = Vec::with_capacity(256 * 3);
        for c in &self.colors {
            t.extend_from_slice(&[c.0, c.1, c.2]);
        }
        t.resize(256 * 3, 0);
        t
    }

    /// The index of the palette colour nearest to (`r`, `g`, `b`) (never [`TRANSPARENT`]).
    pub fn index(&mut self, r: u8, g: u8, b: u8) -> u8 {
        let key = Self::key(r, g, b);
        let cached = self.lut[key];
        if cached != UNSET {
            return cached;
        }
        // The centre of the 8x8x8 bucket, so the answer does not depend on which pixel
        // came first.
        let centre = Rgb((r & !7) | 4, (g & !7) | 4, (b & !7) | 4);
        let best = self
            .colors
            .iter()
            .enumerate()
            .min_by_key(|(_, c)| c.distance2(centre))
            .map(|(i, _)| i as u8)
            .unwrap_or(0);
        self.lut[key] = best;
        best
    }
}

/// Writes frames of one size as an animated GIF that loops forever.
pub struct GifWriter<W: Write> {
    encoder: gif::Encoder<W>,
    palette: Palette,
    width: u16,
    height: u16,
    previous: Vec<u8>,
    current: Vec<u8>,
    patch: Vec<u8>,
    frames: usize,
}

impl<W: Write> GifWriter<W> {
    /// Starts a GIF of `width` × `height` pixels (at most 65 535 each) drawn in `palette`.
    pub fn new(
        out: W,
        width: u16,
        height: u16,
        palette: Palette,
    ) -> Result<GifWriter<W>, gif::EncodingError> {
        let mut encoder = gif::Encoder::new(out, width, height, &palette.table())?;
        encoder.set_repeat(gif::Repeat::Infinite)?;
        let n = width as usize * height as usize;
        Ok(GifWriter {
            encoder,
            palette,
            width,
            height,
            previous: vec![0; n],
            current: vec![0; n],
            patch: Vec::with_capacity(n),
            frames: 0,
        })
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Adds `pixmap` (the GIF's size, opaque) shown for `delay_cs` hundredths of a second.
    pub fn write(&mut self, pixmap: &Pixmap, delay_cs: u16) -> Result<(), gif::EncodingError> {
        let (w, h) = (self.width as usize, self.height as usize);
        if pixmap.width() as usize != w || pixmap.height() as usize != h {
            return Err(gif::EncodingError::from(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "frame is {}x{}, the GIF is {w}x{h}",
                    pixmap.width(),
                    pixmap.height()
                ),
            )));
        }
        for (dst, px) in self.current.iter_mut().zip(pixmap.pixels()) {
            *dst = self.palette.index(px.red(), px.green(), px.blue());
        }
        let mut frame = gif::Frame {
            delay: delay_cs,
            dispose: gif::DisposalMethod::Keep,
            ..gif::Frame::default()
        };
        if self.frames == 0 {
            frame.width = self.width;
            frame.height = self.height;
            frame.buffer = std::borrow::Cow::Borrowed(&self.current);
            self.encoder.write_frame(&frame)?;
        } else {
            // The rectangle that changed.
            let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
            for y in 0..h {
                let row = y * w..(y + 1) * w;
                let (a, b) = (&self.current[row.clone()], &self.previous[row]);
                if let Some(first) = a.iter().zip(b).position(|(p, q)| p != q) {
                    let last = a.iter().zip(b).rposition(|(p, q)| p != q).unwrap_or(first);
                    x0 = x0.min(first);
                    x1 = x1.max(last + 1);
                    y0 = y0.min(y);
                    y1 = y + 1;
                }
            }
            if x1 <= x0 {
                // Nothing changed: one transparent pixel keeps the timing.
                (x0, y0, x1, y1) = (0, 0, 1, 1);
            }
            self.patch.clear();
            for y in y0..y1 {
                for x in x0..x1 {
                    let i = y * w + x;
                    let c = self.current[i];
                    self.patch.push(if c == self.previous[i] {
                        TRANSPARENT
                    } else {
                        c
                    });
                }
            }
            frame.left = x0 as u16;
            frame.top = y0 as u16;
            frame.width = (x1 - x0) as u16;
            frame.height = (y1 - y0) as u16;
            frame.transparent = Some(TRANSPARENT);
            frame.buffer = std::borrow::Cow::Borrowed(&self.patch);
            self.encoder.write_frame(&frame)?;
        }
        std::mem::swap(&mut self.previous, &mut self.current);
        self.frames += 1;
        Ok(())
    }

    /// Ends the file and returns the writer.
    pub fn finish(self) -> std::io::Result<W> {
        self.encoder.into_inner()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::theme;

    #[test]
    fn palette_holds_the_theme_and_its_mixes() {
        let mut p = Palette::mixes(theme::BACKGROUND, &theme::preview_colors()[1..], 24);
        assert!(p.colors().len() <= 255);
        assert_eq!(p.colors()[0], theme::BACKGROUND);
        for c in theme::preview_colors() {
            let i = p.index(c.0, c.1, c.2) as usize;
            assert_eq!(p.colors()[i], c, "drawn colours map onto themselves");
            assert_ne!(i, TRANSPARENT as usize);
        }
        assert_eq!(p.table().len(), 768);
    }

    #[test]
    fn later_frames_store_only_what_changed() {
        let palette = Palette::mixes(Rgb(255, 255, 255), &[Rgb(0, 0, 0)], 4);
        let mut pix = Pixmap::new(20, 10).unwrap();
        pix.fill(tiny_skia::Color::WHITE);
        let mut w = GifWriter::new(Vec::new(), 20, 10, palette).unwrap();
        w.write(&pix, 5).unwrap();
        crate::render::canvas::fill_rect(
            &mut pix,
            crate::render::canvas::Area::new(12.0, 3.0, 2.0, 2.0),
            Rgb(0, 0, 0),
        );
        w.write(&pix, 5).unwrap();
        w.write(&pix, 7).unwrap();
        assert_eq!(w.frames(), 3);
        let bytes = w.finish().unwrap();
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::Indexed);
        let mut d = opts.read_info(bytes.as_slice()).unwrap();
        assert_eq!(d.repeat(), gif::Repeat::Infinite);
        let f = d.read_next_frame().unwrap().unwrap();
        assert_eq!((f.width, f.height, f.delay), (20, 10, 5));
        let f = d.read_next_frame().unwrap().unwrap();
        assert_eq!((f.left, f.top, f.width, f.height), (12, 3, 2, 2));
        let f = d.read_next_frame().unwrap().unwrap();
        assert_eq!((f.width, f.height, f.delay), (1, 1, 7));
        assert!(d.read_next_frame().unwrap().is_none());
    }
}
