//! The height panel: a height map (shape from shading, `tacflow depth`) drawn as a colour
//! picture beside the annotated frame, with its scale in the band under it.
//!
//! The map is given as a plain row-major plane of heights in mm (positive into the gel, as
//! `tacflow::DepthMap::height_mm`), so this crate needs no depth feature of the core crate.
//! Colours: the viridis colour map from 0 (dark purple, untouched gel) to the panel's full scale
//! (yellow); heights below 0 (noise under the untouched level) take the 0 colour, heights above
//! the full scale the full-scale colour. One full scale for a whole run keeps frames comparable.

use image::{Rgb, RgbImage};

use crate::{shade_rect, Annotator, PanelLine, Rect, FRAME_PANEL_MAX_LINES};

/// Viridis (matplotlib's perceptually uniform colour map, readable in grey and by the colour
/// blind) at 0, 1/8, ..., 1; the panel interpolates linearly between these stops.
const VIRIDIS: [[f32; 3]; 9] = [
    [68.0, 1.0, 84.0],
    [71.0, 44.0, 122.0],
    [59.0, 81.0, 139.0],
    [44.0, 113.0, 142.0],
    [33.0, 144.0, 141.0],
    [39.0, 173.0, 129.0],
    [92.0, 200.0, 99.0],
    [170.0, 220.0, 50.0],
    [253.0, 231.0, 37.0],
];

/// Rows of the band the colour bar takes, in text lines: one line of the band's height.
const COLOUR_BAR_LINES: usize = 1;

/// One frame's height map for [`Annotator::annotate_with_height`].
#[derive(Clone, Copy, Debug)]
pub struct HeightView<'a> {
    /// Height per pixel, mm, positive into the gel, row-major `width` x `height` (the frame's
    /// size).
    pub height_mm: &'a [f32],
    /// The height drawn in the full-scale colour (yellow), mm; must be a positive number.
    pub full_scale_mm: f32,
    /// The largest height of the map, mm (shown in the band).
    pub max_height_mm: f32,
    /// Pixels in contact (shown in the band).
    pub contact_px: usize,
}

/// The colour of `t` (0 to 1, clamped; NaN gives the 0 colour) on the viridis map.
pub fn height_colour(t: f32) -> Rgb<u8> {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (VIRIDIS.len() - 1) as f32;
    let k = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - k as f32;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    Rgb([0, 1, 2].map(|c| (a[c] + (b[c] - a[c]) * f).round() as u8))
}

impl Annotator {
    /// The height map of `view` as a `width` x `height` picture (see the module header); `None`
    /// when the plane is not `width * height` long or the full scale is not a positive number.
    pub fn height_panel(&self, view: &HeightView<'_>, width: u32, height: u32) -> Option<RgbImage> {
        let s = view.full_scale_mm;
        if view.height_mm.len() != width as usize * height as usize || !(s.is_finite() && s > 0.0) {
            return None;
        }
        let mut img = RgbImage::new(width, height);
        for (px, &h) in img.pixels_mut().zip(view.height_mm) {
            *px = height_colour(h / s);
        }
        Some(img)
    }

    /// The band lines of a height panel.
    pub fn height_panel_lines(&self, view: &HeightView<'_>) -> Vec<PanelLine> {
        let t = self.style().text;
        vec![
            PanelLine::new().push("height (mm, in)", t),
            PanelLine::new().push(format!("max {:.3}", view.max_height_mm), t),
            PanelLine::new().push(format!("contact {} px", view.contact_px), t),
            PanelLine::new().push(format!("scale 0-{:.3}", view.full_scale_mm), t),
        ]
    }

