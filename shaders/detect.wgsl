// detect.wgsl: smoothed darkness -> dot list with sub-pixel centroids (twin: src/cpu/detect.rs).
//
// Algorithm (keep in sync with the twin's header). find_candidates is split into four passes
// that give the twin's list exactly, independent of thread timing:
// 1. mark_candidates (per working pixel): flag = smoothed >= peak_threshold and the pixel is the
//    strict maximum of the square window of half-width `nms_radius` (clipped at the edge); ties
//    between equal values go to the smaller raster index (is_window_max, 3x3 test first).
// 2. count_row_candidates (per row): the number of flagged pixels of the row.
// 3. scan_rows (one workgroup): exclusive prefix sum of the row counts (integers, exact) gives
//    each row's first slot in the list; the total is `found`, kept = min(found, dot_capacity),
//    overflow = found - kept.
// 4. scatter_candidates (per row): each row writes its candidates, left to right, to its slots;
//    slots at or beyond dot_capacity are dropped. The list is in raster order and, on overflow,
//    holds the first dot_capacity candidates in raster order, as in the twin.
// 5. measure_dots (per kept candidate; the dispatch covers the capacity), three passes over the candidate's
//    neighbourhood. Pass 1: binary moments of the dark pixels (darkness >= area_level) of the
//    disc of radius `centroid_radius` give a moment ellipse (semi-axes 2 sqrt(eigenvalues of
//    the covariance + 1/12 px^2)); the window is that ellipse grown by `window_offset` on each
//    semi-axis. Pass 2: the moments of the dark pixels of that window give the refined ellipse
//    and window. Pass 3, over the refined window: darkness-weighted moments (weight
//    max(darkness - centroid_floor, 0)) give the centroid; area = dark pixels; the ring
//    (window pixels beyond the ellipse grown by `ring_offset`) must have mean darkness <=
//    ring_level; the dark pixels' width profile along the major axis (1 px tent bins) must
//    have no waist (a bin below dip_fraction of the widest bins on both sides, each >=
//    min_lobe_px, in a blob at least min_pair_length long: two touching dots); the squared
//    axis ratio must be <= max_elongation; no pixel inside the ring and outside the
//    candidate's nms window may beat the candidate's smoothed darkness (ties to the lower
//    raster index: one dot, one measurement). Rejected dots get contrast 0 (and area 0 when a
//    pass finds no dark pixel). Windows are walked in the twin's order (dy outer, dx inner);
//    pass 3 sums each row's weights, weighted dx and ring darkness in ROW_LANES lanes (pixel k
//    of the row to lane k % ROW_LANES) added in a fixed tree, then the rows in order.

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> smoothed: array<f32>;
@group(0) @binding(2) var<storage, read> darkness: array<f32>;
@group(0) @binding(3) var<storage, read_write> flags: array<u32>;
@group(0) @binding(4) var<storage, read_write> row_count: array<u32>;
@group(0) @binding(5) var<storage, read_write> row_offset: array<u32>;
@group(0) @binding(6) var<storage, read_write> candidates: array<u32>;
@group(0) @binding(7) var<storage, read_write> counts: DetectCounts;
@group(0) @binding(8) var<storage, read_write> dots: array<Dot>;

fn beats_window(x: u32, y: u32, r: u32, v: f32, idx: u32) -> bool {
    let w = params.width;
    let h = params.height;
    let x0 = select(0u, x - r, x >= r);
    let y0 = select(0u, y - r, y >= r);
    let x1 = min(x + r, w - 1u);
    let y1 = min(y + r, h - 1u);
    for (var yy = y0; yy <= y1; yy++) {
        for (var xx = x0; xx <= x1; xx++) {
            let qi = yy * w + xx;
            let q = smoothed[qi];
            if (q > v || (q == v && qi < idx)) {
                return false;
            }
        }
    }
    return true;
}

fn is_window_max(x: u32, y: u32) -> bool {
    let idx = y * params.width + x;
    let v = smoothed[idx];
    if (!beats_window(x, y, 1u, v, idx)) {
        return false;
    }
    return beats_window(x, y, params.nms_radius, v, idx);
}

