//! Whether a frame's pixels disagree with the reference beyond what marker motion explains: a
//! mirrored frame, a block of one value over the gel, or the seams of a JPEG decoded from
//! damaged data. Such a frame can still give a lattice of matched dots and plausible numbers
//! (a mirrored lattice matches its own mirror image a fraction of a spacing off; the dots
//! around a grey block are inferred), so the marker checks alone do not see it.
//!
//! Algorithm, on the input frame's pixels (host side, the same for every backend: it reads the
//! frame once, a few operations a pixel, sampled every `downscale`-th pixel on both axes):
//! 1. A grid of square cells of [`CELL_SPACINGS`] lattice spacings, centred on the frame so
//!    that a mirror maps cells onto cells. Per cell, over its samples: the mean luminance (mean
//!    of R, G, B) and the background (mean R, G, B of the samples at least as bright as that
//!    mean: the bare gel, markers masked, which marker motion leaves unchanged).
//! 2. Mirrored ([`FrameFlags::mirrored`]): the background differs from the reference's (median
//!    over cells of the mean over channels) by at least [`MIRROR_MIN_LEVELS`], and the reference's mirrored
//!    background (left-right, top-bottom or both) explains it with under [`MIRROR_RATIO`] of
//!    that difference. A press changes the shading under the object alike in every comparison;
//!    a mirror swaps the illumination's sides.
//! 3. Flat blocks ([`FrameFlags::image_damaged`]): tiles of [`TILE_PX`] whose luminance range
//!    is at most [`FLAT_RANGE_LEVELS`] where the reference's reaches [`TEXTURED_RANGE_LEVELS`],
//!    and whose colour is [`OFF_GEL_LEVELS`] off the reference's background there,
//!    over [`FLAT_TILE_FRACTION`] of the reference's textured tiles (a block of one value: a
//!    torn transfer, a camera glitch, a decoder's grey fill). A press or a slide moves the
//!    dots but keeps them as dark and keeps the camera's noise; blur (flagged `faint_dots`)
//!    lowers their contrast but leaves the noise. Not judged when the reference itself is
//!    noise-free ([`NOISE_FREE_TILE_FRACTION`]).
//! 4. Block seams ([`FrameFlags::image_damaged`]): along the 8-px grid of JPEG blocks, the
//!    luminance step across each block edge against the mean of the steps beside it, summed
//!    per band of [`SEAM_BAND_PX`] rows (columns for the horizontal edges). A JPEG decoded from
//!    damaged data puts blocks where they do not belong, so each of its edges is a step; a
//!    clean frame's content crosses block edges as it crosses any other pixel. Flagged when a
//!    band's ratio exceeds the reference's largest band ratio by [`SEAM_RATIO`].
//!
//! [`FrameFlags::mirrored`]: crate::FrameFlags::mirrored
//! [`FrameFlags::image_damaged`]: crate::FrameFlags::image_damaged

/// Cell edge of the comparison grid, lattice spacings: every cell holds at least one dot and
/// bare gel around it, so its brighter half is background however the dots move.
pub const CELL_SPACINGS: f32 = 1.5;

/// A mirrored frame's background differs from the reference's by at least this, intensity
/// levels (median over cells of the mean over channels): under it the illumination is too even for a mirror
/// to change anything the markers do not already see.
pub const MIRROR_MIN_LEVELS: f32 = 3.0;

/// The mirrored reference explains the frame's background with under this fraction of the
/// direct difference: mirrored. A clean frame, pressed or not, is explained best as it is.
pub const MIRROR_RATIO: f32 = 0.5;

/// Edge of the tiles judged flat, px (sampled every `downscale`-th px): the JPEG block, the
/// smallest area a glitch fills with one value.
pub const TILE_PX: usize = 8;

/// A tile of the reference with a luminance range of at least this (intensity levels) holds a
/// dot's edge or a gradient: something a frame of the same gel shows too, however it is
/// pressed (a dot moves by less than a spacing and stays as dark).
pub const TEXTURED_RANGE_LEVELS: f32 = 16.0;

/// A tile whose luminance range is at most this (intensity levels) is flat: one value, give or
/// take rounding. A camera's noise alone spreads 64 pixels over more.
pub const FLAT_RANGE_LEVELS: f32 = 1.0;

/// Flat tiles where the reference's are textured, as a fraction of the textured ones, that make
/// a frame damaged: a block of one value over a twentieth of the gel's texture is no dot lost to
/// a press's glare (a press keeps its dots; blur lowers their contrast but leaves noise).
pub const FLAT_TILE_FRACTION: f32 = 0.05;

