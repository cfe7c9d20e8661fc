// cull_cut.glsl: the light cut of a tile under a budget (LIGHT_TREE, level 2): which nodes
// of the light hierarchy (gpu/tree.rs) the tile leaves out whole, and which leaves it opens,
// whose lights cull_tests.glsl then tests one by one; the words, costs and failure reasons
// cull_hierarchy.glsl (the exact and cutoff walk, taking a cut) shares. Included by cull.comp
// after cull_far.glsl (the group remainder, eq:far-group-remainder), before
// cull_hierarchy.glsl.
//
// Words (cull.comp's glossary has the rest):
//   cost      what leaving a node out adds to the tile's certified bound at its brightest
//             material (scalar_bound): its summed bound dropped (run_bound), or with the far
//             field its group's remainder in place of its diffuse part (eq:far-group), or a
//             leaf's lights each joined with their own remainders, whichever is least
//   frontier  the nodes the cut holds so far (a wave of tree_scratch: indices and costs)
//   open      replace a node of the frontier by its children, or a leaf by its lights
//
// A budget refines the largest cost first (lightcuts' rule) until the frontier's summed cost
// fits TREE_SHARE of the tile's budget: in rounds, each opening every node of the frontier
// within a factor CUT_REFINE of the largest cost (a node that cannot be left out costs
// F32_MAX and is opened first). So the cut is found in one descent, each node's bound
// computed once, and the certificate is the cost the cut actually took (the A, D, S sums of
// its nodes, read again after the descent: take_cut). Exact culling and cutoffs walk the tree
// breadth first (walk_tree): a node goes whole where it adds exactly 0 or, against a cutoff,
// where its brightest light's own bound is below it.
//
// Where a frontier, the opened leaves (TREE_NEAR) or the driver's loop limit would overflow,
// the tile tests every light instead (counted: counters.y; why: counters_c).

#if LIGHT_TREE && CULL_LEVEL == 2

const uint NODE_ZERO = 0u;      // adds exactly 0 to every pixel of the tile
const uint NODE_TAKE = 1u;      // left out, dropped with its bound
const uint NODE_OPEN = 2u;      // its children (or, a leaf, its lights) are looked at
const uint NODE_MEMBERS = 3u;   // a leaf whose lights each join the far field
const uint NODE_FAR = 4u;       // joins the far field as a group, through its moments
const uint NODE_FAR3 = 5u;      // the same to third order (with its third moments)
const uint NODE_MEMBERS3 = 6u;  // a leaf whose lights each join to third order

// Why a cut failed (bits of s_walk_fail, counted per record in counters_c): a frontier, wave
// or stack would overflow; the opened leaves would not fit TREE_NEAR; the walk's share of the
// driver's loop limit was spent (or there was none).
const uint CUT_FULL = 1u;
const uint CUT_LEAVES = 2u;
const uint CUT_LOOPS = 4u;

// A budget's descent opens, each round, every node costing more than CUT_REFINE times the
// frontier's largest (lightcuts open the one largest; a factor of 2 keeps the cut within
// twice the coarsest that fits while the rounds stay few: one per octave of cost).
const float CUT_REFINE = 0.5;

// The cheapest way to leave node N out of the tile under a budget, and its cost (F32_MAX:
// it cannot be left out, `how` = NODE_OPEN). A, D, S: what the pixels may then miss, per
// channel of the light (D the group's or members' remainder where the far field takes it).
float node_cost(Node N, Bounds t, out vec3 A, out vec3 D, out vec3 S, out uint how) {
    how = NODE_OPEN;
    float one;
    if (!run_bound(N.run, t, one, A, D, S)) return F32_MAX;
    float cost = scalar_bound(A, D, S, t);
    if (cost == 0.0) {
        how = NODE_ZERO;
        return 0.0;
    }
    if (finite_f32(cost) && cost < F32_MAX) {
        how = NODE_TAKE;
    } else {
        cost = F32_MAX;
    }
#if FAR_FIELD
    // As a group, or (a leaf) light by light: each light's own expansion costs less than
    // the group's where the leaf is wide against its distance; each to second or third
    // order, whichever bound is less.
    vec3 R2[2], R3[2];
    bool leaf = N.links.y == 0u;
    if (!node_remainder(N, t, leaf, R2, R3)) return cost;
    for (uint m = 0u; m < 2u; ++m) {   // (constant bounds: unrolled)
        if (m == 1u && !leaf) break;
        for (uint order = 2u; order <= 3u; ++order) {
            vec3 R = order == 2u ? R2[m] : R3[m];
            float f = scalar_bound(A, R, S, t);
            if (finite_f32(f) && f < cost) {
                cost = f;
                D = R;
                how = m == 1u ? (order == 2u ? NODE_MEMBERS : NODE_MEMBERS3)
                              : (order == 2u ? NODE_FAR : NODE_FAR3);
            }
        }
    }
#endif
    return cost;
}

