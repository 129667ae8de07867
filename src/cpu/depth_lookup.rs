//! Twin of `shaders/depth_lookup.wgsl`: per frame, per pixel, the key (relative colour change
//! against the reference), its summed magnitude, the marker test and the lookup table's
//! gradient at the key, in one pass with no search and no allocation ([`key_gradients`]); then
//! the markers grown by one pixel and their pixels filled from the known ones around them
//! ([`fill_markers`]).
//!
//! Algorithm (keep in sync with the shader's header): `key_gradients`, per pixel: the frame's
//! levels f (R, G, B) give the marker test dark = f_r + f_g + f_b < threshold (the reference's
//! sum times the calibration's marker ratio), the key k_c = (f_c - reference_c) * key_scale_c
//! per channel, its summed magnitude change = |k_r| + |k_g| + |k_b| (a pixel with change >
//! [`FOREIGN_CHANGE`] counts toward a foreign frame), and the table's trilinear gradient at
//! table coordinates t_c = k_c * inv_step_c + t_of_zero_c ([`CornerTable::lookup`]: t clamped
//! to [0, top], corner cell k = min(floor(t), last), blue, then green, then red).
//! `fill_markers`: known = no dark pixel in the 3 x 3 square around; a pixel that is not known
//! gets the mean gradient and change of the known pixels in the (2 r + 1)^2 window around it,
//! clipped at the frame's edges (0 when none is known). The shader sums each window directly;
//! here running box sums give the same window sums (to f32 rounding) in O(1) per pixel.
//!
//! Two copies of the same arithmetic: the portable loop ([`key_gradients_portable`]) and, where
//! the CPU has AVX2, 8 pixels at a time with gathered table corners ([`x86`]). Both do the same
//! operations in the same order (a product then an add, never fused), so they give the same
//! planes bit for bit; `tests` compares them.

use crate::depth::calibration::key_scale;
use crate::depth::lut::CornerTable;
use crate::depth::raster::{dilate, fill_masked, FillScratch};

/// The change (relative, summed over R, G, B) above which a pixel counts toward a frame that
/// is not of the calibrated sensor: 0.6, the change of a slope of about 1 (45 degrees) on
/// GelSight-style lighting.
pub(crate) const FOREIGN_CHANGE: f32 = 0.6;

/// What each pixel's key and marker test need, one plane per quantity (so that 8 pixels are
/// one vector load each).
#[derive(Debug, Clone)]
pub(crate) struct PixelKeys {
    /// The reference colour per channel, levels.
    reference: [Vec<f32>; 3],
    /// The key's scale per channel ([`key_scale`]).
    key_scale: [Vec<f32>; 3],
    /// `marker_ratio * (R + G + B)` of the reference: a darker frame pixel is a marker.
    marker_threshold: Vec<f32>,
}

impl PixelKeys {
    /// The planes of a calibration's reference colour and marker ratio.
    pub(crate) fn new(reference: &[[f32; 3]], marker_ratio: f32) -> Self {
        let plane = |f: &dyn Fn(&[f32; 3]) -> f32| reference.iter().map(f).collect::<Vec<f32>>();
        Self {
            reference: [0, 1, 2].map(|c| plane(&|r| r[c])),
            key_scale: [0, 1, 2].map(|c| plane(&|r| key_scale(*r)[c])),
            marker_threshold: plane(&|r| marker_ratio * (r[0] + r[1] + r[2])),
        }
    }

    fn len(&self) -> usize {
        self.marker_threshold.len()
    }

    /// The planes in the GPU's layout (`shaders/depth_lookup.wgsl`'s `pixel_planes`): per
    /// pixel (reference R, G, B, marker threshold), then (key scale R, G, B, 0).
    #[cfg(feature = "gpu")]
    pub(crate) fn gpu_planes(&self) -> Vec<[f32; 4]> {
        let mut v = Vec::with_capacity(2 * self.len());
        for i in 0..self.len() {
            let (r, s) = (&self.reference, &self.key_scale);
            v.push([r[0][i], r[1][i], r[2][i], self.marker_threshold[i]]);
            v.push([s[0][i], s[1][i], s[2][i], 0.0]);
        }
        v
    }
}

/// The scratch planes of [`fill_markers`], made once per frame size.
#[derive(Debug, Clone)]
pub(crate) struct MarkerFill {
    marker: Vec<bool>,
    known: Vec<bool>,
    fill: FillScratch,
}

impl MarkerFill {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            marker: vec![false; n],
            known: vec![true; n],
            fill: FillScratch::new(n),
        }
    }
}

