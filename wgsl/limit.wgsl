//! limit.wgsl: the fetch-rate microbenchmark of `volcast bench --limit` (docs/BENCHMARKS.md
//! section 11): the single-pass ray caster's rays (setup_ray, setup_span, march_count of
//! common.wgsl), its pixel order (pixel_order.wgsl) and its sample points (the midpoint of each
//! segment), with the rest of the march taken away stage by stage, so the time of each stage
//! says what the ray caster's loop adds to the bare fetches.
//!
//! LIMIT_STAGE: 0 fetch only (the sum of s, so no fetch is dead code), 1 + the TF lookup,
//! 2 + front-to-back compositing without termination, 3 + early ray termination (the march of
//! `skip = "ert"` without its counters and skip tests). EXACT_FILTER picks the texture unit's
//! trilinear filter or eight loads blended in f32, as in the ray caster.

override LIMIT_STAGE: u32 = 0u;

// xyz: the stage's result (stage 0/1: x the sum; 2/3: the pixel, as finish() gives it),
// w: samples taken, exact in f32 below 2^24.
@group(0) @binding(4) var<storage, read_write> limit_out: array<vec4<f32>>;

@compute @workgroup_size(WG_X, WG_Y, 1)
fn fetch_limit(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let px = pixel_of(wid, lid, nwg);
    if (px.x >= params.image.x || px.y >= params.image.y) {
        return;
    }
    let ray = setup_ray(px.x, px.y);
    let span = setup_span(ray);
    let n = march_count(span);
    let dt = params.dt;
    var acc = composite_init();
    var sum = 0.0;
    var taken = 0u;
    for (var i = 0u; i < n; i++) {
        let ta = span.x + f32(i) * dt;
        let tb = min(ta + dt, span.y);
        let s = march_sample(ray.origin + (0.5 * (ta + tb)) * ray.dir);
        taken += 1u;
        if (LIMIT_STAGE == 0u) {
            sum += s;
        } else if (LIMIT_STAGE == 1u) {
            sum += dot(transfer(s), vec4<f32>(1.0));
        } else {
            composite_sample(&acc, s, tb - ta);
            if (LIMIT_STAGE == 3u && acc.done) {
                break;
            }
        }
    }
    var v = vec3<f32>(sum, 0.0, 0.0);
    if (LIMIT_STAGE >= 2u) {
        v = finish(acc);
    }
    limit_out[px.y * params.image.x + px.x] = vec4<f32>(v, f32(taken));
}
