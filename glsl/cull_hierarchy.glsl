// cull_hierarchy.glsl: the light hierarchy's phase of a tile (LIGHT_TREE, level 2):
// exact culling's and a cutoff's breadth-first walk (walk_tree), the cut taken (take_cut: its
// sums, its far groups, the opened leaves sorted as the candidates) and cut_hierarchy, which
// cull.comp's main calls: a budget's descent (cull_cut.glsl) or the walk, then the cut, or
// every light where it failed. Included by cull.comp after cull_cut.glsl.

#if LIGHT_TREE && CULL_LEVEL == 2

// What becomes of node N under exact culling (tau = 0) or a cutoff tau, decided as for a run
// of lights (blockwise_tests): it goes whole where it adds exactly 0, or against a cutoff
// where its brightest light's own bound is below tau (dropped with its summed bound A, D, S).
uint node_verdict(Node N, Bounds t, float tau, out vec3 A, out vec3 D, out vec3 S) {
    float one;
    bool ok = run_bound(N.run, t, one, A, D, S);
    if (!ok) return NODE_OPEN;
    if (scalar_bound(A, D, S, t) == 0.0) return NODE_ZERO;
    return pc.mode == CULL_CUTOFF && one < tau ? NODE_TAKE : NODE_OPEN;
}

// What node_verdict decides for node idx, carried out by this invocation: a node left out
// adds its bound to (da, dd, ds); an opened leaf's bit is set (open_leaf). Returns whether its
// children are to be looked at.
bool walk_node(uint idx, Bounds t, float tau, inout vec3 da, inout vec3 dd, inout vec3 ds,
               inout uint cut_nodes) {
    Node N = nodes[idx];
    vec3 A, D, S;
    uint v = node_verdict(N, t, tau, A, D, S);
    if (v == NODE_TAKE) {
        da += A;
        dd += D;
        ds += S;
    }
    if (v != NODE_OPEN) {
        cut_nodes += 1u;
        return false;
    }
    if (N.links.y == 0u) {
        open_leaf(idx);
        return false;
    }
    return true;
}

// Exact culling's or a cutoff's walk of the hierarchy: waves of nodes from the roots, breadth
// first, each invocation taking nodes of the wave (walk_node) and putting the children of
// those it opens into the next wave; where the next wave is full, the invocation walks that
// node's subtree itself, depth first (a private stack of TREE_STACK). Returns why it failed
// (descend_tree's bits: a stack would overflow, the opened leaves would, or the walk's loops would spend
// more of the driver's loop limit than g_walk_allowance), 0 where it did not, once every
// invocation has read it.
const uint TREE_STACK = 40u;
uint walk_tree(Bounds t, float tau, inout vec3 da, inout vec3 dd, inout vec3 ds,
               inout uint cut_nodes) {
    uint tid = gl_LocalInvocationIndex;
    if (tid == 0u) {
        s_wave_n[0] = min(pc.roots_count, wave_cap());
        s_wave_n[1] = 0u;
        s_near_n = 0u;
        s_walk_fail = pc.roots_count > wave_cap() ? CUT_FULL : 0u;
    }
    for (uint k = tid; k < min(pc.roots_count, wave_cap()); k += WG) {
        set_wave(0u, k, pc.roots_first + k, 0.0);
    }
    scratch_barrier();
    g_walk += loops_of(min(pc.roots_count, wave_cap()), WG);
    uint cur = 0u;
    while (true) {
        g_walk += 1u;
        uint n = min(s_wave_n[cur], wave_cap());
        bool stop = n == 0u || s_walk_fail != 0u;
        barrier();   // every invocation has read them before any may set s_walk_fail
        if (stop) break;
        for (uint i = tid; i < n; i += WG) {
            g_walk += 1u;
            if (!walk_within()) {
                atomicOr(s_walk_fail, CUT_LOOPS);
                break;
            }
            uint idx = wave_node(cur, i);
            if (idx == ~0u) continue;   // a place reserved by a node that did not fit
            if (!walk_node(idx, t, tau, da, dd, ds, cut_nodes)) continue;
            uvec4 links = nodes[idx].links;
            uint base = atomicAdd(s_wave_n[1u - cur], links.y);
            g_walk += links.y;
            if (base + links.y <= wave_cap()) {
                for (uint j = 0u; j < links.y; ++j) set_wave(1u - cur, base + j, links.x + j, 0.0);
                continue;
            }
            g_walk += wave_cap() - min(base, wave_cap());
            for (uint j = base; j < wave_cap(); ++j) set_wave(1u - cur, j, ~0u, 0.0);
            // depth first from here
            uint stack[TREE_STACK];
            uint top = 0u;
            for (uint j = 0u; j < links.y; ++j) stack[top++] = links.x + j;
            while (top > 0u) {
                g_walk += 1u;
                if (!walk_within()) {
                    atomicOr(s_walk_fail, CUT_LOOPS);
                    break;
                }
                uint m = stack[--top];
                if (!walk_node(m, t, tau, da, dd, ds, cut_nodes)) continue;
                uvec4 below = nodes[m].links;
                if (top + below.y > TREE_STACK) {
                    atomicOr(s_walk_fail, CUT_FULL);
                    break;
                }
                g_walk += below.y;
                for (uint j = 0u; j < below.y; ++j) stack[top++] = below.x + j;
            }
        }
        scratch_barrier();
        if (tid == 0u) s_wave_n[cur] = 0u;
        barrier();
        cur = 1u - cur;
    }
    scratch_barrier();
    uint why = s_walk_fail;
    uint near = s_near_n;
    barrier();
    if (tid == 0u) s_near_n = min(near, near_cap());
    return why;
}