/// Grows the `dark` pixels (from [`key_gradients`]) by one pixel and fills the gradient and
/// change planes there from the known pixels in the `(2 radius + 1)^2` window around them (0
/// where none is known).
#[allow(clippy::too_many_arguments)]
pub(crate) fn fill_markers(
    dark: &[bool],
    gx: &mut [f32],
    gy: &mut [f32],
    change: &mut [f32],
    w: usize,
    h: usize,
    radius: usize,
    s: &mut MarkerFill,
) {
    dilate(dark, w, h, &mut s.marker);
    for (k, m) in s.known.iter_mut().zip(&s.marker) {
        *k = !m;
    }
    fill_masked(
        &mut [gx, gy, change],
        &s.known,
        w,
        h,
        radius,
        0.0,
        &mut s.fill,
    );
}

/// The planes [`key_gradients`] writes, one value per pixel.
pub(crate) struct KeyPlanes<'a> {
    /// Darker than the marker threshold.
    pub(crate) dark: &'a mut [bool],
    /// `|key_r| + |key_g| + |key_b|`.
    pub(crate) change: &'a mut [f32],
    /// Table gradient, x.
    pub(crate) gx: &'a mut [f32],
    /// Table gradient, y.
    pub(crate) gy: &'a mut [f32],
}

/// How the key maps to table coordinates: `t = key * inv_step + t_of_zero` per channel.
#[derive(Debug, Clone, Copy)]
pub(crate) struct KeyToTable {
    /// `1 / step` per channel.
    pub(crate) inv_step: [f32; 3],
    /// Table coordinate of key 0 per channel, `-lo / step - 1/2`.
    pub(crate) t_of_zero: [f32; 3],
}

/// Per pixel of the RGB8 `frame`: the key `(frame - reference) * key_scale` per channel, its
/// summed magnitude (`change`), the marker test (`dark`) and the table's trilinear gradient at
/// the key. Returns how many pixels change by more than [`FOREIGN_CHANGE`].
pub(crate) fn key_gradients(
    frame: &[u8],
    pixels: &PixelKeys,
    table: &CornerTable,
    map: KeyToTable,
    out: KeyPlanes<'_>,
) -> usize {
    let n = pixels.len();
    assert!(
        frame.len() == 3 * n
            && out.dark.len() == n
            && out.change.len() == n
            && out.gx.len() == n
            && out.gy.len() == n,
        "key_gradients: planes of another frame size"
    );
    #[cfg(target_arch = "x86_64")]
    if crate::cpu::simd::has_avx2() {
        // SAFETY: `avx2_key_gradients` only needs the AVX2 instructions, which this CPU has
        // (checked just above); every plane is `n` long (asserted above).
        return unsafe { x86::avx2_key_gradients(frame, pixels, table, map, out) };
    }
    key_gradients_portable(frame, pixels, table, map, out, 0)
}

