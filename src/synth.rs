//! Synthetic GelSight-like frames and known warps, for samples, tests and the simulator.
//!
//! Two tools live here:
//! - [`warp`] resamples a real frame through a known map (translation, rotation, dilation,
//!   any field) with bilinear interpolation, giving frames whose true displacement is known.
//! - [`SyntheticGel`] renders a gel from scratch: coloured, uneven illumination, blurred dark
//!   dots (square, hexagonal or random [`Layout`]; even or uneven sizes; some worn off) moved by
//!   a displacement field, gel texture and sensor noise. It is deterministic for a seed.

use image::{Rgb, RgbImage};

/// Resamples `src` so that a point at `p` in `src` appears at `forward(p)`: the output pixel `q`
/// takes the bilinear sample of `src` at `inverse(q)`. Samples outside the frame clamp to its edge.
pub fn warp(src: &RgbImage, inverse: impl Fn(f64, f64) -> (f64, f64)) -> RgbImage {
    let (w, h) = src.dimensions();
    let mut out = RgbImage::new(w, h);
    for (x, y, px) in out.enumerate_pixels_mut() {
        let (sx, sy) = inverse(x as f64, y as f64);
        *px = bilinear(src, sx, sy);
    }
    out
}

/// Bilinear sample with clamped edges; pixel centres at integer coordinates.
pub fn bilinear(src: &RgbImage, x: f64, y: f64) -> Rgb<u8> {
    let (w, h) = src.dimensions();
    let x = x.clamp(0.0, (w - 1) as f64);
    let y = y.clamp(0.0, (h - 1) as f64);
    let (x0, y0) = (x.floor() as u32, y.floor() as u32);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let mut o = [0u8; 3];
    for (c, oc) in o.iter_mut().enumerate() {
        let v00 = src.get_pixel(x0, y0)[c] as f64;
        let v10 = src.get_pixel(x1, y0)[c] as f64;
        let v01 = src.get_pixel(x0, y1)[c] as f64;
        let v11 = src.get_pixel(x1, y1)[c] as f64;
        let v = (v00 * (1.0 - fx) + v10 * fx) * (1.0 - fy) + (v01 * (1.0 - fx) + v11 * fx) * fy;
        *oc = v.round().clamp(0.0, 255.0) as u8;
    }
    Rgb(o)
}

/// An affine map q = A p + b in image coordinates (x right, y down), A row-major.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AffineMap {
    /// The linear part, row-major `[a11, a12, a21, a22]` (image axes).
    pub a: [f64; 4],
    /// The translation, px.
    pub b: [f64; 2],
}

impl AffineMap {
    /// A translation by (dx, dy) image px.
    pub fn translation(dx: f64, dy: f64) -> Self {
        Self {
            a: [1.0, 0.0, 0.0, 1.0],
            b: [dx, dy],
        }
    }

    /// A rotation by `theta` rad, counter-clockwise as displayed (z up), about (cx, cy).
    pub fn rotation(theta: f64, cx: f64, cy: f64) -> Self {
        let (s, c) = theta.sin_cos();
        // With y pointing down, a counter-clockwise turn on screen is x' = c x + s y, y' = -s x + c y.
        let a = [c, s, -s, c];
        Self::about(a, cx, cy)
    }

    /// A uniform dilation by factor (1 + s) about (cx, cy).
    pub fn dilation(s: f64, cx: f64, cy: f64) -> Self {
        Self::about([1.0 + s, 0.0, 0.0, 1.0 + s], cx, cy)
    }

    fn about(a: [f64; 4], cx: f64, cy: f64) -> Self {
        Self {
            a,
            b: [cx - (a[0] * cx + a[1] * cy), cy - (a[2] * cx + a[3] * cy)],
        }
    }

    /// Maps a point, px.
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        (
            self.a[0] * x + self.a[1] * y + self.b[0],
            self.a[2] * x + self.a[3] * y + self.b[1],
        )
    }

    /// The inverse map.
    pub fn inverse(&self) -> Self {
        let [a, b, c, d] = self.a;
        let det = a * d - b * c;
        let ia = [d / det, -b / det, -c / det, a / det];
        Self {
            a: ia,
            b: [
                -(ia[0] * self.b[0] + ia[1] * self.b[1]),
                -(ia[2] * self.b[0] + ia[3] * self.b[1]),
            ],
        }
    }

    /// Warps a frame by this map.
    pub fn warp(&self, src: &RgbImage) -> RgbImage {
        let inv = self.inverse();
        warp(src, |x, y| inv.apply(x, y))
    }
}

