// contact.wgsl: frame and reference -> contact mask and its moments (twin: src/cpu/contact.rs).
//
// Algorithm (keep in sync with the twin's header):
// 1. measure_cells, one invocation per cell (`cell` x `cell` working px): the cell's samples
//    (every `step`-th working pixel on both axes, read at its block's centre input pixel) off the
//    marker dots (smoothed darkness below `dot_level` in the frame and in the reference's dot
//    mask; in the ring around the reference's dots, below `halo_level` in the frame: a dot still
//    there, or blurred over the ring, would darken the cell) add up the frame's R, G and B minus
//    the reference's (exact i32 sums). A cell with at
//    least `min_bare_px` such samples is measured: its shading
//    change is the RMS over the three channels of the mean difference, intensity levels; it
//    passes when that reaches `threshold` (compared as 3 T^2 px^2 <= the sum of squares, so no
//    division decides it). The cell keeps its sum of squares and its bare samples (the state
//    bits from 2 up); step 3 turns them into the shading change of the mask's cells only.
// 2. vote_cells, one invocation per cell: a cell is in the mask when at least one and at least
//    half of the measured cells of its (2 r + 1)^2 window (r = `vote_radius`) pass. Cells under
//    a dot take their surroundings' vote; a lone passing cell among bare ones is dropped. (The
//    twin gets the same integer counts from summed-area tables.)
// 3. reduce_contact, one workgroup: the mask packed 32 cells a word, and its integer moment sums
//    (cell column and row indices), the counts, the shading sum over the mask's measured cells.
//    Integer sums are exact; the shading sum differs from the twin's sequential one by rounding.

// Keep in sync with `ContactParams` in src/params.rs (48 bytes).
struct ContactParams {
    cell: u32,
    cells_x: u32,
    cells_y: u32,
    mask_words: u32,
    step: u32,
    min_bare_px: u32,
    vote_radius: u32,
    plane_words: u32,
    dot_level: f32,
    threshold: f32,
    halo_level: f32,
    _pad2: f32,
}

// Keep in sync with `ContactSums` in src/params.rs (48 bytes).
struct ContactSums {
    cells: u32,
    sum_x: u32,
    sum_y: u32,
    sum_xx: u32,
    sum_xy: u32,
    sum_yy: u32,
    measured: u32,
    passed: u32,
    shaded: u32,
    shading_sum: f32,
    _pad0: u32,
    _pad1: u32,
}

// Cell state bits. Keep in sync with `cell` in src/cpu/contact.rs.
const CELL_MEASURED: u32 = 1u;
const CELL_PASSED: u32 = 2u;
const CELL_BARE_SHIFT: u32 = 2u;

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<uniform> contact: ContactParams;
@group(0) @binding(2) var<storage, read> rgb_words: array<u32>;
@group(0) @binding(3) var<storage, read> reference_words: array<u32>;
@group(0) @binding(4) var<storage, read> reference_dots: array<u32>;
@group(0) @binding(5) var<storage, read> smoothed: array<f32>;
@group(0) @binding(6) var<storage, read_write> cell_state: array<u32>;
@group(0) @binding(7) var<storage, read_write> cell_shading: array<f32>;
@group(0) @binding(8) var<storage, read_write> cell_in: array<u32>;
@group(0) @binding(9) var<storage, read_write> mask: array<u32>;
@group(0) @binding(10) var<storage, read_write> sums: ContactSums;

fn frame_byte(b: u32) -> i32 {
    return i32((rgb_words[b >> 2u] >> ((b & 3u) * 8u)) & 0xffu);
}

fn reference_byte(b: u32) -> i32 {
    return i32((reference_words[b >> 2u] >> ((b & 3u) * 8u)) & 0xffu);
}

