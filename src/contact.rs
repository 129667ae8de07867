//! Contact and slip per frame: the contact geometry from the contact stage's integer moment
//! sums, and the shear and slip analysis of the markers inside the contact (its calibration is
//! `src/contact_noise.rs`). The per-pixel work is
//! the `contact` stage (`shaders/contact.wgsl`, twin `src/cpu/contact.rs`); everything here
//! runs on the host on a few hundred numbers per frame, the same for both backends.
//!
//! Units: input px (x right, y down) for positions and areas in the image, the sensor frame
//! (x right, z up) for displacements and angles; shading in intensity levels (0-255 scale).

use crate::params::{state, ContactSums, MarkerOut};
use crate::tactile::{ContactFrame, ContactMask};

/// A frame is in contact once its mask covers this many lattice cells (spacing^2): a touch
/// smaller than one lattice cell moves one marker at most and is not told from noise.
pub const CONTACT_ON_LATTICE_CELLS: f32 = 1.0;
/// ...and stays in contact (sequence hysteresis) until the mask falls below this many.
pub const CONTACT_OFF_LATTICE_CELLS: f32 = 0.5;
/// More than this fraction of the measured cells above the threshold is a change of the whole
/// gel's shading (lighting, exposure, another sensor), not a contact: flagged, never a contact.
pub const GLOBAL_CHANGE_FRACTION: f32 = 0.8;
/// A marker follows the contact's stick motion (affine: see [`AFFINE_REFITS`]) when its residual is under this many
/// lattice spacings: well above the tracker's sub-pixel noise, far below the half lattice step
/// at which an assignment becomes ambiguous.
pub const STICK_TOLERANCE_SPACINGS: f32 = 0.1;
/// The stick motion is refitted (affine) at most this many times as it grows from its seed:
/// the set of markers it explains settles in two or three on real and synthetic presses; the
/// bound keeps a frame's cost fixed.
pub const AFFINE_REFITS: usize = 6;
/// An affine stick motion is fitted only to markers whose reference positions spread at least
/// this many lattice spacings (standard deviation) along every direction: a 2 x 2 block of
/// markers reaches it and pins the motion's gradient; a row of markers does not (the fit stays
/// the seed's rigid motion then).
pub const AFFINE_MIN_SPREAD_SPACINGS: f32 = 0.5;
/// A competing seed of the stick motion is the affine motion of the markers within this many
/// lattice spacings of one marker at rest: its 3 x 3 block of neighbours, the smallest
/// neighbourhood that pins a gradient in both directions.
pub const LOCAL_SEED_SPACINGS: f32 = 1.5;
/// `partial_slip` is set when the stick ratio falls below this: less than 70 % of the contact's
/// markers follow one stick motion.
pub const PARTIAL_SLIP_STICK_RATIO: f32 = 0.7;
/// `gross_slip` is set when the contact's footprint slid this many lattice spacings against
/// the gel (see [`ContactState`]): half a lattice step, the distance at which a marker is
/// closer to its neighbour's place than to its own.
pub const GROSS_SLIP_SPACINGS: f32 = 0.5;
/// Fewest matched markers inside the contact for a stick ratio and a rigid fit.
pub const MIN_CONTACT_MARKERS: usize = 4;

