// depth_lookup.wgsl: RGB8 frame -> surface gradient per pixel, markers filled
// (twin: src/cpu/depth_lookup.rs).
//
// Algorithm (keep in sync with the twin's header): `key_gradients`, one invocation per pixel:
// the frame's levels f (R, G, B) give the marker test dark = f_r + f_g + f_b < threshold (the
// reference's sum times the calibration's marker ratio), the key k_c = (f_c - reference_c) *
// key_scale_c per channel (relative colour change), its summed magnitude change = |k_r| + |k_g|
// + |k_b| (a pixel with change > foreign_change counts toward a foreign frame, an atomic add),
// and the table's trilinear gradient at table coordinates t_c = k_c * inv_step_c + t_of_zero_c
// (cell centres at whole numbers): t clamped to [0, top], the corner cell k = min(floor(t),
// last), fractions t - k, the cell's eight corners (near and far along blue, four (r, g) pairs
// each) interpolated along blue, then green, then red. `dilate_markers`: known = no dark pixel
// in the 3 x 3 square around. `fill_markers`: a pixel that is not known gets the mean gradient
// and change of the known pixels in the (2 r + 1)^2 window around it, clipped at the frame's
// edges (0 when none is known); known pixels are only read, unknown ones only written, so the
// fill is in place without a race. The twin sums the same windows with running box sums.
//
// Layouts: `frame_words`: the RGB8 bytes packed little-endian into u32 words (byte b of the
// frame is byte b % 4 of word b / 4). `pixel_planes`: two vec4 per pixel, (reference R, G, B,
// marker threshold) then (key scale R, G, B, 0). `corners`: four vec4 per corner cell (index
// (k_r span + k_g) span + k_b), near corners 0-3 and 4-7, far corners 0-3 and 4-7, corner
// order (r, g) = (0, 0), (0, 1), (1, 0), (1, 1), [gx, gy] each (the twin's `CornerCell`).

// Keep in sync with `DepthLookupParams` in src/gpu/depth_lookup.rs.
struct DepthLookupParams {
    inv_step: vec4<f32>,
    t_of_zero: vec4<f32>,
    width: u32,
    height: u32,
    span: u32,
    fill_radius: u32,
    top: f32,
    last: f32,
    foreign_change: f32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> dl: DepthLookupParams;
@group(0) @binding(1) var<storage, read> frame_words: array<u32>;
@group(0) @binding(2) var<storage, read> pixel_planes: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> corners: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> grad: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read_write> change: array<f32>;
@group(0) @binding(6) var<storage, read_write> dark: array<u32>;
@group(0) @binding(7) var<storage, read_write> known: array<u32>;
@group(0) @binding(8) var<storage, read_write> counts: array<atomic<u32>>;

fn frame_level(b: u32) -> f32 {
    return f32((frame_words[b / 4u] >> (8u * (b % 4u))) & 0xffu);
}

@compute @workgroup_size(WG_2D, WG_2D, 1)
fn key_gradients(@builtin(global_invocation_id) gid: vec3<u32>) {
    let x = gid.x;
    let y = gid.y;
    if (x >= dl.width || y >= dl.height) {
        return;
    }
    let i = y * dl.width + x;
    let f = vec3<f32>(frame_level(3u * i), frame_level(3u * i + 1u), frame_level(3u * i + 2u));
    let ref_thr = pixel_planes[2u * i];
    let scale = pixel_planes[2u * i + 1u].xyz;
    dark[i] = select(0u, 1u, f.x + f.y + f.z < ref_thr.w);
    let key = (f - ref_thr.xyz) * scale;
    let m = abs(key.x) + abs(key.y) + abs(key.z);
    if (m > dl.foreign_change) {
        atomicAdd(&counts[0], 1u);
    }
    change[i] = m;
    let t = key * dl.inv_step.xyz + dl.t_of_zero.xyz;
    let tc = min(max(t, vec3<f32>(0.0)), vec3<f32>(dl.top));
    let k = min(floor(tc), vec3<f32>(dl.last));
    let fr = tc - k;
    let span = f32(dl.span);
    let cell = u32((k.x * span + k.y) * span + k.z);
    let near_a = corners[4u * cell];
    let near_b = corners[4u * cell + 1u];
    let far_a = corners[4u * cell + 2u];
    let far_b = corners[4u * cell + 3u];
    // Along blue: (r 0: g 0, g 1) and (r 1: g 0, g 1), [gx, gy] each.
    let b_a = near_a + (far_a - near_a) * fr.z;
    let b_b = near_b + (far_b - near_b) * fr.z;
    // Along green.
    let g_r0 = b_a.xy + (b_a.zw - b_a.xy) * fr.y;
    let g_r1 = b_b.xy + (b_b.zw - b_b.xy) * fr.y;
    // Along red.
    grad[i] = g_r0 + (g_r1 - g_r0) * fr.x;
}

@compute @workgroup_size(WG_2D, WG_2D, 1)
fn dilate_markers(@builtin(global_invocation_id) gid: vec3<u32>) {
    let x = gid.x;
    let y = gid.y;
    let w = dl.width;
    let h = dl.height;
    if (x >= w || y >= h) {
        return;
    }
    var seen = 0u;
    for (var yy = max(y, 1u) - 1u; yy <= min(y + 1u, h - 1u); yy++) {
        for (var xx = max(x, 1u) - 1u; xx <= min(x + 1u, w - 1u); xx++) {
            seen |= dark[yy * w + xx];
        }
    }
    known[y * w + x] = 1u - seen;
}

@compute @workgroup_size(WG_2D, WG_2D, 1)
fn fill_markers(@builtin(global_invocation_id) gid: vec3<u32>) {
    let x = gid.x;
    let y = gid.y;
    let w = dl.width;
    let h = dl.height;
    if (x >= w || y >= h) {
        return;
    }
    let i = y * w + x;
    if (known[i] != 0u) {
        return;
    }
    let r = dl.fill_radius;
    var weight = 0.0;
    var g = vec2<f32>(0.0);
    var c = 0.0;
    for (var yy = max(y, r) - r; yy <= min(y + r, h - 1u); yy++) {
        for (var xx = max(x, r) - r; xx <= min(x + r, w - 1u); xx++) {
            let j = yy * w + xx;
            if (known[j] != 0u) {
                weight += 1.0;
                g += grad[j];
                c += change[j];
            }
        }
    }
    // Sums of 0/1 weights are whole numbers; half a pixel tells none from some.
    if (weight > 0.5) {
        grad[i] = g / weight;
        change[i] = c / weight;
    } else {
        grad[i] = vec2<f32>(0.0);
        change[i] = 0.0;
    }
}
