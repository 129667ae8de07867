//! The lookup table from a pixel's colour change to the surface gradient there.
//!
//! Key: the relative change of each colour channel against the reference,
//! `(frame_c - reference_c) / max(reference_c, 32 levels)` (dimensionless; dividing by the
//! reference makes the key independent of the gel's uneven illumination and albedo; the floor
//! keeps nearly dark channels from amplifying noise). The key space is a cube of
//! `bins^3` cells between `lo` and `lo + bins * step` per channel. Filling (Yuan et al.,
//! Sensors 2017, without their GUI): each calibration pixel adds its known gradient to its cell;
//! the cells' mean gradients are smoothed with a binomial 3 x 3 x 3 kernel over the filled cells; the
//! cells still empty get the value of the nearest filled cell (breadth-first over the 6
//! neighbours). Lookup is trilinear between cell centres; keys outside the cube are clamped.

/// Smallest key range per channel: a channel that hardly changes in the calibration still
/// gets cells this wide in total (relative change), so that its noise does not span the table.
const MIN_KEY_RANGE: f32 = 0.05;
/// The key range reaches this fraction past the calibration's extremes on both sides: a frame
/// that pushes a little harder than the calibration balls still finds its cells.
const KEY_MARGIN_FRACTION: f32 = 0.05;

/// A filled lookup table (see the module header).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Lut {
    pub(crate) bins: usize,
    /// Lower edge of the key cube per channel.
    pub(crate) lo: [f32; 3],
    /// Cell width per channel.
    pub(crate) step: [f32; 3],
    /// `1 / step` (derived; a multiplication per channel instead of a division per lookup).
    pub(crate) inv_step: [f32; 3],
    /// `(gx, gy)` per cell, index `(r * bins + g) * bins + b`.
    pub(crate) cells: Vec<[f32; 2]>,
}

/// One calibration sample: a key and the gradient the ball's geometry gives there.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sample {
    pub(crate) key: [f32; 3],
    pub(crate) gradient: [f32; 2],
}

impl Lut {
    /// The table of `samples` (non-empty) with `bins` cells per channel (at least 2).
    pub(crate) fn build(samples: &[Sample], bins: usize) -> Self {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for s in samples {
            for c in 0..3 {
                lo[c] = lo[c].min(s.key[c]);
                hi[c] = hi[c].max(s.key[c]);
            }
        }
        let mut step = [0.0f32; 3];
        for c in 0..3 {
            // The cube always holds "no change" (key 0).
            let (mut l, mut h) = (lo[c].min(0.0), hi[c].max(0.0));
            let margin = (h - l) * KEY_MARGIN_FRACTION;
            l -= margin;
            h += margin;
            if h - l < MIN_KEY_RANGE {
                let mid = 0.5 * (h + l);
                l = mid - 0.5 * MIN_KEY_RANGE;
                h = mid + 0.5 * MIN_KEY_RANGE;
            }
            lo[c] = l;
            step[c] = (h - l) / bins as f32;
        }
        let n = bins * bins * bins;
        let mut sum = vec![[0.0f64; 2]; n];
        let mut count = vec![0.0f64; n];
        let mut lut = Self::new(bins, lo, step, vec![[0.0; 2]; n]);
        for s in samples {
            let i = lut.cell_of(s.key);
            sum[i][0] += s.gradient[0] as f64;
            sum[i][1] += s.gradient[1] as f64;
            count[i] += 1.0;
        }
        // Binomial smoothing of the cells' mean gradients: each filled cell counts once, the
        // neighbours at half (faces) to an eighth (corners) of the centre's weight. Means, not
        // sums: a cell crowded with samples (the untouched gel's, at key 0) would otherwise pull
        // its sparsely filled neighbours toward its own value, flattening shallow slopes; a
        // symmetric kernel over means keeps a locally linear map unbiased.
        let mean: Vec<[f64; 2]> = sum
            .iter()
            .zip(&count)
            .map(|(s, &c)| {
                if c > 0.0 {
                    [s[0] / c, s[1] / c]
                } else {
                    [0.0, 0.0]
                }
            })
            .collect();
        let kernel = [0.5f64, 1.0, 0.5];
        let mut filled = vec![false; n];
        let b = bins as isize;
        for r in 0..b {
            for g in 0..b {
                for bl in 0..b {
                    let (mut sx, mut sy, mut sc) = (0.0, 0.0, 0.0);
                    for dr in -1..=1isize {
                        for dg in -1..=1isize {
                            for db in -1..=1isize {
                                let (rr, gg, bb) = (r + dr, g + dg, bl + db);
                                if rr < 0 || gg < 0 || bb < 0 || rr >= b || gg >= b || bb >= b {
                                    continue;
                                }
                                let k = kernel[(dr + 1) as usize]
                                    * kernel[(dg + 1) as usize]
                                    * kernel[(db + 1) as usize];
                                let j = ((rr * b + gg) * b + bb) as usize;
                                if count[j] > 0.0 {
                                    sx += k * mean[j][0];
                                    sy += k * mean[j][1];
                                    sc += k;
                                }
                            }
                        }
                    }
                    let i = ((r * b + g) * b + bl) as usize;
                    if sc > 0.0 {
                        lut.cells[i] = [(sx / sc) as f32, (sy / sc) as f32];
                        filled[i] = true;
                    }
                }
            }
        }
        // Empty cells: the nearest filled cell's value (breadth-first, 6-neighbours).
        let mut queue: std::collections::VecDeque<usize> = (0..n).filter(|&i| filled[i]).collect();
        while let Some(i) = queue.pop_front() {
            let (r, g, bl) = (i / (bins * bins), (i / bins) % bins, i % bins);
            let v = lut.cells[i];
            let mut visit = |j: usize| {
                if !filled[j] {
                    filled[j] = true;
                    lut.cells[j] = v;
                    queue.push_back(j);
                }
            };
            if r > 0 {
                visit(i - bins * bins);
            }
            if r + 1 < bins {
                visit(i + bins * bins);
            }
            if g > 0 {
                visit(i - bins);
            }
            if g + 1 < bins {
                visit(i + bins);
            }
            if bl > 0 {
                visit(i - 1);
            }
            if bl + 1 < bins {
                visit(i + 1);
            }
        }
        lut
    }