@compute @workgroup_size(WG_2D, WG_2D, 1)
fn mark_candidates(@builtin(global_invocation_id) gid: vec3<u32>) {
    let x = gid.x;
    let y = gid.y;
    if (x >= params.width || y >= params.height) {
        return;
    }
    let idx = y * params.width + x;
    var flag = 0u;
    if (smoothed[idx] >= params.peak_threshold && is_window_max(x, y)) {
        flag = 1u;
    }
    flags[idx] = flag;
}

@compute @workgroup_size(WG_1D, 1, 1)
fn count_row_candidates(@builtin(global_invocation_id) gid: vec3<u32>) {
    let y = gid.x;
    if (y >= params.height) {
        return;
    }
    let base = y * params.width;
    var n = 0u;
    for (var x = 0u; x < params.width; x++) {
        n += flags[base + x];
    }
    row_count[y] = n;
}

var<workgroup> chunk_total: array<u32, WG_REDUCE>;

@compute @workgroup_size(WG_REDUCE, 1, 1)
fn scan_rows(@builtin(local_invocation_index) t: u32) {
    let h = params.height;
    // Each invocation owns a contiguous chunk of rows.
    let per = (h + WG_REDUCE - 1u) / WG_REDUCE;
    let start = min(t * per, h);
    let end = min(start + per, h);
    var s = 0u;
    for (var y = start; y < end; y++) {
        s += row_count[y];
    }
    chunk_total[t] = s;
    workgroupBarrier();
    // Inclusive Hillis-Steele scan of the chunk totals (integers: any order is exact).
    for (var step = 1u; step < WG_REDUCE; step = step * 2u) {
        var add = 0u;
        if (t >= step) {
            add = chunk_total[t - step];
        }
        workgroupBarrier();
        chunk_total[t] += add;
        workgroupBarrier();
    }
    var off = chunk_total[t] - s;
    for (var y = start; y < end; y++) {
        row_offset[y] = off;
        off += row_count[y];
    }
    if (t == 0u) {
        let found = chunk_total[WG_REDUCE - 1u];
        let kept = min(found, params.dot_capacity);
        counts.found = found;
        counts.kept = kept;
        counts.overflow = found - kept;
    }
}

@compute @workgroup_size(WG_1D, 1, 1)
fn scatter_candidates(@builtin(global_invocation_id) gid: vec3<u32>) {
    let y = gid.x;
    if (y >= params.height || row_count[y] == 0u) {
        return;
    }
    let base = y * params.width;
    var k = row_offset[y];
    for (var x = 0u; x < params.width && k < params.dot_capacity; x++) {
        if (flags[base + x] != 0u) {
            candidates[k] = base + x;
            k++;
        }
    }
}

const PROFILE_BINS: i32 = 64;
// Pass 3 sums each row's f32 terms in ROW_LANES lanes: pixel k of the row (k = dx - the row's
// first dx) goes to lane k % ROW_LANES, each lane sums in increasing k from 0, and lane_total()
// adds the lanes in a fixed tree. Keep in sync with `ROW_LANES` and `lane_total` in
// src/cpu/detect.rs (the twin's order, one vector register of lanes there).
const ROW_LANES: i32 = 8;

fn lane_total(l: array<f32, 8>) -> f32 {
    return ((l[0] + l[4]) + (l[2] + l[6])) + ((l[1] + l[5]) + (l[3] + l[7]));
}
// Pixel quantisation variance, px^2 (PIXEL_VARIANCE in the twin).
const PIXEL_VARIANCE: f32 = 0.083333336;

// Binary moments of dark pixels relative to the candidate pixel (exact integer sums).
struct Moments {
    n: f32,
    sx: f32,
    sy: f32,
    sxx: f32,
    sxy: f32,
    syy: f32,
}

struct DotWindow {
    valid: bool,
    centre: vec2<f32>,
    window: vec3<f32>,
    inner: vec3<f32>,
    axis: vec2<f32>,
    half: vec2<i32>,
    elongation: f32,
    length: f32,
}

fn add_moment(m: ptr<function, Moments>, dx: i32, dy: i32) {
    let fx = f32(dx);
    let fy = f32(dy);
    (*m).n += 1.0;
    (*m).sx += fx;
    (*m).sy += fy;
    (*m).sxx += fx * fx;
    (*m).sxy += fx * fy;
    (*m).syy += fy * fy;
}

