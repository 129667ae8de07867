//! CPU twin of `shaders/match_dots.wgsl`.
//!
//! Algorithm (keep in sync with the shader's header). Input: one prediction per reference marker
//! (the reference position for a lone frame, the previous position when tracking a sequence).
//! 1. Pass 1, `nearest_dot_per_marker` + `nearest_marker_per_dot` + `resolve_mutual`: each
//!    marker takes the nearest accepted dot within `match_radius` of its prediction, each dot the
//!    nearest prediction within the same radius; a pair is matched only when the choice is mutual
//!    (ties go to the lower index). Anything else stays unmatched: a wrong dot is never taken.
//! 2. `fit_affine`: least-squares affine motion q = A p + b from the pass-1 pairs (prediction to
//!    dot), on centred coordinates; fewer than 3 pairs or a degenerate spread give a pure
//!    translation (or the identity without pairs).
//! 3. `predict_affine` then pass 2: the unmatched markers are predicted again through the affine
//!    model and matched, mutually, to the dots nobody claimed. This recovers markers that moved
//!    more than `match_radius` with the rest of the gel (rotations, large shears).

use crate::params::{Affine, Dot, NONE};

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
        }
    }
}

#[inline]
fn dist2(a: [f32; 2], d: &Dot) -> f32 {
    let dx = d.x - a[0];
    let dy = d.y - a[1];
    dx * dx + dy * dy
}

/// For every unassigned marker: the nearest accepted, unclaimed dot within `radius`.
pub fn nearest_dot_per_marker(
    radius: f32,
    pred: &[[f32; 2]],
    dots: &[Dot],
    assign: &[u32],
    claimed: &[u32],
    out: &mut [u32],
) {
    let r2 = radius * radius;
    for (i, o) in out.iter_mut().enumerate() {
        *o = NONE;
        if assign[i] != NONE {
            continue;
        }
        let mut best = r2;
        for (j, d) in dots.iter().enumerate() {
            if d.contrast <= 0.0 || claimed[j] != 0 {
                continue;
            }
            let e = dist2(pred[i], d);
            if e <= best && (*o == NONE || e < best) {
                best = e;
                *o = j as u32;
            }
        }
    }
}

/// For every accepted, unclaimed dot: the nearest unassigned marker prediction within `radius`.
pub fn nearest_marker_per_dot(
    radius: f32,
    pred: &[[f32; 2]],
    dots: &[Dot],
    assign: &[u32],
    claimed: &[u32],
    out: &mut [u32],
) {
    let r2 = radius * radius;
    for (j, o) in out.iter_mut().enumerate() {
        *o = NONE;
        let d = &dots[j];
        if d.contrast <= 0.0 || claimed[j] != 0 {
            continue;
        }
        let mut best = r2;
        for (i, &pi) in pred.iter().enumerate() {
            if assign[i] != NONE {
                continue;
            }
            let e = dist2(pi, d);
            if e <= best && (*o == NONE || e < best) {
                best = e;
                *o = i as u32;
            }
        }
    }
}

/// Keeps the mutual choices: marker i and dot j are matched when each chose the other.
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

/// Solves A = Sqp Spp^-1, b = mean_q - A mean_p; falls back to a translation when degenerate.
pub fn affine_from_moments(
    n: u32,
    mp: [f32; 2],
    mq: [f32; 2],
    spp: [f32; 3],
    sqp: [f32; 4],
) -> Affine {
    let [sxx, sxy, syy] = spp;
    let det = sxx * syy - sxy * sxy;
    let tr = 0.5 * (sxx + syy);
    let mut a = [1.0, 0.0, 0.0, 1.0];
    if n >= 3 && det > 0.05 * tr * tr && det > 0.0 {
        let inv = 1.0 / det;
        a = [
            (sqp[0] * syy - sqp[1] * sxy) * inv,
            (sqp[1] * sxx - sqp[0] * sxy) * inv,
            (sqp[2] * syy - sqp[3] * sxy) * inv,
            (sqp[3] * sxx - sqp[2] * sxy) * inv,
        ];
    }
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

/// Runs the whole stage; `bufs.assign` holds the result.
pub fn match_dots(radius: f32, pred: &[[f32; 2]], dots: &[Dot], bufs: &mut MatchBuffers) {
    let m = pred.len();
    bufs.assign[..m].fill(NONE);
    bufs.dot_claimed.clear();
    bufs.dot_claimed.resize(dots.len(), 0);
    bufs.dot_best.clear();
    bufs.dot_best.resize(dots.len(), NONE);

    let b = &mut *bufs;
    nearest_dot_per_marker(
        radius,
        pred,
        dots,
        &b.assign,
        &b.dot_claimed,
        &mut b.marker_best,
    );
    nearest_marker_per_dot(
        radius,
        pred,
        dots,
        &b.assign,
        &b.dot_claimed,
        &mut b.dot_best,
    );
    resolve_mutual(
        &b.marker_best,
        &b.dot_best,
        &mut b.assign,
        &mut b.dot_claimed,
    );

    b.affine = fit_affine(pred, dots, &b.assign);
    predict_affine(&b.affine, pred, &mut b.pred2);

    nearest_dot_per_marker(
        radius,
        &b.pred2,
        dots,
        &b.assign,
        &b.dot_claimed,
        &mut b.marker_best,
    );
    nearest_marker_per_dot(
        radius,
        &b.pred2,
        dots,
        &b.assign,
        &b.dot_claimed,
        &mut b.dot_best,
    );
    resolve_mutual(
        &b.marker_best,
        &b.dot_best,
        &mut b.assign,
        &mut b.dot_claimed,
    );
}
