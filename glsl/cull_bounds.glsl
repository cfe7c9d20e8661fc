// cull_bounds.glsl: the workgroup sums and list allocation both culling levels share. The
// bounds of one light, run or node (light_bounds.glsl) are shared with the per-pixel cut.
// Included by cull.comp after its bindings and shared memory.

// The sums over the workgroup of every invocation's a, d and s into s_total (0-2, 3-5, 6-8):
// invocation k < 9 adds up component k of all WG partial sums (two barriers; a tree over 256
// took 27, a large part of a tile's fixed cost on lavapipe). f32 sums of positive terms err
// by at most (terms - 1) 2^-24 relative, and every partial and total sum has at most
// candidates / WG + 1 + WG terms: `up` scales the totals by that much more (upper bounds) or
// less (lower bounds). Every invocation must call it; s_total may be read until the next
// barrier that precedes a write to it.
void workgroup_sums(vec3 a, vec3 d, vec3 s, uint candidates, bool up) {
    uint tid = gl_LocalInvocationIndex;
    vec3 parts[3] = vec3[3](a, d, s);
    for (uint k = 0u; k < 9u; ++k) s_part[k * WG + tid] = parts[k / 3u][k % 3u];
    barrier();
    if (tid < 9u) {
        float sum = 0.0;
        for (uint k = 0u; k < WG; ++k) sum += s_part[tid * WG + k];
        float terms = float(candidates / WG + 1u + WG);
        s_total[tid] = sum * (up ? 1.0 + terms * 6e-8 : max(1.0 - terms * 6e-8, 0.0));
    }
    barrier();
}

// Invocation 0, once s_scan holds each invocation's kept count: turn it into the entries
// before each invocation, and allocate the list (s_offset, s_kept), or flag the tile
// TILE_OVERFLOW (s_flags) where it does not fit. Lists start at multiples of RUN, so level 1's
// runs of a list have a place.
void scan_and_allocate() {
    uint kept = 0u;
    for (uint k = 0u; k < WG; ++k) {
        uint n = s_scan[k];
        s_scan[k] = kept;
        kept += n;
    }
    uint offset = atomicAdd(counters.x, (kept + RUN - 1u) / RUN * RUN);
    s_flags = 0u;
    if (offset + kept > pc.capacity || offset + kept < offset) {
        s_flags = TILE_OVERFLOW;
        atomicOr(counters.y, 1u);
    }
    s_offset = offset;
    s_kept = kept;
}