    /// A table from its parts.
    pub(crate) fn new(bins: usize, lo: [f32; 3], step: [f32; 3], cells: Vec<[f32; 2]>) -> Self {
        Self {
            bins,
            lo,
            step,
            inv_step: step.map(|s| 1.0 / s),
            cells,
        }
    }

    /// The cell holding `key` (clamped into the cube).
    fn cell_of(&self, key: [f32; 3]) -> usize {
        let mut idx = [0usize; 3];
        for c in 0..3 {
            let t = ((key[c] - self.lo[c]) / self.step[c]).floor();
            idx[c] = (t.max(0.0) as usize).min(self.bins - 1);
        }
        (idx[0] * self.bins + idx[1]) * self.bins + idx[2]
    }

    /// The gradient `(gx, gy)` of `key`: trilinear between cell centres, clamped at the cube's
    /// faces.
    #[inline]
    pub(crate) fn lookup(&self, key: [f32; 3]) -> [f32; 2] {
        let b = self.bins;
        let mut i0 = [0usize; 3];
        let mut f = [0.0f32; 3];
        for c in 0..3 {
            // Cell centres sit at lo + (k + 1/2) step.
            let t = ((key[c] - self.lo[c]) * self.inv_step[c] - 0.5).clamp(0.0, (b - 1) as f32);
            let k = (t as usize).min(b - 2);
            i0[c] = k;
            f[c] = t - k as f32;
        }
        let base = (i0[0] * b + i0[1]) * b + i0[2];
        let (sr, sg) = (b * b, b);
        let c = &self.cells;
        let lerp =
            |a: [f32; 2], z: [f32; 2], t: f32| [a[0] + (z[0] - a[0]) * t, a[1] + (z[1] - a[1]) * t];
        let c00 = lerp(c[base], c[base + 1], f[2]);
        let c01 = lerp(c[base + sg], c[base + sg + 1], f[2]);
        let c10 = lerp(c[base + sr], c[base + sr + 1], f[2]);
        let c11 = lerp(c[base + sr + sg], c[base + sr + sg + 1], f[2]);
        let c0 = lerp(c00, c01, f[1]);
        let c1 = lerp(c10, c11, f[1]);
        lerp(c0, c1, f[0])
    }
}

/// The trilinear cells of a [`Lut`] laid out for the per-frame lookup: one 64-byte cache line
/// per cell between 2 x 2 x 2 table cell centres, holding all eight corners' gradients. A
/// lookup reads one line instead of four pairs spread over the table, and the three lerps run
/// on whole corner rows (8, then 4, then 2 floats), which the compiler turns into vector
/// operations. Corner cell `(i, j, k)` (`0 ..= bins - 2` each) is at `(i (B-1) + j) (B-1) + k`.
#[derive(Debug, Clone)]
pub(crate) struct CornerTable {
    /// `bins - 1`: corner cells per channel.
    pub(crate) span: usize,
    /// `bins - 1` as a float: the largest table coordinate.
    pub(crate) top: f32,
    /// `bins - 2` as a float: the largest corner cell index.
    pub(crate) last: f32,
    pub(crate) cells: Vec<CornerCell>,
}

/// Eight corners of one trilinear cell, `[gx, gy]` each: `near` at table coordinate `k` of the
/// blue channel, `far` at `k + 1`, corners in the order (r, g) = (0, 0), (0, 1), (1, 0),
/// (1, 1).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub(crate) struct CornerCell {
    pub(crate) near: [f32; 8],
    pub(crate) far: [f32; 8],
}

