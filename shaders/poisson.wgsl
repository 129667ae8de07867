// poisson.wgsl: gradient field -> least-squares height map (twin: src/cpu/poisson.rs).
//
// Algorithm (keep in sync with the twin's header): the height h whose neighbour differences
// best match the gradient (gx, gy) (px per px, given at pixel centres; between two pixels their
// mean) solves A h = b, A the negative Laplacian with Neumann boundaries. `divergence` forms
// b[x, y] = gx[x-1/2] - gx[x+1/2] + gy[y-1/2] - gy[y+1/2] (terms outside the frame are 0). A is
// diagonal in the DCT-II basis cos(pi k (2n + 1) / (2N)) with eigenvalues
// lambda_k = 2 - 2 cos(pi k / N) per axis, so: `rows_forward` and `cols_forward_solve` take the
// 2-D DCT-II of b (rows, then columns) and divide by lambda_kx + lambda_ky, mode (0, 0) set to
// 0 (the height's mean is free; it becomes 0); `cols_inverse` and `rows_inverse` take the
// inverse (DCT-III with the k = 0 term halved, times 2 / N per axis). The transforms here are
// products with the cosine matrices of `basis` (O(N) per coefficient, one invocation per
// output); the twin uses a fast DCT. Both solve the same equation and agree to f32 rounding.
//
// `basis` layout (f32, computed in f64 by the host, src/gpu/poisson.rs): forward W x W
// (row kx: cos(pi kx (2i + 1) / 2W) over i), forward H x H (row ky over j), inverse W x W (row
// i: (2 / W) w_kx cos(...) over kx, w_0 = 1/2, else 1), inverse H x H (row j over ky), then
// lambda over kx (W) and over ky (H).

// Keep in sync with `PoissonParams` in src/gpu/poisson.rs.
struct PoissonParams {
    width: u32,
    height: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> pp: PoissonParams;
@group(0) @binding(1) var<storage, read> grad: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read> basis: array<f32>;
@group(0) @binding(3) var<storage, read_write> work_a: array<f32>;
@group(0) @binding(4) var<storage, read_write> work_b: array<f32>;
@group(0) @binding(5) var<storage, read_write> height: array<f32>;

fn fwd_w_at() -> u32 { return 0u; }
fn fwd_h_at() -> u32 { return pp.width * pp.width; }
fn inv_w_at() -> u32 { return fwd_h_at() + pp.height * pp.height; }
fn inv_h_at() -> u32 { return inv_w_at() + pp.width * pp.width; }
fn lambda_w_at() -> u32 { return inv_h_at() + pp.height * pp.height; }
fn lambda_h_at() -> u32 { return lambda_w_at() + pp.width; }

// b at (x, y) into work_a.
@compute @workgroup_size(WG_2D, WG_2D, 1)
fn divergence(@builtin(global_invocation_id) gid: vec3<u32>) {
    let w = pp.width;
    let h = pp.height;
    let x = gid.x;
    let y = gid.y;
    if (x >= w || y >= h) {
        return;
    }
    let i = y * w + x;
    let g = grad[i];
    var s = 0.0;
    if (x > 0u) {
        s += 0.5 * (grad[i - 1u].x + g.x);
    }
    if (x + 1u < w) {
        s -= 0.5 * (g.x + grad[i + 1u].x);
    }
    if (y > 0u) {
        s += 0.5 * (grad[i - w].y + g.y);
    }
    if (y + 1u < h) {
        s -= 0.5 * (g.y + grad[i + w].y);
    }
    work_a[i] = s;
}

// work_b[y, kx] = sum_i work_a[y, i] cos_W[kx, i].
@compute @workgroup_size(WG_2D, WG_2D, 1)
fn rows_forward(@builtin(global_invocation_id) gid: vec3<u32>) {
    let w = pp.width;
    let kx = gid.x;
    let y = gid.y;
    if (kx >= w || y >= pp.height) {
        return;
    }
    let row = y * w;
    let c = fwd_w_at() + kx * w;
    var s = 0.0;
    for (var i = 0u; i < w; i++) {
        s += work_a[row + i] * basis[c + i];
    }
    work_b[row + kx] = s;
}

// work_a[ky, kx] = (sum_j cos_H[ky, j] work_b[j, kx]) / (lambda_kx + lambda_ky); 0 at (0, 0).
@compute @workgroup_size(WG_2D, WG_2D, 1)
fn cols_forward_solve(@builtin(global_invocation_id) gid: vec3<u32>) {
    let w = pp.width;
    let h = pp.height;
    let kx = gid.x;
    let ky = gid.y;
    if (kx >= w || ky >= h) {
        return;
    }
    let c = fwd_h_at() + ky * h;
    var s = 0.0;
    for (var j = 0u; j < h; j++) {
        s += basis[c + j] * work_b[j * w + kx];
    }
    var v = 0.0;
    if (kx != 0u || ky != 0u) {
        v = s / (basis[lambda_w_at() + kx] + basis[lambda_h_at() + ky]);
    }
    work_a[ky * w + kx] = v;
}

// work_b[j, kx] = sum_ky inv_H[j, ky] work_a[ky, kx].
@compute @workgroup_size(WG_2D, WG_2D, 1)
fn cols_inverse(@builtin(global_invocation_id) gid: vec3<u32>) {
    let w = pp.width;
    let h = pp.height;
    let kx = gid.x;
    let j = gid.y;
    if (kx >= w || j >= h) {
        return;
    }
    let c = inv_h_at() + j * h;
    var s = 0.0;
    for (var ky = 0u; ky < h; ky++) {
        s += basis[c + ky] * work_a[ky * w + kx];
    }
    work_b[j * w + kx] = s;
}

// height[j, i] = sum_kx inv_W[i, kx] work_b[j, kx].
@compute @workgroup_size(WG_2D, WG_2D, 1)
fn rows_inverse(@builtin(global_invocation_id) gid: vec3<u32>) {
    let w = pp.width;
    let i = gid.x;
    let j = gid.y;
    if (i >= w || j >= pp.height) {
        return;
    }
    let row = j * w;
    let c = inv_w_at() + i * w;
    var s = 0.0;
    for (var kx = 0u; kx < w; kx++) {
        s += basis[c + kx] * work_b[row + kx];
    }
    height[row + i] = s;
}
