//! CPU twin of `shaders/match_dots.wgsl`.
//!
//! Algorithm (keep in sync with the shader's header). Input: one prediction per reference marker
//! (the reference position for a lone frame, the previous position when tracking a sequence).
//! 1. Pass 1, the mutual pass `nearest_dot_per_marker` + `nearest_marker_per_dot` +
//!    `resolve_mutual` on the predictions: each unassigned marker takes the nearest accepted,
//!    unclaimed dot within `match_radius` of its prediction, each such dot the nearest
//!    unassigned prediction within the same radius; a pair is matched only when the choice is
//!    mutual (ties go to the lower index). Anything else stays unmatched: a wrong dot is never
//!    taken.
//! 2. `fit_affine`: least-squares affine motion q = A p + b from the pass-1 pairs (prediction to
//!    dot), on centred coordinates; fewer than [`AFFINE_MIN_PAIRS`] pairs or a degenerate spread
//!    ([`solve_lsq_2x2`]) give a pure translation (or the identity without pairs).
//! 3. `predict_affine` then pass 2, the same mutual pass on the affine predictions: the
//!    unmatched markers are matched, mutually, to the dots nobody claimed. This recovers markers
//!    that moved more than `match_radius` with the rest of the gel (rotations, large shears).

use super::lsq::solve_lsq_2x2;
use super::simd::multiversion;
use crate::params::{Affine, Dot, NONE};

/// The affine fit needs this many pairs (three points in general position fix its six
/// parameters); with fewer it is a pure translation. Keep in sync with `AFFINE_MIN_PAIRS` in
/// `shaders/match_dots.wgsl`.
pub const AFFINE_MIN_PAIRS: u32 = 3;

/// Working buffers of the match stage, allocated once per tracker.
#[derive(Debug, Clone)]
pub struct MatchBuffers {
    /// Best dot of each marker in the current pass.
    pub marker_best: Vec<u32>,
    /// Best marker of each dot in the current pass.
    pub dot_best: Vec<u32>,
    /// Matched dot of each marker, or NONE.
    pub assign: Vec<u32>,
    /// 1 when a dot is matched.
    pub dot_claimed: Vec<u32>,
    /// Pass-2 predictions through the affine model, working px.
    pub pred2: Vec<[f32; 2]>,
    /// The fitted affine model.
    pub affine: Affine,
    /// The points of the current nearest searches.
    pub points: SearchPoints,
}

impl MatchBuffers {
    pub fn new(markers: usize, dot_capacity: usize) -> Self {
        Self {
            marker_best: vec![NONE; markers],
            dot_best: Vec::with_capacity(dot_capacity),
            assign: vec![NONE; markers],
            dot_claimed: Vec::with_capacity(dot_capacity),
            pred2: vec![[0.0; 2]; markers],
            affine: Affine::IDENTITY,
            points: SearchPoints::with_capacity(markers.max(dot_capacity)),
        }
    }
}

/// The points a nearest search chooses from, as a structure of arrays (vector loops): position
/// (working px) and whether the point may be chosen (`u32::MAX`) or not (0).
#[derive(Debug, Clone, Default)]
pub struct SearchPoints {
    x: Vec<f32>,
    y: Vec<f32>,
    choosable: Vec<u32>,
}

impl SearchPoints {
    fn with_capacity(n: usize) -> Self {
        Self {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            choosable: Vec::with_capacity(n),
        }
    }

    /// Refills the points from `(position, choosable)` pairs (the capacity is kept).
    #[inline(always)]
    fn fill(&mut self, points: impl Iterator<Item = ([f32; 2], bool)>) {
        self.x.clear();
        self.y.clear();
        self.choosable.clear();
        for (q, ok) in points {
            self.x.push(q[0]);
            self.y.push(q[1]);
            self.choosable.push(if ok { u32::MAX } else { 0 });
        }
    }

    /// The index of the choosable point nearest to `a` within squared distance `r2`, ties to
    /// the lower index, or NONE: the shader's scan (`e <= best`, the first point of the
    /// smallest distance). The squared distance is dx * dx + dy * dy with d = point - a (the
    /// shader's (dot - prediction)^2 either way round: a negated difference squares to the
    /// same bits). Distances are >= 0, so their bits order like their values: the smallest is
    /// an integer minimum (vector code), then its first index is found.
    #[inline(always)]
    fn nearest(&self, r2: f32, a: [f32; 2]) -> u32 {
        let n = self.x.len();
        let (xs, ys, ok) = (&self.x[..n], &self.y[..n], &self.choosable[..n]);
        // Branch-free: u32::MAX for a point out of reach or not choosable.
        let key = |j: usize| {
            let (dx, dy) = (xs[j] - a[0], ys[j] - a[1]);
            let e = dx * dx + dy * dy;
            let within = if e <= r2 { e.to_bits() } else { u32::MAX };
            within | !ok[j]
        };
        let mut best = u32::MAX;
        for j in 0..n {
            best = best.min(key(j));
        }
        if best == u32::MAX {
            return NONE;
        }
        (0..n)
            .position(|j| key(j) == best)
            .map_or(NONE, |j| j as u32)
    }
}