/// A flat tile counts when its mean colour is this far (intensity levels, in its most distant
/// channel) from the reference's background in its cell: no longer the gel's colour there.
/// Bare gel a dot moved off keeps the gel's colour within the cell's illumination gradient
/// and the compression's rounding (a few levels); a press's shading under the object changes
/// smoothly and is not flat in a camera's noisy frame.
pub const OFF_GEL_LEVELS: f32 = 12.0;

/// A reference with flat tiles over this fraction of all its tiles is noise-free (a rendered
/// or synthetic gel): its pressed shading is flat too, so flat tiles prove nothing there and
/// are not judged. A camera's JPEG frames have flat tiles where the gel is dark or saturated
/// (a fifth of the GelSight Mini's reference) but far from half.
pub const NOISE_FREE_TILE_FRACTION: f32 = 0.5;

/// The JPEG block edge the seams are measured on, px (8: the DCT block; MCUs of 16 px have
/// their edges on the same grid).
pub const SEAM_BLOCK_PX: usize = 8;

/// Rows (columns) summed into one band of block-edge steps: two MCU rows of 4:2:0 JPEG, the
/// least damage a scan can hold between restart markers that is not one block.
pub const SEAM_BAND_PX: usize = 32;

/// A band whose edge-to-neighbour step ratio exceeds the reference's largest by this factor
/// has seams.
pub const SEAM_RATIO: f32 = 2.0;

/// Per-cell statistics of one frame.
#[derive(Clone, Debug, Default)]
struct CellStats {
    /// Background R, G, B per cell.
    background: Vec<[f32; 3]>,
    /// Luminance range (max - min) per tile, tiles row after row.
    tile_range: Vec<f32>,
    /// Mean R, G, B per tile.
    tile_mean: Vec<[f32; 3]>,
    /// Per band: block-edge step sum over neighbour step sum, vertical edges then horizontal.
    seams: Vec<f32>,
    /// Scratch: sums of R + G + B (three times the luminance) and sample counts per cell, in
    /// integers: exact, and in any order.
    lum: Vec<(u64, u32)>,
    /// Scratch: background sums per cell and their counts.
    bg_sums: Vec<([u64; 3], u32)>,
    /// Scratch: per band, step sums (edge, neighbours) and the edges summed.
    steps: Vec<(f32, f32, u32)>,
}

/// What the check found in one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct IntegrityReport {
    /// Background difference from the reference (median over cells), intensity levels.
    pub background_levels: f32,
    /// The smallest of the mirrored references' differences, intensity levels.
    pub mirrored_levels: f32,
    /// Flat tiles where the reference's are textured, fraction of the textured ones.
    pub flat_fraction: f32,
    /// The largest band seam ratio over the reference's largest.
    pub seam_excess: f32,
    /// The frame is mirrored (see the module docs).
    pub mirrored: bool,
    /// The frame holds flat blocks or block seams.
    pub damaged: bool,
}

/// The reference's statistics and the buffers of the check, made once per tracker.
#[derive(Clone, Debug)]
pub(crate) struct IntegrityCheck {
    width: usize,
    height: usize,
    step: usize,
    cell: usize,
    cells_x: usize,
    cells_y: usize,
    x0: usize,
    y0: usize,
    reference: CellStats,
    reference_seam_max: f32,
    /// The reference has flat tiles of its own ([`NOISE_FREE_TILE_FRACTION`]).
    noise_free: bool,
    frame: CellStats,
    /// Scratch: each cell's background difference of one comparison.
    cell_diffs: Vec<f32>,
}

impl IntegrityCheck {
    /// The check of frames like `reference_rgb` (`width` x `height`, RGB8), lattice spacing
    /// `spacing_px` (input px), sampled every `step` px.
    pub(crate) fn new(
        reference_rgb: &[u8],
        width: u32,
        height: u32,
        spacing_px: f32,
        step: u32,
    ) -> Self {
        let (width, height) = (width as usize, height as usize);
        let cell =
            ((CELL_SPACINGS * spacing_px).round() as usize).clamp(4, width.min(height).max(4));
        let cells_x = (width / cell).max(1);
        let cells_y = (height / cell).max(1);
        let mut c = Self {
            width,
            height,
            step: step.max(1) as usize,
            cell,
            cells_x,
            cells_y,
            x0: width.saturating_sub(cells_x * cell) / 2,
            y0: height.saturating_sub(cells_y * cell) / 2,
            reference: CellStats::default(),
            reference_seam_max: 0.0,
            noise_free: false,
            frame: CellStats::default(),
            cell_diffs: Vec::new(),
        };
        let mut reference = CellStats::default();
        c.measure(reference_rgb, &mut reference);
        c.reference_seam_max = reference.seams.iter().copied().fold(0.0, f32::max);
        let flat = reference
            .tile_range
            .iter()
            .filter(|&&r| r <= FLAT_RANGE_LEVELS)
            .count();
        c.noise_free =
            flat as f32 > NOISE_FREE_TILE_FRACTION * reference.tile_range.len().max(1) as f32;
        c.reference = reference;
        c
    }

