//! Drawing tactile results onto frames: displacement arrows coloured by marker state, and a
//! band of text under the frame with its features (the `tacflow annotate` command is built on
//! this).
//!
//! ```
//! use tacflow::{SyntheticGel, MarkerTracker, TrackerConfig};
//! use tacflow_annotate::{lattice_arrow_scale, longest_displacement_px, AnnotateStyle, Annotator};
//!
//! let gel = SyntheticGel::default();
//! let reference = gel.render(0, |_, _| (0.0, 0.0));
//! let frame = gel.render(1, |_, _| (3.0, -2.0));
//! let mut tracker = MarkerTracker::from_image(&reference, &TrackerConfig::default())?;
//! let features = tracker.process(&frame)?;
//!
//! // Arrows scaled so that the longest is about one lattice spacing.
//! let spacing = tracker.calibration().spacing_px();
//! let longest = longest_displacement_px(&features).expect("markers matched");
//! let style = AnnotateStyle {
//!     arrow_scale: lattice_arrow_scale(spacing, longest),
//!     ..AnnotateStyle::default()
//! };
//! let annotator = Annotator::new(style)?;
//! let picture = annotator.annotate(&frame, &features, "frame_0001.png");
//! // The frame keeps its size; the text band is added below it.
//! assert_eq!(picture.width(), frame.width());
//! assert_eq!(picture.height(), frame.height() + annotator.frame_band_height(frame.dimensions()));
//! # Ok::<(), tacflow::TacflowError>(())
//! ```
//!
//! # What is drawn
//! - For every marker an arrow from its reference position to its current position, lengthened
//!   [`AnnotateStyle::arrow_scale`] times: the tip is at `reference + arrow_scale *
//!   displacement`, with the displacement turned back from the sensor frame (x right, z up) into
//!   image axes (image dy = -dz). [`lattice_arrow_scale`] picks the scale that draws the longest
//!   displacement of a sequence as one lattice spacing, so that arrows do not cross each other.
//!   An arrow shorter than [`AnnotateStyle::min_arrow_px`] after scaling is not drawn; a
//!   matched marker gets a dot there instead, so that every marker the tracker matched shows.
//! - Colours: [`MarkerState::Matched`] yellow, [`MarkerState::Inferred`] white,
//!   [`MarkerState::Missing`] red. A missing marker also gets a small cross at its predicted
//!   position (kept inside the frame), or a ring when its dot is cut by the frame's edge
//!   ([`tacflow::Marker::edge`]): a marker half outside the picture, not a torn one. Every stroke has an opaque black outline, so it reads on
//!   bright, dark and coloured (cyan, purple, green) gels alike.
//! - A band under the frame (nothing of the frame is covered): the file name, backend and
//!   tracking time (ms), mean Curl, mean Divergence (dimensionless), mean displacement
//!   `[dx, dz]` (px, or mm with [`AnnotateStyle::scale`]; sensor frame, x right, z up), markers
//!   matched / reference, inferred and missing counts, the arrow scale, and the frame's flags if
//!   any are set. For two sensors each image gets its part of the band, and a last line shows
//!   Diff (px, and mm with a scale) and the combined Curl, the mean of the two sensors' curls
//!   ([`tacflow::pair_features`]).
//! - With a height map (shape from shading), [`Annotator::annotate_with_height`] puts a height
//!   panel beside the frame: the map in the viridis colours from 0 to a full scale in mm, and
//!   under it the largest height, the contact pixels and the colour bar.
//! - The contact ([`tacflow::ContactFrame`]), when the frame is `in_contact`: the outline of
//!   the ellipse with the contact mask's second moments ([`AnnotateStyle::contact`], cyan), red
//!   ([`AnnotateStyle::missing`]) on gross slip and orange ([`AnnotateStyle::warning`]) on
//!   partial slip; the band's contact line gives the area (px^2) and `SLIP` (gross slip) or
//!   `part` (partial slip), or `no contact`.

mod height;
mod raster;
mod text;

use image::{Rgb, RgbImage};

use height::draw_colour_bar;
pub use height::{height_colour, height_picture, HeightView};
pub use raster::{
    draw_arrow, draw_cross, draw_dot, draw_ellipse, draw_ring, shade_rect, ArrowPen, Rect,
};
pub use text::{MonoFont, TextMetrics};

use tacflow::Result;
use tacflow::{MarkerState, TactileFrame};
use tacflow::{PairFeatures, SensorScale};

/// The arrow scale of the paper's figures (8x), the largest [`lattice_arrow_scale`] picks: a
/// nearly still sequence keeps its noise-sized arrows short.
pub const MAX_LATTICE_ARROW_SCALE: f32 = 8.0;
/// Radius of a still matched marker's dot, in stroke widths: as wide as an arrow's head, so
/// that it reads as a marker and not as a speck.
const DOT_RADIUS_STROKES: f32 = 1.0;