/// The frame's contact geometry from the stage's sums: input px, image axes for positions,
/// the sensor frame for the orientation. `cell_px` is the cell edge in input px.
pub(crate) fn geometry(sums: &ContactSums, cell_px: f64, out: &mut ContactFrame) {
    let n = sums.cells as f64;
    out.area_px2 = (n * cell_px * cell_px) as f32;
    out.shading = (sums.shaded > 0).then(|| sums.shading_sum / sums.shaded as f32);
    if sums.cells == 0 {
        out.centroid_px = None;
        out.axes_px = None;
        out.orientation_rad = None;
        return;
    }
    let (mx, my) = (sums.sum_x as f64 / n, sums.sum_y as f64 / n);
    // Cell units; a cell's own extent adds 1/12 to each variance (a uniform square).
    let cxx = sums.sum_xx as f64 / n - mx * mx + 1.0 / 12.0;
    let cyy = sums.sum_yy as f64 / n - my * my + 1.0 / 12.0;
    let cxy = sums.sum_xy as f64 / n - mx * my;
    let half_tr = 0.5 * (cxx + cyy);
    let root = (0.25 * (cxx - cyy).powi(2) + cxy * cxy).sqrt();
    // A uniform ellipse of semi-axes a, b has variances a^2 / 4 and b^2 / 4 along its axes.
    let major = 2.0 * (half_tr + root).max(0.0).sqrt() * cell_px;
    let minor = 2.0 * (half_tr - root).max(0.0).sqrt() * cell_px;
    out.centroid_px = Some([
        ((mx + 0.5) * cell_px - 0.5) as f32,
        ((my + 0.5) * cell_px - 0.5) as f32,
    ]);
    out.axes_px = Some([major as f32, minor as f32]);
    // Image axes (y down) give the major axis at 0.5 atan2(2 cxy, cxx - cyy) clockwise as
    // displayed; the sensor frame (z up) counts counter-clockwise: the sign flips.
    let theta_img = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    out.orientation_rad = (root > 0.0).then_some(-theta_img as f32);
}

/// Whether cell (`cx`, `cy`) of `mask` is in the contact.
pub(crate) fn in_mask(mask: &ContactMask, x_px: f32, y_px: f32) -> bool {
    let l = mask.cell_px as f32;
    if x_px < -0.5 || y_px < -0.5 {
        return false;
    }
    // Both are at least 0 here, so truncation is the floor (without a call to floorf on
    // targets without SSE 4.1's rounding).
    let (cx, cy) = (((x_px + 0.5) / l) as u32, ((y_px + 0.5) / l) as u32);
    if cx >= mask.cells_x || cy >= mask.cells_y {
        return false;
    }
    let i = (cy * mask.cells_x + cx) as usize;
    mask.words
        .get(i >> 5)
        .is_some_and(|w| (w >> (i & 31)) & 1 != 0)
}

/// Scratch space of [`slip`], one entry per marker (no allocation once sized).
#[derive(Clone, Debug, Default)]
pub(crate) struct SlipScratch {
    /// Reference and current position of the matched markers inside the contact, input px.
    pairs: Vec<([f64; 2], [f64; 2])>,
    /// Each pair's displacement, input px.
    disp: Vec<[f64; 2]>,
    /// Whether each pair follows the stick motion.
    inlier: Vec<bool>,
}

impl SlipScratch {
    pub(crate) fn new(markers: usize) -> Self {
        Self {
            pairs: Vec::with_capacity(markers),
            disp: Vec::with_capacity(markers),
            inlier: Vec::with_capacity(markers),
        }
    }
}

/// The stick motion q = A p + t, input px, image axes: an affine motion (a rigid motion when A
/// is a rotation).
#[derive(Clone, Copy, Debug)]
struct Motion {
    /// The linear part, row-major.
    a: [[f64; 2]; 2],
    t: [f64; 2],
}

impl Motion {
    /// No motion.
    const IDENTITY: Self = Self {
        a: [[1.0, 0.0], [0.0, 1.0]],
        t: [0.0; 2],
    };

    /// A translation by `t`.
    fn translation(t: [f64; 2]) -> Self {
        Self {
            t,
            ..Self::IDENTITY
        }
    }

    fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let a = &self.a;
        [
            a[0][0] * p[0] + a[0][1] * p[1] + self.t[0],
            a[1][0] * p[0] + a[1][1] * p[1] + self.t[1],
        ]
    }

    /// The point p with `apply(p) = q` (the linear part of a fitted motion is far from
    /// singular: a stick region is never squashed flat).
    fn invert(&self, q: [f64; 2]) -> [f64; 2] {
        let a = &self.a;
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let (x, y) = (q[0] - self.t[0], q[1] - self.t[1]);
        [
            (a[1][1] * x - a[0][1] * y) / det,
            (-a[1][0] * x + a[0][0] * y) / det,
        ]
    }

    /// The rotation of the linear part (its polar decomposition's), rad, image axes.
    fn rotation(&self) -> f64 {
        let a = &self.a;
        (a[1][0] - a[0][1]).atan2(a[0][0] + a[1][1])
    }

    /// The means of the reference and current positions of the pairs `use_pair` selects, and
    /// their number.
    fn means(
        pairs: &[([f64; 2], [f64; 2])],
        use_pair: &impl Fn(usize) -> bool,
    ) -> (f64, [f64; 2], [f64; 2]) {
        let (mut n, mut sp, mut sq) = (0.0, [0.0; 2], [0.0; 2]);
        for (i, (p, q)) in pairs.iter().enumerate() {
            if use_pair(i) {
                n += 1.0;
                sp = [sp[0] + p[0], sp[1] + p[1]];
                sq = [sq[0] + q[0], sq[1] + q[1]];
            }
        }
        let n1 = f64::max(n, 1.0);
        (n, [sp[0] / n1, sp[1] / n1], [sq[0] / n1, sq[1] / n1])
    }

    /// The least-squares rigid motion (2-D Procrustes) of the pairs `use_pair` selects.
    fn fit_rigid(pairs: &[([f64; 2], [f64; 2])], use_pair: impl Fn(usize) -> bool) -> Option<Self> {
        let (n, mp, mq) = Self::means(pairs, &use_pair);
        if n < 2.0 {
            return None;
        }
        let (mut a, mut b) = (0.0, 0.0);
        for (i, (p, q)) in pairs.iter().enumerate() {
            if use_pair(i) {
                let (px, py) = (p[0] - mp[0], p[1] - mp[1]);
                let (qx, qy) = (q[0] - mq[0], q[1] - mq[1]);
                a += px * qx + py * qy;
                b += px * qy - py * qx;
            }
        }
        let theta = b.atan2(a);
        let (sin, cos) = theta.sin_cos();
        let t = [
            mq[0] - (cos * mp[0] - sin * mp[1]),
            mq[1] - (sin * mp[0] + cos * mp[1]),
        ];
        Some(Self {
            a: [[cos, -sin], [sin, cos]],
            t,
        })
    }

    /// The least-squares affine motion of the pairs `use_pair` selects, when their reference
    /// positions spread at least `min_sd` px (standard deviation) along every direction, so
    /// that they pin the motion's gradient; `None` otherwise.
    fn fit_affine(
        pairs: &[([f64; 2], [f64; 2])],
        use_pair: impl Fn(usize) -> bool,
        min_sd: f64,
    ) -> Option<Self> {
        let (n, mp, mq) = Self::means(pairs, &use_pair);
        if n < 3.0 {
            return None;
        }
        // Centred scatter of the reference positions (s) and cross terms with the current
        // ones (c): A = C S^-1.
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        let mut c = [[0.0; 2]; 2];
        for (i, (p, q)) in pairs.iter().enumerate() {
            if use_pair(i) {
                let (px, py) = (p[0] - mp[0], p[1] - mp[1]);
                let (qx, qy) = (q[0] - mq[0], q[1] - mq[1]);
                sxx += px * px;
                sxy += px * py;
                syy += py * py;
                c[0][0] += qx * px;
                c[0][1] += qx * py;
                c[1][0] += qy * px;
                c[1][1] += qy * py;
            }
        }
        // The scatter's smaller eigenvalue over n is the variance along the narrowest
        // direction.
        let half_tr = 0.5 * (sxx + syy);
        let root = (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt();
        if (half_tr - root) / n < min_sd * min_sd {
            return None;
        }
        let det = sxx * syy - sxy * sxy;
        let inv = [[syy / det, -sxy / det], [-sxy / det, sxx / det]];
        let mut a = [[0.0; 2]; 2];
        for (row, cr) in a.iter_mut().zip(&c) {
            row[0] = cr[0] * inv[0][0] + cr[1] * inv[1][0];
            row[1] = cr[0] * inv[0][1] + cr[1] * inv[1][1];
        }
        let t = [
            mq[0] - (a[0][0] * mp[0] + a[0][1] * mp[1]),
            mq[1] - (a[1][0] * mp[0] + a[1][1] * mp[1]),
        ];
        Some(Self { a, t })
    }
}