/// For every unassigned marker: the nearest accepted, unclaimed dot within `radius` (`dots`:
/// the dots, choosable when accepted and unclaimed).
#[inline(always)]
pub fn nearest_dot_per_marker(
    radius: f32,
    pred: &[[f32; 2]],
    dots: &SearchPoints,
    assign: &[u32],
    out: &mut [u32],
) {
    let r2 = radius * radius;
    for (i, o) in out.iter_mut().enumerate() {
        *o = if assign[i] != NONE {
            NONE
        } else {
            dots.nearest(r2, pred[i])
        };
    }
}

/// For every accepted, unclaimed dot: the nearest unassigned marker prediction within `radius`
/// (`markers`: the predictions, choosable when unassigned).
#[inline(always)]
pub fn nearest_marker_per_dot(
    radius: f32,
    dots: &[Dot],
    markers: &SearchPoints,
    claimed: &[u32],
    out: &mut [u32],
) {
    let r2 = radius * radius;
    for (j, o) in out.iter_mut().enumerate() {
        let d = &dots[j];
        *o = if d.contrast <= 0.0 || claimed[j] != 0 {
            NONE
        } else {
            markers.nearest(r2, [d.x, d.y])
        };
    }
}

/// Keeps the mutual choices: marker i and dot j are matched when each chose the other.
#[inline(always)]
pub fn resolve_mutual(
    marker_best: &[u32],
    dot_best: &[u32],
    assign: &mut [u32],
    claimed: &mut [u32],
) {
    for (i, &j) in marker_best.iter().enumerate() {
        if assign[i] == NONE && j != NONE && dot_best[j as usize] == i as u32 {
            assign[i] = j;
            claimed[j as usize] = 1;
        }
    }
}

/// Least-squares affine model from the matched pairs (prediction -> dot).
pub fn fit_affine(pred: &[[f32; 2]], dots: &[Dot], assign: &[u32]) -> Affine {
    // Pass 1: means.
    let (mut n, mut px, mut py, mut qx, mut qy) = (0u32, 0.0f32, 0.0f32, 0.0f32, 0.0f32);
    for (i, &j) in assign.iter().enumerate() {
        if j == NONE {
            continue;
        }
        let d = &dots[j as usize];
        n += 1;
        px += pred[i][0];
        py += pred[i][1];
        qx += d.x;
        qy += d.y;
    }
    if n == 0 {
        return Affine::IDENTITY;
    }
    let nf = n as f32;
    let (mpx, mpy, mqx, mqy) = (px / nf, py / nf, qx / nf, qy / nf);
    // Pass 2: centred second moments.
    let (mut sxx, mut sxy, mut syy) = (0.0f32, 0.0f32, 0.0f32);
    let (mut qxx, mut qxy, mut qyx, mut qyy) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
    for (i, &j) in assign.iter().enumerate() {
        if j == NONE {
            continue;
        }
        let d = &dots[j as usize];
        let (ax, ay) = (pred[i][0] - mpx, pred[i][1] - mpy);
        let (bx, by) = (d.x - mqx, d.y - mqy);
        sxx += ax * ax;
        sxy += ax * ay;
        syy += ay * ay;
        qxx += bx * ax;
        qxy += bx * ay;
        qyx += by * ax;
        qyy += by * ay;
    }
    affine_from_moments(
        n,
        [mpx, mpy],
        [mqx, mqy],
        [sxx, sxy, syy],
        [qxx, qxy, qyx, qyy],
    )
}

/// Solves A = Sqp Spp^-1 ([`solve_lsq_2x2`], at least [`AFFINE_MIN_PAIRS`] pairs), else keeps
/// the identity (a translation); b = mean_q - A mean_p.
pub fn affine_from_moments(
    n: u32,
    mp: [f32; 2],
    mq: [f32; 2],
    spp: [f32; 3],
    sqp: [f32; 4],
) -> Affine {
    let a = (n >= AFFINE_MIN_PAIRS)
        .then(|| solve_lsq_2x2(spp, sqp))
        .flatten()
        .unwrap_or(Affine::IDENTITY.a);
    Affine {
        a,
        b: [
            mq[0] - (a[0] * mp[0] + a[1] * mp[1]),
            mq[1] - (a[2] * mp[0] + a[3] * mp[1]),
        ],
        pairs: n,
        _pad: 0,
    }
}