@compute @workgroup_size(WG_2D, WG_2D, 1)
fn measure_cells(@builtin(global_invocation_id) gid: vec3<u32>) {
    let cx = gid.x;
    let cy = gid.y;
    if (cx >= contact.cells_x || cy >= contact.cells_y) {
        return;
    }
    let k = cy * contact.cells_x + cx;
    let f = params.downscale;
    let c = contact.cell;
    let st = contact.step;
    var d = vec3<i32>(0);
    var bare = 0u;
    for (var y = cy * c + st / 2u; y < (cy + 1u) * c; y += st) {
        // The sample's input pixel: its block's centre pixel.
        let row = (y * f + f / 2u) * params.input_width + f / 2u;
        for (var x = cx * c + st / 2u; x < (cx + 1u) * c; x += st) {
            let i = y * params.width + x;
            if (((reference_dots[i >> 5u] >> (i & 31u)) & 1u) != 0u) {
                continue;
            }
            let ring = ((reference_dots[contact.plane_words + (i >> 5u)] >> (i & 31u)) & 1u) != 0u;
            if (smoothed[i] >= select(contact.dot_level, contact.halo_level, ring)) {
                continue;
            }
            bare += 1u;
            let b = (row + x * f) * 3u;
            d += vec3<i32>(
                frame_byte(b) - reference_byte(b),
                frame_byte(b + 1u) - reference_byte(b + 1u),
                frame_byte(b + 2u) - reference_byte(b + 2u),
            );
        }
    }
    if (bare < contact.min_bare_px) {
        cell_state[k] = 0u;
        cell_shading[k] = 0.0;
        return;
    }
    let px = f32(bare);
    let df = vec3<f32>(d);
    let ss = df.x * df.x + df.y * df.y + df.z * df.z;
    let thr3 = 3.0 * contact.threshold * contact.threshold;
    cell_shading[k] = ss;
    var s = CELL_MEASURED | (bare << CELL_BARE_SHIFT);
    if (ss >= thr3 * px * px) {
        s |= CELL_PASSED;
    }
    cell_state[k] = s;
}

@compute @workgroup_size(WG_2D, WG_2D, 1)
fn vote_cells(@builtin(global_invocation_id) gid: vec3<u32>) {
    let cx = i32(gid.x);
    let cy = i32(gid.y);
    let nx = i32(contact.cells_x);
    let ny = i32(contact.cells_y);
    if (cx >= nx || cy >= ny) {
        return;
    }
    let r = i32(contact.vote_radius);
    var measured = 0u;
    var passed = 0u;
    for (var y = max(cy - r, 0); y <= min(cy + r, ny - 1); y++) {
        for (var x = max(cx - r, 0); x <= min(cx + r, nx - 1); x++) {
            let s = cell_state[u32(y * nx + x)];
            measured += s & CELL_MEASURED;
            passed += (s & CELL_PASSED) >> 1u;
        }
    }
    cell_in[u32(cy * nx + cx)] = select(0u, 1u, passed > 0u && 2u * passed >= measured);
}

// x = cells, y = sum_x, z = sum_y, w = sum_xx.
var<workgroup> red_a: array<vec4<u32>, WG_REDUCE>;
// x = sum_xy, y = sum_yy, z = measured, w = passed.
var<workgroup> red_b: array<vec4<u32>, WG_REDUCE>;
var<workgroup> red_shaded: array<u32, WG_REDUCE>;
var<workgroup> red_shading: array<f32, WG_REDUCE>;

@compute @workgroup_size(WG_REDUCE, 1, 1)
fn reduce_contact(@builtin(local_invocation_index) t: u32) {
    let n = contact.cells_x * contact.cells_y;
    var a = vec4<u32>(0u);
    var b = vec4<u32>(0u);
    var shaded = 0u;
    var shading = 0.0;
    for (var j = t; j < contact.mask_words; j += WG_REDUCE) {
        var word = 0u;
        for (var bit = 0u; bit < 32u; bit++) {
            let k = j * 32u + bit;
            if (k >= n) {
                break;
            }
            let st = cell_state[k];
            b.z += st & CELL_MEASURED;
            b.w += (st & CELL_PASSED) >> 1u;
            if (cell_in[k] == 0u) {
                continue;
            }
            word |= 1u << bit;
            let x = k % contact.cells_x;
            let y = k / contact.cells_x;
            a += vec4<u32>(1u, x, y, x * x);
            b.x += x * y;
            b.y += y * y;
            if ((st & CELL_MEASURED) != 0u) {
                shaded += 1u;
                shading += sqrt(cell_shading[k] / 3.0) / f32(st >> CELL_BARE_SHIFT);
            }
        }
        mask[j] = word;
    }
    red_a[t] = a;
    red_b[t] = b;
    red_shaded[t] = shaded;
    red_shading[t] = shading;
    workgroupBarrier();
    for (var step = WG_REDUCE / 2u; step > 0u; step = step / 2u) {
        if (t < step) {
            red_a[t] += red_a[t + step];
            red_b[t] += red_b[t + step];
            red_shaded[t] += red_shaded[t + step];
            red_shading[t] += red_shading[t + step];
        }
        workgroupBarrier();
    }
    if (t == 0u) {
        let ta = red_a[0];
        let tb = red_b[0];
        sums = ContactSums(ta.x, ta.y, ta.z, ta.w, tb.x, tb.y, tb.z, tb.w, red_shaded[0], red_shading[0], 0u, 0u);
    }
}