/// The shear and slip analysis of one frame, into `out`: the matched markers (`markers`,
/// working px, `reference` their reference positions) whose current position lies in the
/// contact mask, the affine motion most of them follow (grown from the largest group moving
/// together: see [`AFFINE_REFITS`]), the stick
/// ratio, the slip score, `partial_slip`, and the contact region's mean curl and divergence.
/// `to_input` turns working px into input px; `spacing_px` is the lattice spacing, input px.
fn slip(
    markers: &[MarkerOut],
    reference: &[[f32; 2]],
    to_input: impl Fn(f32) -> f32,
    spacing_px: f32,
    scratch: &mut SlipScratch,
    out: &mut ContactFrame,
) -> Option<Motion> {
    let tol = (STICK_TOLERANCE_SPACINGS * spacing_px) as f64;
    scratch.pairs.clear();
    let (mut curl, mut div, mut field) = (0.0f32, 0.0f32, 0u32);
    let mut contact_markers = 0usize;
    for (m, r) in markers.iter().zip(reference) {
        if m.state != state::MATCHED {
            continue;
        }
        let q = [to_input(m.x), to_input(m.y)];
        if !in_mask(&out.mask, q[0], q[1]) {
            continue;
        }
        contact_markers += 1;
        scratch.pairs.push((
            [to_input(r[0]) as f64, to_input(r[1]) as f64],
            [q[0] as f64, q[1] as f64],
        ));
        if m.field_valid != 0 {
            field += 1;
            curl += m.curl;
            div += m.divergence;
        }
    }
    out.contact_markers = contact_markers;
    out.curl = (field > 0).then(|| curl / field as f32);
    out.divergence = (field > 0).then(|| div / field as f32);
    out.stick_ratio = None;
    out.slip_score = None;
    out.stick_rotation_rad = None;
    out.stick_translation_px = None;
    out.partial_slip = false;
    let pairs = &scratch.pairs;
    let n = pairs.len();
    if n < MIN_CONTACT_MARKERS {
        return None;
    }
    let residual2 = |m: &Motion, (p, q): &([f64; 2], [f64; 2])| {
        let e = m.apply(*p);
        (e[0] - q[0]).powi(2) + (e[1] - q[1]).powi(2)
    };
    // The stick motion's seed: the largest group of markers that move together, each within
    // half the tolerance of one of them (so within the tolerance of each other; a wider group
    // would let one compromise motion explain a slip that spreads the markers' motion over
    // twice the tolerance), ties to the smaller sum of differences; the rigid motion of that
    // group by least squares. n^2 differences.
    let half = 0.5 * tol;
    let half2 = half * half;
    let disp = |(p, q): &([f64; 2], [f64; 2])| [q[0] - p[0], q[1] - p[1]];
    scratch.disp.clear();
    scratch.disp.extend(pairs.iter().map(disp));
    let d = &scratch.disp;
    let near2 = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    let mut best: Option<(usize, f64, usize)> = None;
    for (i, &di) in d.iter().enumerate() {
        // Squared distances decide; only the group's own are rooted for the tie-break.
        let (mut k, mut s) = (0usize, 0.0);
        for &dj in d {
            let r2 = near2(dj, di);
            if r2 < half2 {
                k += 1;
                s += r2.sqrt();
            }
        }
        if best.is_none_or(|(bk, bs, _)| k > bk || (k == bk && s < bs)) {
            best = Some((k, s, i));
        }
    }
    let (_, _, seed) = best?;
    let ds = d[seed];
    scratch.inlier.clear();
    scratch
        .inlier
        .extend(d.iter().map(|&dj| near2(dj, ds) < half2));
    let mut stick =
        Motion::fit_rigid(pairs, |k| scratch.inlier[k]).unwrap_or(Motion::translation(ds));
    let tol2 = tol * tol;
    let min_sd = AFFINE_MIN_SPREAD_SPACINGS as f64 * spacing_px as f64;
    // Competing seeds: each marker's neighbourhood (the markers within
    // `LOCAL_SEED_SPACINGS` of it at rest) fitted as an affine motion. In a stuck region that
    // spreads, the group moving together is a thin band (the displacements differ by more than
    // the tolerance across the region), from which no gradient can be grown; a neighbourhood
    // pins the gradient. The seed explaining the most markers within the tolerance wins (ties
    // to the group moving together).
    let inliers_of = |m: &Motion| pairs.iter().filter(|pq| residual2(m, pq) < tol2).count();
    let mut best_count = inliers_of(&stick);
    let reach2 = (LOCAL_SEED_SPACINGS as f64 * spacing_px as f64).powi(2);
    for (p0, _) in pairs {
        let near = |k: usize| near2(pairs[k].0, *p0) <= reach2;
        if let Some(m) = Motion::fit_affine(pairs, near, min_sd) {
            let count = inliers_of(&m);
            if count > best_count {
                best_count = count;
                stick = m;
            }
        }
    }
    for (inl, pq) in scratch.inlier.iter_mut().zip(pairs) {
        *inl = residual2(&stick, pq) < tol2;
    }
    // The seed's motion is a near-translation of a small group; the stick region moves with
    // the object but also spreads under the press (the divergence that the paper reads as
    // normal load) and shears with the gel: an affine motion, which a rigid one leaves as
    // residuals growing to the contact's rim. So the stick motion is grown from the seed: the
    // affine motion of the markers within the tolerance of the current one, refitted until
    // that set stops changing. A slip whose lag is symmetric about the stick region (a
    // slipping annulus) has no affine part, so growing does not take it in.
    for _ in 0..AFFINE_REFITS {
        let inlier = &scratch.inlier;
        match Motion::fit_affine(pairs, |k| inlier[k], min_sd) {
            Some(m) => stick = m,
            None => break,
        }
        let mut changed = false;
        for (inl, pq) in scratch.inlier.iter_mut().zip(pairs) {
            let now = residual2(&stick, pq) < tol2;
            changed |= now != *inl;
            *inl = now;
        }
        if !changed {
            break;
        }
    }
    let (mut k, mut ss) = (0usize, 0.0);
    for pq in pairs {
        let r2 = residual2(&stick, pq);
        k += (r2 < tol2) as usize;
        ss += r2;
    }
    let ratio = k as f32 / n as f32;
    out.stick_ratio = Some(ratio);
    out.slip_score = Some(((ss / n as f64).sqrt() / spacing_px as f64) as f32);
    // Image axes: R(theta) with y down turns clockwise as displayed; the sensor frame's angle
    // is counter-clockwise.
    out.stick_rotation_rad = Some(-stick.rotation() as f32);
    // The stick motion's translation at the contact's centroid, sensor frame.
    if let Some(c) = out.centroid_px {
        let c = [c[0] as f64, c[1] as f64];
        let e = stick.apply(c);
        out.stick_translation_px = Some([(e[0] - c[0]) as f32, -(e[1] - c[1]) as f32]);
    }
    out.partial_slip = ratio < PARTIAL_SLIP_STICK_RATIO;
    Some(stick)
}

