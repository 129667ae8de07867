//! Drawing tactile results onto frames: displacement arrows coloured by marker state and a
//! text panel with the frame's features (the `tacflow annotate` command is built on this).
//!
//! # What is drawn
//! - For every marker an arrow from its reference position to its current position, lengthened
//!   `arrow_scale` times (8 by default, as in the paper's figures): the tip is at
//!   `reference + arrow_scale * displacement`, with the displacement turned back from the sensor
//!   frame (x right, z up) into image axes (image dy = -dz). Arrows shorter than
//!   [`AnnotateStyle::min_arrow_px`] after scaling are not drawn, so a still frame stays clean.
//! - Colours: [`MarkerState::Matched`] yellow, [`MarkerState::Inferred`] cyan,
//!   [`MarkerState::Missing`] red (missing markers also get a small cross at their predicted
//!   position, since their arrow is a guess). Every stroke has a dark outline so that it reads on
//!   bright and dark gel alike.
//! - A panel in the top-left corner: frame index, backend and tracking time (ms), mean Curl,
//!   mean Divergence (dimensionless), mean displacement `[dx, dz]` (px, sensor frame), markers
//!   matched / reference, inferred and missing counts, and the frame's flags if any are set.
//!   For two sensors each image gets its panel and a second panel (bottom left) shows Diff (px)
//!   and the combined Curl ([`tacflow::pair`]).
//!
//! Annotated images have the size of the input (two sensors: the two inputs side by side).
//!
//! ```
//! use tacflow::{synth::SyntheticGel, MarkerTracker, TrackerConfig};
//! use tacflow_annotate::{AnnotateStyle, Annotator};
//!
//! // A synthetic gel and the same gel shifted 2 px to the right.
//! let gel = SyntheticGel::default();
//! let reference = gel.render(0, |_, _| (0.0, 0.0));
//! let frame = gel.render(1, |_, _| (2.0, 0.0));
//! let features = MarkerTracker::from_image(&reference, &TrackerConfig::default())?.process(&frame)?;
//!
//! let picture = Annotator::new(AnnotateStyle::default())?.annotate(&frame, &features);
//! assert_eq!(picture.dimensions(), frame.dimensions());
//! assert_ne!(picture, frame); // arrows and the panel were drawn
//! # Ok::<(), tacflow::TacflowError>(())
//! ```
#![warn(missing_docs)]

mod raster;
mod text;

use image::{Rgb, RgbImage};

pub use raster::{draw_arrow, draw_cross, shade_rect, ArrowPen};
pub use text::{MonoFont, TextMetrics};

use tacflow::PairFeatures;
use tacflow::Result;
use tacflow::{MarkerState, TactileFrame};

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

/// Which corner of its region a panel sits in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Corner {
    /// The top left corner.
    TopLeft,
    /// The bottom left corner.
    BottomLeft,
}

/// Colours and sizes of the drawing.
#[derive(Clone, Debug, PartialEq)]
pub struct AnnotateStyle {
    /// Arrow length per px of displacement (dimensionless). Default 8.
    pub arrow_scale: f32,
    /// Arrows shorter than this after scaling are not drawn, px.
    pub min_arrow_px: f32,
    /// Colour of matched markers' arrows.
    pub matched: Rgb<u8>,
    /// Colour of inferred markers.
    pub inferred: Rgb<u8>,
    /// Colour of the crosses of missing markers.
    pub missing: Rgb<u8>,
    /// Panel text colour.
    pub text: Rgb<u8>,
    /// Colour of flags and warnings in the panel.
    pub warning: Rgb<u8>,
    /// Panel background and its opacity (0..=1).
    pub panel: Rgb<u8>,
    /// Opacity of the panel background, 0 to 1.
    pub panel_alpha: f32,
}

impl Default for AnnotateStyle {
    fn default() -> Self {
        Self {
            arrow_scale: 8.0,
            min_arrow_px: 1.0,
            matched: Rgb([255, 221, 0]),
            inferred: Rgb([0, 229, 255]),
            missing: Rgb([255, 59, 48]),
            text: Rgb([245, 245, 245]),
            warning: Rgb([255, 110, 90]),
            panel: Rgb([12, 12, 16]),
            panel_alpha: 0.62,
        }
    }
}