fn ellipse_form(e: vec2<f32>, a: f32, b: f32) -> vec3<f32> {
    let k1 = 1.0 / (a * a);
    let k2 = 1.0 / (b * b);
    let k = k1 - k2;
    return vec3<f32>(k2 + k * e.x * e.x, k * e.x * e.y, k2 + k * e.y * e.y);
}

fn form(m: vec3<f32>, vx: f32, vy: f32) -> f32 {
    return vx * (m.x * vx + m.y * vy) + vy * (m.y * vx + m.z * vy);
}

fn dot_window(m: Moments) -> DotWindow {
    var win: DotWindow;
    win.valid = m.n > 0.0;
    if (!win.valid) {
        return win;
    }
    let mx = m.sx / m.n;
    let my = m.sy / m.n;
    let cxx = m.sxx / m.n - mx * mx + PIXEL_VARIANCE;
    let cxy = m.sxy / m.n - mx * my;
    let cyy = m.syy / m.n - my * my + PIXEL_VARIANCE;
    let half_trace = 0.5 * (cxx + cyy);
    let half_diff = 0.5 * (cxx - cyy);
    let root = sqrt(half_diff * half_diff + cxy * cxy);
    let l1 = max(half_trace + root, PIXEL_VARIANCE);
    let l2 = max(half_trace - root, PIXEL_VARIANCE);
    let ex = half_diff + root;
    let len = sqrt(ex * ex + cxy * cxy);
    var axis = vec2<f32>(0.0, 1.0);
    if (len > 0.0) {
        axis = vec2<f32>(ex / len, cxy / len);
    }
    let a = 2.0 * sqrt(l1);
    let b = 2.0 * sqrt(l2);
    let wa = a + params.window_offset;
    let wb = b + params.window_offset;
    let ra = a + params.ring_offset;
    let rb = b + params.ring_offset;
    let hx = sqrt(wa * wa * axis.x * axis.x + wb * wb * axis.y * axis.y);
    let hy = sqrt(wa * wa * axis.y * axis.y + wb * wb * axis.x * axis.x);
    let cap = f32(params.centroid_radius) + params.window_offset + 1.0;
    win.centre = vec2<f32>(mx, my);
    win.window = ellipse_form(axis, wa, wb);
    win.inner = ellipse_form(axis, ra, rb);
    win.axis = axis;
    win.half = vec2<i32>(i32(min(ceil(hx) + 1.0, cap)), i32(min(ceil(hy) + 1.0, cap)));
    win.elongation = l1 / l2;
    win.length = 2.0 * a;
    return win;
}