/// SplitMix64: a small, good, deterministic generator (no dependency needed).
#[derive(Clone, Debug)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-12);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// How the marker dots of a [`SyntheticGel`] are laid out.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Layout {
    /// `rows` x `cols` on a square lattice of pitch `spacing`.
    #[default]
    Square,
    /// A hexagonal lattice of pitch `spacing` (rows `spacing * sqrt(3) / 2` apart, every other
    /// row shifted by half a pitch) over the square layout's extent.
    Hex,
    /// As many dots as the square layout, placed at random over its extent, no two closer than
    /// [`RANDOM_MIN_DISTANCE_SPACINGS`] `spacing` (hand-made gels).
    Random,
}

/// Smallest distance between two dots of the random layout, in `spacing`s: as dense as random
/// placement reaches without many retries (about 0.4 of the plane covered by the exclusion
/// discs, below the 0.55 at which random sequential placement jams).
pub const RANDOM_MIN_DISTANCE_SPACINGS: f64 = 0.7;

/// One dot of a synthetic gel in the reference state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GelDot {
    /// Centre, image px.
    pub position: [f64; 2],
    /// Radius, px.
    pub radius: f64,
    /// False for a dot that wore off: it is not drawn.
    pub drawn: bool,
}

/// A synthetic GelSight-like gel.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticGel {
    /// Frame width, px.
    pub width: u32,
    /// Frame height, px.
    pub height: u32,
    /// Lattice spacing, px.
    pub spacing: f64,
    /// Dot radius, px (the dot edge is blurred over about 1.5 px); the median radius when the
    /// sizes vary.
    pub dot_radius: f64,
    /// Top-left lattice point, px.
    pub origin: [f64; 2],
    /// Lattice rows.
    pub rows: u32,
    /// Lattice columns.
    pub cols: u32,
    /// Standard deviation of the sensor noise, intensity levels.
    pub noise: f64,
    /// Seed of the noise and texture (and of the dot layout, sizes and wear).
    pub seed: u64,
    /// Where the dots sit.
    pub layout: Layout,
    /// Uneven dots: each dot's area is `dot_radius`'s times a factor uniform in
    /// [1 - spread, 1 + spread] (0 = all alike; below 1).
    pub dot_area_spread: f64,
    /// Fraction of dots whose area is instead 2 to 4 times `dot_radius`'s (uniform factor).
    pub large_dot_fraction: f64,
    /// Worn gel: the fraction of dots that are not drawn, chosen at random.
    pub missing_fraction: f64,
}

impl Default for SyntheticGel {
    /// A GelSight Mini-like 320 x 240 gel with 7 x 9 markers.
    fn default() -> Self {
        Self {
            width: 320,
            height: 240,
            spacing: 34.0,
            dot_radius: 5.0,
            origin: [24.0, 18.0],
            rows: 7,
            cols: 9,
            noise: 2.0,
            seed: 7,
            layout: Layout::Square,
            dot_area_spread: 0.0,
            large_dot_fraction: 0.0,
            missing_fraction: 0.0,
        }
    }
}