/// One line of a panel: pieces of text, each with its colour.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PanelLine {
    /// The pieces, left to right, each with its colour.
    pub pieces: Vec<(String, Rgb<u8>)>,
}

impl PanelLine {
    /// An empty line.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends a piece of text.
    pub fn push(mut self, text: impl Into<String>, color: Rgb<u8>) -> Self {
        self.pieces.push((text.into(), color));
        self
    }

    /// The line's text without colours.
    pub fn text(&self) -> String {
        self.pieces.iter().map(|(s, _)| s.as_str()).collect()
    }
}

/// Where a panel goes and how its text is sized, px.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PanelLayout {
    /// The panel's rectangle, px.
    pub rect: Rect,
    /// The font size and line spacing of its text.
    pub metrics: TextMetrics,
    /// Space between the rectangle's edge and the text, px.
    pub padding: f32,
}

/// The widest panel line, in characters; longer lines are clipped at the panel's edge.
pub const PANEL_CHARS: usize = 20;
/// Most lines a sensor's panel has (the last one only when flags are set).
pub const FRAME_PANEL_MAX_LINES: usize = 7;

/// Draws annotations with one style and the bundled font.
#[derive(Clone, Debug)]
pub struct Annotator {
    style: AnnotateStyle,
    font: MonoFont,
}

/// `+0.0123`, or `n/a` when there is no value.
fn signed(v: Option<f32>, decimals: usize) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v:+.decimals$}"),
        _ => "n/a".into(),
    }
}

impl Annotator {
    /// An annotator with this style; an error for a non-positive or non-finite arrow scale.
    pub fn new(style: AnnotateStyle) -> Result<Self> {
        if !(style.arrow_scale.is_finite() && style.arrow_scale > 0.0) {
            return Err(tacflow::TacflowError::Config(format!(
                "arrow scale must be a positive number, got {}",
                style.arrow_scale
            )));
        }
        Ok(Self {
            style,
            font: MonoFont::bundled()?,
        })
    }

    /// The style in use.
    pub fn style(&self) -> &AnnotateStyle {
        &self.style
    }

    /// Stroke width for a region of this height, px (1.5 px at 240 px, growing with the image).
    fn stroke_px(region_height: u32) -> f32 {
        (region_height as f32 / 160.0).clamp(1.2, 4.0)
    }

    /// Font size for a region of this height, px (11 px at 240 px).
    fn font_px(region_height: u32) -> f32 {
        (region_height as f32 / 22.0).clamp(10.0, 28.0).round()
    }

    /// The colour of a marker state.
    pub fn state_color(&self, s: MarkerState) -> Rgb<u8> {
        match s {
            MarkerState::Matched => self.style.matched,
            MarkerState::Inferred => self.style.inferred,
            MarkerState::Missing => self.style.missing,
        }
    }

    /// Where each marker's arrow goes, image px: `(from, to)` with
    /// `to = reference + arrow_scale * [dx, -dz]`.
    pub fn arrow_ends(&self, m: &tacflow::Marker) -> ([f32; 2], [f32; 2]) {
        let s = self.style.arrow_scale;
        let r = m.reference_px;
        let d = m.displacement_px;
        (r, [r[0] + s * d[0], r[1] - s * d[1]])
    }

    /// Draws the arrows of `frame` onto `img`, whose region `origin` (top-left, px) holds the
    /// sensor's image.
    pub fn draw_markers(&self, img: &mut RgbImage, origin: [u32; 2], frame: &TactileFrame) {
        let width = Self::stroke_px(img.height());
        let o = [origin[0] as f32, origin[1] as f32];
        // Missing first, then inferred, then matched: the trusted arrows end on top.
        for pass in [
            MarkerState::Missing,
            MarkerState::Inferred,
            MarkerState::Matched,
        ] {
            let pen = ArrowPen {
                color: self.state_color(pass),
                width,
                outline_color: Rgb([0, 0, 0]),
                outline: 1.0,
                outline_alpha: 0.55,
            };
            for m in frame.markers.iter().filter(|m| m.state == pass) {
                let (from, to) = self.arrow_ends(m);
                let (from, to) = (
                    [from[0] + o[0], from[1] + o[1]],
                    [to[0] + o[0], to[1] + o[1]],
                );
                let len = (to[0] - from[0]).hypot(to[1] - from[1]);
                if len >= self.style.min_arrow_px {
                    draw_arrow(img, from, to, &pen);
                }
                if pass == MarkerState::Missing {
                    let p = m.position_px;
                    draw_cross(img, [p[0] + o[0], p[1] + o[1]], 1.5 * width + 1.0, &pen);
                }
            }
        }
    }

