//! Raster helpers of the depth module: box sums, normalised (masked) box means, the marker
//! mask, connected components. Row-major `f32` planes, `w` x `h`.

/// Box sums of `v` over the `(2r + 1)^2` window around each pixel, clipped at the frame's
/// edges, into `out`; `tmp` is scratch of the same length. Running sums: O(1) per pixel.
pub(crate) fn box_sum(v: &[f32], w: usize, h: usize, r: usize, tmp: &mut [f32], out: &mut [f32]) {
    box_sum_lanes::<1>(
        bytemuck::cast_slice(v),
        w,
        h,
        r,
        bytemuck::cast_slice_mut(tmp),
        bytemuck::cast_slice_mut(out),
    );
}

/// [`box_sum`] of `L` planes at once, interleaved (`v[i][l]` is pixel `i` of plane `l`): each
/// lane's sums are the same additions in the same order as one plane's, so they equal
/// [`box_sum`]'s bit for bit, and a row's `L` lanes share one vector operation.
pub(crate) fn box_sum_lanes<const L: usize>(
    v: &[[f32; L]],
    w: usize,
    h: usize,
    r: usize,
    tmp: &mut [[f32; L]],
    out: &mut [[f32; L]],
) {
    let add = |a: &mut [f32; L], b: &[f32; L]| {
        for (x, y) in a.iter_mut().zip(b) {
            *x += y;
        }
    };
    let sub = |a: &mut [f32; L], b: &[f32; L]| {
        for (x, y) in a.iter_mut().zip(b) {
            *x -= y;
        }
    };
    for y in 0..h {
        let row = &v[y * w..(y + 1) * w];
        let dst = &mut tmp[y * w..(y + 1) * w];
        let mut s = [0.0f32; L];
        for p in &row[..(r + 1).min(w)] {
            add(&mut s, p);
        }
        for x in 0..w {
            dst[x] = s;
            if x + r + 1 < w {
                add(&mut s, &row[x + r + 1]);
            }
            if x >= r {
                sub(&mut s, &row[x - r]);
            }
        }
    }
    // Columns: one running sum per column, all columns of a row at once (cache friendly); the
    // running sums live in `out` itself (row y + 1 = row y + the row entering - the row
    // leaving), so that no row buffer is allocated per call.
    if h == 0 {
        return;
    }
    let first = &mut out[..w];
    first.fill([0.0f32; L]);
    for y in 0..(r + 1).min(h) {
        for (a, t) in first.iter_mut().zip(&tmp[y * w..(y + 1) * w]) {
            add(a, t);
        }
    }
    for y in 0..h - 1 {
        let (done, rest) = out.split_at_mut((y + 1) * w);
        let (cur, next) = (&done[y * w..], &mut rest[..w]);
        next.copy_from_slice(cur);
        if y + r + 1 < h {
            for (a, t) in next.iter_mut().zip(&tmp[(y + r + 1) * w..(y + r + 2) * w]) {
                add(a, t);
            }
        }
        if y >= r {
            for (a, t) in next.iter_mut().zip(&tmp[(y - r) * w..(y - r + 1) * w]) {
                sub(a, t);
            }
        }
    }
}

/// Planes [`fill_masked`] fills at once, at most.
pub(crate) const FILL_PLANES: usize = 3;

/// Scratch planes of [`fill_masked`], made once per frame size: the known weight and up to
/// [`FILL_PLANES`] masked planes, interleaved, and their box sums.
#[derive(Debug, Clone)]
pub(crate) struct FillScratch {
    packed: Vec<[f32; FILL_PLANES + 1]>,
    sums: Vec<[f32; FILL_PLANES + 1]>,
    tmp: Vec<[f32; FILL_PLANES + 1]>,
}

impl FillScratch {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            packed: vec![[0.0; FILL_PLANES + 1]; n],
            sums: vec![[0.0; FILL_PLANES + 1]; n],
            tmp: vec![[0.0; FILL_PLANES + 1]; n],
        }
    }
}

/// Fills the pixels of each plane in `planes` (at most [`FILL_PLANES`]) where `known` is false
/// with the mean of the known pixels in the `(2r + 1)^2` window around them (normalised box
/// filter); a pixel without a known neighbour in its window gets `empty`. Known pixels are left
/// as they are. The weight and the planes are summed in one pass of interleaved lanes.
pub(crate) fn fill_masked(
    planes: &mut [&mut [f32]],
    known: &[bool],
    w: usize,
    h: usize,
    r: usize,
    empty: f32,
    s: &mut FillScratch,
) {
    assert!(planes.len() <= FILL_PLANES, "fill_masked: too many planes");
    if known.iter().all(|&k| k) {
        return;
    }
    for (i, (p, &k)) in s.packed.iter_mut().zip(known).enumerate() {
        let wt = if k { 1.0 } else { 0.0 };
        p[0] = wt;
        for (l, plane) in planes.iter().enumerate() {
            p[l + 1] = if k { plane[i] } else { 0.0 };
        }
    }
    box_sum_lanes(&s.packed, w, h, r, &mut s.tmp, &mut s.sums);
    for (i, &k) in known.iter().enumerate() {
        if !k {
            let sum = &s.sums[i];
            for (l, plane) in planes.iter_mut().enumerate() {
                // Sums of 0/1 weights are whole numbers; half a pixel tells none from some.
                plane[i] = if sum[0] > 0.5 {
                    sum[l + 1] / sum[0]
                } else {
                    empty
                };
            }
        }
    }
}