impl SyntheticGel {
    /// Every dot of the gel (drawn or worn off), reference state, row-major for the lattices.
    /// Deterministic for a seed; the layout, sizes and wear use their own random streams, so
    /// changing one leaves the others alone.
    pub fn dots(&self) -> Vec<GelDot> {
        let (x0, y0) = (self.origin[0], self.origin[1]);
        let (x1, y1) = (
            x0 + (self.cols.max(1) - 1) as f64 * self.spacing,
            y0 + (self.rows.max(1) - 1) as f64 * self.spacing,
        );
        let mut pos: Vec<[f64; 2]> = Vec::new();
        match self.layout {
            Layout::Square => {
                for r in 0..self.rows {
                    for c in 0..self.cols {
                        pos.push([x0 + c as f64 * self.spacing, y0 + r as f64 * self.spacing]);
                    }
                }
            }
            Layout::Hex => {
                let pitch_y = self.spacing * 3f64.sqrt() / 2.0;
                let rows = ((y1 - y0) / pitch_y + 1e-9).floor() as u32 + 1;
                for r in 0..rows {
                    let shift = if r % 2 == 1 { 0.5 * self.spacing } else { 0.0 };
                    let mut x = x0 + shift;
                    while x <= x1 + 1e-9 {
                        pos.push([x, y0 + r as f64 * pitch_y]);
                        x += self.spacing;
                    }
                }
            }
            Layout::Random => {
                let want = (self.rows * self.cols) as usize;
                let min_d2 = (RANDOM_MIN_DISTANCE_SPACINGS * self.spacing).powi(2);
                let mut rng = SplitMix64(self.seed ^ 0x6c61_796f_7574);
                let mut tries = 0;
                while pos.len() < want && tries < 1000 * want {
                    tries += 1;
                    let p = [
                        x0 + rng.uniform() * (x1 - x0),
                        y0 + rng.uniform() * (y1 - y0),
                    ];
                    if pos
                        .iter()
                        .all(|q| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) >= min_d2)
                    {
                        pos.push(p);
                    }
                }
            }
        }
        let mut size_rng = SplitMix64(self.seed ^ 0x7369_7a65);
        let mut wear_rng = SplitMix64(self.seed ^ 0x7765_6172);
        let n = pos.len();
        // Exactly round(missing_fraction * n) dots wear off: the first ones of a seeded shuffle.
        let mut order: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = (wear_rng.next_u64() % (i as u64 + 1)) as usize;
            order.swap(i, j);
        }
        let missing = ((self.missing_fraction.clamp(0.0, 1.0) * n as f64).round() as usize).min(n);
        let mut drawn = vec![true; n];
        for &i in &order[..missing] {
            drawn[i] = false;
        }
        pos.into_iter()
            .zip(drawn)
            .map(|(position, drawn)| {
                let large = size_rng.uniform() < self.large_dot_fraction;
                let u = size_rng.uniform();
                let area_factor = if large {
                    2.0 + 2.0 * u
                } else {
                    1.0 + self.dot_area_spread * (2.0 * u - 1.0)
                };
                GelDot {
                    position,
                    radius: self.dot_radius * area_factor.max(0.01).sqrt(),
                    drawn,
                }
            })
            .collect()
    }

    /// Reference positions of the drawn markers, image px (row-major for the lattices).
    pub fn lattice(&self) -> Vec<[f64; 2]> {
        self.dots()
            .into_iter()
            .filter(|d| d.drawn)
            .map(|d| d.position)
            .collect()
    }

    /// Renders the gel with each drawn marker at `position + displacement(position)` (image px).
    /// `frame` varies the noise from frame to frame.
    pub fn render(&self, frame: u64, displacement: impl Fn(f64, f64) -> (f64, f64)) -> RgbImage {
        self.render_pressed(frame, displacement, |_, _| [0.0; 3])
    }

    /// [`SyntheticGel::render`] with a shading change: `shading(x, y)` intensity levels added
    /// to the gel's R, G and B at image point (x, y) (not on the dots, which stay dark), as a
    /// pressed object changes the light the gel reflects. [`Press::render`] draws a press.
    pub fn render_pressed(
        &self,
        frame: u64,
        displacement: impl Fn(f64, f64) -> (f64, f64),
        shading: impl Fn(f64, f64) -> [f64; 3],
    ) -> RgbImage {
        let (w, h) = (self.width as f64, self.height as f64);
        let dots: Vec<([f64; 2], f64)> = self
            .dots()
            .into_iter()
            .filter(|d| d.drawn)
            .map(|d| {
                let p = d.position;
                let (dx, dy) = displacement(p[0], p[1]);
                ([p[0] + dx, p[1] + dy], d.radius)
            })
            .collect();
        // Grid cells at least as large as a dot's reach, so the 3 x 3 cells around a pixel hold
        // every dot that can cover it.
        let reach = dots.iter().map(|d| d.1 + 1.5).fold(0.0f64, f64::max);
        let cell = self.spacing.max(reach).max(1.0);
        let gx = (w / cell).ceil() as usize + 1;
        let gy = (h / cell).ceil() as usize + 1;
        let mut grid: Vec<Vec<usize>> = vec![Vec::new(); gx * gy];
        for (i, (d, _)) in dots.iter().enumerate() {
            let cx = (d[0] / cell).floor().clamp(0.0, (gx - 1) as f64) as usize;
            let cy = (d[1] / cell).floor().clamp(0.0, (gy - 1) as f64) as usize;
            grid[cy * gx + cx].push(i);
        }
        let mut rng = SplitMix64(self.seed.wrapping_mul(0x1000_0001).wrapping_add(frame));
        let mut img = RgbImage::new(self.width, self.height);
        for (x, y, px) in img.enumerate_pixels_mut() {
            let (xf, yf) = (x as f64, y as f64);
            let (u, v) = (xf / w, yf / h);
            // Uneven coloured illumination: a purple centre, blue-green edges, a vignette.
            let r2 = (u - 0.55).powi(2) + (v - 0.5).powi(2);
            let vignette = 1.0 - 0.8 * r2;
            let base = [
                (90.0 + 80.0 * (-r2 * 6.0).exp()) * vignette,
                (120.0 + 30.0 * v - 40.0 * (-r2 * 6.0).exp()) * vignette,
                (150.0 + 40.0 * u) * vignette,
            ];
            // Gel texture: faint ripples.
            let ripple = 3.0 * ((xf * 0.37 + yf * 0.11).sin() * (yf * 0.23 - xf * 0.05).cos());
            // Darkening by the nearest dots (soft discs).
            let (cx, cy) = ((xf / cell) as isize, (yf / cell) as isize);
            let mut cover = 0.0f64;
            for gyi in (cy - 1).max(0)..=(cy + 1).min(gy as isize - 1) {
                for gxi in (cx - 1).max(0)..=(cx + 1).min(gx as isize - 1) {
                    for &i in &grid[gyi as usize * gx + gxi as usize] {
                        let (c, radius) = dots[i];
                        let d = ((xf - c[0]).powi(2) + (yf - c[1]).powi(2)).sqrt();
                        let t = ((radius + 0.75 - d) / 1.5).clamp(0.0, 1.0);
                        cover = cover.max(t * t * (3.0 - 2.0 * t));
                    }
                }
            }
            let dot_level = [25.0, 28.0, 35.0];
            let shade = shading(xf, yf);
            for c in 0..3 {
                let bg = base[c] + ripple + shade[c];
                let val = bg * (1.0 - cover) + dot_level[c] * cover + self.noise * rng.normal();
                px[c] = val.round().clamp(0.0, 255.0) as u8;
            }
        }
        img
    }
}