fn search_moments(cx: i32, cy: i32) -> Moments {
    let w = i32(params.width);
    let h = i32(params.height);
    let r = i32(params.centroid_radius);
    var m = Moments(0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (var dy = max(-r, -cy); dy <= min(r, h - 1 - cy); dy++) {
        for (var dx = max(-r, -cx); dx <= min(r, w - 1 - cx); dx++) {
            if (dx * dx + dy * dy <= r * r && darkness[u32((cy + dy) * w + cx + dx)] >= params.area_level) {
                add_moment(&m, dx, dy);
            }
        }
    }
    return m;
}

fn window_moments(cx: i32, cy: i32, win: DotWindow) -> Moments {
    let w = i32(params.width);
    let h = i32(params.height);
    var m = Moments(0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (var dy = max(-win.half.y, -cy); dy <= min(win.half.y, h - 1 - cy); dy++) {
        let vy = f32(dy) - win.centre.y;
        for (var dx = max(-win.half.x, -cx); dx <= min(win.half.x, w - 1 - cx); dx++) {
            let vx = f32(dx) - win.centre.x;
            if (form(win.window, vx, vy) <= 1.0 && darkness[u32((cy + dy) * w + cx + dx)] >= params.area_level) {
                add_moment(&m, dx, dy);
            }
        }
    }
    return m;
}

fn has_waist(profile: ptr<function, array<f32, 64>>) -> bool {
    var right: array<f32, 64>;
    var widest = 0.0;
    for (var k = PROFILE_BINS - 1; k >= 0; k--) {
        widest = max(widest, (*profile)[k]);
        right[k] = widest;
    }
    var left = 0.0;
    for (var k = 1; k < PROFILE_BINS - 1; k++) {
        left = max(left, (*profile)[k - 1]);
        let lobe = min(left, right[k + 1]);
        if (lobe >= params.min_lobe_px && (*profile)[k] < params.dip_fraction * lobe) {
            return true;
        }
    }
    return false;
}

fn measure_dot(pixel: u32) -> Dot {
    let w = i32(params.width);
    let h = i32(params.height);
    let cx = i32(pixel % params.width);
    let cy = i32(pixel / params.width);
    let rejected = Dot(f32(cx), f32(cy), 0.0, 0.0);
    let w1 = dot_window(search_moments(cx, cy));
    if (!w1.valid) {
        return rejected;
    }
    let win = dot_window(window_moments(cx, cy, w1));
    if (!win.valid) {
        return rejected;
    }
    let peak = smoothed[pixel];
    let nms = i32(params.nms_radius);
    var sw = 0.0;
    var sx = 0.0;
    var sy = 0.0;
    var area = 0.0;
    var ring_sum = 0.0;
    var ring_n = 0.0;
    var owner = true;
    var profile: array<f32, 64>;
    let mid = f32(PROFILE_BINS / 2);
    // The width profile only decides for a blob long enough to be a pair.
    let needs_profile = win.length >= params.min_pair_length;
    for (var dy = max(-win.half.y, -cy); dy <= min(win.half.y, h - 1 - cy); dy++) {
        let vy = f32(dy) - win.centre.y;
        // Row sums in lanes first, then into the totals: the CPU twin's order of additions.
        // A pixel outside the window adds nothing to its lanes, so it is skipped.
        var lane_w: array<f32, 8>;
        var lane_x: array<f32, 8>;
        var lane_ring: array<f32, 8>;
        var row_a = 0u;
        let dx_first = max(-win.half.x, -cx);
        for (var dx = dx_first; dx <= min(win.half.x, w - 1 - cx); dx++) {
            let vx = f32(dx) - win.centre.x;
            if (form(win.window, vx, vy) > 1.0) {
                continue;
            }
            let lane = (dx - dx_first) % ROW_LANES;
            let i = u32((cy + dy) * w + cx + dx);
            let d = darkness[i];
            let wgt = max(d - params.centroid_floor, 0.0);
            lane_w[lane] += wgt;
            lane_x[lane] += wgt * f32(dx);
            if (d >= params.area_level) {
                row_a += 1u;
                if (needs_profile) {
                    // Tent binning into the two nearest bins (the twin's comment says why).
                    let u = clamp(vx * win.axis.x + vy * win.axis.y + mid, 0.0, f32(PROFILE_BINS - 2));
                    let b0 = floor(u);
                    let f = u - b0;
                    profile[u32(b0)] += 1.0 - f;
                    profile[u32(b0) + 1u] += f;
                }
            }
            if (form(win.inner, vx, vy) > 1.0) {
                lane_ring[lane] += d;
                ring_n += 1.0;
            } else if (max(abs(dx), abs(dy)) > nms) {
                let q = smoothed[i];
                if (q > peak || (q == peak && i < pixel)) {
                    owner = false;
                }
            }
        }
        let row_w = lane_total(lane_w);
        sx += lane_total(lane_x);
        ring_sum += lane_total(lane_ring);
        sw += row_w;
        sy += row_w * f32(dy);
        area += f32(row_a);
    }
    let ring_ok = ring_n == 0.0 || ring_sum <= params.ring_level * ring_n;
    let accepted = sw > 0.0 && area >= params.min_area && area <= params.max_area && ring_ok
        && owner && win.elongation <= params.max_elongation && !(needs_profile && has_waist(&profile));
    var ox = 0.0;
    var oy = 0.0;
    if (sw > 0.0) {
        ox = sx / sw;
        oy = sy / sw;
    }
    var contrast = 0.0;
    if (accepted) {
        contrast = peak;
    }
    return Dot(f32(cx) + ox, f32(cy) + oy, area, contrast);
}

@compute @workgroup_size(WG_1D, 1, 1)
fn measure_dots(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if (k >= counts.kept) {
        return;
    }
    dots[k] = measure_dot(candidates[k]);
}