/// The contact state a sequence carries from frame to frame: the hysteresis, and the footprint
/// the slide against the gel is measured from.
///
/// Gross slip is the object sliding over the gel: the footprint (the contact mask) moves
/// against the gel points under it. A contact that grows to one side or shrinks moves its
/// centroid too, without sliding, so the centroid's motion is no measure of it. Instead the
/// *anchor*, the footprint of an earlier frame taken back to the gel's rest positions (the
/// reference) by that frame's stick motion, is carried to the current frame by the current
/// stick motion (where that gel is now) and compared with the current mask cell by cell:
/// the anchor's cells the contact left (`lost`) and the contact's cells outside the anchor
/// (`gained`). Growth only gains and shrinking only loses; a slide gains on its leading side
/// what it loses on its trailing one. The slide is the part of the change that a translation
/// explains: `min(gained, lost) (c_gained - c_lost) / max(cells)`, with `c_*` the centroids
/// of the two sets; for a footprint translated by `d` it is exactly `d` (the centroid's
/// shift), for growth or shrinking alone it is 0. The anchor is replaced by the current
/// footprint whenever the contact is larger than the anchor (so a contact that has grown is
/// measured from its grown footprint, and a slide shows as soon as the trailing edge moves),
/// the slide measured so far kept; a sequence's slide is that sum plus the slide from the
/// current anchor.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct ContactState {
    /// The last frame was in contact (hysteresis).
    in_contact: bool,
    /// The anchor's cell centres at the gel's rest positions (reference), input px; empty
    /// before the contact's first frame.
    anchor: Vec<[f64; 2]>,
    /// The anchor's mean point, input px (the sum of an affine motion over the anchor's points is
    /// the motion of this point times their number).
    anchor_mean: [f64; 2],
    /// The slide measured from earlier anchors, input px, image axes.
    slid: [f64; 2],
}

