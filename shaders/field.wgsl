// field.wgsl: per-marker position, displacement gradient, curl and divergence (twin: src/cpu/field.rs).
//
// Algorithm (keep in sync with the twin's header), one invocation per marker (marker_field):
// - Matched: u_i = x_i - X_i. Over the matched lattice neighbours j (the reference neighbour
//   table, `neighbor_stride` slots, in table order), least squares of u_j - u_i = G (X_j - X_i)
//   gives G = (sum du dX^T)(sum dX dX^T)^-1 (image axes). It needs n >= 2 and
//   det > 0.05 (trace/2)^2. Sensor frame (x right, z up): curl = G01 - G10, divergence = G00 + G11.
// - Not matched: with >= 2 matched neighbours the displacement is their mean (STATE_INFERRED);
//   otherwise the position is the pass-2 affine prediction (STATE_MISSING). No field either way.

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
        let det = sxx * syy - sxy * sxy;
        let tr = 0.5 * (sxx + syy);
        if (n >= 2u && det > 0.05 * tr * tr && det > 0.0) {
            let inv = 1.0 / det;
            let g = vec4<f32>(
                (axx * syy - axy * sxy) * inv,
                (axy * sxx - axx * sxy) * inv,
                (ayx * syy - ayy * sxy) * inv,
                (ayy * sxx - ayx * sxy) * inv,
            );
            out.grad = g;
            out.curl = g.y - g.z;
            out.divergence = g.x + g.w;
            out.field_valid = 1u;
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
        if (n >= 2u) {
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
