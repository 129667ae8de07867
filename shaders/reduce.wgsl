// reduce.wgsl: per-marker results -> FrameSums (twin: src/cpu/reduce.rs), one workgroup.
//
// Algorithm (keep in sync with the twin's header): counts of matched, inferred and field-valid
// markers; the mean displacement over matched markers (working px, image axes); the mean curl
// and divergence over markers with a valid field. Means of empty sets are 0. Each invocation sums
// a strided subset, then a fixed tree adds the partial sums (deterministic; integer counts are
// exact, float sums differ from the twin's sequential sums only by rounding). The detection
// counts (candidates found, accepted dots among the kept candidates, overflow) and the accepted
// dots' mean contrast are filled in here too, so the frame's scalars come back in one struct.

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> reference: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read> markers: array<MarkerOut>;
@group(0) @binding(3) var<storage, read> counts: DetectCounts;
@group(0) @binding(4) var<storage, read> dots: array<Dot>;
@group(0) @binding(5) var<storage, read_write> sums: FrameSums;

var<workgroup> red_f: array<vec4<f32>, WG_REDUCE>;
// x = matched, y = inferred, z = field_valid, w = accepted dots.
var<workgroup> red_u: array<vec4<u32>, WG_REDUCE>;
// Sum of the accepted dots' contrast.
var<workgroup> red_c: array<f32, WG_REDUCE>;

@compute @workgroup_size(WG_REDUCE, 1, 1)
fn reduce(@builtin(local_invocation_index) t: u32) {
    var f = vec4<f32>(0.0);
    var c = vec4<u32>(0u);
    var contrast = 0.0;
    for (var i = t; i < params.marker_count; i += WG_REDUCE) {
        let m = markers[i];
        if (m.state == STATE_MATCHED) {
            c.x += 1u;
            f.x += m.x - reference[i].x;
            f.y += m.y - reference[i].y;
        } else if (m.state == STATE_INFERRED) {
            c.y += 1u;
        }
        if (m.field_valid != 0u) {
            c.z += 1u;
            f.z += m.curl;
            f.w += m.divergence;
        }
    }
    for (var j = t; j < counts.kept; j += WG_REDUCE) {
        if (dots[j].contrast > 0.0) {
            c.w += 1u;
            contrast += dots[j].contrast;
        }
    }
    red_f[t] = f;
    red_u[t] = c;
    red_c[t] = contrast;
    workgroupBarrier();
    for (var step = WG_REDUCE / 2u; step > 0u; step = step / 2u) {
        if (t < step) {
            red_f[t] += red_f[t + step];
            red_u[t] += red_u[t + step];
            red_c[t] += red_c[t + step];
        }
        workgroupBarrier();
    }
    if (t == 0u) {
        let tf = red_f[0];
        let tc = red_u[0];
        var s = FrameSums(counts.found, tc.w, counts.overflow, tc.x, tc.y, tc.z, 0.0, 0u, 0.0, 0.0, 0.0, 0.0);
        if (tc.w > 0u) {
            s.mean_dot_contrast = red_c[0] / f32(tc.w);
        }
        if (tc.x > 0u) {
            s.mean_ux = tf.x / f32(tc.x);
            s.mean_uy = tf.y / f32(tc.x);
        }
        if (tc.z > 0u) {
            s.mean_curl = tf.z / f32(tc.z);
            s.mean_divergence = tf.w / f32(tc.z);
        }
        sums = s;
    }
}