    /// Fills `s` with the statistics of `rgb` (the reference's size).
    fn measure(&self, rgb: &[u8], s: &mut CellStats) {
        let n = self.cells_x * self.cells_y;
        s.lum.clear();
        s.lum.resize(n, (0, 0));
        s.bg_sums.clear();
        s.bg_sums.resize(n, ([0; 3], 0));
        let w = self.width;
        // Three times a pixel's luminance, (R + G + B), in integers.
        let lum3 = |p: &[u8]| u32::from(p[0]) + u32::from(p[1]) + u32::from(p[2]);
        // Cell by cell (no division per pixel): the sampled pixels of a cell are those of the
        // whole frame's grid (every `step` px from (x0, y0)) that fall in it, each cell's sums
        // taken in row order as a whole-frame walk would.
        let first = |origin: usize, start: usize| origin + start.div_ceil(self.step) * self.step;
        for cy in 0..self.cells_y {
            let rows = first(self.y0, cy * self.cell)..self.y0 + (cy + 1) * self.cell;
            for cx in 0..self.cells_x {
                let cols = first(self.x0, cx * self.cell)..self.x0 + (cx + 1) * self.cell;
                let k = cy * self.cells_x + cx;
                let (mut sum, mut count) = (0u64, 0u32);
                // Each sampled row of the cell as one slice: no index check per pixel.
                let row_px = |y: usize| {
                    let (a, b) = ((y * w + cols.start) * 3, (y * w + cols.end) * 3);
                    rgb[a..b].chunks_exact(3).step_by(self.step)
                };
                for y in rows.clone().step_by(self.step) {
                    for p in row_px(y) {
                        sum += u64::from(lum3(p));
                        count += 1;
                    }
                }
                s.lum[k] = (sum, count);
                // Brighter than the cell's mean, in integers: lum3 * count >= sum.
                let b = &mut s.bg_sums[k];
                for y in rows.clone().step_by(self.step) {
                    for p in row_px(y) {
                        if u64::from(lum3(p)) * u64::from(count) >= sum {
                            for (acc, &v) in b.0.iter_mut().zip(p) {
                                *acc += u64::from(v);
                            }
                            b.1 += 1;
                        }
                    }
                }
            }
        }
        s.background.clear();
        s.background.extend(s.bg_sums.iter().map(|(sum, count)| {
            let c = (*count).max(1) as f32;
            [sum[0] as f32 / c, sum[1] as f32 / c, sum[2] as f32 / c]
        }));
        self.tiles(rgb, s);
        self.seams(rgb, s);
    }

    /// The luminance range of each whole tile of `rgb` into `s.tile_range`.
    fn tiles(&self, rgb: &[u8], s: &mut CellStats) {
        let edge = TILE_PX * self.step;
        let (tx, ty) = (self.width / edge, self.height / edge);
        s.tile_range.clear();
        s.tile_mean.clear();
        for j in 0..ty {
            for i in 0..tx {
                // In integers (R + G + B for the luminance): exact, and cheap per pixel.
                let (mut lo, mut hi) = (u32::MAX, 0u32);
                let (mut sum, mut n) = ([0u32; 3], 0u32);
                for y in (j * edge..(j + 1) * edge).step_by(self.step) {
                    let row = y * self.width;
                    let (a, b) = ((row + i * edge) * 3, (row + (i + 1) * edge) * 3);
                    for p in rgb[a..b].chunks_exact(3).step_by(self.step) {
                        for (acc, &v) in sum.iter_mut().zip(p) {
                            *acc += u32::from(v);
                        }
                        n += 1;
                        let l = u32::from(p[0]) + u32::from(p[1]) + u32::from(p[2]);
                        lo = lo.min(l);
                        hi = hi.max(l);
                    }
                }
                s.tile_range.push(hi.saturating_sub(lo) as f32 / 3.0);
                let n = n.max(1) as f32;
                s.tile_mean
                    .push([sum[0] as f32 / n, sum[1] as f32 / n, sum[2] as f32 / n]);
            }
        }
    }