impl ContactState {
    /// A state with room for an anchor of `cells` cells (no allocation per frame).
    pub(crate) fn with_cells(cells: usize) -> Self {
        Self {
            anchor: Vec::with_capacity(cells),
            ..Self::default()
        }
    }

    /// Out of contact: no hysteresis, no anchor (keeping its storage).
    pub(crate) fn reset(&mut self) {
        self.in_contact = false;
        self.anchor.clear();
        self.slid = [0.0; 2];
    }

    /// The current footprint (the set cells of `mask`, `out`'s centroid) becomes the anchor,
    /// taken back to the reference by the stick motion `stick`.
    fn anchor_on(&mut self, mask: &ContactMask, stick: &Motion) {
        self.anchor.clear();
        let (mut sx, mut sy) = (0.0, 0.0);
        for_each_cell(mask, |c| {
            let p = stick.invert(c);
            sx += p[0];
            sy += p[1];
            self.anchor.push(p);
        });
        let n = self.anchor.len().max(1) as f64;
        self.anchor_mean = [sx / n, sy / n];
    }

    /// The slide of the current footprint (`mask`, its `cells` cells with centroid `centroid`)
    /// against the anchor carried by `stick`, input px, image axes (see the type's docs).
    fn slide(
        &self,
        mask: &ContactMask,
        cells: f64,
        centroid: [f64; 2],
        stick: &Motion,
    ) -> [f64; 2] {
        let (mut kept, mut kx, mut ky) = (0usize, 0.0, 0.0);
        for &p in &self.anchor {
            let q = stick.apply(p);
            if in_mask(mask, q[0] as f32, q[1] as f32) {
                kept += 1;
                kx += q[0];
                ky += q[1];
            }
        }
        let na = self.anchor.len() as f64;
        let k = kept as f64;
        let lost = na - k;
        let gained = cells - k;
        let paired = lost.min(gained);
        if paired <= 0.0 {
            return [0.0; 2];
        }
        let all = stick.apply(self.anchor_mean);
        let c_lost = [(na * all[0] - kx) / lost, (na * all[1] - ky) / lost];
        let c_gained = [
            (cells * centroid[0] - kx) / gained,
            (cells * centroid[1] - ky) / gained,
        ];
        let w = paired / na.max(cells);
        [w * (c_gained[0] - c_lost[0]), w * (c_gained[1] - c_lost[1])]
    }
}

