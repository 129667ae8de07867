//! Anti-aliased raster primitives on RGB8 images: arrows (a thick segment plus a triangular
//! head, with a dark outline) and darkened rectangles.
//!
//! Coordinates are input px, image axes (x right, y down), pixel centres at integers, like
//! [`tacflow::Marker::position_px`]. Coverage is estimated from the distance of the
//! pixel centre to the shape's boundary (a 1 px wide linear ramp), which is plenty for
//! strokes of 1-4 px.

use image::{Rgb, RgbImage};

/// A rectangle of pixels: `x..x + width`, `y..y + height`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Rect {
    /// Left column, px.
    pub x: u32,
    /// Top row, px.
    pub y: u32,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

impl Rect {
    /// True when the pixel `(x, y)` is inside.
    pub fn contains(&self, x: u32, y: u32) -> bool {
        x >= self.x && y >= self.y && x < self.x + self.width && y < self.y + self.height
    }
}

/// Blends `color` into the pixel at `(x, y)` with opacity `a` (0..=1); outside pixels are
/// ignored.
#[inline]
pub(crate) fn blend(img: &mut RgbImage, x: i64, y: i64, color: Rgb<u8>, a: f32) {
    if a <= 0.0 || x < 0 || y < 0 || x >= img.width() as i64 || y >= img.height() as i64 {
        return;
    }
    let a = a.min(1.0);
    let p = img.get_pixel_mut(x as u32, y as u32);
    for c in 0..3 {
        let v = p.0[c] as f32 * (1.0 - a) + color.0[c] as f32 * a;
        p.0[c] = v.round().clamp(0.0, 255.0) as u8;
    }
}