/// Width of the opaque outline around arrows and crosses, px: wide enough to separate a stroke
/// from a gel of its own colour, narrow enough not to hide the dots.
pub const OUTLINE_PX: f32 = 1.25;
/// The smallest scale [`lattice_arrow_scale`] picks: even a slide of several spacings keeps
/// visible arrows.
pub const MIN_LATTICE_ARROW_SCALE: f32 = 0.25;

/// The arrow scale that draws a displacement of `longest_px` as one lattice spacing
/// (`spacing_px`, both input px), clamped to [`MIN_LATTICE_ARROW_SCALE`] ..=
/// [`MAX_LATTICE_ARROW_SCALE`]; `MAX_LATTICE_ARROW_SCALE` when nothing moved or a figure is not
/// a positive number.
pub fn lattice_arrow_scale(spacing_px: f32, longest_px: f32) -> f32 {
    if !(spacing_px.is_finite() && spacing_px > 0.0 && longest_px.is_finite() && longest_px > 0.0) {
        return MAX_LATTICE_ARROW_SCALE;
    }
    (spacing_px / longest_px).clamp(MIN_LATTICE_ARROW_SCALE, MAX_LATTICE_ARROW_SCALE)
}

/// The longest displacement of a matched marker in `frame`, px; `None` when none matched.
/// Inferred and missing markers are left out: their positions are estimates.
pub fn longest_displacement_px(frame: &TactileFrame) -> Option<f32> {
    frame
        .markers
        .iter()
        .filter(|m| m.state == MarkerState::Matched)
        .map(|m| m.displacement_px[0].hypot(m.displacement_px[1]))
        .filter(|d| d.is_finite())
        .reduce(f32::max)
}

/// Colours and sizes of the drawing.
#[derive(Clone, Debug, PartialEq)]
pub struct AnnotateStyle {
    /// Arrow length per px of displacement (dimensionless). Default
    /// [`MAX_LATTICE_ARROW_SCALE`] (8); see [`lattice_arrow_scale`].
    pub arrow_scale: f32,
    /// Arrows shorter than this after scaling are not drawn, px.
    pub min_arrow_px: f32,
    /// Colour of matched markers' arrows (yellow).
    pub matched: Rgb<u8>,
    /// Colour of inferred markers' arrows (white).
    pub inferred: Rgb<u8>,
    /// Colour of missing markers' arrows and crosses (red).
    pub missing: Rgb<u8>,
    /// Outline around every arrow and cross (black, opaque).
    pub outline: Rgb<u8>,
    /// Text colour of the band.
    pub text: Rgb<u8>,
    /// Colour of the flags line.
    pub warning: Rgb<u8>,
    /// Background of the band under the frame.
    pub band: Rgb<u8>,
    /// Colour of the contact's outline while it does not slip (cyan).
    pub contact: Rgb<u8>,
    /// Gel mm per frame px: when set, displacements and Diff are shown in mm as well.
    pub scale: Option<SensorScale>,
}

impl Default for AnnotateStyle {
    fn default() -> Self {
        Self {
            arrow_scale: MAX_LATTICE_ARROW_SCALE,
            min_arrow_px: 1.0,
            matched: Rgb([255, 221, 0]),
            inferred: Rgb([255, 255, 255]),
            missing: Rgb([255, 48, 48]),
            outline: Rgb([0, 0, 0]),
            text: Rgb([235, 235, 235]),
            warning: Rgb([255, 120, 100]),
            band: Rgb([16, 16, 20]),
            contact: Rgb([0, 230, 255]),
            scale: None,
        }
    }
}

/// One line of text in the band: pieces of text, each with its colour.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PanelLine {
    /// The pieces, left to right.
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

/// How lines are set in a band: columns of [`PANEL_CHARS`] characters, filled top to bottom,
/// then left to right. Sizes in px.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BandLayout {
    /// The font's metrics at the band's size.
    pub metrics: TextMetrics,
    /// Margin around the text, px.
    pub padding: f32,
    /// Width of one column including the gap after it, px.
    pub column_px: f32,
    /// Columns side by side.
    pub columns: usize,
    /// Lines per column.
    pub rows: usize,
    /// Height of the band, px.
    pub height: u32,
}

/// The widest line, in characters; longer lines are clipped at their column's edge.
pub const PANEL_CHARS: usize = 20;
/// Most lines one sensor's part of the band has (the last one only when flags are set); the
/// band is always sized for this many, so every frame of a sequence has the same size.
pub const FRAME_PANEL_MAX_LINES: usize = 10;

/// One sensor's input to [`Annotator::annotate_pair`]: its frame, its features and the name
/// shown for it.
#[derive(Clone, Copy, Debug)]
pub struct SensorView<'a> {
    /// The camera frame.
    pub image: &'a RgbImage,
    /// Its features.
    pub frame: &'a TactileFrame,
    /// The name shown in the band (the file name).
    pub name: &'a str,
}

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