/// Calls `f` with the centre of each set cell of `mask`, input px.
fn for_each_cell(mask: &ContactMask, mut f: impl FnMut([f64; 2])) {
    let l = mask.cell_px as f64;
    for (j, &w) in mask.words.iter().enumerate() {
        let mut bits = w;
        while bits != 0 {
            let k = (j * 32 + bits.trailing_zeros() as usize) as u32;
            bits &= bits - 1;
            let (x, y) = (k % mask.cells_x, k / mask.cells_x);
            f([(x as f64 + 0.5) * l - 0.5, (y as f64 + 0.5) * l - 0.5]);
        }
    }
}

/// The whole contact result of one frame into `out`: the backend's mask and sums `raw`, the
/// frame's markers (`markers`, working px) and flags, and the sequence's `state` (`None` for a
/// lone frame: no hysteresis, no slide against the gel).
#[allow(clippy::too_many_arguments)]
pub(crate) fn analyse(
    cal: &crate::calibrate::Calibration,
    raw: &crate::params::ContactOut,
    markers: &[MarkerOut],
    flags: &crate::tactile::FrameFlags,
    state: Option<&mut ContactState>,
    scratch: &mut SlipScratch,
    out: &mut ContactFrame,
) {
    let c = &cal.contact.params;
    let cell_px = c.cell * cal.params.downscale;
    out.mask.cells_x = c.cells_x;
    out.mask.cells_y = c.cells_y;
    out.mask.cell_px = cell_px;
    out.mask.words.clear();
    out.mask.words.extend_from_slice(&raw.mask);
    geometry(&raw.sums, cell_px as f64, out);
    let spacing = cal.spacing_px;
    let lattice_cell = spacing * spacing;
    let trusted = !(flags.no_markers
        || flags.low_match
        || flags.dot_overflow
        || flags.foreign_pattern
        || flags.shading_changed
        || flags.faint_dots
        || flags.mirrored
        || flags.image_damaged);
    let held = state.as_ref().is_some_and(|s| s.in_contact);
    let on_area = if held {
        CONTACT_OFF_LATTICE_CELLS
    } else {
        CONTACT_ON_LATTICE_CELLS
    } * lattice_cell;
    out.in_contact = trusted && out.area_px2 >= on_area;
    let stick = slip(
        markers,
        &cal.reference,
        |v| cal.to_input(v),
        spacing,
        scratch,
        out,
    );
    out.slip_px = None;
    out.gross_slip = false;
    if !out.in_contact {
        if let Some(state) = state {
            state.reset();
        }
        out.partial_slip = false;
        return;
    }
    let Some(state) = state else {
        return;
    };
    state.in_contact = true;
    let Some(centroid) = out.centroid_px.map(|c| [c[0] as f64, c[1] as f64]) else {
        return;
    };
    let cells = raw.sums.cells as f64;
    if state.anchor.is_empty() {
        // The contact's first frame: its footprint is the anchor. Without a stick motion (too
        // few markers in it yet) the gel is taken to be at rest under it.
        state.anchor_on(&out.mask, &stick.unwrap_or(Motion::IDENTITY));
        return;
    }
    // Without a stick motion the gel's motion is unknown: no slide is measured this frame.
    let Some(s) = stick else {
        return;
    };
    let d = state.slide(&out.mask, cells, centroid, &s);
    let total = [state.slid[0] + d[0], state.slid[1] + d[1]];
    if cells > state.anchor.len() as f64 {
        state.slid = total;
        state.anchor_on(&out.mask, &s);
    }
    let slid = total[0].hypot(total[1]);
    out.slip_px = Some(slid as f32);
    out.gross_slip = slid >= (GROSS_SLIP_SPACINGS * spacing) as f64;
}

/// Whether the frame's shading changed all over the gel (see [`GLOBAL_CHANGE_FRACTION`]).
pub(crate) fn shading_changed(sums: &ContactSums) -> bool {
    sums.measured > 0 && sums.passed as f32 > GLOBAL_CHANGE_FRACTION * sums.measured as f32
}