/// Distance from `p` to the segment `a`-`b`, px.
#[inline]
fn segment_distance(p: [f32; 2], a: [f32; 2], b: [f32; 2]) -> f32 {
    let (abx, aby) = (b[0] - a[0], b[1] - a[1]);
    let (apx, apy) = (p[0] - a[0], p[1] - a[1]);
    let len2 = abx * abx + aby * aby;
    let t = if len2 > 0.0 {
        ((apx * abx + apy * aby) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (dx, dy) = (apx - t * abx, apy - t * aby);
    (dx * dx + dy * dy).sqrt()
}

/// Signed distance of `p` to a counter-clockwise-or-clockwise triangle (positive outside),
/// approximated by the largest signed distance to its three edge lines (exact inside and near
/// the edges, which is all the anti-aliasing needs).
#[inline]
fn triangle_signed_distance(p: [f32; 2], t: &[[f32; 2]; 3]) -> f32 {
    // Orientation, so that "outside" is positive whichever way the vertices turn.
    let area =
        (t[1][0] - t[0][0]) * (t[2][1] - t[0][1]) - (t[1][1] - t[0][1]) * (t[2][0] - t[0][0]);
    let s = if area >= 0.0 { 1.0 } else { -1.0 };
    let mut d = f32::NEG_INFINITY;
    for i in 0..3 {
        let (a, b) = (t[i], t[(i + 1) % 3]);
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let len = (ex * ex + ey * ey).sqrt().max(1e-6);
        // Outward normal of edge a->b for a counter-clockwise (in y-down axes: area > 0) turn.
        let e = s * ((p[0] - a[0]) * ey - (p[1] - a[1]) * ex) / len;
        d = d.max(e);
    }
    d
}

/// How an arrow looks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArrowPen {
    /// Fill colour.
    pub color: Rgb<u8>,
    /// Shaft width, px.
    pub width: f32,
    /// Outline colour, drawn `outline` px around the shape.
    pub outline_color: Rgb<u8>,
    /// Outline width, px.
    pub outline: f32,
    /// Outline opacity, 0 to 1.
    pub outline_alpha: f32,
}

/// Draws an arrow from `from` to `to` (px): a shaft and a filled triangular head whose tip is
/// at `to`. The arrow is blended once per pixel (shaft and head coverages are merged), so the
/// outline does not darken twice where they overlap.
pub fn draw_arrow(img: &mut RgbImage, from: [f32; 2], to: [f32; 2], pen: &ArrowPen) {
    let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
    let len = (dx * dx + dy * dy).sqrt();
    if !len.is_finite() || len <= 0.0 {
        return;
    }
    let (ux, uy) = (dx / len, dy / len);
    // Head: a fixed shape for long arrows, shrinking with short ones so that they stay arrows.
    let head_len = (3.0 + 2.5 * pen.width)
        .min(0.45 * len)
        .max(0.6 * len.min(3.0));
    let head_half = 0.55 * head_len + 0.5 * pen.width;
    let base = [to[0] - ux * head_len, to[1] - uy * head_len];
    let head = [
        to,
        [base[0] - uy * head_half, base[1] + ux * head_half],
        [base[0] + uy * head_half, base[1] - ux * head_half],
    ];
    // The shaft stops inside the head so that its round end does not poke out of the tip.
    let shaft_end = [to[0] - ux * head_len * 0.8, to[1] - uy * head_len * 0.8];
    let half = 0.5 * pen.width;
    let reach = half.max(head_half) + pen.outline + 1.5;
    let lo = [from[0].min(to[0]) - reach, from[1].min(to[1]) - reach];
    let hi = [from[0].max(to[0]) + reach, from[1].max(to[1]) + reach];
    paint_distance_field(img, lo, hi, pen, |p| {
        (segment_distance(p, from, shaft_end) - half).min(triangle_signed_distance(p, &head))
    });
}

/// Draws a small "x" of half-size `r` px centred on `c`, with the pen's outline.
pub fn draw_cross(img: &mut RgbImage, c: [f32; 2], r: f32, pen: &ArrowPen) {
    let half = 0.5 * pen.width;
    let a = ([c[0] - r, c[1] - r], [c[0] + r, c[1] + r]);
    let b = ([c[0] - r, c[1] + r], [c[0] + r, c[1] - r]);
    let reach = r + half + pen.outline + 1.5;
    let lo = [c[0] - reach, c[1] - reach];
    let hi = [c[0] + reach, c[1] + reach];
    paint_distance_field(img, lo, hi, pen, |p| {
        segment_distance(p, a.0, a.1).min(segment_distance(p, b.0, b.1)) - half
    });
}

/// Draws a filled dot of radius `r` px centred on `c`, with the pen's outline.
pub fn draw_dot(img: &mut RgbImage, c: [f32; 2], r: f32, pen: &ArrowPen) {
    let reach = r + pen.outline + 1.5;
    let lo = [c[0] - reach, c[1] - reach];
    let hi = [c[0] + reach, c[1] + reach];
    paint_distance_field(img, lo, hi, pen, |p| (p[0] - c[0]).hypot(p[1] - c[1]) - r);
}

/// Draws a ring (a circle's stroke of the pen's width) of radius `r` px centred on `c`, with the
/// pen's outline; its centre is left as it was.
pub fn draw_ring(img: &mut RgbImage, c: [f32; 2], r: f32, pen: &ArrowPen) {
    let half = 0.5 * pen.width;
    let reach = r + half + pen.outline + 1.5;
    let lo = [c[0] - reach, c[1] - reach];
    let hi = [c[0] + reach, c[1] + reach];
    paint_distance_field(img, lo, hi, pen, |p| {
        ((p[0] - c[0]).hypot(p[1] - c[1]) - r).abs() - half
    });
}

/// Draws the outline (a stroke of the pen's width) of the ellipse centred on `c` with semi-axes
/// `axes` (`[major, minor]`, px) whose major axis lies at `angle` rad from the image's +x axis
/// (clockwise as displayed: image y points down), with the pen's outline.
pub fn draw_ellipse(img: &mut RgbImage, c: [f32; 2], axes: [f32; 2], angle: f32, pen: &ArrowPen) {
    let [a, b] = axes;
    if !(a > 0.0 && b > 0.0 && c[0].is_finite() && c[1].is_finite() && angle.is_finite()) {
        return;
    }
    let half = 0.5 * pen.width;
    let reach = a + half + pen.outline + 1.5;
    let lo = [c[0] - reach, c[1] - reach];
    let hi = [c[0] + reach, c[1] + reach];
    let (sin, cos) = angle.sin_cos();
    paint_distance_field(img, lo, hi, pen, |p| {
        // The point in the ellipse's own axes; its distance from the curve to first order:
        // the implicit function over its gradient's length.
        let (x, y) = (p[0] - c[0], p[1] - c[1]);
        let (u, v) = (cos * x + sin * y, -sin * x + cos * y);
        let f = (u / a).powi(2) + (v / b).powi(2) - 1.0;
        let g = 2.0 * ((u / (a * a)).powi(2) + (v / (b * b)).powi(2)).sqrt();
        let d = if g > 0.0 { f / g } else { b };
        d.abs() - half
    });
}

/// Paints a shape given by its signed distance `d(p)` (px, negative inside) over the box
/// `lo..hi` (clipped to the image): the pen's outline where `d < outline`, then its colour where
/// `d < 0`, each blended once per pixel with a one-pixel antialiased edge.
fn paint_distance_field(
    img: &mut RgbImage,
    lo: [f32; 2],
    hi: [f32; 2],
    pen: &ArrowPen,
    d: impl Fn([f32; 2]) -> f32,
) {
    let (w, h) = (img.width() as f32, img.height() as f32);
    let x0 = lo[0].floor().max(0.0);
    let y0 = lo[1].floor().max(0.0);
    let x1 = hi[0].ceil().min(w - 1.0);
    let y1 = hi[1].ceil().min(h - 1.0);
    // NaN corners fail these comparisons too: nothing is drawn.
    if !(x0 <= x1 && y0 <= y1) {
        return;
    }
    for y in y0 as i64..=y1 as i64 {
        for x in x0 as i64..=x1 as i64 {
            let dist = d([x as f32, y as f32]);
            let outline_cov = (pen.outline + 0.5 - dist).clamp(0.0, 1.0);
            if outline_cov <= 0.0 {
                continue;
            }
            blend(
                img,
                x,
                y,
                pen.outline_color,
                outline_cov * pen.outline_alpha,
            );
            blend(img, x, y, pen.color, (0.5 - dist).clamp(0.0, 1.0));
        }
    }
}

/// Blends `color` with opacity `alpha` over the pixels of `rect` (clipped to the image).
pub fn shade_rect(img: &mut RgbImage, rect: Rect, color: Rgb<u8>, alpha: f32) {
    let x1 = (rect.x + rect.width).min(img.width());
    let y1 = (rect.y + rect.height).min(img.height());
    for y in rect.y..y1 {
        for x in rect.x..x1 {
            blend(img, x as i64, y as i64, color, alpha);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pen() -> ArrowPen {
        ArrowPen {
            color: Rgb([255, 0, 0]),
            width: 2.0,
            outline_color: Rgb([0, 0, 0]),
            outline: 1.0,
            outline_alpha: 0.5,
        }
    }

    #[test]
    fn arrow_covers_its_shaft_and_tip_and_nothing_far_away() {
        let mut img = RgbImage::from_pixel(60, 40, Rgb([100, 100, 100]));
        draw_arrow(&mut img, [5.0, 20.0], [50.0, 20.0], &pen());
        // On the shaft and just behind the tip: the arrow colour.
        assert_eq!(img.get_pixel(20, 20).0, [255, 0, 0]);
        assert_eq!(img.get_pixel(48, 20).0, [255, 0, 0]);
        // Head is wider than the shaft.
        assert_eq!(img.get_pixel(45, 22).0, [255, 0, 0]);
        // Half a pixel of outline at 50 % opacity beside the shaft: 100 * (1 - 0.25).
        assert_eq!(img.get_pixel(20, 22).0[0], 75);
        // Far from the arrow: untouched.
        assert_eq!(img.get_pixel(20, 30).0, [100, 100, 100]);
        assert_eq!(img.get_pixel(55, 20).0, [100, 100, 100]);
    }

    #[test]
    fn arrows_outside_the_image_or_degenerate_are_ignored() {
        let mut img = RgbImage::from_pixel(10, 10, Rgb([7, 7, 7]));
        let before = img.clone();
        draw_arrow(&mut img, [-50.0, -50.0], [-30.0, -40.0], &pen());
        draw_arrow(&mut img, [5.0, 5.0], [5.0, 5.0], &pen());
        draw_arrow(&mut img, [f32::NAN, 5.0], [5.0, 5.0], &pen());
        assert_eq!(img, before);
    }

    #[test]
    fn triangle_distance_sign_ignores_orientation() {
        let t = [[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]];
        let r = [t[0], t[2], t[1]];
        for tri in [t, r] {
            assert!(triangle_signed_distance([2.0, 2.0], &tri) < 0.0);
            assert!(triangle_signed_distance([-2.0, 2.0], &tri) > 0.0);
            assert!((triangle_signed_distance([-2.0, 2.0], &tri) - 2.0).abs() < 1e-5);
        }
    }
}