impl CornerTable {
    /// The corner layout of `lut` (at least 2 bins).
    pub(crate) fn new(lut: &Lut) -> Self {
        let b = lut.bins;
        let span = b - 1;
        let mut cells = vec![CornerCell::default(); span * span * span];
        for i in 0..span {
            for j in 0..span {
                for k in 0..span {
                    let cell = &mut cells[(i * span + j) * span + k];
                    for (c, (dr, dg)) in [(0, 0), (0, 1), (1, 0), (1, 1)].into_iter().enumerate() {
                        let at = ((i + dr) * b + j + dg) * b + k;
                        cell.near[2 * c..2 * c + 2].copy_from_slice(&lut.cells[at]);
                        cell.far[2 * c..2 * c + 2].copy_from_slice(&lut.cells[at + 1]);
                    }
                }
            }
        }
        Self {
            span,
            top: span as f32,
            last: (span - 1) as f32,
            cells,
        }
    }

    /// The gradient `(gx, gy)` at table coordinates `t` (per channel, `(key - lo) / step -
    /// 1/2`: cell centres at whole numbers), clamped to the table: the same trilinear value as
    /// [`Lut::lookup`] of the key.
    // Channels and corners index several arrays together: indices read best.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    pub(crate) fn lookup(&self, t: [f32; 3]) -> [f32; 2] {
        // Comparisons rather than `clamp`, `min` and `as usize`: single instructions (`t` is
        // finite, from 8-bit levels), and the index is formed in f32 (exact: below 2^24) with
        // one conversion.
        let mut k = [0.0f32; 3];
        let mut f = [0.0f32; 3];
        for c in 0..3 {
            let lo = if t[c] > 0.0 { t[c] } else { 0.0 };
            let tc = if lo < self.top { lo } else { self.top };
            let fl = tc.floor();
            let kc = if fl < self.last { fl } else { self.last };
            k[c] = kc;
            f[c] = tc - kc;
        }
        let span = self.span as f32;
        let index = ((k[0] * span + k[1]) * span + k[2]) as i32 as usize;
        let cell = &self.cells[index];
        // Along blue: the four (r, g) corner pairs at once.
        let mut b = [0.0f32; 8];
        for i in 0..8 {
            b[i] = cell.near[i] + (cell.far[i] - cell.near[i]) * f[2];
        }
        // Along green: (r 0: g 0 -> g 1), (r 1: g 0 -> g 1).
        let mut g = [0.0f32; 4];
        for i in 0..2 {
            g[i] = b[i] + (b[2 + i] - b[i]) * f[1];
            g[2 + i] = b[4 + i] + (b[6 + i] - b[4 + i]) * f[1];
        }
        // Along red.
        [g[0] + (g[2] - g[0]) * f[0], g[1] + (g[3] - g[1]) * f[0]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_linear_map_is_learned_and_empty_cells_are_filled() {
        // Gradient = (key_r - key_b, key_g) on a 2-D sheet of the key cube.
        let mut samples = Vec::new();
        for i in 0..60 {
            for j in 0..60 {
                let (a, b) = (i as f32 / 59.0 - 0.5, j as f32 / 59.0 - 0.5);
                let key = [a, b, -a];
                samples.push(Sample {
                    key,
                    gradient: [key[0] - key[2], key[1]],
                });
            }
        }
        let lut = Lut::build(&samples, 16);
        let g = lut.lookup([0.2, -0.1, -0.2]);
        assert!(
            (g[0] - 0.4).abs() < 0.06 && (g[1] + 0.1).abs() < 0.06,
            "{g:?}"
        );
        // Far off the sheet: the nearest filled cell, never NaN.
        let far = lut.lookup([0.5, 0.5, 0.5]);
        assert!(far.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn the_corner_table_gives_the_tables_trilinear_values() {
        let mut rng = crate::SplitMix64(3);
        let bins = 9;
        let cells: Vec<[f32; 2]> = (0..bins * bins * bins)
            .map(|_| [rng.normal() as f32, rng.normal() as f32])
            .collect();
        let lut = Lut::new(bins, [-0.3, -0.2, -0.4], [0.07, 0.05, 0.09], cells);
        let corners = CornerTable::new(&lut);
        // Inside, on cell centres and faces, and beyond every face of the cube (clamped).
        for _ in 0..2000 {
            let key = [0, 1, 2].map(|c| (rng.normal() as f32) * 0.4 + [0.0, 0.02, -0.05][c]);
            let t = [0, 1, 2].map(|c| (key[c] - lut.lo[c]) * lut.inv_step[c] - 0.5);
            let (a, b) = (lut.lookup(key), corners.lookup(t));
            for c in 0..2 {
                assert!(
                    (a[c] - b[c]).abs() <= 1e-6 * (1.0 + a[c].abs()),
                    "{key:?}: {a:?} vs {b:?}"
                );
            }
        }
        for t in [
            [0.0, 0.0, 0.0],
            [8.0, 8.0, 8.0],
            [7.0, 0.5, 3.0],
            [-5.0, 99.0, f32::MAX],
        ] {
            let key = [0, 1, 2].map(|c| lut.lo[c] + (t[c] + 0.5) * lut.step[c]);
            let (a, b) = (lut.lookup(key), corners.lookup(t));
            assert!(
                (a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-5,
                "{t:?}"
            );
        }
    }
}
