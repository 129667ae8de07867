//! The 2x2 least-squares solve of the field stage (displacement gradient) and the match stage
//! (affine motion). Twin: `solve_lsq_2x2` in `shaders/common.wgsl`; keep the two in sync.

/// A spread S = sum x x^T is degenerate unless det(S) > `LSQ_MIN_SPREAD` (trace(S)/2)^2, i.e.
/// 4 l1 l2 / (l1 + l2)^2 > 0.05 for its eigenvalues: the weaker axis keeps at least about 1.3 %
/// of the stronger one's variance. Nearly collinear points leave the solution across their line
/// undetermined (noise divided by a tiny eigenvalue). Keep in sync with `LSQ_MIN_SPREAD` in
/// `shaders/common.wgsl`.
pub const LSQ_MIN_SPREAD: f32 = 0.05;

/// Least squares of y = M x over pairs: M = A S^-1, with S = sum x x^T given as
/// `[sxx, sxy, syy]` and A = sum y x^T as `[axx, axy, ayx, ayy]` (row-major). Returns M
/// row-major, or `None` when the spread is degenerate (see [`LSQ_MIN_SPREAD`]) or not finite.
#[inline]
pub fn solve_lsq_2x2(s: [f32; 3], a: [f32; 4]) -> Option<[f32; 4]> {
    let [sxx, sxy, syy] = s;
    let det = sxx * syy - sxy * sxy;
    let tr = 0.5 * (sxx + syy);
    if !(det > LSQ_MIN_SPREAD * tr * tr && det > 0.0) {
        return None;
    }
    let inv = 1.0 / det;
    Some([
        (a[0] * syy - a[1] * sxy) * inv,
        (a[1] * sxx - a[0] * sxy) * inv,
        (a[2] * syy - a[3] * sxy) * inv,
        (a[3] * sxx - a[2] * sxy) * inv,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// S and A of the pairs (x, M x).
    fn moments(points: &[[f32; 2]], m: [f32; 4]) -> ([f32; 3], [f32; 4]) {
        let (mut s, mut a) = ([0.0f32; 3], [0.0f32; 4]);
        for &[x, y] in points {
            let (qx, qy) = (m[0] * x + m[1] * y, m[2] * x + m[3] * y);
            s[0] += x * x;
            s[1] += x * y;
            s[2] += y * y;
            a[0] += qx * x;
            a[1] += qx * y;
            a[2] += qy * x;
            a[3] += qy * y;
        }
        (s, a)
    }

    #[test]
    fn recovers_a_general_matrix_from_a_good_spread() {
        let m = [0.9, -0.2, 0.35, 1.1];
        let (s, a) = moments(&[[1.0, 0.0], [0.0, 1.0], [-1.0, 0.5], [0.3, -0.8]], m);
        let got = solve_lsq_2x2(s, a).expect("a good spread");
        for (g, w) in got.iter().zip(m) {
            assert!((g - w).abs() < 1e-5, "{got:?} vs {m:?}");
        }
    }

    #[test]
    fn collinear_points_are_degenerate() {
        let (s, a) = moments(
            &[[1.0, 2.0], [2.0, 4.0], [-1.0, -2.0]],
            [1.0, 0.0, 0.0, 1.0],
        );
        assert_eq!(solve_lsq_2x2(s, a), None);
    }

    #[test]
    fn the_threshold_sits_at_the_stated_eigenvalue_ratio() {
        // Axis-aligned spread with eigenvalues 1 and r: 4 r / (1 + r)^2 against 0.05.
        let ratio_at_threshold = {
            // Root of 0.05 r^2 + (0.1 - 4) r + 0.05 = 0 below 1.
            let (a, b, c) = (LSQ_MIN_SPREAD, 2.0 * LSQ_MIN_SPREAD - 4.0, LSQ_MIN_SPREAD);
            (-b - (b * b - 4.0 * a * c).sqrt()) / (2.0 * a)
        };
        assert!(
            (ratio_at_threshold - 0.0128).abs() < 1e-3,
            "{ratio_at_threshold}"
        );
        let a = [1.0, 0.0, 0.0, 1.0];
        assert!(solve_lsq_2x2([1.0, 0.0, 1.2 * ratio_at_threshold], a).is_some());
        assert!(solve_lsq_2x2([1.0, 0.0, 0.8 * ratio_at_threshold], a).is_none());
    }

    #[test]
    fn empty_and_non_finite_spreads_are_refused() {
        let a = [1.0, 0.0, 0.0, 1.0];
        assert_eq!(solve_lsq_2x2([0.0; 3], a), None);
        assert_eq!(solve_lsq_2x2([f32::NAN, 0.0, 1.0], a), None);
        assert_eq!(solve_lsq_2x2([f32::INFINITY, 0.0, 1.0], a), None);
    }
}
