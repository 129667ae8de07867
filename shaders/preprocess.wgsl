// preprocess.wgsl: RGB8 frame -> background-subtracted, smoothed darkness (twin: src/cpu/preprocess.rs).
//
// Algorithm (keep in sync with the twin's header), one invocation per working pixel, 16x16 tiles:
// 1. downscale_intensity: sum R+G+B over each `downscale` x `downscale` block of the input into
//    one working pixel. The frame arrives as u32 words, 4 bytes a word, little-endian, the last
//    word zero-padded; byte b sits in word b/4 at bit 8*(b%4). Integer sums, exact.
// 2. background_rows / background_cols_darkness: a separable box filter of half-width
//    `background_radius` (edges clamped) estimates the local background; darkness =
//    max(box * bg_scale - intensity * i_scale, 0) in intensity levels (0-255). Box sums are
//    direct integer sums, equal to the twin's running sums; the two scales come from the host
//    (the twin's f32 expressions) so that no GPU division enters.
// 3. smooth_rows / smooth_cols: a separable Gaussian with the host's taps (offsets -r..=r,
//    summed in increasing offset from 0, like the twin), edges clamped.

@group(0) @binding(0) var<uniform> params: Params;
// x = bg_scale = 1 / (3 f^2 n^2), y = i_scale = 1 / (3 f^2), computed on the host in f32.
@group(0) @binding(1) var<uniform> scales: vec4<f32>;
@group(0) @binding(2) var<storage, read> rgb_words: array<u32>;
@group(0) @binding(3) var<storage, read> weights: array<f32>;
@group(0) @binding(4) var<storage, read_write> intensity_sum: array<u32>;
@group(0) @binding(5) var<storage, read_write> row_sum: array<u32>;
@group(0) @binding(6) var<storage, read_write> darkness: array<f32>;
@group(0) @binding(7) var<storage, read_write> row_smooth: array<f32>;
@group(0) @binding(8) var<storage, read_write> smoothed: array<f32>;

fn rgb_byte(b: u32) -> u32 {
    return (rgb_words[b >> 2u] >> ((b & 3u) * 8u)) & 0xffu;
}

@compute @workgroup_size(WG_2D, WG_2D, 1)
fn downscale_intensity(@builtin(global_invocation_id) gid: vec3<u32>) {
    let x = gid.x;
    let y = gid.y;
    if (x >= params.width || y >= params.height) {
        return;
    }
    let f = params.downscale;
    var s = 0u;
    for (var dy = 0u; dy < f; dy++) {
        let row = (y * f + dy) * params.input_width + x * f;
        for (var dx = 0u; dx < f; dx++) {
            let b = (row + dx) * 3u;
            s += rgb_byte(b) + rgb_byte(b + 1u) + rgb_byte(b + 2u);
        }
    }
    intensity_sum[y * params.width + x] = s;
}

@compute @workgroup_size(WG_2D, WG_2D, 1)
fn background_rows(@builtin(global_invocation_id) gid: vec3<u32>) {
    let x = i32(gid.x);
    let y = gid.y;
    let w = i32(params.width);
    if (x >= w || y >= params.height) {
        return;
    }
    let r = i32(params.background_radius);
    let base = y * params.width;
    var s = 0u;
    for (var k = -r; k <= r; k++) {
        s += intensity_sum[base + u32(clamp(x + k, 0, w - 1))];
    }
    row_sum[base + u32(x)] = s;
}

@compute @workgroup_size(WG_2D, WG_2D, 1)
fn background_cols_darkness(@builtin(global_invocation_id) gid: vec3<u32>) {
    let x = gid.x;
    let y = i32(gid.y);
    let h = i32(params.height);
    if (x >= params.width || y >= h) {
        return;
    }
    let r = i32(params.background_radius);
    var s = 0u;
    for (var k = -r; k <= r; k++) {
        s += row_sum[u32(clamp(y + k, 0, h - 1)) * params.width + x];
    }
    let idx = u32(y) * params.width + x;
    // darkness_of() of the twin.
    darkness[idx] = max(f32(s) * scales.x - f32(intensity_sum[idx]) * scales.y, 0.0);
}

@compute @workgroup_size(WG_2D, WG_2D, 1)
fn smooth_rows(@builtin(global_invocation_id) gid: vec3<u32>) {
    let x = i32(gid.x);
    let y = gid.y;
    let w = i32(params.width);
    if (x >= w || y >= params.height) {
        return;
    }
    let r = i32(params.smooth_radius);
    let base = y * params.width;
    var acc = 0.0;
    for (var k = 0; k <= 2 * r; k++) {
        acc += weights[k] * darkness[base + u32(clamp(x + k - r, 0, w - 1))];
    }
    row_smooth[base + u32(x)] = acc;
}

@compute @workgroup_size(WG_2D, WG_2D, 1)
fn smooth_cols(@builtin(global_invocation_id) gid: vec3<u32>) {
    let x = gid.x;
    let y = i32(gid.y);
    let h = i32(params.height);
    if (x >= params.width || y >= h) {
        return;
    }
    let r = i32(params.smooth_radius);
    var acc = 0.0;
    for (var k = 0; k <= 2 * r; k++) {
        acc += weights[k] * row_smooth[u32(clamp(y + k - r, 0, h - 1)) * params.width + x];
    }
    smoothed[u32(y) * params.width + x] = acc;
}