// Node idx of the cut, costed again and left out as node_cost decides: its A, D, S into
// (da, dd, ds), and with the far field its expansion (as a group, or its lights one by one)
// into acc.
void take_node(uint idx, Bounds t, inout vec3 da, inout vec3 dd, inout vec3 ds,
               inout FarSum acc, inout FarK kacc, inout uint far_nodes,
               inout uint far_nodes_3) {
    Node N = nodes[idx];
    vec3 A, D, S;
    uint how;
    node_cost(N, t, A, D, S, how);
    if (how == NODE_ZERO || how == NODE_OPEN) return;
    da += A;
    dd += D;
    ds += S;
#if FAR_FIELD
    if (how == NODE_MEMBERS || how == NODE_MEMBERS3) {
        // (the leaf's K terms sum apart and join kacc once: node_remainder's chain)
        FarK leaf_k = far_k_zero();
        for (uint j = 0u; j < N.links.w; ++j) {   // (descend_tree charges RUN + 1)
            Light L = lights[N.links.z + j];
            far_sum_light(L, t.c, acc);
            if (how == NODE_MEMBERS3) far_k_accumulate(L, t.c, leaf_k);
        }
        if (how == NODE_MEMBERS3) far_k_add(leaf_k, kacc);
        far_nodes += 1u;
        far_nodes_3 += how == NODE_MEMBERS3 ? 1u : 0u;
    } else if (how == NODE_FAR || how == NODE_FAR3) {
        far_sum_group(N, t.c, how == NODE_FAR3, acc, kacc);
        far_nodes += 1u;
        far_nodes_3 += how == NODE_FAR3 ? 1u : 0u;
    }
#endif
}

// Opened leaf idx: its bit is set (compact_near lists the opened leaves in light order), or
// the walk fails where more than TREE_NEAR leaves open.
void open_leaf(uint idx) {
    uint slot = atomicAdd(s_near_n, 1u);
    if (slot < near_cap()) {   // (leaves are the first nodes: node k is leaf k)
        atomicOr(tree_scratch[near_bits_at() + idx / 32u], 1u << (idx % 32u));
    } else {
        atomicOr(s_walk_fail, CUT_LEAVES);
    }
}

// The descent's reductions go in two levels, CUT_GROUPS groups of WG / CUT_GROUPS
// invocations, so that a round waits at four barriers (a barrier costs more than a short
// loop on lavapipe; a tree of log2(WG) steps took 22 per round).
const uint CUT_GROUPS = 8u;
const uint CUT_GROUP = WG / CUT_GROUPS;
shared float s_cut_sum[CUT_GROUPS], s_cut_most[CUT_GROUPS];
shared uint s_cut_count[CUT_GROUPS];
const uint CUT_SUMS_PASSES = CUT_GROUP + CUT_GROUPS + 2u;
// The descent counts the passes of its own loops, the same in every invocation; a node's
// cost (node_cost, at every child entered) passes through loops of its own that the driver
// keeps (node_remainder's per mode and channel), not counted one by one: on the million-light
// down scene the descents of the tiles that ran longest passed about 1.27 times what they
// counted (the lab's loop canary, cull.comp, short by up to 3,119 passes after 20,473
// counted), so the account charges twice the count.
const uint DESCENT_SAFETY = 2u;
const uint CUT_SCAN_PASSES = 2u * CUT_GROUP + CUT_GROUPS + 3u;