/// The shape of a synthetic contact, image px (x right, y down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PressedShape {
    /// A disc of `radius` around `centre`.
    Disc {
        /// Centre, px.
        centre: [f64; 2],
        /// Radius, px.
        radius: f64,
    },
    /// An ellipse of semi-axes `axes` (major, minor) around `centre`, its major axis at
    /// `angle` rad counter-clockwise from +x as displayed (the sensor frame's sense).
    Ellipse {
        /// Centre, px.
        centre: [f64; 2],
        /// Semi-axes, major then minor, px.
        axes: [f64; 2],
        /// Direction of the major axis, rad, counter-clockwise as displayed.
        angle: f64,
    },
    /// An annulus between radii `radii` (inner, outer) around `centre` (a cup's rim).
    Ring {
        /// Centre, px.
        centre: [f64; 2],
        /// Inner and outer radius, px.
        radii: [f64; 2],
    },
}

impl PressedShape {
    /// The centre, px.
    pub fn centre(&self) -> [f64; 2] {
        match *self {
            PressedShape::Disc { centre, .. }
            | PressedShape::Ellipse { centre, .. }
            | PressedShape::Ring { centre, .. } => centre,
        }
    }

    /// Area, px^2.
    pub fn area(&self) -> f64 {
        use std::f64::consts::PI;
        match *self {
            PressedShape::Disc { radius, .. } => PI * radius * radius,
            PressedShape::Ellipse { axes, .. } => PI * axes[0] * axes[1],
            PressedShape::Ring { radii, .. } => PI * (radii[1].powi(2) - radii[0].powi(2)),
        }
    }

