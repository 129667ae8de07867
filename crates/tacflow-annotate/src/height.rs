//! The height panel: a height map (shape from shading, `tacflow depth`) drawn as a colour
//! picture beside the annotated frame, with its scale in the band under it.
//!
//! The map is given as a plain row-major plane of heights in mm (positive into the gel, as
//! `tacflow::DepthMap::height_mm`), so this crate needs no depth feature of the core crate.
//! Colours: the viridis colour map from 0 (dark purple, untouched gel) to the panel's full scale
//! (yellow); heights below 0 (noise under the untouched level) take the 0 colour, heights above
//! the full scale the full-scale colour. One full scale for a whole run keeps frames comparable.

use image::{Rgb, RgbImage};

use crate::raster::{shade_rect, Rect};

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

/// One frame's height map for [`crate::Annotator::annotate_with_height`].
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

/// The height map of `view` as a `width` x `height` picture (see the module header); `None`
/// when the plane is not `width * height` long or the full scale is not a positive number.
pub fn height_picture(view: &HeightView<'_>, width: u32, height: u32) -> Option<RgbImage> {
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

/// Draws the colour bar (0 at the left, the full scale at the right) over `rect` of `img`.
pub(crate) fn draw_colour_bar(img: &mut RgbImage, rect: Rect) {
    if rect.width < 2 {
        return;
    }
    let span = (rect.width - 1) as f32;
    for dx in 0..rect.width {
        let column = Rect {
            x: rect.x + dx,
            width: 1,
            ..rect
        };
        shade_rect(img, column, height_colour(dx as f32 / span), 1.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
