// match_dots.wgsl: reference markers -> detected dots (twin: src/cpu/match_dots.rs).
//
// Algorithm (keep in sync with the twin's header). Input: one prediction per reference marker.
// 0. reset_markers / reset_dots: nothing assigned, no dot claimed; pred2 (the predictions the
//    next pass matches from) starts as a copy of pred.
// 1. A mutual pass, nearest_dot_per_marker + nearest_marker_per_dot + resolve_mutual: each
//    unassigned marker takes the nearest accepted, unclaimed dot within `match_radius` of its
//    pred2 prediction, each such dot the nearest unassigned prediction within the same radius
//    (loops in index order, so ties go to the lower index); a pair is matched only when the
//    choice is mutual. Pass 1 runs it on the predictions as given.
// 2. neighbour_support + release_unsupported: a pass-1 pair is kept only when more of its
//    matched lattice neighbours (the calibration's table) moved with it than against it, "with"
//    meaning their displacements from the predictions differ by under
//    NEIGHBOUR_AGREEMENT_SPACINGS; a pair that no neighbour confirms is released. A marker that
//    moved past `match_radius` (the outer markers of a lone frame rotated by a few degrees) can
//    only have found another marker's dot, off its neighbours' displacements by a dot distance.
//    neighbour_support writes the kept dot to marker_best (free until the next pass).
// 3. fit_affine (one workgroup): least-squares affine motion q = A p + b from the kept pairs
//    (prediction -> dot) with the twin's two passes: means, then centred second moments (each a
//    strided per-invocation sum followed by a fixed tree, deterministic), then
//    affine_from_moments with the twin's fallbacks (fewer than AFFINE_MIN_PAIRS pairs or a
//    degenerate spread, see solve_lsq_2x2: a translation; no pairs: the identity).
//    predict_affine writes pred2 = A pred + b.
// 4. release_off_model: a kept pair whose dot lies beyond `match_radius` of pred2 is released
//    (a region that slipped by one lattice step agrees within itself, not with the model).
// 5. Pass 2 is the same mutual pass on pred2: it matches the unmatched markers to the dots
//    nobody claimed.
// 6. restore_predictions (pred2 = pred), pass 3, the same mutual pass on the predictions again
//    (a released pair whose dot no affine prediction took is matched back: motion the affine
//    model does not describe), then predict_affine again: field.wgsl reads pred2 (the affine
//    prediction) for the markers that stay unmatched.
// Steps 2 to 6 run MATCH_ROUNDS times (the host's loop, src/gpu/match_dots.rs; the twin's
// constant, once).
// The number of dots is `counts.kept` from detect; per-dot passes cover the dot list's capacity
// and stop at `kept`.

// The affine fit needs this many pairs; with fewer it is a translation.
// Keep in sync with `AFFINE_MIN_PAIRS` in src/cpu/match_dots.rs.
const AFFINE_MIN_PAIRS: u32 = 3u;

// Two lattice neighbours' displacements agree (step 2) when they differ by less than this many
// lattice spacings: a smooth field moves neighbours together (0.14 spacings apart under a 5
// degree rotation), another marker's dot is at least 0.7 spacings away. Keep in sync with
// `NEIGHBOUR_AGREEMENT_SPACINGS` in src/cpu/match_dots.rs.
const NEIGHBOUR_AGREEMENT_SPACINGS: f32 = 0.3;

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> counts: DetectCounts;
@group(0) @binding(2) var<storage, read> dots: array<Dot>;
@group(0) @binding(3) var<storage, read> pred: array<vec2<f32>>;
@group(0) @binding(4) var<storage, read_write> pred2: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read_write> marker_best: array<u32>;
@group(0) @binding(6) var<storage, read_write> dot_best: array<u32>;
@group(0) @binding(7) var<storage, read_write> assign: array<u32>;
@group(0) @binding(8) var<storage, read_write> dot_claimed: array<u32>;
@group(0) @binding(9) var<storage, read_write> affine: Affine;
@group(0) @binding(10) var<storage, read> neighbors: array<u32>;

fn dist2(a: vec2<f32>, d: Dot) -> f32 {
    let dx = d.x - a.x;
    let dy = d.y - a.y;
    return dx * dx + dy * dy;
}