// The opened leaves' bits (open_leaf) into the near list, in light order, so that the
// candidates run through the light buffer in order: each invocation takes a block of the bit
// words, counts their bits, and after a scan writes its leaves (where a bitonic sort of up
// to TREE_NEAR entries would take thousands of loop passes). Every invocation must call it;
// its passes are at most compact_loops().
uint compact_loops() {
    uint per = (leaf_words() + WG - 1u) / WG;
    return 2u * (per + 1u) + per * 33u + CUT_SCAN_PASSES + 2u;
}
void compact_near() {
    uint tid = gl_LocalInvocationIndex;
    uint words = leaf_words(), bits_at = near_bits_at();
    uint per = (words + WG - 1u) / WG;
    uint first = min(tid * per, words), last = min(first + per, words);
    uint count = 0u;
    for (uint w = first; w < last; ++w) count += uint(bitCount(tree_scratch[bits_at + w]));
    uint total;
    uint at = cut_scan(count, total);
    for (uint w = first; w < last; ++w) {
        uint bits = tree_scratch[bits_at + w];
        while (bits != 0u) {
            uint b = uint(findLSB(bits));
            bits &= bits - 1u;
            if (at < near_cap()) tree_scratch[near_at() + at] = w * 32u + b;
            at += 1u;
        }
    }
    scratch_barrier();
}

// The opened leaves' bits cleared, before a walk sets them.
void clear_near() {
    uint bits_at = near_bits_at();
    for (uint w = gl_LocalInvocationIndex; w < leaf_words(); w += WG) tree_scratch[bits_at + w] = 0u;
    scratch_barrier();
}

// A cut, taken: what its nodes left out cost (ta, td, ts: this invocation's part, summed over
// the workgroup here) into pa, pd, ps, its far groups' expansion into s_tree_far, the lights
// of the leaves it opened (sorted) as the candidates, and its size in counters_b (y: nodes,
// z: opened leaves). Returns the far nodes it took. Every invocation must call it.
uint take_cut(uint tid, vec3 ta, vec3 td, vec3 ts, FarSum tacc, FarK tkacc, uint fn,
              uint cut_nodes, inout vec3 pa, inout vec3 pd, inout vec3 ps,
              inout uint candidates) {
    workgroup_sums(ta, td, ts, frame.counts.x, true);
    pa = vec3(s_total[0], s_total[1], s_total[2]);
    pd = vec3(s_total[3], s_total[4], s_total[5]);
    ps = vec3(s_total[6], s_total[7], s_total[8]);
    barrier();
#if FAR_FIELD
    reduce_far(far_sum_result(tacc));
    reduce_far_k(tkacc);
    for (uint k = tid; k < 3u * FAR_TERMS; k += WG) s_tree_far[k] = s_far[k];
#endif
    atomicAdd(s_far_count, fn);
    atomicAdd(counters_b.y, cut_nodes);
    barrier();
    uint tree_nodes = s_far_count;
    uint n = s_near_n;
    if (tid == 0u) atomicAdd(counters_b.z, n);
    compact_near();
    g_source = FROM_TREE;
    uint leaves = (frame.counts.x + RUN - 1u) / RUN;
    candidates = n * RUN;
    if (n > 0u && near_leaf(n - 1u) == leaves - 1u) {
        candidates -= leaves * RUN - frame.counts.x;
    }
    return tree_nodes;
}