    /// Where (x, y) lies across the shape: 0 on its middle line (the centre of a disc or an
    /// ellipse, the mid-radius of a ring), 1 on its edge, above 1 outside.
    pub fn depth(&self, x: f64, y: f64) -> f64 {
        let c = self.centre();
        let (dx, dy) = (x - c[0], y - c[1]);
        match *self {
            PressedShape::Disc { radius, .. } => (dx * dx + dy * dy).sqrt() / radius,
            PressedShape::Ellipse { axes, angle, .. } => {
                // Into the ellipse's frame; image y is down, so the angle turns the other way.
                let (s, co) = angle.sin_cos();
                let u = co * dx - s * dy;
                let v = s * dx + co * dy;
                ((u / axes[0]).powi(2) + (v / axes[1]).powi(2)).sqrt()
            }
            PressedShape::Ring { radii, .. } => {
                let r = (dx * dx + dy * dy).sqrt();
                let (mid, half) = (0.5 * (radii[0] + radii[1]), 0.5 * (radii[1] - radii[0]));
                (r - mid).abs() / half
            }
        }
    }

    /// Whether (x, y) is inside.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        self.depth(x, y) <= 1.0
    }
}

/// A synthetic press with partial slip: an object touches the gel on `shape` (where the press
/// began, in the reference's coordinates) and moves by `shift` px (image axes), dragging the
/// gel: the stick core (reference points of depth up to `stick_depth`, see
/// [`PressedShape::depth`]) moves with it, rigidly by `shift`, the slipping annulus around it by
/// less and less out to the edge (a linear fall from `shift` to 0), the gel outside not at all.
/// The frame shows the object's footprint, `shape` moved by `shift`, with the gel's shading
/// changed by `shading` levels (R, G, B) inside it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Press {
    /// Where the object touches.
    pub shape: PressedShape,
    /// Shading change inside, intensity levels (R, G, B).
    pub shading: [f64; 3],
    /// Displacement of the stick core, px, image axes.
    pub shift: [f64; 2],
    /// Depth of the stick core's edge, 0 to 1.
    pub stick_depth: f64,
}

impl Press {
    /// The displacement at reference point (x, y), px, image axes.
    pub fn displacement(&self, x: f64, y: f64) -> (f64, f64) {
        let d = self.shape.depth(x, y);
        let k = if d <= self.stick_depth {
            1.0
        } else if d >= 1.0 {
            0.0
        } else {
            (1.0 - d) / (1.0 - self.stick_depth)
        };
        (k * self.shift[0], k * self.shift[1])
    }

    /// Whether image point (x, y) of the frame lies in the footprint (`shape` moved by
    /// `shift`).
    pub fn in_footprint(&self, x: f64, y: f64) -> bool {
        self.shape.contains(x - self.shift[0], y - self.shift[1])
    }

    /// The footprint's centre in the frame, px.
    pub fn footprint_centre(&self) -> [f64; 2] {
        let c = self.shape.centre();
        [c[0] + self.shift[0], c[1] + self.shift[1]]
    }

    /// The frame of `gel` with this press (frame number `frame` for the noise).
    pub fn render(&self, gel: &SyntheticGel, frame: u64) -> RgbImage {
        let shading = self.shading;
        gel.render_pressed(
            frame,
            |x, y| self.displacement(x, y),
            |x, y| {
                if self.in_footprint(x, y) {
                    shading
                } else {
                    [0.0; 3]
                }
            },
        )
    }

    /// Of the drawn markers now inside the footprint, the fraction whose displacement is within
    /// `tolerance` px of the stick core's (the stick ratio a tracker should report).
    pub fn stick_ratio(&self, gel: &SyntheticGel, tolerance: f64) -> Option<f64> {
        let (mut inside, mut stick) = (0usize, 0usize);
        for dot in gel.dots().into_iter().filter(|d| d.drawn) {
            let [x, y] = dot.position;
            let (dx, dy) = self.displacement(x, y);
            if !self.in_footprint(x + dx, y + dy) {
                continue;
            }
            inside += 1;
            let e = ((dx - self.shift[0]).powi(2) + (dy - self.shift[1]).powi(2)).sqrt();
            stick += (e < tolerance) as usize;
        }
        (inside > 0).then(|| stick as f64 / inside as f64)
    }
}

/// The gel of the pressed-shape sequences (`tacflow synth --press`): 320 x 240, a 20 px square
/// lattice of 16 x 12 dots of 3.5 px radius. A press of 60-95 px holds 30-60 markers, so one
/// marker moves a stick ratio by 0.02-0.03, finer than the 0.05 a tracker is held to.
pub fn pressed_gel() -> SyntheticGel {
    SyntheticGel {
        spacing: 20.0,
        dot_radius: 3.5,
        origin: [10.0, 10.0],
        rows: 12,
        cols: 16,
        ..SyntheticGel::default()
    }
}

