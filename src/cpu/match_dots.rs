//! CPU twin of `shaders/match_dots.wgsl`.
//!
//! Algorithm (keep in sync with the shader's header). Input: one prediction per reference marker
//! (the reference position for a lone frame, the previous position when tracking a sequence).
//! 1. Pass 1, the mutual pass `nearest_dot_per_marker` + `nearest_marker_per_dot` +
//!    `resolve_mutual` on the predictions: each unassigned marker takes the nearest accepted,
//!    unclaimed dot within `match_radius` of its prediction, each such dot the nearest
//!    unassigned prediction within the same radius; a pair is matched only when the choice is
//!    mutual (ties go to the lower index). Anything else stays unmatched.
//! 2. `neighbour_support` + `release_unsupported`: a pass-1 pair is kept only when more of its
//!    matched lattice neighbours (the calibration's table) moved with it than against it,
//!    "with" meaning their displacements from the predictions differ by under
//!    [`NEIGHBOUR_AGREEMENT_SPACINGS`]; a pair that no neighbour confirms is released. A marker that moved past `match_radius` (the outer
//!    markers of a lone frame rotated by a few degrees) can only have found another marker's
//!    dot, whose displacement is off its neighbours' by a dot distance; the pairs of the
//!    markers that moved less than the radius agree with each other.
//! 3. `fit_affine`: least-squares affine motion q = A p + b from the kept pairs (prediction to
//!    dot), on centred coordinates; fewer than [`AFFINE_MIN_PAIRS`] pairs or a degenerate spread
//!    ([`solve_lsq_2x2`]) give a pure translation (or the identity without pairs).
//!    `predict_affine` writes the affine predictions.
//! 4. `release_off_model`: a kept pair whose dot lies beyond `match_radius` of the marker's
//!    affine prediction is released too (a whole region that slipped by the same lattice step
//!    agrees within itself, not with the model).
//! 5. Pass 2, the same mutual pass on the affine predictions: the unmatched markers are
//!    matched, mutually, to the dots nobody claimed. This recovers markers that moved more than
//!    `match_radius` with the rest of the gel (rotations, large shears).
//! 6. Pass 3, the same mutual pass on the predictions again: a released pair whose dot no
//!    affine prediction took is matched back (motion the affine model does not describe, as a
//!    press's).
//!
//! Steps 2 to 6 run [`MATCH_ROUNDS`] times (once); the last round's affine prediction is kept.
use super::lsq::solve_lsq_2x2;
use super::simd::multiversion;
use crate::params::{Affine, Dot, NONE};

/// The affine fit needs this many pairs (three points in general position fix its six
/// parameters); with fewer it is a pure translation. Keep in sync with `AFFINE_MIN_PAIRS` in
/// `shaders/match_dots.wgsl`.
pub const AFFINE_MIN_PAIRS: u32 = 3;

/// Two lattice neighbours' displacements agree (step 2) when they differ by less than this many
/// lattice spacings. A gel's field is smooth: neighbours (up to 1.6 spacings apart) move
/// together within the strain times their distance, 0.14 spacings under a 5 degree rotation
/// and under 0.07 in the GelSight Mini press and slide; a pair on another marker's dot is off by
/// that dot's distance, at least 0.7 spacings (a random layout's closest dots). Keep in sync with
/// `NEIGHBOUR_AGREEMENT_SPACINGS` in `shaders/match_dots.wgsl`.
pub const NEIGHBOUR_AGREEMENT_SPACINGS: f32 = 0.3;

/// Steps 2 to 6 run this many times. One: a second round (neighbour check, fit and passes on
/// the whole assignment) was measured to fix no more synthetic frames (none of 570 lone
/// rotations and dilations of square, hex and random gels at 320 x 240 to 960 x 720 has a
/// marker on another's dot after one round) and to turn the GelSlim reference's 5 degree lone
/// frame, whose outer lattice sectors snap by one step as a whole, into broken sectors (curl
/// 4.8 % off, `tracking_lost`). The GPU host (`src/gpu/match_dots.rs`) encodes this many
/// rounds.
pub const MATCH_ROUNDS: usize = 1;

/// The reference lattice the neighbour check of step 2 reads.
#[derive(Clone, Copy, Debug)]
pub struct Lattice<'a> {
    /// `stride` neighbour indices per marker, `NONE`-padded (the calibration's table).
    pub neighbors: &'a [u32],
    /// Slots per marker in `neighbors`.
    pub stride: usize,
    /// The lattice spacing, working px.
    pub spacing: f32,
}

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