// The hierarchy's cut for the tile: where it fits, what the nodes it leaves out cost (added
// to pa, pd, ps), its far groups' expansion (s_tree_far), and the lights of the leaves it
// opened as the candidates (g_source = FROM_TREE); else every light. A budget's cut spends at
// most TREE_SHARE of the tile's budget (descend_tree), the lights of its opened leaves are
// tested one by one with what it left; exact culling and cutoffs walk once (walk_tree).
// Returns the far nodes it took.
uint cut_hierarchy(Bounds t, uint tid, inout vec3 pa, inout vec3 pd, inout vec3 ps,
                   inout uint candidates) {
    g_source = FROM_ALL;
    candidates = frame.counts.x;
    uint tree_nodes = 0u;
    for (uint k = tid; k < 3u * FAR_TERMS; k += WG) s_tree_far[k] = 0.0;
    if (tid == 0u) s_far_count = 0u;
    // The walk's share of the driver's loop limit (cull_shared.glsl): what is left once the
    // tests over the most candidates a cut may leave (TREE_NEAR leaves), the compaction of
    // its leaves and the cut's workgroup sums are reserved; an exact walk's over LOOP_LANES
    // (a vector runs each loop as long as its longest invocation), a budget's descent's loops
    // (the same in every invocation) times DESCENT_SAFETY (cull_cut.glsl). Where a walk
    // fails, the tests over every light run if they still fit, else the record is cut short
    // (its pixels evaluate every light).
    uint most = min(frame.counts.x, near_cap() * RUN);
    uint reserve = tests_loops(most) + 2u * loops_of(WG, 1u) + compact_loops()
                 + loops_of(leaf_words(), WG)
                 + 4096u;   // (walk_within is checked between steps: their overshoot)
    bool room = loops_fit(reserve);
    uint lanes = pc.mode == CULL_BUDGET ? DESCENT_SAFETY : LOOP_LANES;
    g_walk = 0u;
    g_walk_allowance = room ? (uint(LOOP_LIMIT) - g_loops - reserve) / lanes : 0u;
    if (tid == 0u) s_walk_loops = 0u;
    barrier();
    uint why = room ? 0u : CUT_LOOPS;
    if (pc.roots_count > 0u && room) {
        g_loops += loops_of(leaf_words(), WG);
        clear_near();
        vec3 ta = vec3(0.0), td = vec3(0.0), ts = vec3(0.0);
        FarSum tacc = far_sum_zero();
        FarK tkacc = far_k_zero();
        uint fn = 0u, cut_nodes = 0u;
        if (pc.mode == CULL_BUDGET) {
            why = descend_tree(t, TREE_SHARE * pc.limit, ta, td, ts, tacc, tkacc, fn,
                               cut_nodes);
        } else {
            float tau = pc.mode == CULL_CUTOFF ? pc.limit : 0.0;
            why = walk_tree(t, tau, ta, td, ts, cut_nodes);
        }
        if (why == 0u) {
            tree_nodes = take_cut(tid, ta, td, ts, tacc, tkacc, fn, cut_nodes, pa, pd, ps,
                                  candidates);
        }
    }
    // The walk's loops, charged for the longest invocation in a vector (uniform again).
    atomicMax(s_walk_loops, g_walk);
    barrier();
    g_loops += lanes * s_walk_loops + 2u * loops_of(WG, 1u) + (why == 0u ? compact_loops() : 0u);
    if (tid == 0u && tree_nodes > 0u) {
        atomicAdd(counters.z, tree_nodes);
    }
    if (tid == 0u) atomicAdd(counters.w, 1u);
    // (y's bit 0 flags an overflow; the rest counts the records that fell back)
    if (tid == 0u && g_source != FROM_TREE) {
        atomicAdd(counters.y, 2u);
        if ((why & CUT_FULL) != 0u) atomicAdd(counters_c.x, 1u);
        if ((why & CUT_LEAVES) != 0u) atomicAdd(counters_c.y, 1u);
        if ((why & CUT_LOOPS) != 0u) atomicAdd(counters_c.z, 1u);
    }
    barrier();
    return tree_nodes;
}

#endif