/// Grows `mask` (true = set) by one pixel in the 8-neighbourhood (a 3 x 3 square), into
/// `out`: a column pass into `out`, then a row pass in place (the left neighbour's value
/// before its growth kept in a scalar), with no buffer allocated.
pub(crate) fn dilate(mask: &[bool], w: usize, h: usize, out: &mut [bool]) {
    for y in 0..h {
        let dst = &mut out[y * w..(y + 1) * w];
        let cur = &mask[y * w..(y + 1) * w];
        let above = (y > 0).then(|| &mask[(y - 1) * w..y * w]);
        let below = (y + 1 < h).then(|| &mask[(y + 1) * w..(y + 2) * w]);
        for x in 0..w {
            dst[x] = cur[x] || above.is_some_and(|a| a[x]) || below.is_some_and(|b| b[x]);
        }
    }
    for y in 0..h {
        let row = &mut out[y * w..(y + 1) * w];
        let mut left = false;
        for x in 0..w {
            let c = row[x];
            row[x] = c || left || (x + 1 < w && row[x + 1]);
            left = c;
        }
    }
}

/// One 4-connected component of a mask.
#[derive(Debug, Clone)]
pub(crate) struct Component {
    /// Its pixels' indices (row-major).
    pub(crate) pixels: Vec<usize>,
}

/// The 4-connected components of `mask`, largest first.
pub(crate) fn components(mask: &[bool], w: usize, h: usize) -> Vec<Component> {
    let mut seen = vec![false; w * h];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !mask[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut pixels = Vec::new();
        while let Some(i) = stack.pop() {
            pixels.push(i);
            let (x, y) = (i % w, i / w);
            let mut visit = |j: usize| {
                if mask[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < w {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - w);
            }
            if y + 1 < h {
                visit(i + w);
            }
        }
        out.push(Component { pixels });
    }
    out.sort_by_key(|c| std::cmp::Reverse(c.pixels.len()));
    out
}

/// `region` with its holes filled: every pixel not reachable from the frame's border through
/// pixels outside `region` joins it.
pub(crate) fn fill_holes(region: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut outside = vec![false; w * h];
    let mut stack = Vec::new();
    let seed = |i: usize, outside: &mut [bool], stack: &mut Vec<usize>| {
        if !region[i] && !outside[i] {
            outside[i] = true;
            stack.push(i);
        }
    };
    for x in 0..w {
        seed(x, &mut outside, &mut stack);
        seed((h - 1) * w + x, &mut outside, &mut stack);
    }
    for y in 0..h {
        seed(y * w, &mut outside, &mut stack);
        seed(y * w + w - 1, &mut outside, &mut stack);
    }
    while let Some(i) = stack.pop() {
        let (x, y) = (i % w, i / w);
        if x > 0 {
            seed(i - 1, &mut outside, &mut stack);
        }
        if x + 1 < w {
            seed(i + 1, &mut outside, &mut stack);
        }
        if y > 0 {
            seed(i - w, &mut outside, &mut stack);
        }
        if y + 1 < h {
            seed(i + w, &mut outside, &mut stack);
        }
    }
    outside.iter().map(|&o| !o).collect()
}

/// The `q`-quantile (0 to 1) of `v` (reorders `v`); NaN for an empty slice.
pub(crate) fn quantile(v: &mut [f32], q: f64) -> f32 {
    if v.is_empty() {
        return f32::NAN;
    }
    let k = ((v.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
    let (_, x, _) = v.select_nth_unstable_by(k, f32::total_cmp);
    *x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_sums_equal_the_brute_force_sums() {
        let (w, h, r) = (13, 9, 2);
        let v: Vec<f32> = (0..w * h).map(|i| (i % 7) as f32 - 2.0).collect();
        let mut tmp = vec![0.0; w * h];
        let mut out = vec![0.0; w * h];
        box_sum(&v, w, h, r, &mut tmp, &mut out);
        for y in 0..h {
            for x in 0..w {
                let mut s = 0.0;
                for yy in y.saturating_sub(r)..=(y + r).min(h - 1) {
                    for xx in x.saturating_sub(r)..=(x + r).min(w - 1) {
                        s += v[yy * w + xx];
                    }
                }
                assert!((out[y * w + x] - s).abs() < 1e-4, "({x}, {y})");
            }
        }
    }

    #[test]
    fn dilation_is_the_3x3_square_on_a_random_mask() {
        let mut rng = crate::SplitMix64(5);
        for (w, h) in [(17, 11), (1, 6), (7, 1)] {
            let mask: Vec<bool> = (0..w * h)
                .map(|_| rng.next_u64().is_multiple_of(9))
                .collect();
            let mut out = vec![false; w * h];
            dilate(&mask, w, h, &mut out);
            for y in 0..h {
                for x in 0..w {
                    let want = (y.saturating_sub(1)..=(y + 1).min(h - 1)).any(|yy| {
                        (x.saturating_sub(1)..=(x + 1).min(w - 1)).any(|xx| mask[yy * w + xx])
                    });
                    assert_eq!(out[y * w + x], want, "{w}x{h} ({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn holes_are_filled_and_components_counted() {
        let (w, h) = (9, 7);
        let mut ring = vec![false; w * h];
        for y in 1..6 {
            for x in 1..6 {
                ring[y * w + x] = !(2..5).contains(&x) || !(2..5).contains(&y);
            }
        }
        ring[3 * w + 7] = true;
        let mut grown = vec![false; w * h];
        dilate(&ring, w, h, &mut grown);
        assert!(!grown[8] && grown[3 * w + 8] && !grown[3 * w + 3] && grown[2 * w + 2]);
        assert!(grown[0] && !ring[0]);
        let comps = components(&ring, w, h);
        assert_eq!(comps.len(), 2);
        assert_eq!(comps[0].pixels.len(), 16);
        let filled = fill_holes(&ring, w, h);
        assert!(filled[3 * w + 3]);
        assert!(!filled[0]);
    }
}
