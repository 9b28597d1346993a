// opencl/preint.cl: builds the pre-integration table (docs/ACCURACY.md 2) behind the baked TF
// in its buffer: entry (i, j) integrates the segment from s = i / (side - 1) to j / (side - 1)
// over one step (rel_step reference lengths), s linear along it, by the midpoint rule over
// substeps * (|i - j| + 1) slabs through the baked table. Twin of wgsl/preint_build.wgsl.

__kernel void preint_build(__global float4* tf, uint tf_size, float rel_step, uint side, uint substeps) {
    uint i = get_global_id(0);
    uint j = get_global_id(1);
    if (i >= side || j >= side) {
        return;
    }
    float last = (float)(side - 1u);
    float s_f = (float)i / last;
    float s_b = (float)j / last;
    uint span = i > j ? i - j : j - i;
    uint n = substeps * (span + 1u);
    float h = rel_step / (float)n;
    float tl = (float)tf_size - 1.0f;
    float3 rgb = (float3)(0.0f);
    float trans = 1.0f;
    for (uint k = 0u; k < n; k++) {
        float u = ((float)k + 0.5f) / (float)n;
        float x = clamp(mix(s_f, s_b, u), 0.0f, 1.0f) * tl;
        uint i0 = min((uint)x, (uint)tl - 1u);
        float f = x - (float)i0;
        float4 c = mix(tf[i0], tf[i0 + 1u], f);
        float a = 1.0f;
        if (c.w < 1.0f) {
            a = 1.0f - exp2(log2(1.0f - c.w) * h);
        }
        rgb += trans * a * c.xyz;
        trans *= 1.0f - a;
    }
    tf[tf_size + i + side * j] = (float4)(rgb, 1.0f - trans);
}