/// Step 2, for every marker matched in pass 1: `keep[i]` is its dot when more of its matched
/// neighbours agree with its displacement from the prediction than disagree
/// ([`NEIGHBOUR_AGREEMENT_SPACINGS`]), else NONE: a pair no neighbour confirms is released.
pub fn neighbour_support(
    lattice: &Lattice<'_>,
    pred: &[[f32; 2]],
    dots: &[Dot],
    assign: &[u32],
    keep: &mut [u32],
) {
    let tol = NEIGHBOUR_AGREEMENT_SPACINGS * lattice.spacing;
    let tol2 = tol * tol;
    let shift = |i: usize, j: u32| {
        let d = &dots[j as usize];
        [d.x - pred[i][0], d.y - pred[i][1]]
    };
    for (i, k) in keep.iter_mut().enumerate() {
        let j = assign[i];
        *k = j;
        if j == NONE {
            continue;
        }
        let u = shift(i, j);
        let (mut agree, mut disagree) = (0u32, 0u32);
        for &n in &lattice.neighbors[i * lattice.stride..(i + 1) * lattice.stride] {
            if n == NONE || assign[n as usize] == NONE {
                continue;
            }
            let v = shift(n as usize, assign[n as usize]);
            let (dx, dy) = (u[0] - v[0], u[1] - v[1]);
            if dx * dx + dy * dy < tol2 {
                agree += 1;
            } else {
                disagree += 1;
            }
        }
        if agree <= disagree {
            *k = NONE;
        }
    }
}

/// Step 2: the pairs `neighbour_support` did not keep are released (marker unassigned, dot
/// unclaimed).
pub fn release_unsupported(keep: &[u32], assign: &mut [u32], claimed: &mut [u32]) {
    for (a, &k) in assign.iter_mut().zip(keep) {
        if *a != NONE && k == NONE {
            claimed[*a as usize] = 0;
            *a = NONE;
        }
    }
}

