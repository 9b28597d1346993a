//! skip_view.wgsl: nn-view's map, one invocation per cell: the cone march of crates/volcast-core/src/skip/distance.rs
//! (`cone_march`) over the omni map's squared distances in `src`, raised to the cone's octant
//! map (in `vis`) when the cone lies in one octant, written to `dst` as bytes for skip_pack's
//! raw mode. The march is the CPU's step for step, in f32 with the margin mu (`cone_margin.x`,
//! sized in crates/volcast-core/src/skip/gpu_view.rs) taken where every rounding could lengthen a step: the ball
//! grows by mu, each certified radius and the distance out of the sampled region shrink by mu,
//! each cell exit comes mu earlier, and the result is floor(t - mu). Each step so certifies a
//! ball at least as wide as the exact one, so the map is safe on its own and at most the CPU's
//! f64 value where the two marches visit the same cells; at a cell face the walks can part
//! (crates/volcast-core/src/skip/gpu_view.rs), each valid (tests/gpu_skip_build.rs measures how often, and audits
//! the maps). Twin: `skip_view` in opencl/skip_build.cl, the same march operation for operation.

// Half-voxel shell between the outermost voxel centres and the volume's faces (distance.rs).
const SHELL: f32 = 0.5;
// The CPU's guard against float stalls.
const MARCH_STEPS: u32 = 4096u;
// Stands for "no bound" (WGSL may assume no infinities at run time).
const FAR: f32 = 1.0e9;

fn omni_at(u: vec3<u32>) -> u32 {
    let n = bp.cells.xyz;
    return d2_to_u8(src[u.x + n.x * (u.y + n.y * u.z)]);
}

// Distance from x to the box [b0, b1] (b0 <= b1 per axis).
fn box_dist(x: vec3<f32>, b0: vec3<f32>, b1: vec3<f32>) -> f32 {
    return length(max(max(b0 - x, x - b1), vec3<f32>(0.0)));
}

fn cone_march(c: vec3<u32>, own: u32) -> u32 {
    let n = bp.cells.xyz;
    let nf = vec3<f32>(n);
    let a = bp.cone.xyz;
    let kappa = bp.cone.w;
    let mu = bp.cone_margin.x;
    let cf = vec3<f32>(c);
    // The cell's box, widened over the shell on the volume's faces.
    let lo = select(cf, vec3<f32>(-SHELL), c == vec3<u32>(0u));
    let hi = select(cf + 1.0, nf + SHELL, c + 1u == n);
    let m = 0.5 * (lo + hi);
    let rho0 = 0.5 * length(hi - lo) + mu;
    var t = 0.0;
    for (var s = 0u; s < MARCH_STEPS; s++) {
        if t >= 255.0 {
            break;
        }
        let x = m + t * a;
        // The cell holding the axis point's clamp (ties go the way the axis runs).
        let xc = clamp(x, vec3<f32>(0.0), nf);
        let f = select(ceil(xc) - 1.0, floor(xc), a >= vec3<f32>(0.0));
        let u = min(vec3<u32>(max(f, vec3<f32>(0.0))), n - 1u);
        let r = f32(omni_at(u)) - mu;
        let ball = rho0 + kappa * t;
        let inside = all(x >= vec3<f32>(0.0)) && all(x <= nf);
        var via_cell: f32;
        if inside {
            var dt_exit = FAR;
            for (var i = 0; i < 3; i++) {
                if a[i] > 0.0 {
                    dt_exit = min(dt_exit, (f32(u[i]) + 1.0 - x[i]) / a[i]);
                } else if a[i] < 0.0 {
                    dt_exit = min(dt_exit, (f32(u[i]) - x[i]) / a[i]);
                }
            }
            let t_exit = t + max(dt_exit, 0.0) - mu;
            if ball >= r {
                via_cell = t;
            } else if rho0 + kappa * t_exit <= r {
                via_cell = (r - rho0 + t_exit) / (1.0 + kappa);
            } else if kappa > 0.0 {
                via_cell = (r - rho0) / kappa;
            } else {
                via_cell = FAR;
            }
        } else {
            let e = box_dist(x, vec3<f32>(0.0), nf);
            via_cell = (r - e - rho0 + t) / (1.0 + kappa);
        }
        // How far the ball stays out of the sampled region altogether.
        let out = box_dist(x, vec3<f32>(-SHELL), nf + SHELL) - mu;
        let via_outside = (out - rho0 + t) / (1.0 + kappa);
        let t_new = max(via_cell, via_outside);
        if t_new <= t {
            break;
        }
        t = t_new;
    }
    let marched = u32(max(floor(min(t, 255.0) - mu), 0.0));
    return max(marched, own);
}

@compute @workgroup_size(64)
fn skip_view(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = folded_index(gid, groups, 64u);
    if i >= bp.cells.w {
        return;
    }
    let n = bp.cells.xyz;
    let c = vec3<u32>(i % n.x, (i / n.x) % n.y, i / (n.x * n.y));
    let own = d2_to_u8(src[i]);
    var d = 0u;
    if own > 0u {
        d = cone_march(c, own);
    }
    if bp.cone_margin.y != 0.0 {
        d = max(d, d2_to_u8(vis[i]));
    }
    dst[i] = d;
}