    /// The panel lines of one sensor's frame.
    pub fn frame_panel_lines(&self, frame: &TactileFrame) -> Vec<PanelLine> {
        let st = &self.style;
        let t = st.text;
        let backend = frame.backend.map(|b| b.as_str()).unwrap_or("-");
        let disp = match frame.mean_displacement_px {
            Some([dx, dz]) => format!("{dx:+.2},{dz:+.2}px"),
            None => "n/a".into(),
        };
        let mut lines = vec![
            PanelLine::new().push(
                format!(
                    "#{:<5} {backend} {:.1}ms",
                    frame.index, frame.timings.total_ms
                ),
                t,
            ),
            PanelLine::new()
                .push("Curl ", t)
                .push(signed(frame.curl, 4), t),
            PanelLine::new()
                .push("Div  ", t)
                .push(signed(frame.divergence, 4), t),
            PanelLine::new().push("disp ", t).push(disp, t),
            PanelLine::new()
                .push("matched ", st.matched)
                .push(format!("{}/{}", frame.matched, frame.markers_reference), t),
            PanelLine::new()
                .push("inferred ", st.inferred)
                .push(format!("{:<3}", frame.inferred), t)
                .push("miss ", st.missing)
                .push(frame.missing.to_string(), t),
        ];
        let flags = frame.flags.names();
        if !flags.is_empty() {
            lines.push(PanelLine::new().push(format!("! {}", flags.join(" ")), st.warning));
        }
        lines
    }

    /// The panel lines of a sensor pair.
    pub fn pair_panel_lines(&self, pair: &PairFeatures, mirror_right: bool) -> Vec<PanelLine> {
        let t = self.style.text;
        vec![
            PanelLine::new()
                .push("Diff ", t)
                .push(format!("{} px", signed(pair.diff_px, 3)), t),
            PanelLine::new()
                .push("Curl ", t)
                .push(signed(pair.curl, 4), t)
                .push(if mirror_right { " L+Rm" } else { " L+R" }, t),
        ]
    }

    /// Where a panel of `lines` lines sits in `region`.
    pub fn panel_layout(&self, region: Rect, corner: Corner, lines: usize) -> PanelLayout {
        let metrics = self.font.metrics(Self::font_px(region.height));
        let padding = (metrics.px * 0.4).round();
        let width = (PANEL_CHARS as f32 * metrics.advance + 2.0 * padding).ceil() as u32;
        let height = (lines as f32 * metrics.line_height + 2.0 * padding).ceil() as u32;
        let width = width.min(region.width);
        let height = height.min(region.height);
        let margin = 2u32.min(region.width - width).min(region.height - height);
        let y = match corner {
            Corner::TopLeft => region.y + margin,
            Corner::BottomLeft => region.y + region.height - height - margin,
        };
        PanelLayout {
            rect: Rect {
                x: region.x + margin,
                y,
                width,
                height,
            },
            metrics,
            padding,
        }
    }

    /// The largest area a sensor's panel can cover in `region` (tests and tools that compare
    /// annotated frames with their input leave it out).
    pub fn frame_panel_bounds(&self, region: Rect) -> Rect {
        self.panel_layout(region, Corner::TopLeft, FRAME_PANEL_MAX_LINES)
            .rect
    }