/// Step 4: pairs whose dot is beyond `radius` of the marker's affine prediction are released.
pub fn release_off_model(
    radius: f32,
    pred2: &[[f32; 2]],
    dots: &[Dot],
    assign: &mut [u32],
    claimed: &mut [u32],
) {
    let r2 = radius * radius;
    for (a, p) in assign.iter_mut().zip(pred2) {
        if *a == NONE {
            continue;
        }
        let d = &dots[*a as usize];
        let (dx, dy) = (d.x - p[0], d.y - p[1]);
        if dx * dx + dy * dy > r2 {
            claimed[*a as usize] = 0;
            *a = NONE;
        }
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
/// choices are kept ([`resolve_mutual`]). Passes 1 and 3 run it on the predictions, pass 2 on the
/// affine predictions.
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
pub fn match_dots(
    radius: f32,
    lattice: &Lattice<'_>,
    pred: &[[f32; 2]],
    dots: &[Dot],
    bufs: &mut MatchBuffers,
) {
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

    // Pass 1.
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
    for _ in 0..MATCH_ROUNDS {
        // Step 2 (marker_best is free until the next pass: the kept pairs).
        neighbour_support(lattice, pred, dots, assign, marker_best);
        release_unsupported(marker_best, assign, dot_claimed);
        // Steps 3 and 4.
        *affine = fit_affine(pred, dots, assign);
        predict_affine(affine, pred, pred2);
        release_off_model(radius, pred2, dots, assign, dot_claimed);
        // Passes 2 and 3.
        for from in [&pred2[..], pred] {
            mutual_pass(
                radius,
                from,
                dots,
                marker_best,
                dot_best,
                assign,
                dot_claimed,
                points,
            );
        }
    }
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

    /// No neighbour table: every pass-1 pair is kept by step 2.
    const NO_LATTICE: Lattice<'static> = Lattice {
        neighbors: &[],
        stride: 0,
        spacing: 10.0,
    };

    fn run(radius: f32, pred: &[[f32; 2]], dots: &[Dot]) -> MatchBuffers {
        let mut b = MatchBuffers::new(pred.len(), dots.len());
        match_dots(radius, &NO_LATTICE, pred, dots, &mut b);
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

    /// An n x n lattice of spacing 10 and its image under q = A p + b.
    fn square(n: usize, a: [f32; 4], b: [f32; 2]) -> (Vec<[f32; 2]>, Vec<Dot>) {
        let p: Vec<[f32; 2]> = (0..n * n)
            .map(|i| [10.0 * (i % n) as f32, 10.0 * (i / n) as f32])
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

    /// A 5 x 5 lattice of spacing 10 and its image under q = A p + b.
    fn lattice(a: [f32; 4], b: [f32; 2]) -> (Vec<[f32; 2]>, Vec<Dot>) {
        square(5, a, b)
    }

    /// The assignment of pass 1 alone.
    fn pass_1(radius: f32, pred: &[[f32; 2]], dots: &[Dot]) -> Vec<u32> {
        let mut b = MatchBuffers::new(pred.len(), dots.len());
        let mut assign = vec![NONE; pred.len()];
        let mut claimed = vec![0; dots.len()];
        let mut dot_best = vec![NONE; dots.len()];
        mutual_pass(
            radius,
            pred,
            dots,
            &mut b.marker_best,
            &mut dot_best,
            &mut assign,
            &mut claimed,
            &mut b.points,
        );
        assign
    }

    /// Slots per marker of [`neighbour_table`].
    const STRIDE: usize = 8;

    /// The neighbours of each point within 1.6 spacings of 10 (the calibration's radius),
    /// `STRIDE` slots, NONE-padded.
    fn neighbour_table(p: &[[f32; 2]]) -> Vec<u32> {
        let mut t = vec![NONE; p.len() * STRIDE];
        for (i, a) in p.iter().enumerate() {
            let near = (0..p.len())
                .filter(|&j| j != i && (p[j][0] - a[0]).hypot(p[j][1] - a[1]) <= 16.0)
                .take(STRIDE);
            for (k, j) in near.enumerate() {
                t[i * STRIDE + k] = j as u32;
            }
        }
        t
    }

    /// Rotation by `deg` degrees about `c`: (A, b).
    fn rotation(deg: f32, c: f32) -> ([f32; 4], [f32; 2]) {
        let (s, co) = deg.to_radians().sin_cos();
        (
            [co, -s, s, co],
            [c - (co * c - s * c), c - (s * c + co * c)],
        )
    }

    #[test]
    fn pass_2_recovers_markers_that_moved_past_the_radius_with_the_gel() {
        // A rotation by 8 degrees about the lattice centre: the outer markers move up to 4 px,
        // beyond the 3 px radius, the inner ones less.
        let s = 8f32.to_radians().sin();
        let (a, b) = rotation(8.0, 20.0);
        let (pred, dots) = lattice(a, b);
        let table = neighbour_table(&pred);
        let grid = Lattice {
            neighbors: &table,
            stride: STRIDE,
            spacing: 10.0,
        };
        let first = pass_1(3.0, &pred, &dots);
        let pairs = first.iter().filter(|&&j| j != NONE).count();
        assert!((3..25).contains(&pairs), "pass 1: {pairs} pairs");
        let mut bufs = MatchBuffers::new(pred.len(), dots.len());
        match_dots(3.0, &grid, &pred, &dots, &mut bufs);
        let (assign, affine) = (bufs.assign.clone(), bufs.affine);
        assert!(affine.pairs >= 3 && affine.pairs < 25, "{affine:?}");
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

    /// A jittered 9 x 9 lattice of spacing 10 (each point moved by up to 3 px in x and y, a
    /// hand-made gel) and its image under q = A p + b.
    fn jittered(a: [f32; 4], b: [f32; 2]) -> (Vec<[f32; 2]>, Vec<Dot>) {
        // A fixed integer hash to [0, 1): the same points on every platform.
        let h = |i: u32| {
            let mut x = i.wrapping_mul(2_654_435_761);
            x ^= x >> 13;
            x = x.wrapping_mul(0x5bd1_e995);
            x ^= x >> 15;
            x as f32 / 4_294_967_296.0
        };
        let model = Affine {
            a,
            b,
            pairs: 0,
            _pad: 0,
        };
        let p: Vec<[f32; 2]> = (0..81u32)
            .map(|k| {
                [
                    10.0 * (k % 9) as f32 + 3.0 * (2.0 * h(2 * k) - 1.0),
                    10.0 * (k / 9) as f32 + 3.0 * (2.0 * h(2 * k + 1) - 1.0),
                ]
            })
            .collect();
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
    fn markers_that_moved_past_the_radius_onto_a_neighbours_dot_are_matched_to_their_own() {
        // A hand-made gel rotated by 8 degrees about its centre, radius 4 (0.4 spacings): the
        // markers within about 30 px of the centre find their own dots in pass 1; outer ones
        // moved up to 8 px, and several of them find another marker's dot within the radius,
        // unclaimed because its own marker moved away.
        let (a, b) = rotation(8.0, 40.0);
        let (pred, dots) = jittered(a, b);
        let table = neighbour_table(&pred);
        let grid = Lattice {
            neighbors: &table,
            stride: STRIDE,
            spacing: 10.0,
        };
        // Pass 1 alone takes other markers' dots: the case this test is about.
        let assign = pass_1(4.0, &pred, &dots);
        let wrong = (0..pred.len())
            .filter(|&i| assign[i] != NONE && assign[i] != i as u32)
            .count();
        assert!(wrong >= 4, "pass 1 took {wrong} other markers' dots");
        let mut bufs = MatchBuffers::new(pred.len(), dots.len());
        match_dots(4.0, &grid, &pred, &dots, &mut bufs);
        assert_eq!(
            bufs.assign,
            (0..81).collect::<Vec<u32>>(),
            "every marker on its own dot"
        );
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
