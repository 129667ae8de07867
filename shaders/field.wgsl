// field.wgsl: per-marker position, displacement gradient, curl and divergence (twin: src/cpu/field.rs).
//
// Algorithm (keep in sync with the twin's header), one invocation per marker (marker_field):
// - Matched: u_i = x_i - X_i. Over the matched lattice neighbours j (the reference neighbour
//   table, `neighbor_stride` slots, in table order), least squares of u_j - u_i = G (X_j - X_i)
//   gives G = (sum du dX^T)(sum dX dX^T)^-1 (image axes) through solve_lsq_2x2 (common.wgsl):
//   it needs FIELD_MIN_NEIGHBORS neighbours and a spread that is not degenerate. Sensor frame
//   (x right, z up): curl = G01 - G10, divergence = G00 + G11.
// - Not matched: with FIELD_MIN_NEIGHBORS or more matched neighbours the displacement is their
//   mean (STATE_INFERRED); otherwise the position is the pass-2 affine prediction (STATE_MISSING). No field either way.

// A gradient, or an inferred displacement, needs this many matched neighbours.
// Keep in sync with `FIELD_MIN_NEIGHBORS` in src/cpu/field.rs.
const FIELD_MIN_NEIGHBORS: u32 = 2u;

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> reference: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read> neighbors: array<u32>;
@group(0) @binding(3) var<storage, read> dots: array<Dot>;
@group(0) @binding(4) var<storage, read> assign: array<u32>;
@group(0) @binding(5) var<storage, read> pred2: array<vec2<f32>>;
@group(0) @binding(6) var<storage, read_write> markers: array<MarkerOut>;

fn marker_field(i: u32) -> MarkerOut {
    let ri = reference[i];
    let stride = params.neighbor_stride;
    var out = MarkerOut(0.0, 0.0, assign[i], STATE_MATCHED, vec4<f32>(0.0), 0.0, 0.0, 0u, 0u);
    if (assign[i] != NONE) {
        let d = dots[assign[i]];
        out.x = d.x;
        out.y = d.y;
        let ux = d.x - ri.x;
        let uy = d.y - ri.y;
        var n = 0u;
        var sxx = 0.0;
        var sxy = 0.0;
        var syy = 0.0;
        var axx = 0.0;
        var axy = 0.0;
        var ayx = 0.0;
        var ayy = 0.0;
        for (var k = 0u; k < stride; k++) {
            let j = neighbors[i * stride + k];
            if (j == NONE || assign[j] == NONE) {
                continue;
            }
            let rj = reference[j];
            let dj = dots[assign[j]];
            let ex = rj.x - ri.x;
            let ey = rj.y - ri.y;
            let vx = (dj.x - rj.x) - ux;
            let vy = (dj.y - rj.y) - uy;
            n += 1u;
            sxx += ex * ex;
            sxy += ex * ey;
            syy += ey * ey;
            axx += vx * ex;
            axy += vx * ey;
            ayx += vy * ex;
            ayy += vy * ey;
        }
        if (n >= FIELD_MIN_NEIGHBORS) {
            let fit = solve_lsq_2x2(vec3<f32>(sxx, sxy, syy), vec4<f32>(axx, axy, ayx, ayy));
            if (fit.ok) {
                let g = fit.m;
                out.grad = g;
                out.curl = g.y - g.z;
                out.divergence = g.x + g.w;
                out.field_valid = 1u;
            }
        }
    } else {
        var n = 0u;
        var sx = 0.0;
        var sy = 0.0;
        for (var k = 0u; k < stride; k++) {
            let j = neighbors[i * stride + k];
            if (j == NONE || assign[j] == NONE) {
                continue;
            }
            let rj = reference[j];
            let dj = dots[assign[j]];
            n += 1u;
            sx += dj.x - rj.x;
            sy += dj.y - rj.y;
        }
        if (n >= FIELD_MIN_NEIGHBORS) {
            out.x = ri.x + sx / f32(n);
            out.y = ri.y + sy / f32(n);
            out.state = STATE_INFERRED;
        } else {
            out.x = pred2[i].x;
            out.y = pred2[i].y;
            out.state = STATE_MISSING;
        }
    }
    return out;
}

@compute @workgroup_size(WG_1D, 1, 1)
fn field(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.marker_count) {
        return;
    }
    markers[i] = marker_field(i);
}