@compute @workgroup_size(WG_1D, 1, 1)
fn reset_markers(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.marker_count) {
        return;
    }
    assign[i] = NONE;
    marker_best[i] = NONE;
    pred2[i] = pred[i];
}

@compute @workgroup_size(WG_1D, 1, 1)
fn reset_dots(@builtin(global_invocation_id) gid: vec3<u32>) {
    let j = gid.x;
    if (j >= counts.kept) {
        return;
    }
    dot_claimed[j] = 0u;
    dot_best[j] = NONE;
}

// The twin's nearest_dot_per_marker, for marker i.
@compute @workgroup_size(WG_1D, 1, 1)
fn nearest_dot_per_marker(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.marker_count) {
        return;
    }
    var o = NONE;
    if (assign[i] == NONE) {
        let p = pred2[i];
        var best = params.match_radius * params.match_radius;
        let n = counts.kept;
        for (var j = 0u; j < n; j++) {
            let d = dots[j];
            if (d.contrast <= 0.0 || dot_claimed[j] != 0u) {
                continue;
            }
            let e = dist2(p, d);
            if (e <= best && (o == NONE || e < best)) {
                best = e;
                o = j;
            }
        }
    }
    marker_best[i] = o;
}

// The twin's nearest_marker_per_dot, for dot j.
@compute @workgroup_size(WG_1D, 1, 1)
fn nearest_marker_per_dot(@builtin(global_invocation_id) gid: vec3<u32>) {
    let j = gid.x;
    if (j >= counts.kept) {
        return;
    }
    var o = NONE;
    let d = dots[j];
    if (d.contrast > 0.0 && dot_claimed[j] == 0u) {
        var best = params.match_radius * params.match_radius;
        for (var i = 0u; i < params.marker_count; i++) {
            if (assign[i] != NONE) {
                continue;
            }
            let e = dist2(pred2[i], d);
            if (e <= best && (o == NONE || e < best)) {
                best = e;
                o = i;
            }
        }
    }
    dot_best[j] = o;
}

// Marker i and dot j are matched when each chose the other. Only invocation i writes assign[i],
// and only the one marker that dot j chose can write dot_claimed[j]: no races.
@compute @workgroup_size(WG_1D, 1, 1)
fn resolve_mutual(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.marker_count) {
        return;
    }
    let j = marker_best[i];
    if (assign[i] == NONE && j != NONE && dot_best[j] == i) {
        assign[i] = j;
        dot_claimed[j] = 1u;
    }
}

var<workgroup> red_a: array<vec4<f32>, WG_REDUCE>;
var<workgroup> red_b: array<vec4<f32>, WG_REDUCE>;
var<workgroup> red_n: array<u32, WG_REDUCE>;

// Tree sum of red_a, red_b, red_n into slot 0 (fixed order: deterministic).
fn tree_sum(t: u32) {
    for (var step = WG_REDUCE / 2u; step > 0u; step = step / 2u) {
        if (t < step) {
            red_a[t] += red_a[t + step];
            red_b[t] += red_b[t + step];
            red_n[t] += red_n[t + step];
        }
        workgroupBarrier();
    }
}

// The twin's affine_from_moments: A = Sqp Spp^-1 (solve_lsq_2x2 of common.wgsl, at least 3
// pairs), else the identity (a translation); b = mean_q - A mean_p.
fn affine_from_moments(n: u32, mp: vec2<f32>, mq: vec2<f32>, spp: vec3<f32>, sqp: vec4<f32>) -> Affine {
    var a = vec4<f32>(1.0, 0.0, 0.0, 1.0);
    if (n >= AFFINE_MIN_PAIRS) {
        let fit = solve_lsq_2x2(spp, sqp);
        if (fit.ok) {
            a = fit.m;
        }
    }
    let b = vec2<f32>(mq.x - (a.x * mp.x + a.y * mp.y), mq.y - (a.z * mp.x + a.w * mp.y));
    return Affine(a, b, n, 0u);
}