// The frontier's summed and largest cost from each invocation's part, as every invocation
// reads them (the same sums in the same order: uniform), and whether the descent failed
// (s_walk_fail, read where no invocation may be setting it). Every invocation must call it;
// its loop passes (CUT_SUMS_PASSES) are the caller's to charge.
void cut_sums(float sum, float most, out float total, out float largest, out bool failed) {
    uint tid = gl_LocalInvocationIndex;
    s_part[tid] = sum;
    s_part[WG + tid] = most;
    barrier();
    failed = s_walk_fail != 0u;
    if (tid < CUT_GROUPS) {
        float a = 0.0, b = 0.0;
        for (uint k = tid * CUT_GROUP; k < (tid + 1u) * CUT_GROUP; ++k) {
            a += s_part[k];
            b = max(b, s_part[WG + k]);
        }
        s_cut_sum[tid] = a;
        s_cut_most[tid] = b;
    }
    barrier();
    total = 0.0;
    largest = 0.0;
    for (uint g = 0u; g < CUT_GROUPS; ++g) {
        total += s_cut_sum[g];
        largest = max(largest, s_cut_most[g]);
    }
    // (f32 partial sums of at most TREE_WAVE positive terms; the certificate is summed
    // again after the descent)
    total *= 1.0 + 1e-4;
}

// Where each invocation's `outs` entries go: the entries of the invocations before it
// (returned), and all of them (`total`). Every invocation must call it; its loop passes
// (CUT_SCAN_PASSES) are the caller's to charge.
uint cut_scan(uint outs, out uint total) {
    uint tid = gl_LocalInvocationIndex;
    s_scan[tid] = outs;
    barrier();
    if (tid < CUT_GROUPS) {
        uint a = 0u;
        for (uint k = tid * CUT_GROUP; k < (tid + 1u) * CUT_GROUP; ++k) a += s_scan[k];
        s_cut_count[tid] = a;
    }
    barrier();
    uint mine = tid / CUT_GROUP, before = 0u;
    total = 0u;
    for (uint g = 0u; g < CUT_GROUPS; ++g) {
        before += g < mine ? s_cut_count[g] : 0u;
        total += s_cut_count[g];
    }
    for (uint k = mine * CUT_GROUP; k < tid; ++k) before += s_scan[k];
    return before;
}

// Node id entering the frontier at place `at` of wave `plane`: costed (node_cost), its cost
// added to this invocation's sum and largest; where it adds exactly 0 it leaves at once (a
// dead place, counted in cut_nodes).
void enter_cut(uint id, uint plane, uint at, Bounds t, inout uint cut_nodes, inout float sum,
               inout float most) {
    vec3 A, D, S;
    uint how;
    float c = node_cost(nodes[id], t, A, D, S, how);
    bool zero = how == NODE_ZERO;
    cut_nodes += zero ? 1u : 0u;
    set_wave(plane, at, zero ? ~0u : id, c);
    sum += c;
    most = max(most, c);
}

