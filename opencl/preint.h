// opencl/preint.h: pre-integrated segments (docs/ACCURACY.md 2; `-D PREINT=1`): the table
// lookup, its rescale to a shorter segment and the composite of one segment. The table follows
// the baked TF in the same buffer (entry (i, j) at tf[TF size + i + PREINT_SIDE * j]), built
// by the preint_build kernel (opencl/preint.cl). Twin of wgsl/preint.wgsl and of
// transfer/preint.rs.

#if PREINT

#ifndef PREINT_SIDE
#error "PREINT needs -D PREINT_SIDE (transfer::preint::PREINT_SIDE)"
#endif

// The table at (s_f, s_b), bilinear between its entries.
float4 preint_lookup(const struct Params* params, __global const float4* tf, float s_f, float s_b) {
    __global const float4* table = tf + (uint)params->tf_size;
    float last = (float)(PREINT_SIDE - 1);
    float x = s_f * last;
    float y = s_b * last;
    uint i0 = min((uint)x, (uint)(PREINT_SIDE - 2));
    uint j0 = min((uint)y, (uint)(PREINT_SIDE - 2));
    float fx = x - (float)i0;
    float fy = y - (float)j0;
    float4 a = table[i0 + PREINT_SIDE * j0];
    float4 b = table[i0 + 1u + PREINT_SIDE * j0];
    float4 c = table[i0 + PREINT_SIDE * (j0 + 1u)];
    float4 d = table[i0 + 1u + PREINT_SIDE * (j0 + 1u)];
    return mix(mix(a, b, fx), mix(c, d, fx), fy);
}

// An entry for dt rescaled to a segment `ratio` = L / dt of its length (transfer/preint.rs).
float4 preint_rescale(float4 e, float ratio) {
    if (e.w <= 0.0f) {
        return (float4)(0.0f);
    }
    if (e.w >= 1.0f) {
        return (float4)(e.xyz, 1.0f);
    }
    float alpha = 1.0f - exp2(log2(1.0f - e.w) * ratio);
    return (float4)(e.xyz * (alpha / e.w), alpha);
}

// Folds the segment from s_f to s_b, `seg` long, into the accumulator; returns whether it was
// invisible (opacity 0).
bool composite_preint(const struct Params* params, __global const float4* tf, struct Accum* acc, float s_f, float s_b, float seg) {
    float4 e = preint_rescale(preint_lookup(params, tf, s_f, s_b), seg / PARAMS_DT(params));
    acc->rgb += acc->trans * e.xyz;
    acc->trans *= 1.0f - e.w;
    if (1.0f - acc->trans >= PARAMS_TERMINATION(params)) {
        acc->done = true;
    }
    return e.w == 0.0f;
}

#endif