/// The portable loop of [`key_gradients`] over the pixels from `start` on.
fn key_gradients_portable(
    frame: &[u8],
    pixels: &PixelKeys,
    table: &CornerTable,
    map: KeyToTable,
    out: KeyPlanes<'_>,
    start: usize,
) -> usize {
    let mut foreign = 0usize;
    for i in start..pixels.len() {
        let px = &frame[3 * i..3 * i + 3];
        let f = [px[0] as f32, px[1] as f32, px[2] as f32];
        out.dark[i] = f[0] + f[1] + f[2] < pixels.marker_threshold[i];
        let key = [0, 1, 2].map(|c| (f[c] - pixels.reference[c][i]) * pixels.key_scale[c][i]);
        let m = key[0].abs() + key[1].abs() + key[2].abs();
        foreign += (m > FOREIGN_CHANGE) as usize;
        out.change[i] = m;
        let g = table.lookup([0, 1, 2].map(|c| key[c] * map.inv_step[c] + map.t_of_zero[c]));
        out.gx[i] = g[0];
        out.gy[i] = g[1];
    }
    foreign
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::{
        __m256, _mm256_add_epi32, _mm256_add_ps, _mm256_and_ps, _mm256_and_si256,
        _mm256_castsi256_ps, _mm256_cmp_ps, _mm256_cvtepi32_ps, _mm256_cvttps_epi32,
        _mm256_floor_ps, _mm256_i32gather_epi32, _mm256_i32gather_ps, _mm256_loadu_ps,
        _mm256_max_ps, _mm256_min_ps, _mm256_movemask_ps, _mm256_mul_ps, _mm256_set1_epi32,
        _mm256_set1_ps, _mm256_setr_epi32, _mm256_setzero_ps, _mm256_slli_epi32, _mm256_storeu_ps,
        _mm256_sub_ps, _CMP_GT_OQ, _CMP_LT_OQ,
    };

    use super::{key_gradients_portable, KeyPlanes, KeyToTable, PixelKeys, FOREIGN_CHANGE};
    use crate::depth::lut::CornerTable;

    /// Pixels per vector.
    const LANES: usize = 8;
    /// The byte gathers read 4 bytes at each pixel's channel: a block may start only where
    /// those reads stay inside the frame (3 bytes past the last lane's channel).
    const TAIL_PIXELS: usize = 1;

    /// See [`super::key_gradients`]: blocks of 8 pixels, the rest by the portable loop.
    ///
    /// # Safety
    /// The CPU must have AVX2; every plane of `out` and `pixels` must be `n` long and `frame`
    /// `3 n`.
    #[target_feature(enable = "avx2")]
    pub(crate) unsafe fn avx2_key_gradients(
        frame: &[u8],
        pixels: &PixelKeys,
        table: &CornerTable,
        map: KeyToTable,
        out: KeyPlanes<'_>,
    ) -> usize {
        let n = pixels.len();
        let blocks = n.saturating_sub(TAIL_PIXELS) / LANES;
        let zero = _mm256_setzero_ps();
        let byte = _mm256_set1_epi32(0xff);
        let top = _mm256_set1_ps(table.top);
        let last = _mm256_set1_ps(table.last);
        let span = _mm256_set1_ps(table.span as f32);
        let foreign_change = _mm256_set1_ps(FOREIGN_CHANGE);
        let abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
        let inv_step = map.inv_step.map(|v| _mm256_set1_ps(v));
        let t_of_zero = map.t_of_zero.map(|v| _mm256_set1_ps(v));
        // Byte offsets of the 8 pixels' red channels within a block.
        let lane_bytes = _mm256_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21);
        let cells = table.cells.as_ptr() as *const f32;
        let mut foreign = 0usize;
        for block in 0..blocks {
            let i = block * LANES;
            let load = |v: &[f32]| -> __m256 {
                // SAFETY: `i + LANES <= n` (blocks end before the tail) and `v` is `n` long.
                unsafe { _mm256_loadu_ps(v.as_ptr().add(i)) }
            };
            let base = frame.as_ptr().wrapping_add(3 * i) as *const i32;
            let f: [__m256; 3] = [0, 1, 2].map(|c| {
                // SAFETY: lane k reads bytes `3 (i + k) + c .. + 4`, at most `3 (i + 7) + 6 <
                // 3 (i + 8) + 3 TAIL_PIXELS <= 3 n`: inside `frame`.
                let v =
                    unsafe { _mm256_i32gather_epi32::<1>(base.wrapping_byte_add(c), lane_bytes) };
                _mm256_cvtepi32_ps(_mm256_and_si256(v, byte))
            });
            let sum = _mm256_add_ps(_mm256_add_ps(f[0], f[1]), f[2]);
            let dark = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(
                sum,
                load(&pixels.marker_threshold),
            ));
            for k in 0..LANES {
                out.dark[i + k] = dark & (1 << k) != 0;
            }
            let key: [__m256; 3] = [0, 1, 2].map(|c| {
                _mm256_mul_ps(
                    _mm256_sub_ps(f[c], load(&pixels.reference[c])),
                    load(&pixels.key_scale[c]),
                )
            });
            let m = _mm256_add_ps(
                _mm256_add_ps(
                    _mm256_and_ps(key[0], abs_mask),
                    _mm256_and_ps(key[1], abs_mask),
                ),
                _mm256_and_ps(key[2], abs_mask),
            );
            let changed = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(m, foreign_change));
            foreign += changed.count_ones() as usize;
            // SAFETY: `i + LANES <= n`, `change` is `n` long.
            unsafe { _mm256_storeu_ps(out.change.as_mut_ptr().add(i), m) };
            // Table coordinates, clamped as `CornerTable::lookup` does (MAXPS / MINPS return
            // their second operand unless the first is greater / smaller: the same selects).
            let mut k = [zero; 3];
            let mut fr = [zero; 3];
            for c in 0..3 {
                let t = _mm256_add_ps(_mm256_mul_ps(key[c], inv_step[c]), t_of_zero[c]);
                let tc = _mm256_min_ps(_mm256_max_ps(t, zero), top);
                k[c] = _mm256_min_ps(_mm256_floor_ps(tc), last);
                fr[c] = _mm256_sub_ps(tc, k[c]);
            }
            let index = _mm256_cvttps_epi32(_mm256_add_ps(
                _mm256_mul_ps(_mm256_add_ps(_mm256_mul_ps(k[0], span), k[1]), span),
                k[2],
            ));
            // 16 floats per corner cell.
            let first = _mm256_slli_epi32::<4>(index);
            let corner = |j: i32| -> __m256 {
                // SAFETY: `index` is at most `span^3 - 1` (each coordinate clamped to
                // `0..=last`), so `16 index + j` with `j < 16` is inside `table.cells`.
                unsafe {
                    _mm256_i32gather_ps::<4>(cells, _mm256_add_epi32(first, _mm256_set1_epi32(j)))
                }
            };
            let lerp = |a: __m256, z: __m256, t: __m256| {
                _mm256_add_ps(a, _mm256_mul_ps(_mm256_sub_ps(z, a), t))
            };
            let mut b = [zero; 8];
            for (j, bj) in b.iter_mut().enumerate() {
                *bj = lerp(corner(j as i32), corner(j as i32 + 8), fr[2]);
            }
            let g = [
                lerp(b[0], b[2], fr[1]),
                lerp(b[1], b[3], fr[1]),
                lerp(b[4], b[6], fr[1]),
                lerp(b[5], b[7], fr[1]),
            ];
            let gx = lerp(g[0], g[2], fr[0]);
            let gy = lerp(g[1], g[3], fr[0]);
            // SAFETY: `i + LANES <= n`, `gx` and `gy` are `n` long.
            unsafe {
                _mm256_storeu_ps(out.gx.as_mut_ptr().add(i), gx);
                _mm256_storeu_ps(out.gy.as_mut_ptr().add(i), gy);
            }
        }
        foreign + key_gradients_portable(frame, pixels, table, map, out, blocks * LANES)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::depth::lut::Lut;

    #[test]
    fn the_vector_copy_equals_the_portable_loop_bit_for_bit() {
        let mut rng = crate::SplitMix64(11);
        let bins = 12;
        let cells: Vec<[f32; 2]> = (0..bins * bins * bins)
            .map(|_| [rng.normal() as f32, rng.normal() as f32])
            .collect();
        let lut = Lut::new(bins, [-0.5, -0.4, -0.6], [0.08, 0.07, 0.1], cells);
        let table = CornerTable::new(&lut);
        let map = KeyToTable {
            inv_step: lut.inv_step,
            t_of_zero: [0, 1, 2].map(|c| -lut.lo[c] * lut.inv_step[c] - 0.5),
        };
        // 8 blocks and a tail; levels all over 0-255, references of every brightness, dark
        // ones below the key's floor among them.
        let n = 8 * 9 + 5;
        let reference: Vec<[f32; 3]> = (0..n)
            .map(|_| [0, 1, 2].map(|_| (rng.next_u64() % 256) as f32 + 0.25))
            .collect();
        let frame: Vec<u8> = (0..3 * n).map(|_| (rng.next_u64() % 256) as u8).collect();
        let pixels = PixelKeys::new(&reference, 0.6);
        let run = |vector: bool| {
            let mut dark = vec![false; n];
            let (mut change, mut gx, mut gy) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let planes = KeyPlanes {
                dark: &mut dark,
                change: &mut change,
                gx: &mut gx,
                gy: &mut gy,
            };
            let foreign = if vector {
                key_gradients(&frame, &pixels, &table, map, planes)
            } else {
                key_gradients_portable(&frame, &pixels, &table, map, planes, 0)
            };
            (foreign, dark, change, gx, gy)
        };
        let (portable, vector) = (run(false), run(true));
        assert!(portable.0 > 0 && portable.1.iter().any(|&d| d));
        assert_eq!(portable.0, vector.0);
        assert_eq!(portable.1, vector.1);
        for (p, v) in [
            (&portable.2, &vector.2),
            (&portable.3, &vector.3),
            (&portable.4, &vector.4),
        ] {
            let (pb, vb): (Vec<u32>, Vec<u32>) = (
                p.iter().map(|x| x.to_bits()).collect(),
                v.iter().map(|x| x.to_bits()).collect(),
            );
            assert_eq!(pb, vb);
        }
        // The portable loop is the table's own trilinear lookup of the key.
        for i in 0..n {
            let key = [0, 1, 2]
                .map(|c| (frame[3 * i + c] as f32 - reference[i][c]) * key_scale(reference[i])[c]);
            let g = lut.lookup(key);
            assert!((g[0] - portable.3[i]).abs() < 1e-4 && (g[1] - portable.4[i]).abs() < 1e-4);
        }
    }
}