    /// Draws a panel of `lines` in a corner of `region` and returns its rectangle.
    pub fn draw_panel(
        &self,
        img: &mut RgbImage,
        region: Rect,
        corner: Corner,
        lines: &[PanelLine],
    ) -> Rect {
        let layout = self.panel_layout(region, corner, lines.len());
        let r = layout.rect;
        shade_rect(img, r, self.style.panel, self.style.panel_alpha);
        let m = layout.metrics;
        let right = (r.x + r.width) as f32 - layout.padding * 0.5;
        for (i, line) in lines.iter().enumerate() {
            let baseline = r.y as f32 + layout.padding + m.ascent + i as f32 * m.line_height;
            let mut x = r.x as f32 + layout.padding;
            for (text, color) in &line.pieces {
                x = self
                    .font
                    .draw(img, text, [x, baseline.round()], m.px, *color, right);
            }
        }
        r
    }

    /// One sensor: a copy of `input` with arrows and panel.
    pub fn annotate(&self, input: &RgbImage, frame: &TactileFrame) -> RgbImage {
        let mut img = input.clone();
        self.annotate_in_place(&mut img, frame);
        img
    }

    /// One sensor, drawn onto `img` itself.
    pub fn annotate_in_place(&self, img: &mut RgbImage, frame: &TactileFrame) {
        let region = Rect {
            x: 0,
            y: 0,
            width: img.width(),
            height: img.height(),
        };
        self.draw_markers(img, [0, 0], frame);
        let lines = self.frame_panel_lines(frame);
        self.draw_panel(img, region, Corner::TopLeft, &lines);
    }

    /// The regions of the left and right images in a side-by-side canvas.
    pub fn pair_regions(left: (u32, u32), right: (u32, u32)) -> (Rect, Rect) {
        (
            Rect {
                x: 0,
                y: 0,
                width: left.0,
                height: left.1,
            },
            Rect {
                x: left.0,
                y: 0,
                width: right.0,
                height: right.1,
            },
        )
    }

