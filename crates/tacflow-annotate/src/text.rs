//! Text drawn with the bundled DejaVu Sans Mono (see `font/LICENSE`) through ab_glyph.

use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};
use image::{Rgb, RgbImage};

use tacflow::{Result, TacflowError};

use super::raster::blend;

/// DejaVu Sans Mono 2.37 (Bitstream Vera licence, `src/annotate/font/LICENSE`).
static FONT_TTF: &[u8] = include_bytes!("font/DejaVuSansMono.ttf");

/// A monospace font at one pixel size.
#[derive(Clone, Debug)]
pub struct MonoFont {
    font: FontRef<'static>,
}

/// Metrics of the font at one size, px.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextMetrics {
    /// Font size, px.
    pub px: f32,
    /// Advance of one character (the font is monospace).
    pub advance: f32,
    /// Height above the baseline.
    pub ascent: f32,
    /// Distance between baselines.
    pub line_height: f32,
}

impl MonoFont {
    /// Loads the bundled font.
    pub fn bundled() -> Result<Self> {
        let font = FontRef::try_from_slice(FONT_TTF)
            .map_err(|e| TacflowError::Config(format!("the bundled font does not parse: {e}")))?;
        Ok(Self { font })
    }

    /// The metrics at a size of `px` px.
    pub fn metrics(&self, px: f32) -> TextMetrics {
        let s = self.font.as_scaled(PxScale::from(px));
        TextMetrics {
            px,
            advance: s.h_advance(self.font.glyph_id('0')),
            ascent: s.ascent(),
            line_height: (s.ascent() - s.descent() + s.line_gap()).ceil(),
        }
    }

    /// Draws `text` starting at `origin = [x, baseline]` px and returns the x after it.
    /// Glyphs are clipped to `clip_right` (exclusive) and to the image.
    pub fn draw(
        &self,
        img: &mut RgbImage,
        text: &str,
        origin: [f32; 2],
        px: f32,
        color: Rgb<u8>,
        clip_right: f32,
    ) -> f32 {
        let scale = PxScale::from(px);
        let advance = self.metrics(px).advance;
        let [mut pen_x, baseline] = origin;
        for ch in text.chars() {
            if pen_x + advance > clip_right + 0.5 {
                break;
            }
            let glyph = self
                .font
                .glyph_id(ch)
                .with_scale_and_position(scale, point(pen_x, baseline));
            if let Some(outlined) = self.font.outline_glyph(glyph) {
                let b = outlined.px_bounds();
                outlined.draw(|gx, gy, c| {
                    let px_x = b.min.x as i64 + gx as i64;
                    if (px_x as f32) < clip_right {
                        blend(img, px_x, b.min.y as i64 + gy as i64, color, c);
                    }
                });
            }
            pen_x += advance;
        }
        pen_x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_font_loads_and_draws_inside_its_line() {
        let f = MonoFont::bundled().unwrap();
        let m = f.metrics(12.0);
        assert!(m.advance > 6.0 && m.advance < 8.0, "{m:?}");
        let mut img = RgbImage::new(80, 20);
        let end = f.draw(
            &mut img,
            "Curl +0.01",
            [2.0, 2.0 + m.ascent],
            12.0,
            Rgb([255; 3]),
            80.0,
        );
        assert!((end - (2.0 + 10.0 * m.advance)).abs() < 1e-3);
        let lit: Vec<(u32, u32)> = img
            .enumerate_pixels()
            .filter(|(_, _, p)| p.0[0] > 128)
            .map(|(x, y, _)| (x, y))
            .collect();
        assert!(lit.len() > 40, "only {} pixels lit", lit.len());
        assert!(lit
            .iter()
            .all(|&(x, y)| x >= 2 && (x as f32) < end + 1.0 && y < 18));
    }
}
