//! PNG output: an opaque pixmap as 8-bit RGB.

use super::RenderError;
use std::io::Write;
use tiny_skia::Pixmap;

/// Encodes `pixmap` (opaque) as an 8-bit RGB PNG into `out`; `path` names the file in
/// errors.
pub fn write_png<W: Write>(out: W, pixmap: &Pixmap, path: &str) -> Result<(), RenderError> {
    let mut rgb = Vec::with_capacity(pixmap.pixels().len() * 3);
    for px in pixmap.pixels() {
        rgb.extend_from_slice(&[px.red(), px.green(), px.blue()]);
    }
    let mut enc = png::Encoder::new(out, pixmap.width(), pixmap.height());
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Best);
    let encode = |e: png::EncodingError| RenderError::Encode {
        path: path.to_string(),
        message: e.to_string(),
    };
    let mut writer = enc.write_header().map_err(encode)?;
    writer.write_image_data(&rgb).map_err(encode)?;
    writer.finish().map_err(encode)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_the_png_decoder() {
        let mut p = Pixmap::new(7, 5).unwrap();
        p.fill(tiny_skia::Color::from_rgba8(10, 200, 30, 255));
        let mut bytes = Vec::new();
        write_png(&mut bytes, &p, "mem").unwrap();
        let mut reader = png::Decoder::new(bytes.as_slice()).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (7, 5));
        assert_eq!(&buf[..3], &[10, 200, 30]);
    }
}