    /// Two sensors side by side (left image, then right image; the canvas is as tall as the
    /// taller one, black below the shorter), each with its arrows and panel, and the pair
    /// panel (Diff, combined Curl) in the bottom-left corner of the left image.
    pub fn annotate_pair(
        &self,
        left_img: &RgbImage,
        left: &TactileFrame,
        right_img: &RgbImage,
        right: &TactileFrame,
        pair: &PairFeatures,
        mirror_right: bool,
    ) -> RgbImage {
        let (lr, rr) = Self::pair_regions(left_img.dimensions(), right_img.dimensions());
        let mut img = RgbImage::new(lr.width + rr.width, lr.height.max(rr.height));
        image::imageops::replace(&mut img, left_img, 0, 0);
        image::imageops::replace(&mut img, right_img, rr.x as i64, 0);
        // Arrows are clipped to their own half: draw each into its own image first.
        let mut l = left_img.clone();
        self.draw_markers(&mut l, [0, 0], left);
        let mut r = right_img.clone();
        self.draw_markers(&mut r, [0, 0], right);
        image::imageops::replace(&mut img, &l, 0, 0);
        image::imageops::replace(&mut img, &r, rr.x as i64, 0);
        self.draw_panel(&mut img, lr, Corner::TopLeft, &self.frame_panel_lines(left));
        self.draw_panel(
            &mut img,
            rr,
            Corner::TopLeft,
            &self.frame_panel_lines(right),
        );
        let pair_lines = self.pair_panel_lines(pair, mirror_right);
        self.draw_panel(&mut img, lr, Corner::BottomLeft, &pair_lines);
        img
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tacflow::Marker;

    fn frame_with(d: [f32; 2], state: MarkerState) -> TactileFrame {
        TactileFrame {
            markers: vec![Marker {
                reference_px: [150.0, 150.0],
                position_px: [150.0 + d[0], 150.0 - d[1]],
                displacement_px: d,
                state,
                edge: false,
                curl: None,
                divergence: None,
            }],
            markers_reference: 1,
            matched: 1,
            ..TactileFrame::default()
        }
    }

    #[test]
    fn arrow_tip_is_scaled_and_z_up_points_up_in_the_image() {
        let a = Annotator::new(AnnotateStyle::default()).unwrap();
        let f = frame_with([2.0, 3.0], MarkerState::Matched);
        let (from, to) = a.arrow_ends(&f.markers[0]);
        assert_eq!(from, [150.0, 150.0]);
        assert_eq!(to, [166.0, 126.0]);
        let input = RgbImage::from_pixel(240, 200, Rgb([90, 60, 120]));
        let out = a.annotate(&input, &f);
        // Along the arrow, away from the panel: the matched colour.
        assert_eq!(*out.get_pixel(158, 138), a.style().matched);
        // Below the reference position (where z-down would have pointed): untouched.
        assert_eq!(out.get_pixel(158, 162), input.get_pixel(158, 162));
    }

    #[test]
    fn tiny_displacements_draw_no_arrow_and_the_panel_stays_in_its_bounds() {
        let a = Annotator::new(AnnotateStyle::default()).unwrap();
        let f = frame_with([0.05, -0.04], MarkerState::Matched);
        let input = RgbImage::from_pixel(320, 240, Rgb([90, 60, 120]));
        let out = a.annotate(&input, &f);
        let bounds = a.frame_panel_bounds(Rect {
            x: 0,
            y: 0,
            width: 320,
            height: 240,
        });
        let mut inside = 0;
        for (x, y, p) in out.enumerate_pixels() {
            if bounds.contains(x, y) {
                inside += (p != input.get_pixel(x, y)) as usize;
            } else {
                assert_eq!(p, input.get_pixel(x, y), "pixel {x},{y} changed");
            }
        }
        assert!(inside > 1000, "the panel was not drawn ({inside} px)");
    }

    #[test]
    fn missing_markers_get_a_cross_and_their_colour() {
        let a = Annotator::new(AnnotateStyle::default()).unwrap();
        let mut f = frame_with([0.0, 0.0], MarkerState::Missing);
        f.matched = 0;
        f.missing = 1;
        let input = RgbImage::from_pixel(320, 240, Rgb([90, 60, 120]));
        let out = a.annotate(&input, &f);
        assert_eq!(*out.get_pixel(150, 150), a.style().missing);
    }

    #[test]
    fn panel_shows_the_numbers_and_flags() {
        let a = Annotator::new(AnnotateStyle::default()).unwrap();
        let mut f = frame_with([1.0, 2.0], MarkerState::Matched);
        f.index = 12;
        f.curl = Some(-0.0125);
        f.divergence = None;
        f.mean_displacement_px = Some([1.0, 2.0]);
        f.flags.low_match = true;
        let text: Vec<String> = a.frame_panel_lines(&f).iter().map(|l| l.text()).collect();
        assert!(text[0].starts_with("#12 "), "{text:?}");
        assert_eq!(text[1], "Curl -0.0125");
        assert_eq!(text[2], "Div  n/a");
        assert_eq!(text[3], "disp +1.00,+2.00px");
        assert_eq!(text[4], "matched 1/1");
        assert_eq!(text.last().unwrap(), "! low_match");
        assert!(text.len() <= FRAME_PANEL_MAX_LINES);
        let p = PairFeatures {
            diff_px: Some(1.5),
            curl: Some(0.01),
            ..PairFeatures::default()
        };
        let pt: Vec<String> = a
            .pair_panel_lines(&p, true)
            .iter()
            .map(|l| l.text())
            .collect();
        assert_eq!(pt[0], "Diff +1.500 px");
        assert!(pt.iter().all(|l| l.chars().count() <= PANEL_CHARS));
    }

    #[test]
    fn pair_canvas_is_side_by_side() {
        let a = Annotator::new(AnnotateStyle::default()).unwrap();
        let l = RgbImage::from_pixel(200, 150, Rgb([10, 10, 10]));
        let r = RgbImage::from_pixel(180, 160, Rgb([200, 200, 200]));
        let f = TactileFrame::default();
        let out = a.annotate_pair(&l, &f, &r, &f, &PairFeatures::default(), false);
        assert_eq!(out.dimensions(), (380, 160));
        assert_eq!(out.get_pixel(379, 100).0, [200, 200, 200]);
        assert_eq!(out.get_pixel(199, 100).0, [10, 10, 10]);
    }

    #[test]
    fn bad_arrow_scale_is_an_error() {
        for s in [0.0, -1.0, f32::NAN] {
            let style = AnnotateStyle {
                arrow_scale: s,
                ..AnnotateStyle::default()
            };
            assert!(Annotator::new(style).is_err());
        }
    }
}