/// The pressed shapes of `tacflow synth --press`, on [`pressed_gel`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PressKind {
    /// A disc of 62 px radius.
    Disc,
    /// An ellipse of 95 x 50 px semi-axes, its major axis 0.5 rad counter-clockwise of +x.
    Ellipse,
    /// A ring of 45 to 95 px radius (a cup's rim).
    Ring,
}

/// The shading change inside the presses of [`PressKind::press`], intensity levels (R, G, B):
/// 18 levels RMS, three times the contact threshold that 8 rest frames of [`pressed_gel`]
/// give, as a press tints a gel.
pub const PRESS_SHADING: [f64; 3] = [24.0, -16.0, 12.0];

/// The drag of the presses of [`PressKind::press`] at full shift, px, image axes: 10 px, five
/// times the stick tolerance on [`pressed_gel`] (a slip must spread the markers' motion over
/// more than twice the tolerance to be told from one compromise motion).
pub const PRESS_SHIFT: [f64; 2] = [9.0, -4.5];

impl PressKind {
    /// All of them.
    pub const ALL: [PressKind; 3] = [PressKind::Disc, PressKind::Ellipse, PressKind::Ring];

    /// The name (`disc`, `ellipse`, `ring`).
    pub fn name(self) -> &'static str {
        match self {
            PressKind::Disc => "disc",
            PressKind::Ellipse => "ellipse",
            PressKind::Ring => "ring",
        }
    }

    /// The press at full drag ([`PRESS_SHIFT`]), shading [`PRESS_SHADING`] inside, a stick
    /// core of half the shape's depth (the ring's: 0.4 of its half-width around its mid-radius).
    pub fn press(self) -> Press {
        let (shape, stick_depth) = match self {
            PressKind::Disc => (
                PressedShape::Disc {
                    centre: [150.0, 118.0],
                    radius: 62.0,
                },
                0.5,
            ),
            PressKind::Ellipse => (
                PressedShape::Ellipse {
                    centre: [165.0, 120.0],
                    axes: [95.0, 50.0],
                    angle: 0.5,
                },
                0.5,
            ),
            PressKind::Ring => (
                PressedShape::Ring {
                    centre: [160.0, 120.0],
                    radii: [45.0, 95.0],
                },
                0.4,
            ),
        };
        Press {
            shape,
            shading: PRESS_SHADING,
            shift: PRESS_SHIFT,
            stick_depth,
        }
    }
}

/// What a tracker should report of a [`Press`] frame (see [`Press::truth`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PressTruth {
    /// The footprint's area, px^2.
    pub area_px2: f64,
    /// The footprint's centre (its centroid: the shapes are symmetric), px, image axes.
    pub centroid_px: [f64; 2],
    /// The direction of the footprint's major axis, rad, counter-clockwise from +x as
    /// displayed (sensor frame), in (-pi/2, pi/2]; `None` for a disc or a ring.
    pub orientation_rad: Option<f64>,
    /// [`Press::stick_ratio`] at the tolerance given.
    pub stick_ratio: Option<f64>,
}

impl Press {
    /// Frame `k` (from 0) of a sequence of `frames` in which the drag grows linearly to
    /// `shift`: this press with `(k + 1) / frames` of the shift.
    pub fn ramp(&self, k: u32, frames: u32) -> Press {
        let s = (k + 1) as f64 / frames.max(1) as f64;
        Press {
            shift: [s * self.shift[0], s * self.shift[1]],
            ..*self
        }
    }

    /// The ground truth of this press's frame on `gel`, the stick ratio at `tolerance` px.
    pub fn truth(&self, gel: &SyntheticGel, tolerance: f64) -> PressTruth {
        let orientation_rad = match self.shape {
            PressedShape::Ellipse { axes, angle, .. } if axes[0] != axes[1] => {
                let half = std::f64::consts::FRAC_PI_2;
                // The axis is a line: its angle is taken modulo pi.
                let mut a = angle.rem_euclid(std::f64::consts::PI);
                if a > half {
                    a -= std::f64::consts::PI;
                }
                Some(a)
            }
            _ => None,
        };
        PressTruth {
            area_px2: self.shape.area(),
            centroid_px: self.footprint_centre(),
            orientation_rad,
            stick_ratio: self.stick_ratio(gel, tolerance),
        }
    }
}