    /// [`Annotator::annotate`] with the frame's height map beside it: the annotated frame and
    /// its band on the left, the height panel on the right (the frame's size) with its band
    /// (largest height, contact pixels, and the colour bar from 0 to the full scale) under it.
    /// The result is `2 * input.width()` wide and as high as [`Annotator::annotate`]'s. `None`
    /// when the map does not fit the frame (see [`Annotator::height_panel`]).
    pub fn annotate_with_height(
        &self,
        input: &RgbImage,
        frame: &tacflow::TactileFrame,
        name: &str,
        view: &HeightView<'_>,
    ) -> Option<RgbImage> {
        let (w, h) = input.dimensions();
        let panel = self.height_panel(view, w, h)?;
        let left = self.annotate(input, frame, name);
        let mut img = RgbImage::new(2 * w, left.height());
        image::imageops::replace(&mut img, &left, 0, 0);
        image::imageops::replace(&mut img, &panel, w as i64, 0);
        let layout = self.band_layout(w, h, FRAME_PANEL_MAX_LINES);
        let band = Rect {
            x: w,
            y: h,
            width: w,
            height: left.height() - h,
        };
        let lines = self.height_panel_lines(view);
        self.draw_band(&mut img, band, &layout, &lines);
        // The colour bar: in the band's last text row of the first column, or under the text
        // when the band has one column.
        let m = layout.metrics;
        let row = (lines.len().div_ceil(layout.columns)).min(layout.rows - COLOUR_BAR_LINES);
        let bar_x0 = band.x + layout.padding as u32;
        let bar_x1 = (band.x + band.width).saturating_sub(layout.padding as u32);
        let bar_y0 = band.y + (layout.padding + row as f32 * m.line_height).round() as u32;
        let bar_h = ((COLOUR_BAR_LINES as f32 * m.line_height) * 0.6)
            .round()
            .max(2.0) as u32;
        if bar_x1 > bar_x0 + 1 && bar_y0 + bar_h <= img.height() {
            let span = (bar_x1 - bar_x0 - 1) as f32;
            for x in bar_x0..bar_x1 {
                let c = height_colour((x - bar_x0) as f32 / span);
                let r = Rect {
                    x,
                    y: bar_y0,
                    width: 1,
                    height: bar_h,
                };
                shade_rect(&mut img, r, c, 1.0);
            }
        }
        Some(img)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AnnotateStyle;

    #[test]
    fn the_colour_map_runs_from_purple_to_yellow_and_clamps() {
        assert_eq!(height_colour(0.0).0, [68, 1, 84]);
        assert_eq!(height_colour(1.0).0, [253, 231, 37]);
        assert_eq!(height_colour(-3.0), height_colour(0.0));
        assert_eq!(height_colour(7.0), height_colour(1.0));
        assert_eq!(height_colour(f32::NAN), height_colour(0.0));
        // Half way between the stops at 1/8 and 2/8.
        assert_eq!(height_colour(0.1875).0, [65, 63, 131]);
        // Brighter (green channel) the higher, all the way.
        let g: Vec<u8> = (0..=64)
            .map(|k| height_colour(k as f32 / 64.0).0[1])
            .collect();
        assert!(g.windows(2).all(|p| p[1] >= p[0]), "{g:?}");
    }

    #[test]
    fn a_bump_is_drawn_beside_the_frame_with_its_band() {
        let (w, h) = (120u32, 90u32);
        let heights: Vec<f32> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 - 60.0, (i / w) as f32 - 45.0);
                (0.5 - (x * x + y * y) / 800.0).max(0.0)
            })
            .collect();
        let view = HeightView {
            height_mm: &heights,
            full_scale_mm: 0.5,
            max_height_mm: 0.5,
            contact_px: 2513,
        };
        let a = Annotator::new(AnnotateStyle::default()).unwrap();
        let input = RgbImage::from_pixel(w, h, Rgb([120, 130, 140]));
        let frame = tacflow::TactileFrame::default();
        let img = a
            .annotate_with_height(&input, &frame, "f.png", &view)
            .unwrap();
        let plain = a.annotate(&input, &frame, "f.png");
        assert_eq!(img.dimensions(), (2 * w, plain.height()));
        // The left half is the plain annotation.
        for y in 0..plain.height() {
            for x in 0..w {
                assert_eq!(img.get_pixel(x, y), plain.get_pixel(x, y));
            }
        }
        // The bump's top is yellow, the flat corner purple.
        assert_eq!(img.get_pixel(w + 60, 45).0, [253, 231, 37]);
        assert_eq!(img.get_pixel(w + 2, 2).0, [68, 1, 84]);
        // The band under the panel holds the colour bar: both ends of the map appear in it.
        let band: Vec<[u8; 3]> = (h..img.height())
            .flat_map(|y| (w..2 * w).map(move |x| (x, y)))
            .map(|(x, y)| img.get_pixel(x, y).0)
            .collect();
        assert!(band.contains(&[68, 1, 84]) && band.contains(&[253, 231, 37]));
        // A map of another size is refused.
        let short = HeightView {
            height_mm: &heights[1..],
            ..view
        };
        assert!(a
            .annotate_with_height(&input, &frame, "f.png", &short)
            .is_none());
    }
}