/// `name` cut to `chars` characters, keeping its end (the frame number) behind an ellipsis.
fn fit_name(name: &str, chars: usize) -> String {
    let n = name.chars().count();
    if n <= chars {
        return name.to_string();
    }
    let tail: String = name.chars().skip(n - (chars - 1)).collect();
    format!("\u{2026}{tail}")
}

impl Annotator {
    /// An annotator; the arrow scale must be a positive number.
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

    /// The style it draws with.
    pub fn style(&self) -> &AnnotateStyle {
        &self.style
    }

    /// Stroke width for a frame of this height, px (1.5 px at 240 px, growing with the image).
    fn stroke_px(frame_height: u32) -> f32 {
        (frame_height as f32 / 160.0).clamp(1.2, 4.0)
    }

    /// Font size for a frame of this height, px (11 px at 240 px).
    fn font_px(frame_height: u32) -> f32 {
        (frame_height as f32 / 22.0).clamp(10.0, 28.0).round()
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

    /// Draws the arrows (dots for matched markers too still for one, crosses or rings for
    /// missing markers) of `frame` onto `img`, the
    /// sensor's frame itself; strokes are clipped to it.
    pub fn draw_markers(&self, img: &mut RgbImage, frame: &TactileFrame) {
        let width = Self::stroke_px(img.height());
        // Missing first, then inferred, then matched: the trusted arrows end on top.
        for pass in [
            MarkerState::Missing,
            MarkerState::Inferred,
            MarkerState::Matched,
        ] {
            let pen = ArrowPen {
                color: self.state_color(pass),
                width,
                outline_color: self.style.outline,
                outline: OUTLINE_PX,
                outline_alpha: 1.0,
            };
            for m in frame.markers.iter().filter(|m| m.state == pass) {
                let (from, to) = self.arrow_ends(m);
                let len = (to[0] - from[0]).hypot(to[1] - from[1]);
                if len >= self.style.min_arrow_px {
                    draw_arrow(img, from, to, &pen);
                } else if pass == MarkerState::Matched {
                    draw_dot(img, m.position_px, DOT_RADIUS_STROKES * width, &pen);
                }
                if pass == MarkerState::Missing {
                    let r = 1.5 * width + 1.0;
                    let c = Self::inside(img, m.position_px, r + 0.5 * width + pen.outline);
                    if m.edge {
                        draw_ring(img, c, r, &pen);
                    } else {
                        draw_cross(img, c, r, &pen);
                    }
                }
            }
        }
    }

    /// The colour of `frame`'s contact outline: red on gross slip, orange on partial slip,
    /// else [`AnnotateStyle::contact`]; `None` when the frame is not in contact or its mask has
    /// no ellipse.
    pub fn contact_color(&self, frame: &TactileFrame) -> Option<Rgb<u8>> {
        let c = &frame.contact;
        if !c.in_contact || c.centroid_px.is_none() || c.axes_px.is_none() {
            return None;
        }
        Some(if c.gross_slip {
            self.style.missing
        } else if c.partial_slip {
            self.style.warning
        } else {
            self.style.contact
        })
    }

    /// Draws the outline of `frame`'s contact ellipse onto `img` (see [`Self::contact_color`]);
    /// nothing when the frame is not in contact.
    pub fn draw_contact(&self, img: &mut RgbImage, frame: &TactileFrame) {
        let Some(color) = self.contact_color(frame) else {
            return;
        };
        let c = &frame.contact;
        let (Some(centre), Some(axes)) = (c.centroid_px, c.axes_px) else {
            return;
        };
        let pen = ArrowPen {
            color,
            width: Self::stroke_px(img.height()),
            outline_color: self.style.outline,
            outline: OUTLINE_PX,
            outline_alpha: 1.0,
        };
        // The orientation is counter-clockwise in the sensor frame (z up); the image's y axis
        // points down, so the image angle is its negative. A round mask has none.
        let angle = -c.orientation_rad.unwrap_or(0.0);
        // A mask a cell wide still shows as a ring of a stroke's size.
        let min = pen.width;
        draw_ellipse(
            img,
            centre,
            [axes[0].max(min), axes[1].max(min)],
            angle,
            &pen,
        );
    }

    /// `p` moved into `img` so that a shape reaching `reach` px around it is not cut by the
    /// frame's edge (a missing marker's prediction is often at or beyond the edge).
    fn inside(img: &RgbImage, p: [f32; 2], reach: f32) -> [f32; 2] {
        let clamp = |v: f32, size: u32| {
            let hi = size as f32 - 1.0 - reach;
            if hi < reach {
                v
            } else {
                v.clamp(reach, hi)
            }
        };
        [clamp(p[0], img.width()), clamp(p[1], img.height())]
    }

    /// The band lines of one sensor's frame, `name` (the file name) first.
    pub fn frame_panel_lines(&self, frame: &TactileFrame, name: &str) -> Vec<PanelLine> {
        let st = &self.style;
        let t = st.text;
        let backend = frame.backend.map(|b| b.as_str()).unwrap_or("-");
        let disp = match (frame.mean_displacement_px, &st.scale) {
            (Some(d), Some(s)) => {
                let [dx, dz] = s.vec_to_mm(d);
                format!("{dx:+.3},{dz:+.3}mm")
            }
            (Some([dx, dz]), None) => format!("{dx:+.2},{dz:+.2}px"),
            (None, _) => "n/a".into(),
        };
        let mut lines = vec![
            PanelLine::new().push(fit_name(name, PANEL_CHARS), t),
            PanelLine::new().push(format!("{backend} {:.1} ms", frame.timings.total_ms), t),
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
            PanelLine::new().push(format!("arrows x{:.2}", st.arrow_scale), t),
            self.contact_line(frame),
        ];
        let flags = frame.flags.names();
        if !flags.is_empty() {
            lines.push(PanelLine::new().push(format!("! {}", flags.join(" ")), st.warning));
        }
        lines
    }

    /// The contact line of the band: `touch AREApx2` (px^2) in the outline's colour, then
    /// `SLIP` (gross slip) or `part` (partial slip); `no contact` otherwise.
    pub fn contact_line(&self, frame: &TactileFrame) -> PanelLine {
        let st = &self.style;
        let c = &frame.contact;
        let Some(color) = self.contact_color(frame) else {
            return PanelLine::new().push("no contact", st.text);
        };
        let line = PanelLine::new()
            .push("touch ", color)
            .push(format!("{:.0}px2", c.area_px2), st.text);
        if c.gross_slip {
            line.push(" SLIP", st.missing)
        } else if c.partial_slip {
            line.push(" part", st.warning)
        } else {
            line
        }
    }

    /// The one line of a sensor pair: Diff (px, and mm with a scale) and the combined Curl,
    /// the mean of the two sensors' curls (the right one mirrored when `mirror_right`).
    pub fn pair_panel_line(&self, pair: &PairFeatures, mirror_right: bool) -> PanelLine {
        let t = self.style.text;
        let mut diff = format!("{} px", signed(pair.diff_px, 3));
        if let Some(s) = &self.style.scale {
            diff.push_str(&format!(" ({} mm)", signed(s.diff_mm(pair), 4)));
        }
        PanelLine::new()
            .push("Diff ", t)
            .push(diff, t)
            .push("  Curl ", t)
            .push(signed(pair.curl, 4), t)
            .push(
                if mirror_right {
                    " mean(L, R mirrored)"
                } else {
                    " mean(L, R)"
                },
                t,
            )
    }

    /// How `lines` lines are set in a band `width` px wide under a frame `frame_height` px high
    /// (the font grows with the frame).
    pub fn band_layout(&self, width: u32, frame_height: u32, lines: usize) -> BandLayout {
        let metrics = self.font.metrics(Self::font_px(frame_height));
        let padding = (metrics.px * 0.4).round();
        let gap = 2.0 * metrics.advance;
        let column_px = PANEL_CHARS as f32 * metrics.advance + gap;
        let usable = width as f32 - 2.0 * padding + gap;
        let columns = ((usable / column_px).floor() as usize).max(1);
        let rows = lines.div_ceil(columns).max(1);
        let height = (rows as f32 * metrics.line_height + 2.0 * padding).ceil() as u32;
        BandLayout {
            metrics,
            padding,
            column_px,
            columns,
            rows,
            height,
        }
    }

    /// Height of the band [`Annotator::annotate`] adds under a frame of `(width, height)` px.
    pub fn frame_band_height(&self, frame: (u32, u32)) -> u32 {
        self.band_layout(frame.0, frame.1, FRAME_PANEL_MAX_LINES)
            .height
    }

    /// Fills `region` with the band colour and sets `lines` in it as `layout` says.
    fn draw_band(
        &self,
        img: &mut RgbImage,
        region: Rect,
        layout: &BandLayout,
        lines: &[PanelLine],
    ) {
        shade_rect(img, region, self.style.band, 1.0);
        let m = layout.metrics;
        let col_text = PANEL_CHARS as f32 * m.advance;
        for (i, line) in lines.iter().enumerate() {
            let (col, row) = (i / layout.rows, i % layout.rows);
            if col >= layout.columns {
                break;
            }
            let x0 = region.x as f32 + layout.padding + col as f32 * layout.column_px;
            let right = (x0 + col_text).min((region.x + region.width) as f32);
            let baseline = region.y as f32 + layout.padding + m.ascent + row as f32 * m.line_height;
            self.draw_line(img, line, [x0, baseline.round()], m.px, right);
        }
    }

    fn draw_line(&self, img: &mut RgbImage, line: &PanelLine, at: [f32; 2], px: f32, right: f32) {
        let mut x = at[0];
        for (text, color) in &line.pieces {
            x = self.font.draw(img, text, [x, at[1]], px, *color, right);
        }
    }

    /// One sensor: the frame with its arrows, and the band of its features (named `name`)
    /// under it. The result is `input.width()` wide and `input.height() +
    /// frame_band_height(input.dimensions())` high.
    pub fn annotate(&self, input: &RgbImage, frame: &TactileFrame, name: &str) -> RgbImage {
        let (w, h) = input.dimensions();
        let layout = self.band_layout(w, h, FRAME_PANEL_MAX_LINES);
        let mut img = RgbImage::new(w, h + layout.height);
        let mut drawn = input.clone();
        self.draw_contact(&mut drawn, frame);
        self.draw_markers(&mut drawn, frame);
        image::imageops::replace(&mut img, &drawn, 0, 0);
        let band = Rect {
            x: 0,
            y: h,
            width: w,
            height: layout.height,
        };
        self.draw_band(
            &mut img,
            band,
            &layout,
            &self.frame_panel_lines(frame, name),
        );
        img
    }

    /// The band lines of a height panel.
    pub fn height_panel_lines(&self, view: &HeightView<'_>) -> Vec<PanelLine> {
        let t = self.style.text;
        vec![
            PanelLine::new().push("height (mm, in)", t),
            PanelLine::new().push(format!("max {:.3}", view.max_height_mm), t),
            PanelLine::new().push(format!("contact {} px", view.contact_px), t),
            PanelLine::new().push(format!("scale 0-{:.3}", view.full_scale_mm), t),
        ]
    }

    /// [`Annotator::annotate`] with the frame's height map beside it: the annotated frame and
    /// its band on the left, the height panel ([`height_picture`], the frame's size) on the
    /// right with its band under it (largest height, contact pixels, and the colour bar from 0
    /// to the full scale). The result is `2 * input.width()` wide and as high as
    /// [`Annotator::annotate`]'s. `None` when the map does not fit the frame.
    pub fn annotate_with_height(
        &self,
        input: &RgbImage,
        frame: &TactileFrame,
        name: &str,
        view: &HeightView<'_>,
    ) -> Option<RgbImage> {
        let (w, h) = input.dimensions();
        let panel = height_picture(view, w, h)?;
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
        // The colour bar, 0.6 of a line high: in the first column's next free row when the
        // lines leave one, else in the first row of the columns the lines leave free.
        let m = layout.metrics;
        let pad = layout.padding as u32;
        let used_columns = lines.len().div_ceil(layout.rows);
        let (row, x0) = if lines.len() < layout.rows {
            (lines.len(), 0)
        } else if used_columns < layout.columns {
            (0, (used_columns as f32 * layout.column_px).round() as u32)
        } else {
            (usize::MAX, 0)
        };
        let bar = Rect {
            x: band.x + pad + x0,
            y: band.y
                + (layout.padding + row.min(layout.rows) as f32 * m.line_height).round() as u32,
            width: band.width.saturating_sub(2 * pad + x0),
            height: (0.6 * m.line_height).round().max(2.0) as u32,
        };
        if row < layout.rows && bar.y + bar.height <= img.height() {
            draw_colour_bar(&mut img, bar);
        }
        Some(img)
    }

    /// The regions of the left and right frames in a side-by-side canvas.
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

    /// Two sensors side by side (left frame, then right frame; black below the shorter one),
    /// each with its arrows and its part of the band under the frames, and a last band line
    /// with Diff and the combined Curl across the whole width.
    pub fn annotate_pair(
        &self,
        left: SensorView<'_>,
        right: SensorView<'_>,
        pair: &PairFeatures,
        mirror_right: bool,
    ) -> RgbImage {
        let (lr, rr) = Self::pair_regions(left.image.dimensions(), right.image.dimensions());
        let frames_h = lr.height.max(rr.height);
        let ll = self.band_layout(lr.width, frames_h, FRAME_PANEL_MAX_LINES);
        let rl = self.band_layout(rr.width, frames_h, FRAME_PANEL_MAX_LINES);
        let sensors_h = ll.height.max(rl.height);
        let width = lr.width + rr.width;
        let pl = self.band_layout(width, frames_h, 1);
        let mut img = RgbImage::new(width, frames_h + sensors_h + pl.height);
        // Arrows are clipped to their own frame: draw each into its own image first.
        for (view, region) in [(&left, lr), (&right, rr)] {
            let mut drawn = view.image.clone();
            self.draw_contact(&mut drawn, view.frame);
            self.draw_markers(&mut drawn, view.frame);
            image::imageops::replace(&mut img, &drawn, region.x as i64, 0);
        }
        for (view, region, layout) in [(&left, lr, ll), (&right, rr, rl)] {
            let band = Rect {
                x: region.x,
                y: frames_h,
                width: region.width,
                height: sensors_h,
            };
            let lines = self.frame_panel_lines(view.frame, view.name);
            self.draw_band(&mut img, band, &layout, &lines);
        }
        let pair_band = Rect {
            x: 0,
            y: frames_h + sensors_h,
            width,
            height: pl.height,
        };
        shade_rect(&mut img, pair_band, self.style.band, 1.0);
        let m = pl.metrics;
        self.draw_line(
            &mut img,
            &self.pair_panel_line(pair, mirror_right),
            [
                pl.padding,
                (pair_band.y as f32 + pl.padding + m.ascent).round(),
            ],
            m.px,
            width as f32 - pl.padding,
        );
        img
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tacflow::Marker;

    fn frame_with(d: [f32; 2], state: MarkerState) -> TactileFrame {
        frame_at([150.0, 150.0], d, state)
    }

    fn frame_at(r: [f32; 2], d: [f32; 2], state: MarkerState) -> TactileFrame {
        TactileFrame {
            markers: vec![Marker {
                reference_px: r,
                position_px: [r[0] + d[0], r[1] - d[1]],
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
        let out = a.annotate(&input, &f, "x.png");
        // Along the arrow: the matched colour.
        assert_eq!(*out.get_pixel(158, 138), a.style().matched);
        // Below the reference position (where z-down would have pointed): untouched.
        assert_eq!(out.get_pixel(158, 162), input.get_pixel(158, 162));
    }

    #[test]
    fn the_band_is_under_the_frame_and_covers_none_of_it() {
        let a = Annotator::new(AnnotateStyle::default()).unwrap();
        // A still marker in the top-left corner, where the old panel sat.
        let f = frame_at([12.0, 12.0], [0.05, -0.04], MarkerState::Matched);
        let input = RgbImage::from_pixel(320, 240, Rgb([90, 60, 120]));
        let out = a.annotate(&input, &f, "frame_0000.png");
        let band = a.frame_band_height((320, 240));
        assert_eq!(out.dimensions(), (320, 240 + band));
        // 9 lines in two columns of 20 characters at 11 px: 5 rows.
        let layout = a.band_layout(320, 240, FRAME_PANEL_MAX_LINES);
        assert_eq!((layout.columns, layout.rows), (2, 5), "{layout:?}");
        assert!(band < 90, "band {band} px");
        // Only the still marker's dot is drawn on the frame.
        let dot_reach = 8.0;
        for (x, y, p) in out.enumerate_pixels() {
            let near_dot = (x as f32 - 12.05).hypot(y as f32 - 12.04) < dot_reach;
            if y < 240 && !near_dot {
                assert_eq!(p, input.get_pixel(x, y), "frame pixel {x},{y} changed");
            }
        }
        assert_eq!(*out.get_pixel(12, 12), a.style().matched, "no dot");
        let lit = (240..240 + band)
            .flat_map(|y| (0..320).map(move |x| (x, y)))
            .filter(|&(x, y)| out.get_pixel(x, y).0[0] > 150)
            .count();
        assert!(lit > 400, "the band holds no text ({lit} px)");
    }

    #[test]
    fn a_matched_marker_too_still_for_an_arrow_gets_a_dot_and_an_edge_marker_a_ring() {
        let a = Annotator::new(AnnotateStyle::default()).unwrap();
        let input = RgbImage::from_pixel(320, 240, Rgb([90, 60, 120]));
        // 0.06 px x 8: under the shortest arrow.
        let still = frame_with([0.06, 0.0], MarkerState::Matched);
        let out = a.annotate(&input, &still, "x.png");
        assert_eq!(*out.get_pixel(150, 150), a.style().matched);
        // A still inferred marker gets nothing: its position is an estimate.
        let inferred = frame_with([0.06, 0.0], MarkerState::Inferred);
        let out = a.annotate(&input, &inferred, "x.png");
        assert_eq!(out.get_pixel(150, 150), input.get_pixel(150, 150));
        // Missing: a torn marker's cross covers its centre; an edge marker's ring leaves it.
        let mut torn = frame_with([0.0, 0.0], MarkerState::Missing);
        let cross = a.annotate(&input, &torn, "x.png");
        torn.markers[0].edge = true;
        let ring = a.annotate(&input, &torn, "x.png");
        assert_eq!(*cross.get_pixel(150, 150), a.style().missing);
        assert_eq!(ring.get_pixel(150, 150), input.get_pixel(150, 150));
        let red = |img: &RgbImage| img.pixels().filter(|p| **p == a.style().missing).count();
        assert!(red(&ring) > 8, "no ring: {} px", red(&ring));
    }

    #[test]
    fn missing_markers_get_a_whole_cross_inside_the_frame() {
        let a = Annotator::new(AnnotateStyle::default()).unwrap();
        let mut f = frame_with([0.0, 0.0], MarkerState::Missing);
        f.matched = 0;
        f.missing = 1;
        let input = RgbImage::from_pixel(320, 240, Rgb([90, 60, 120]));
        let out = a.annotate(&input, &f, "x.png");
        assert_eq!(*out.get_pixel(150, 150), a.style().missing);
        // A prediction on the top edge: the cross is moved down, whole, not cut in half.
        let mut g = frame_at([100.0, 0.0], [0.0, 0.0], MarkerState::Missing);
        g.matched = 0;
        let out = a.annotate(&input, &g, "x.png");
        let red: Vec<(u32, u32)> = (0..240)
            .flat_map(|y| (0..320).map(move |x| (x, y)))
            .filter(|&(x, y)| *out.get_pixel(x, y) == a.style().missing)
            .collect();
        assert!(!red.is_empty());
        let top = red.iter().map(|p| p.1).min().unwrap();
        let bottom = red.iter().map(|p| p.1).max().unwrap();
        assert!(top >= 1, "the cross touches the edge at row {top}");
        // Symmetric about its centre: as far above the centre as below.
        let centre = (top + bottom) as f32 / 2.0;
        assert!(centre > 3.0, "centre row {centre}");
    }

    #[test]
    fn outlines_are_opaque_so_arrows_read_on_a_gel_of_their_own_colour() {
        let a = Annotator::new(AnnotateStyle::default()).unwrap();
        for state in [
            MarkerState::Matched,
            MarkerState::Inferred,
            MarkerState::Missing,
        ] {
            let colour = a.state_color(state);
            let input = RgbImage::from_pixel(320, 240, colour);
            let f = frame_with([3.0, 0.0], state);
            let out = a.annotate(&input, &f, "x.png");
            // Beside the shaft (y 150 +- 2): the outline, black, on a gel of the arrow's colour.
            let dark = (145..156)
                .filter(|&y| out.get_pixel(160, y).0.iter().all(|&c| c < 80))
                .count();
            assert!(dark >= 2, "{state:?}: {dark} outline px");
        }
    }

    #[test]
    fn panel_shows_the_name_numbers_scale_and_flags() {
        let style = AnnotateStyle {
            arrow_scale: 2.5,
            ..AnnotateStyle::default()
        };
        let a = Annotator::new(style).unwrap();
        let mut f = frame_with([1.0, 2.0], MarkerState::Matched);
        f.index = 12;
        f.curl = Some(-0.0125);
        f.divergence = None;
        f.mean_displacement_px = Some([1.0, 2.0]);
        f.flags.low_match = true;
        let text: Vec<String> = a
            .frame_panel_lines(&f, "frame_0012.png")
            .iter()
            .map(|l| l.text())
            .collect();
        assert_eq!(text[0], "frame_0012.png");
        assert_eq!(text[2], "Curl -0.0125");
        assert_eq!(text[3], "Div  n/a");
        assert_eq!(text[4], "disp +1.00,+2.00px");
        assert_eq!(text[5], "matched 1/1");
        assert_eq!(text[7], "arrows x2.50");
        assert_eq!(text.last().unwrap(), "! low_match");
        assert!(text.len() <= FRAME_PANEL_MAX_LINES);
        assert!(
            text.iter().all(|l| l.chars().count() <= PANEL_CHARS),
            "{text:?}"
        );
        let long = a.frame_panel_lines(&f, "a_very_long_recording_name_0012.png");
        assert_eq!(long[0].text(), "\u{2026}rding_name_0012.png");

        let mm = Annotator::new(AnnotateStyle {
            scale: Some(SensorScale::new(0.05).unwrap()),
            ..AnnotateStyle::default()
        })
        .unwrap();
        assert_eq!(
            mm.frame_panel_lines(&f, "x")[4].text(),
            "disp +0.050,+0.100mm"
        );
        let p = PairFeatures {
            diff_px: Some(1.5),
            curl: Some(0.01),
            ..PairFeatures::default()
        };
        assert_eq!(
            a.pair_panel_line(&p, true).text(),
            "Diff +1.500 px  Curl +0.0100 mean(L, R mirrored)"
        );
        assert_eq!(
            mm.pair_panel_line(&p, false).text(),
            "Diff +1.500 px (+0.0750 mm)  Curl +0.0100 mean(L, R)"
        );
    }

    #[test]
    fn lattice_scale_draws_the_longest_arrow_one_spacing_long() {
        assert!((lattice_arrow_scale(30.6, 15.3) - 2.0).abs() < 1e-6);
        assert_eq!(lattice_arrow_scale(30.6, 0.01), MAX_LATTICE_ARROW_SCALE);
        assert_eq!(lattice_arrow_scale(30.6, 1000.0), MIN_LATTICE_ARROW_SCALE);
        assert_eq!(lattice_arrow_scale(30.6, f32::NAN), MAX_LATTICE_ARROW_SCALE);
        assert_eq!(lattice_arrow_scale(0.0, 3.0), MAX_LATTICE_ARROW_SCALE);
        let mut f = frame_with([3.0, 4.0], MarkerState::Matched);
        let mut other = f.markers[0];
        other.displacement_px = [30.0, 0.0];
        other.state = MarkerState::Inferred;
        f.markers.push(other);
        assert_eq!(longest_displacement_px(&f), Some(5.0));
        assert_eq!(longest_displacement_px(&TactileFrame::default()), None);
    }

    #[test]
    fn pair_canvas_is_side_by_side_with_a_band_under_both() {
        let a = Annotator::new(AnnotateStyle::default()).unwrap();
        let l = RgbImage::from_pixel(200, 150, Rgb([10, 10, 10]));
        let r = RgbImage::from_pixel(180, 160, Rgb([200, 200, 200]));
        let f = TactileFrame::default();
        let view = |image, name| SensorView {
            image,
            frame: &f,
            name,
        };
        let out = a.annotate_pair(
            view(&l, "l.png"),
            view(&r, "r.png"),
            &PairFeatures::default(),
            false,
        );
        assert_eq!(out.width(), 380);
        assert!(out.height() > 160 + 30, "{}", out.height());
        assert_eq!(out.get_pixel(379, 100).0, [200, 200, 200]);
        assert_eq!(out.get_pixel(199, 100).0, [10, 10, 10]);
        // Below the shorter left frame and above the band: black.
        assert_eq!(out.get_pixel(100, 155).0, [0, 0, 0]);
    }

    /// A frame in contact: a 40 x 20 px ellipse at (100, 80), its major axis 0.5 rad
    /// counter-clockwise (sensor frame), no markers.
    fn contact_frame(partial: bool, gross: bool) -> TactileFrame {
        let mut f = TactileFrame::default();
        f.contact.in_contact = true;
        f.contact.area_px2 = 2500.0;
        f.contact.centroid_px = Some([100.0, 80.0]);
        f.contact.axes_px = Some([40.0, 20.0]);
        f.contact.orientation_rad = Some(0.5);
        f.contact.partial_slip = partial;
        f.contact.gross_slip = gross;
        f
    }

    #[test]
    fn the_contact_outline_is_its_ellipse_coloured_by_slip() {
        let a = Annotator::new(AnnotateStyle::default()).unwrap();
        let st = a.style().clone();
        let grey = Rgb([128, 128, 128]);
        for (partial, gross, want) in [
            (false, false, st.contact),
            (true, false, st.warning),
            (true, true, st.missing),
        ] {
            let f = contact_frame(partial, gross);
            let mut img = RgbImage::from_pixel(200, 320, grey);
            a.draw_contact(&mut img, &f);
            // On the curve: the ends of the major axis, 0.5 rad counter-clockwise as displayed
            // (image y down: the end right of the centre is above it), and of the minor axis.
            let (s, c) = 0.5f32.sin_cos();
            for p in [
                [100.0 + 40.0 * c, 80.0 - 40.0 * s],
                [100.0 - 40.0 * c, 80.0 + 40.0 * s],
                [100.0 + 20.0 * s, 80.0 + 20.0 * c],
            ] {
                assert!(has_near(&img, p, want), "at {p:?}, slip {partial} {gross}");
            }
            // Inside, and on the unrotated ellipse's major-axis end, the frame is untouched.
            assert_eq!(*img.get_pixel(100, 80), grey);
            assert_eq!(*img.get_pixel(140, 80), grey);
        }
        // Not in contact: nothing drawn, and the band says so.
        let mut f = contact_frame(false, false);
        f.contact.in_contact = false;
        let mut img = RgbImage::from_pixel(200, 320, grey);
        a.draw_contact(&mut img, &f);
        assert!(img.pixels().all(|p| *p == grey));
        assert_eq!(a.contact_line(&f).text(), "no contact");
    }

    #[test]
    fn the_band_gives_the_contact_area_and_marks_slip() {
        let a = Annotator::new(AnnotateStyle::default()).unwrap();
        let st = a.style().clone();
        let line = a.contact_line(&contact_frame(false, false));
        assert_eq!(line.text(), "touch 2500px2");
        let line = a.contact_line(&contact_frame(true, false));
        assert_eq!(line.text(), "touch 2500px2 part");
        assert_eq!(line.pieces.last().unwrap().1, st.warning);
        let line = a.contact_line(&contact_frame(true, true));
        assert_eq!(line.text(), "touch 2500px2 SLIP");
        assert_eq!(line.pieces.last().unwrap().1, st.missing);
        let mut f = contact_frame(true, true);
        f.contact.area_px2 = 76800.0;
        f.flags.low_match = true;
        let lines = a.frame_panel_lines(&f, "a_long_frame_name_0012.png");
        assert!(lines.len() <= FRAME_PANEL_MAX_LINES);
        assert!(lines
            .iter()
            .all(|l| l.text().chars().count() <= PANEL_CHARS));
        // The whole picture: the outline is drawn into the frame, nothing into the band.
        let input = RgbImage::from_pixel(200, 320, Rgb([128, 128, 128]));
        let pic = a.annotate(&input, &contact_frame(false, false), "x");
        let (s, c) = 0.5f32.sin_cos();
        assert!(has_near(
            &pic,
            [100.0 + 40.0 * c, 80.0 - 40.0 * s],
            st.contact
        ));
    }

    /// Whether a pixel within 1 px of `p` has exactly `color` (the stroke's core).
    fn has_near(img: &RgbImage, p: [f32; 2], color: Rgb<u8>) -> bool {
        let (x, y) = (p[0].round() as i64, p[1].round() as i64);
        (-1..=1)
            .any(|dy| (-1..=1).any(|dx| *img.get_pixel((x + dx) as u32, (y + dy) as u32) == color))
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