/// The displacement field of the bundled synthetic sequence at `frame` of `frames`: a round
/// indenter presses, twists counter-clockwise (as displayed) and slides right, then releases.
/// Returns image-axis displacement (dx, dy) in px at image point (x, y).
pub fn press_twist_slide(
    frame: u32,
    frames: u32,
    width: f64,
    height: f64,
) -> impl Fn(f64, f64) -> (f64, f64) {
    // Load rises then falls: 0 at the first and last frame.
    let phase = frame as f64 / (frames - 1).max(1) as f64;
    let load = (std::f64::consts::PI * phase).sin().powi(2);
    let (cx, cy) = (0.5 * width, 0.5 * height);
    let sigma = 0.3 * width.min(height);
    let twist = 0.06 * load; // rad at the centre
    let slide = 5.0 * load; // px at the centre
    let dilate = 0.03 * load;
    move |x, y| {
        let (rx, ry) = (x - cx, y - cy);
        let g = (-(rx * rx + ry * ry) / (2.0 * sigma * sigma)).exp();
        let (s, c) = (twist * g).sin_cos();
        // Counter-clockwise on screen (y down): x' = c x + s y, y' = -s x + c y.
        let (tx, ty) = (c * rx + s * ry - rx, -s * rx + c * ry - ry);
        (tx + dilate * g * rx + slide * g, ty + dilate * g * ry)
    }
}

/// Frames to benchmark: a reference and a sequence, all of one size.
#[cfg(feature = "bench-internals")]
pub struct BenchFrames {
    /// The no-contact frame.
    pub reference: RgbImage,
    /// Frames of the press and slide.
    pub frames: Vec<RgbImage>,
    /// Where the frames came from, in words.
    pub source: String,
}

/// Where [`bench_frames`] takes real frames from: the GelSight Mini sample sequence
/// (`gsmini-press-slide`), each frame decoded by the caller (the core reads no files).
#[cfg(feature = "bench-internals")]
pub struct BenchSamples<'a, E> {
    /// Frame `i` of the sequence (`frame_{i:04}.png`).
    pub load: &'a dyn Fn(usize) -> Result<RgbImage, E>,
    /// Where they come from, for [`BenchFrames::source`].
    pub origin: String,
}

/// Real GelSight Mini frames from `samples` (reference frame 0 and `count` frames spread over
/// the press and slide) scaled to `width` x `height`; the synthetic gel without samples.
/// [`BenchFrames::source`] says which.
#[cfg(feature = "bench-internals")]
pub fn bench_frames<E>(
    samples: Option<BenchSamples<'_, E>>,
    width: u32,
    height: u32,
    count: usize,
) -> Result<BenchFrames, E> {
    if let Some(samples) = samples {
        let load =
            |i: usize| -> Result<RgbImage, E> { Ok(scale(&(samples.load)(i)?, width, height)) };
        let reference = load(0)?;
        // Frames 60-205 hold the presses and slides.
        let frames = (0..count.max(1))
            .map(|k| load(60 + (k * 145) / count.max(1)))
            .collect::<Result<Vec<_>, E>>()?;
        return Ok(BenchFrames {
            reference,
            frames,
            source: format!(
                "real GelSight Mini frames ({}) scaled from 320x240 to {width}x{height}",
                samples.origin
            ),
        });
    }
    let gel = SyntheticGel::default();
    let reference = scale(&gel.render(0, |_, _| (0.0, 0.0)), width, height);
    let n = count.max(2) as u32;
    let frames = (0..n)
        .map(|k| {
            let f = press_twist_slide(k, n, gel.width as f64, gel.height as f64);
            scale(&gel.render(k as u64 + 1, f), width, height)
        })
        .collect();
    Ok(BenchFrames {
        reference,
        frames,
        source: format!("synthetic gel (tacflow::synth) scaled from 320x240 to {width}x{height}"),
    })
}

#[cfg(feature = "bench-internals")]
fn scale(img: &RgbImage, width: u32, height: u32) -> RgbImage {
    if img.dimensions() == (width, height) {
        return img.clone();
    }
    image::imageops::resize(img, width, height, image::imageops::FilterType::Triangle)
}