    /// The band seam ratios of `rgb` into `s.seams`: vertical block edges per band of rows,
    /// then horizontal ones per band of columns.
    fn seams(&self, rgb: &[u8], s: &mut CellStats) {
        let (w, h) = (self.width, self.height);
        let luma = |x: usize, y: usize| {
            let i = (y * w + x) * 3;
            (rgb[i] as u32 + rgb[i + 1] as u32 + rgb[i + 2] as u32) as f32 / 3.0
        };
        let bands_y = h.div_ceil(SEAM_BAND_PX);
        let bands_x = w.div_ceil(SEAM_BAND_PX);
        s.steps.clear();
        s.steps.resize(bands_y + bands_x, (0.0, 0.0, 0));
        let b = SEAM_BLOCK_PX;
        // Edges between columns x-1 and x, x a multiple of the block, with a column either side.
        for y in (0..h).step_by(self.step) {
            let band = &mut s.steps[y / SEAM_BAND_PX];
            for x in (b..w.saturating_sub(1)).step_by(b) {
                let (l0, l1, l2, l3) = (luma(x - 2, y), luma(x - 1, y), luma(x, y), luma(x + 1, y));
                band.0 += (l2 - l1).abs();
                band.1 += ((l1 - l0).abs() + (l3 - l2).abs()) / 2.0;
                band.2 += 1;
            }
        }
        for y in (b..h.saturating_sub(1)).step_by(b) {
            for x in (0..w).step_by(self.step) {
                let band = &mut s.steps[bands_y + x / SEAM_BAND_PX];
                let (l0, l1, l2, l3) = (luma(x, y - 2), luma(x, y - 1), luma(x, y), luma(x, y + 1));
                band.0 += (l2 - l1).abs();
                band.1 += ((l1 - l0).abs() + (l3 - l2).abs()) / 2.0;
                band.2 += 1;
            }
        }
        s.seams.clear();
        // A floor of one level a step beside each edge: a flat band (no content, all
        // quantisation) has no seams to judge.
        s.seams.extend(
            s.steps
                .iter()
                .map(|&(edge, beside, n)| edge / (beside + n as f32)),
        );
    }

    /// Checks one frame (`rgb`, the reference's size).
    pub(crate) fn check(&mut self, rgb: &[u8]) -> IntegrityReport {
        let mut frame = std::mem::take(&mut self.frame);
        self.measure(rgb, &mut frame);
        let r = &self.reference;
        let (cx, cy) = (self.cells_x, self.cells_y);
        let mut cells = std::mem::take(&mut self.cell_diffs);
        // The median over cells: a press changes the shading of the cells under the object
        // alike in every comparison, a mirror that of most cells.
        let mut diff = |flip_x: bool, flip_y: bool| {
            cells.clear();
            for y in 0..cy {
                for x in 0..cx {
                    let rx = if flip_x { cx - 1 - x } else { x };
                    let ry = if flip_y { cy - 1 - y } else { y };
                    let a = frame.background[y * cx + x];
                    let b = r.background[ry * cx + rx];
                    cells.push(
                        ((a[0] - b[0]).abs() + (a[1] - b[1]).abs() + (a[2] - b[2]).abs()) / 3.0,
                    );
                }
            }
            let mid = cells.len() / 2;
            *cells.select_nth_unstable_by(mid, f32::total_cmp).1
        };
        let direct = diff(false, false);
        let mirrored_levels = diff(true, false)
            .min(diff(false, true))
            .min(diff(true, true));
        self.cell_diffs = cells;
        let mirrored = direct >= MIRROR_MIN_LEVELS && mirrored_levels < MIRROR_RATIO * direct;
        let (mut textured, mut flat_tiles) = (0usize, 0usize);
        let edge = TILE_PX * self.step;
        let tiles_x = self.width / edge;
        for (k, (&f, &t)) in frame.tile_range.iter().zip(&r.tile_range).enumerate() {
            if t < TEXTURED_RANGE_LEVELS {
                continue;
            }
            textured += 1;
            if f > FLAT_RANGE_LEVELS {
                continue;
            }
            // A flat tile of the gel's own colour there is bare gel (a dot moved off it, in a
            // frame without noise); one of another colour is a block of one value.
            let centre = |i: usize| i * edge + edge / 2;
            let (x, y) = (centre(k % tiles_x), centre(k / tiles_x));
            let col = (x.saturating_sub(self.x0) / self.cell).min(cx - 1);
            let row = (y.saturating_sub(self.y0) / self.cell).min(cy - 1);
            let gel = r.background[row * cx + col];
            let m = frame.tile_mean[k];
            let off = (0..3).map(|c| (m[c] - gel[c]).abs()).fold(0.0, f32::max);
            flat_tiles += (off >= OFF_GEL_LEVELS) as usize;
        }
        let flat_fraction = flat_tiles as f32 / textured.max(1) as f32;
        let seam_max = frame.seams.iter().copied().fold(0.0, f32::max);
        let seam_excess = seam_max / self.reference_seam_max.max(f32::MIN_POSITIVE);
        let flat = !self.noise_free && flat_fraction > FLAT_TILE_FRACTION;
        let damaged = flat || seam_excess > SEAM_RATIO;
        self.frame = frame;
        IntegrityReport {
            background_levels: direct,
            mirrored_levels,
            flat_fraction,
            seam_excess,
            mirrored,
            damaged,
        }
    }
}