@compute @workgroup_size(WG_REDUCE, 1, 1)
fn fit_affine(@builtin(local_invocation_index) t: u32) {
    let m = params.marker_count;
    // Pass 1: means.
    var n = 0u;
    var s = vec4<f32>(0.0);
    for (var i = t; i < m; i += WG_REDUCE) {
        let j = assign[i];
        if (j == NONE) {
            continue;
        }
        let d = dots[j];
        n += 1u;
        s += vec4<f32>(pred[i].x, pred[i].y, d.x, d.y);
    }
    red_a[t] = s;
    red_b[t] = vec4<f32>(0.0);
    red_n[t] = n;
    workgroupBarrier();
    tree_sum(t);
    let total = red_n[0];
    let nf = f32(total);
    let mean = red_a[0] / max(nf, 1.0);
    workgroupBarrier();
    // Pass 2: centred second moments.
    var spp = vec4<f32>(0.0);
    var sqp = vec4<f32>(0.0);
    for (var i = t; i < m; i += WG_REDUCE) {
        let j = assign[i];
        if (j == NONE) {
            continue;
        }
        let d = dots[j];
        let ax = pred[i].x - mean.x;
        let ay = pred[i].y - mean.y;
        let bx = d.x - mean.z;
        let by = d.y - mean.w;
        spp += vec4<f32>(ax * ax, ax * ay, ay * ay, 0.0);
        sqp += vec4<f32>(bx * ax, bx * ay, by * ax, by * ay);
    }
    red_a[t] = spp;
    red_b[t] = sqp;
    red_n[t] = 0u;
    workgroupBarrier();
    tree_sum(t);
    if (t == 0u) {
        if (total == 0u) {
            affine = Affine(vec4<f32>(1.0, 0.0, 0.0, 1.0), vec2<f32>(0.0), 0u, 0u);
        } else {
            affine = affine_from_moments(total, mean.xy, mean.zw, red_a[0].xyz, red_b[0]);
        }
    }
}

@compute @workgroup_size(WG_1D, 1, 1)
fn predict_affine(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.marker_count) {
        return;
    }
    let p = pred[i];
    let a = affine.a;
    pred2[i] = vec2<f32>(a.x * p.x + a.y * p.y + affine.b.x, a.z * p.x + a.w * p.y + affine.b.y);
}

// The twin's neighbour_support, for marker i: marker_best[i] is its pass-1 dot when more of its
// matched neighbours agree with its displacement than disagree, else NONE.
@compute @workgroup_size(WG_1D, 1, 1)
fn neighbour_support(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.marker_count) {
        return;
    }
    let j = assign[i];
    var keep = j;
    if (j != NONE) {
        let tol = NEIGHBOUR_AGREEMENT_SPACINGS * params.spacing;
        let tol2 = tol * tol;
        let u = vec2<f32>(dots[j].x - pred[i].x, dots[j].y - pred[i].y);
        var agree = 0u;
        var disagree = 0u;
        let stride = params.neighbor_stride;
        for (var k = 0u; k < stride; k++) {
            let n = neighbors[i * stride + k];
            if (n == NONE) {
                continue;
            }
            let jn = assign[n];
            if (jn == NONE) {
                continue;
            }
            let v = vec2<f32>(dots[jn].x - pred[n].x, dots[jn].y - pred[n].y);
            let dx = u.x - v.x;
            let dy = u.y - v.y;
            if (dx * dx + dy * dy < tol2) {
                agree += 1u;
            } else {
                disagree += 1u;
            }
        }
        if (agree <= disagree) {
            keep = NONE;
        }
    }
    marker_best[i] = keep;
}

// The twin's release_unsupported: only invocation i writes assign[i] and its dot's claim.
@compute @workgroup_size(WG_1D, 1, 1)
fn release_unsupported(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.marker_count) {
        return;
    }
    let j = assign[i];
    if (j != NONE && marker_best[i] == NONE) {
        dot_claimed[j] = 0u;
        assign[i] = NONE;
    }
}

// The twin's release_off_model: a pair whose dot is beyond match_radius of pred2 is released.
@compute @workgroup_size(WG_1D, 1, 1)
fn release_off_model(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.marker_count) {
        return;
    }
    let j = assign[i];
    if (j != NONE && dist2(pred2[i], dots[j]) > params.match_radius * params.match_radius) {
        dot_claimed[j] = 0u;
        assign[i] = NONE;
    }
}

// Pass 3 matches from the predictions as given.
@compute @workgroup_size(WG_1D, 1, 1)
fn restore_predictions(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.marker_count) {
        return;
    }
    pred2[i] = pred[i];
}