// A budget's light cut: refine the largest cost first until the frontier's cost fits
// `share` (the file's header). The frontier is one wave of tree_scratch, rewritten into the
// other each round (cull_shared.glsl): each invocation takes a block of it, counts what its
// entries become (kept: one; opened: its children; a leaf: none, its bit set), and after a
// scan of the counts writes them in the same order. Every loop of the descent runs alike in
// every invocation (a block's length, at most TREE_BRANCH children an entry), so its passes
// are charged for the workgroup (walk_fits, times DESCENT_SAFETY), not for the longest of 16
// lanes.
// Where it fits, the cut's nodes are taken (take_node: their A, D, S into da, dd, ds, their
// expansions into acc and kacc) and its opened leaves' bits are set; cut_nodes: the nodes
// this invocation took (those that add exactly 0 included). Returns why the descent failed, 0
// where it did not (CUT_FULL: a frontier over TREE_WAVE, CUT_LEAVES: more than TREE_NEAR
// leaves, CUT_LOOPS: the walk's share of the loop limit spent): the tile then tests every
// light.
uint descend_tree(Bounds t, float share, inout vec3 da, inout vec3 dd, inout vec3 ds,
                  inout FarSum acc, inout FarK kacc, inout uint far_nodes,
                  inout uint cut_nodes) {
    uint tid = gl_LocalInvocationIndex;
    if (tid == 0u) {
        s_near_n = 0u;
        s_walk_fail = pc.roots_count > wave_cap() ? CUT_FULL : 0u;
    }
    // The roots, one per invocation.
    float sum = 0.0, most = 0.0;
    uint n = min(pc.roots_count, wave_cap());
    uint cur = 0u;
    g_walk += loops_of(n, WG);
    for (uint k = tid; k < n; k += WG) enter_cut(pc.roots_first + k, cur, k, t, cut_nodes, sum, most);
    bool full = false, spent = false;
    while (true) {
        g_walk += CUT_SUMS_PASSES + 1u;
        // (its first barrier: the entries written, s_walk_fail set, before they are read)
        memoryBarrierBuffer();
        float total_cost, largest;
        bool failed;
        cut_sums(sum, most, total_cost, largest, failed);
        if (failed || total_cost <= share) break;
        float tau = largest * CUT_REFINE;
        uint per = (n + WG - 1u) / WG;
        // this round's passes: the count, the scan, the writing with each entry's children
        uint passes = (per + 1u) * (TREE_BRANCH + 3u) + CUT_SCAN_PASSES;
        if (!walk_fits(passes)) {
            spent = true;
            break;
        }
        g_walk += passes;
        uint first = min(tid * per, n), last = min(first + per, n);
        uint outs = 0u;
        for (uint i = first; i < last; ++i) {
            uint id = wave_node(cur, i);
            if (id == ~0u) continue;
            if (!(wave_cost(cur, i) > tau)) {
                outs += 1u;
                continue;
            }
            uint children = nodes[id].links.y;
            if (children == 0u) open_leaf(id);
            outs += children;
        }
        // (its first barrier: every count made before the scan reads them)
        uint total;
        uint at = cut_scan(outs, total);
        if (total > wave_cap()) {
            full = true;
            break;
        }
        uint next = 1u - cur;
        sum = 0.0;
        most = 0.0;
        for (uint i = first; i < last; ++i) {
            uint id = wave_node(cur, i);
            if (id == ~0u) continue;
            float c = wave_cost(cur, i);
            if (!(c > tau)) {
                set_wave(next, at, id, c);
                at += 1u;
                sum += c;
                most = max(most, c);
                continue;
            }
            uvec4 links = nodes[id].links;   // (a leaf: no children)
            for (uint j = 0u; j < links.y; ++j) {
                enter_cut(links.x + j, next, at, t, cut_nodes, sum, most);
                at += 1u;
            }
        }
        n = total;
        cur = next;
    }
    scratch_barrier();   // (every invocation has read s_walk_fail and s_near_n's last writes)
    uint near = s_near_n;
    uint why = s_walk_fail | (full ? CUT_FULL : 0u) | (spent ? CUT_LOOPS : 0u);
    // The cut: the frontier's nodes, costed again, one per invocation (a leaf's lights each).
    uint take = loops_of(n, WG) * (RUN + 2u);
    if (why == 0u && !walk_fits(take)) why = CUT_LOOPS;
    barrier();
    if (tid == 0u) s_near_n = min(near, near_cap());
    if (why != 0u) return why;
    g_walk += take;
    uint far_nodes_3 = 0u;
    for (uint i = tid; i < n; i += WG) {
        uint k = wave_node(cur, i);
        if (k == ~0u) continue;
        take_node(k, t, da, dd, ds, acc, kacc, far_nodes, far_nodes_3);
        cut_nodes += 1u;
    }
    if (far_nodes_3 > 0u) atomicAdd(counters_c.w, far_nodes_3);
    barrier();
    return 0u;
}

#endif
