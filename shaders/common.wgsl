// common.wgsl: structs and constants shared by every tacflow stage.
//
// Prepended to each stage file at composition time (src/gpu/shaders.rs). Keep in sync with
// src/params.rs: every struct here mirrors a #[repr(C)] bytemuck struct with the same field
// order, types and size (size asserts live on the Rust side). Rust `[u32; 2]` pads are spelled
// as scalar pads here so that the uniform layout rules do not add array strides.

// Keep in sync with `StageParams` in src/params.rs (112 bytes).
struct Params {
    input_width: u32,
    input_height: u32,
    width: u32,
    height: u32,
    downscale: u32,
    background_radius: u32,
    smooth_radius: u32,
    nms_radius: u32,
    centroid_radius: u32,
    dot_capacity: u32,
    marker_count: u32,
    neighbor_stride: u32,
    smooth_sigma: f32,
    peak_threshold: f32,
    centroid_floor: f32,
    area_level: f32,
    min_area: f32,
    max_area: f32,
    match_radius: f32,
    spacing: f32,
    ring_offset: f32,
    ring_level: f32,
    window_offset: f32,
    max_elongation: f32,
    dip_fraction: f32,
    min_lobe_px: f32,
    min_pair_length: f32,
    _pad0: u32,
}

// Keep in sync with `Dot` in src/params.rs (16 bytes). Working px; contrast 0 = rejected.
struct Dot {
    x: f32,
    y: f32,
    area: f32,
    contrast: f32,
}

// Keep in sync with `MarkerOut` in src/params.rs (48 bytes).
struct MarkerOut {
    x: f32,
    y: f32,
    dot: u32,
    state: u32,
    grad: vec4<f32>,
    curl: f32,
    divergence: f32,
    field_valid: u32,
    _pad: u32,
}

// Keep in sync with `FrameSums` in src/params.rs (48 bytes).
struct FrameSums {
    candidates: u32,
    dots_valid: u32,
    dot_overflow: u32,
    matched: u32,
    inferred: u32,
    field_valid: u32,
    mean_dot_contrast: f32,
    _pad1: u32,
    mean_ux: f32,
    mean_uy: f32,
    mean_curl: f32,
    mean_divergence: f32,
}

// Keep in sync with `Affine` in src/params.rs (32 bytes). q = A p + b, A row-major.
struct Affine {
    a: vec4<f32>,
    b: vec2<f32>,
    pairs: u32,
    _pad: u32,
}

// Detection counts, written by detect.wgsl and read by match_dots.wgsl and reduce.wgsl (the
// per-dot passes cover the dot list's capacity and stop at `kept`).
// Keep in sync with `DetectCounts` in src/gpu/layout.rs (16 bytes).
struct DetectCounts {
    // Candidates found in the whole frame (may exceed the capacity).
    found: u32,
    // Candidates kept in the dot list: min(found, dot_capacity).
    kept: u32,
    // Candidates lost to the capacity: found - kept.
    overflow: u32,
    _pad0: u32,
}

// Match states. Keep in sync with `params::state` in src/params.rs.
const STATE_MATCHED: u32 = 0u;
const STATE_INFERRED: u32 = 1u;
const STATE_MISSING: u32 = 2u;

// No dot / no neighbour / no marker (u32::MAX). Keep in sync with `params::NONE`.
const NONE: u32 = 0xffffffffu;

// Workgroup sizes. Keep in sync with src/gpu/layout.rs.
const WG_2D: u32 = 16u;
const WG_1D: u32 = 64u;
const WG_REDUCE: u32 = 256u;

// The 2x2 least-squares solve of field.wgsl (displacement gradient) and match_dots.wgsl (affine
// motion). Twin: `solve_lsq_2x2` in src/cpu/lsq.rs; keep the two in sync.
//
// A spread S = sum x x^T (symmetric, given as sxx, sxy, syy) is refused as degenerate unless
// det(S) > LSQ_MIN_SPREAD (trace(S)/2)^2, i.e. 4 l1 l2 / (l1 + l2)^2 > 0.05 for its eigenvalues:
// the weaker axis keeps at least about 1.3 % of the stronger one's variance. Nearly collinear
// points leave the solution across their line undetermined (noise over a tiny eigenvalue).
// Keep in sync with `LSQ_MIN_SPREAD` in src/cpu/lsq.rs.
const LSQ_MIN_SPREAD: f32 = 0.05;

// The solution M (row-major m00, m01, m10, m11) and whether the spread allowed one.
struct Lsq2x2 {
    m: vec4<f32>,
    ok: bool,
}

// Least squares of y = M x over pairs: M = A S^-1 with A = sum y x^T (row-major axx, axy, ayx,
// ayy) and S as above.
fn solve_lsq_2x2(s: vec3<f32>, a: vec4<f32>) -> Lsq2x2 {
    let sxx = s.x;
    let sxy = s.y;
    let syy = s.z;
    let det = sxx * syy - sxy * sxy;
    let tr = 0.5 * (sxx + syy);
    if (!(det > LSQ_MIN_SPREAD * tr * tr && det > 0.0)) {
        return Lsq2x2(vec4<f32>(0.0), false);
    }
    let inv = 1.0 / det;
    let m = vec4<f32>(
        (a.x * syy - a.y * sxy) * inv,
        (a.y * sxx - a.x * sxy) * inv,
        (a.z * syy - a.w * sxy) * inv,
        (a.w * sxx - a.z * sxy) * inv,
    );
    return Lsq2x2(m, true);
}