/// `pred2[i] = A pred[i] + b`.
pub fn predict_affine(affine: &Affine, pred: &[[f32; 2]], pred2: &mut [[f32; 2]]) {
    for (o, p) in pred2.iter_mut().zip(pred) {
        let (x, y) = affine.apply(p[0], p[1]);
        *o = [x, y];
    }
}

/// One mutual pass: the unassigned markers (predicted at `pred`) and the unclaimed accepted
/// dots choose each other ([`nearest_dot_per_marker`], [`nearest_marker_per_dot`]) and the mutual
/// choices are kept ([`resolve_mutual`]). Pass 1 runs it on the predictions, pass 2 on the affine
/// predictions.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn mutual_pass(
    radius: f32,
    pred: &[[f32; 2]],
    dots: &[Dot],
    marker_best: &mut [u32],
    dot_best: &mut [u32],
    assign: &mut [u32],
    claimed: &mut [u32],
    points: &mut SearchPoints,
) {
    // The negated comparison keeps the shader's test for NaN contrasts.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    let choosable = |j: usize, d: &Dot| !(d.contrast <= 0.0) && claimed[j] == 0;
    points.fill(
        dots.iter()
            .enumerate()
            .map(|(j, d)| ([d.x, d.y], choosable(j, d))),
    );
    nearest_dot_per_marker(radius, pred, points, assign, marker_best);
    points.fill(
        pred.iter()
            .zip(assign.iter())
            .map(|(&q, &a)| (q, a == NONE)),
    );
    nearest_marker_per_dot(radius, dots, points, claimed, dot_best);
    resolve_mutual(marker_best, dot_best, assign, claimed);
}

multiversion! {
/// Runs the whole stage; `bufs.assign` holds the result.
pub fn match_dots(radius: f32, pred: &[[f32; 2]], dots: &[Dot], bufs: &mut MatchBuffers) {
    let m = pred.len();
    let MatchBuffers {
        marker_best,
        dot_best,
        assign,
        dot_claimed,
        pred2,
        affine,
        points,
    } = bufs;
    assign[..m].fill(NONE);
    dot_claimed.clear();
    dot_claimed.resize(dots.len(), 0);
    dot_best.clear();
    dot_best.resize(dots.len(), NONE);

    mutual_pass(
        radius,
        pred,
        dots,
        marker_best,
        dot_best,
        assign,
        dot_claimed,
        points,
    );
    *affine = fit_affine(pred, dots, assign);
    predict_affine(affine, pred, pred2);
    mutual_pass(
        radius,
        pred2,
        dots,
        marker_best,
        dot_best,
        assign,
        dot_claimed,
        points,
    );
}}

#[cfg(test)]
mod tests {
    use super::*;

    fn dot(x: f32, y: f32) -> Dot {
        Dot {
            x,
            y,
            area: 9.0,
            contrast: 10.0,
        }
    }

    fn run(radius: f32, pred: &[[f32; 2]], dots: &[Dot]) -> MatchBuffers {
        let mut b = MatchBuffers::new(pred.len(), dots.len());
        match_dots(radius, pred, dots, &mut b);
        b
    }

    #[test]
    fn equidistant_markers_tie_to_the_lower_index() {
        // Two markers 1 px either side of one dot: the dot picks marker 0.
        let b = run(2.0, &[[9.0, 5.0], [11.0, 5.0]], &[dot(10.0, 5.0)]);
        assert_eq!(b.assign, vec![0, NONE]);
        // One marker between two equidistant dots: it picks dot 0.
        let b = run(2.0, &[[10.0, 5.0]], &[dot(9.0, 5.0), dot(11.0, 5.0)]);
        assert_eq!(b.assign, vec![0]);
    }

    #[test]
    fn only_mutual_choices_match_and_a_dot_is_never_taken_twice() {
        // Marker 0's nearest dot is dot 0, whose nearest marker is marker 1: marker 1 gets it;
        // marker 0 then has no free dot within the radius.
        let pred = [[0.0, 0.0], [1.6, 0.0]];
        let b = run(2.0, &pred, &[dot(1.5, 0.0)]);
        assert_eq!(b.assign, vec![NONE, 0]);
        assert_eq!(b.dot_claimed, vec![1]);
    }

