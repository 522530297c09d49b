//! The picture as data: an RGB raster with pixel access, filled rectangles, 8×8 bitmap text
//! (`font8x8`: Latin, Latin-1 and Greek, so units like µm and symbols like γ and σ print) and
//! PNG encoding (`png`).

use super::colour::Rgb;
use font8x8::UnicodeFonts;
use std::path::Path;

/// An RGB picture, row-major from the top-left pixel, 8 bits per channel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Picture {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height` colours, row-major from the top-left pixel.
    pub pixels: Vec<Rgb>,
}

/// Errors of writing a picture.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    /// The PNG encoder failed.
    #[error("cannot encode the PNG: {0}")]
    Encode(#[from] png::EncodingError),
    /// The PNG file could not be created or written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file that could not be written.
        path: std::path::PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
}

impl Picture {
    /// A `width × height` picture filled with `colour`.
    pub fn filled(width: u32, height: u32, colour: Rgb) -> Self {
        Self { width, height, pixels: vec![colour; width as usize * height as usize] }
    }

    /// The pixel in column `x`, row `y` (row 0 at the top).
    pub fn get(&self, x: u32, y: u32) -> Rgb {
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// Sets a pixel; coordinates outside the picture are ignored.
    pub fn set(&mut self, x: i64, y: i64, colour: Rgb) {
        if x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height {
            let i = y as usize * self.width as usize + x as usize;
            self.pixels[i] = colour;
        }
    }

    /// Fills columns `x..x + w`, rows `y..y + h` (clipped to the picture).
    pub fn fill_rect(&mut self, x: i64, y: i64, w: i64, h: i64, colour: Rgb) {
        for row in y..y + h {
            for col in x..x + w {
                self.set(col, row, colour);
            }
        }
    }

    /// Draws `text` with its top-left corner at `(x, y)`, each font pixel a `zoom × zoom` block.
    /// Characters the font lacks are drawn as `?`. Returns the width drawn, `8·zoom` per character.
    pub fn draw_text(&mut self, x: i64, y: i64, text: &str, zoom: u32, colour: Rgb) -> i64 {
        let z = zoom.max(1) as i64;
        let mut left = x;
        for c in text.chars() {
            let glyph = glyph(c);
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        self.fill_rect(left + col * z, y + row as i64 * z, z, z, colour);
                    }
                }
            }
            left += 8 * z;
        }
        left - x
    }

    /// The PNG encoding (8-bit RGB, no interlacing): same picture, same bytes.
    pub fn to_png(&self) -> Result<Vec<u8>, PictureError> {
        let mut out = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut out, self.width, self.height);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder.write_header()?;
            writer.write_image_data(self.pixels.as_flattened())?;
        }
        Ok(out)
    }

    /// Writes the PNG encoding to `path`.
    pub fn write_png(&self, path: &Path) -> Result<(), PictureError> {
        let bytes = self.to_png()?;
        crate::core::atomic_file::write_bytes_atomically(path, &bytes)
            .map_err(|source| PictureError::Write { path: path.to_path_buf(), source })
    }
}

/// Width in pixels of `text` drawn at `zoom`.
pub(crate) fn text_width(text: &str, zoom: u32) -> i64 {
    text.chars().count() as i64 * 8 * zoom.max(1) as i64
}

fn glyph(c: char) -> [u8; 8] {
    let c = if c == '\u{2212}' { '-' } else { c };
    font8x8::BASIC_FONTS
        .get(c)
        .or_else(|| font8x8::LATIN_FONTS.get(c))
        .or_else(|| font8x8::GREEK_FONTS.get(c))
        .or_else(|| font8x8::BASIC_FONTS.get('?'))
        .unwrap_or([0; 8])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trips_through_the_decoder() {
        let mut p = Picture::filled(5, 3, [1, 2, 3]);
        p.set(4, 2, [250, 0, 7]);
        p.set(9, 9, [0, 0, 0]);
        let bytes = p.to_png().unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height, info.color_type), (5, 3, png::ColorType::Rgb));
        assert_eq!(&buf[..3], &[1, 2, 3]);
        assert_eq!(&buf[3 * 14..3 * 15], &[250, 0, 7]);
    }

    #[test]
    fn text_sets_the_font_bits() {
        let mut p = Picture::filled(40, 10, [0, 0, 0]);
        let w = p.draw_text(0, 0, "Iγ", 1, [255, 255, 255]);
        assert_eq!(w, 16);
        let lit = |x0: u32| (0..8).flat_map(|y| (x0..x0 + 8).map(move |x| (x, y))).filter(|&(x, y)| p.get(x, y) == [255, 255, 255]).count();
        let bits = |c: char| glyph(c).iter().map(|b| b.count_ones() as usize).sum::<usize>();
        assert_eq!(lit(0), bits('I'));
        assert_eq!(lit(8), bits('γ'));
        assert!(bits('γ') > 0 && bits('µ') > 0, "Greek and Latin-1 glyphs exist");
    }
}
