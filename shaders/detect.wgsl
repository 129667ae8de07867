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
//    overflow = found - kept, and the indirect dispatch size of the per-dot passes.
// 4. scatter_candidates (per row): each row writes its candidates, left to right, to its slots;
//    slots at or beyond dot_capacity are dropped. The list is in raster order and, on overflow,
//    holds the first dot_capacity candidates in raster order, as in the twin.
// 5. measure_dots (per kept candidate, indirect dispatch): darkness-weighted moments over the
//    disc of radius `centroid_radius` (weight max(darkness - centroid_floor, 0)) give the centroid;
//    area = disc pixels with darkness >= area_level; the ring (disc pixels at radius >=
//    ring_radius) must have mean darkness <= ring_level; rejected dots get contrast 0.
//    The disc is walked in the twin's order (dy outer, dx inner).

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
        counts.dispatch_x = (kept + WG_1D - 1u) / WG_1D;
        counts.dispatch_y = 1u;
        counts.dispatch_z = 1u;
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

fn measure_dot(pixel: u32) -> Dot {
    let w = i32(params.width);
    let h = i32(params.height);
    let cx = i32(pixel % params.width);
    let cy = i32(pixel / params.width);
    let r = i32(params.centroid_radius);
    let r2 = r * r;
    let ring2 = params.ring_radius * params.ring_radius;
    var sw = 0.0;
    var sx = 0.0;
    var sy = 0.0;
    var area = 0.0;
    var ring_sum = 0.0;
    var ring_n = 0.0;
    for (var dy = -r; dy <= r; dy++) {
        let y = cy + dy;
        if (y < 0 || y >= h) {
            continue;
        }
        // Row sums first, then into the totals: the CPU twin's order of additions.
        var row_w = 0.0;
        var row_a = 0u;
        for (var dx = -r; dx <= r; dx++) {
            let x = cx + dx;
            if (x < 0 || x >= w || dx * dx + dy * dy > r2) {
                continue;
            }
            let d = darkness[u32(y * w + x)];
            let wgt = max(d - params.centroid_floor, 0.0);
            row_w += wgt;
            sx += wgt * f32(dx);
            if (d >= params.area_level) {
                row_a += 1u;
            }
            if (f32(dx * dx + dy * dy) >= ring2) {
                ring_sum += d;
                ring_n += 1.0;
            }
        }
        sw += row_w;
        sy += row_w * f32(dy);
        area += f32(row_a);
    }
    let ring_ok = ring_n == 0.0 || ring_sum <= params.ring_level * ring_n;
    let accepted = sw > 0.0 && area >= params.min_area && area <= params.max_area && ring_ok;
    var ox = 0.0;
    var oy = 0.0;
    if (sw > 0.0) {
        ox = sx / sw;
        oy = sy / sw;
    }
    var contrast = 0.0;
    if (accepted) {
        contrast = smoothed[pixel];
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