    #[test]
    fn rejected_and_distant_dots_are_never_matched() {
        let rejected = Dot {
            contrast: 0.0,
            ..dot(5.0, 5.0)
        };
        let b = run(2.0, &[[5.0, 5.0]], &[rejected, dot(7.5, 5.0)]);
        assert_eq!(b.assign, vec![NONE]);
        // On the radius counts as inside.
        let b = run(2.5, &[[5.0, 5.0]], &[rejected, dot(7.5, 5.0)]);
        assert_eq!(b.assign, vec![1]);
    }

    /// A 5 x 5 lattice of spacing 10 and its image under q = A p + b.
    fn lattice(a: [f32; 4], b: [f32; 2]) -> (Vec<[f32; 2]>, Vec<Dot>) {
        let p: Vec<[f32; 2]> = (0..25)
            .map(|i| [10.0 * (i % 5) as f32, 10.0 * (i / 5) as f32])
            .collect();
        let model = Affine {
            a,
            b,
            pairs: 0,
            _pad: 0,
        };
        let q = p
            .iter()
            .map(|&[x, y]| {
                let (qx, qy) = model.apply(x, y);
                dot(qx, qy)
            })
            .collect();
        (p, q)
    }

    #[test]
    fn pass_2_recovers_markers_that_moved_past_the_radius_with_the_gel() {
        // A rotation by 8 degrees about the lattice centre: the outer markers move up to 4 px,
        // beyond the 3 px radius, the inner ones less.
        let (s, c) = (8f32.to_radians().sin(), 8f32.to_radians().cos());
        let b = [20.0 - (c * 20.0 - s * 20.0), 20.0 - (s * 20.0 + c * 20.0)];
        let (pred, dots) = lattice([c, -s, s, c], b);
        let mut bufs = MatchBuffers::new(pred.len(), dots.len());
        match_dots(3.0, &pred, &dots, &mut bufs);
        let (assign, affine) = (bufs.assign.clone(), bufs.affine);
        assert!(
            affine.pairs >= 3 && affine.pairs < 25,
            "pass 1: {} pairs",
            affine.pairs
        );
        assert!((affine.a[1] + s).abs() < 1e-3, "{affine:?}");
        assert_eq!(
            assign,
            (0..25).collect::<Vec<u32>>(),
            "every marker on its own dot"
        );
        for (p2, d) in bufs.pred2.iter().zip(&dots) {
            assert!((p2[0] - d.x).abs() < 1e-3 && (p2[1] - d.y).abs() < 1e-3);
        }
    }

    #[test]
    fn the_affine_fit_recovers_a_general_map_and_falls_back_when_degenerate() {
        let (a, b) = ([1.02, 0.05, -0.03, 0.97], [1.5, -0.5]);
        let (pred, dots) = lattice(a, b);
        let all: Vec<u32> = (0..25).collect();
        let fit = fit_affine(&pred, &dots, &all);
        assert_eq!(fit.pairs, 25);
        for (got, want) in fit.a.iter().zip(a) {
            assert!((got - want).abs() < 1e-4, "{fit:?}");
        }
        assert!((fit.b[0] - b[0]).abs() < 1e-3 && (fit.b[1] - b[1]).abs() < 1e-3);

        // Two pairs: a translation by the mean displacement.
        let mut two = vec![NONE; 25];
        two[0] = 0;
        two[6] = 6;
        let fit = fit_affine(&pred, &dots, &two);
        assert_eq!((fit.a, fit.pairs), (Affine::IDENTITY.a, 2));
        let mean_x = 0.5 * ((dots[0].x - pred[0][0]) + (dots[6].x - pred[6][0]));
        let mean_y = 0.5 * ((dots[0].y - pred[0][1]) + (dots[6].y - pred[6][1]));
        assert!((fit.b[0] - mean_x).abs() < 1e-4 && (fit.b[1] - mean_y).abs() < 1e-4);

        // Five pairs on one lattice row: collinear, so a translation too.
        let mut row = vec![NONE; 25];
        for (i, r) in row.iter_mut().enumerate().take(5) {
            *r = i as u32;
        }
        let fit = fit_affine(&pred, &dots, &row);
        assert_eq!((fit.a, fit.pairs), (Affine::IDENTITY.a, 5));

        // No pairs: the identity.
        assert_eq!(fit_affine(&pred, &dots, &[NONE; 25]), Affine::IDENTITY);
    }

    #[test]
    fn a_frame_without_dots_leaves_every_marker_unmatched_at_its_prediction() {
        let pred = [[3.0, 4.0], [13.0, 4.0]];
        let b = run(3.0, &pred, &[]);
        assert_eq!(b.assign, vec![NONE, NONE]);
        assert_eq!(b.affine, Affine::IDENTITY);
        assert_eq!(b.pred2, pred.to_vec());
    }
}
