// cull_shared.glsl: cull.comp's constants and its workgroup's shared memory (the Bounds of a
// tile, or slice, every test reads are light_bounds.glsl's). Needs the push constants `pc`,
// WG, SLICES, CULL_LEVEL, FAR_FIELD, LIGHT_TREE, KEEP_WORDS, TREE_WAVE, TREE_NEAR and
// FAR_TERMS.

#ifndef CULL_SHARED_GLSL
#define CULL_SHARED_GLSL

// MAX_GROUPS: the most light groups (the host's MAX_LIGHT_GROUPS; it refuses more).

// Budget bins: upper edges limit * 2^(-k / BINS_PER_OCTAVE), k = 0 .. BINS - 1 (48 octaves).
// A bin counts at its upper edge, so bins an octave wide could waste up to half the budget
// (measured: 74% of 1/256 spent on the bench's down scene); an eighth of an octave wastes at
// most 8% (98% spent, 13% fewer lights per pixel kept; docs/measurements.md, "Many lights").
const uint BINS_PER_OCTAVE = 8u;
const uint BINS = 48u * BINS_PER_OCTAVE;
const uint SAMPLE = 4u; // a budget's first binning looks at every SAMPLE-th candidate

// The share of a budget level 1 spends: half, or with the far field, which only level 2
// builds (level 1 can only drop lights, and what it drops is no longer there for level 2 to
// expand more cheaply), an eighth. Level 2 spends what level 1 left.
// With the hierarchy, level 1 does nothing and level 2's cut may spend TREE_SHARE of the
// budget on the nodes it leaves out (cull_cut.glsl); the lights of the leaves it opens get
// the rest.
const float TREE_SHARE = 0.5;
#if FAR_FIELD
const float LEVEL1_SHARE = 0.125;
#else
const float LEVEL1_SHARE = 0.5;
#endif


// The driver's loop limit (LOOP_LIMIT, set by the host: plan/defines.rs, loop_limit).
// llvmpipe gives each SIMD vector of invocations 65,535 loop passes in all: gallivm keeps one
// loop limiter per shader function, set at its entry and decremented at the end of every pass
// of every loop (a loop's exit pass too), never reset, and where it reaches 0 every loop
// stops, silently (tests/driver_loop_limit.rs; a million-light culling pass once wrote lists
// it never filled: docs/many-lights.md, "The driver's loop limit"). So the culling pass keeps
// an account, g_loops, uniform over the workgroup: before a phase whose passes grow with the
// candidates runs, it charges that phase's worst case for one vector (loops_take); a record
// whose next phase would not fit is cut short and falls back as an overflowed one does (its
// pixels evaluate the parent's list, or every light: nothing is dropped), counted in
// counters_b.x. Every slice first charges LOOP_SLICE for the loops of fixed length (boxes,
// workgroup sums, the budget's bins, groups: about 3,700 passes
// at level 2, 2,000 at level 1). An exact or cutoff hierarchy walk's loops differ per
// invocation: each counts its own and charges LOOP_LANES times the largest (llvmpipe runs at
// most 16 invocations in one vector); a budget's descent runs the same loops in every
// invocation and charges them with a safety factor (cull_cut.glsl, DESCENT_SAFETY). 0: no
// limit (every other driver).
#ifndef LOOP_LIMIT
#define LOOP_LIMIT 0
#endif
const uint LOOP_SLICE = 6144u;
const uint LOOP_LANES = 16u;
uint g_loops = 0u;

#if defined(LOOP_CANARY) && LOOP_LIMIT > 0
// The lab's check of the account (cull.comp's last step): the passes it says are left must
// all run. A vector that passed more loops than the account charged stops this one early
// (the driver's limiter), and counts itself in counters_b.w (an invocation each).
void loop_canary() {
    uint left = g_loops < uint(LOOP_LIMIT) ? uint(LOOP_LIMIT) - g_loops : 0u;
    uint want = left > 64u ? left - 64u : 0u;
    uint ran = 0u;
    for (uint i = 0u; i < want; ++i) ran += 1u;
    if (ran < want) atomicAdd(counters_b.w, 1u);
}
#endif

// Whether a phase of at most n loop iterations (per vector) still fits the driver's limit.
bool loops_fit(uint n) {
    return uint(LOOP_LIMIT) == 0u || (g_loops <= uint(LOOP_LIMIT) && n <= uint(LOOP_LIMIT) - g_loops);
}

// Charge a phase of at most n passes where it fits (true), else charge nothing (false).
bool loops_take(uint n) {
    bool fit = loops_fit(n);
    if (fit) g_loops += n;
    return fit;
}

// A strided loop's passes for one invocation over n items, d apart, at most: ceil(n / d)
// and the exit pass.
uint loops_of(uint n, uint d) {
    return n / d + 2u;
}

// A budget's tests over n candidates (cull_tests.glsl, budget_tests), in loop passes at most:
// the sampled binning, pass B, and the list's writing (with the verdict bits: a word's set
// bits, up to 32 each, and their count); budget_refit_loops(n) more where the sampled choice
// does not fit and every candidate is binned again.
uint budget_refit_loops(uint n) {
    bool bits_fit = n <= KEEP_WORDS * 32u;
    uint pass_b = bits_fit ? loops_of(n, WG) : n / WG + 2u;
    return loops_of(n, WG) + pass_b;
}
uint budget_loops(uint n) {
    bool bits_fit = n <= KEEP_WORDS * 32u;
    uint stride = n >= 16u * WG ? SAMPLE : 1u;
    uint per = bits_fit ? (n + 31u) / 32u / WG + 1u : n / WG + 1u;
    uint write = bits_fit ? (per + 1u) * 34u + loops_of((n + 31u) / 32u, WG) : per + 1u;
    return loops_of(n, WG * stride) + budget_refit_loops(n) - loops_of(n, WG) + write;
}

// Exact and cutoff tests over n candidates (cull_tests.glsl, blockwise_tests), in loop passes
// at most: passes A and B, each up to a block of runs of RUN members per invocation, and at
// level 1 the runs of its list and the verdict words.
uint blockwise_loops(uint n) {
    uint runs = (n + RUN - 1u) / RUN;
    uint block = (runs + WG - 1u) / WG;
    return 2u * (block + 1u) * (RUN + 1u) + loops_of(n / RUN, WG) + loops_of((runs + 31u) / 32u, WG);
}

// The tests of this frame's mode over n candidates, at most.
uint tests_loops(uint n) {
    return pc.mode == CULL_BUDGET ? budget_loops(n) : blockwise_loops(n);
}

// Order-preserving map of floats to uints, for atomicMin/atomicMax in shared memory.
uint fkey(float f) {
    uint b = floatBitsToUint(f);
    return (b & 0x80000000u) != 0u ? ~b : b | 0x80000000u;
}
float unkey(uint k) {
    return uintBitsToFloat((k & 0x80000000u) != 0u ? k & 0x7fffffffu : ~k);
}

// Per slice: box of points (0-5), of normals (6-11), material maxima (12-20), pixels (21),
// smallest shininess (22), material minima of k_a (23-25) and k_d (26-28), largest
// shininess (29), the largest m . p of the wedge's four planes (30-33; cull_tile.glsl).
const uint FIELDS = 34u;
shared uint s_red[SLICES * FIELDS];
#if SLICES > 1
shared uint s_zmin, s_zmax;
#endif
shared uint s_bins[BINS];
shared uint s_kept, s_offset, s_flags;
shared float s_drop_limit;
#if FAR_FIELD && CULL_LEVEL == 2
const uint PARTS = FAR_TERMS_2;   // the far-field coefficients are reduced a channel (and F/J/H or K) at a time
#else
const uint PARTS = 9u;
#endif
shared float s_part[PARTS * WG];   // per invocation: its dropped A, D, S sums (or far terms)
shared float s_far[3u * FAR_TERMS];
shared uint s_far_count;
shared uint s_nd, s_dm;   // far field: the tile's largest |n . (p - c)| and |p - c|
shared float s_total[9];
shared uint s_groups[MAX_GROUPS / 32u];   // level 2: the light groups this tile's lists touch
// Pass A's verdicts as bits (kept or not), where they suffice for pass B (KEEP_WORDS: what the
// device's shared memory leaves, set by the host).
shared uint s_keep[KEEP_WORDS];
shared uint s_scan[WG];   // pass B: kept entries before each invocation's block
#if LIGHT_TREE && CULL_LEVEL == 2
// The walk's waves of nodes (a budget's descent: the frontier's nodes and their costs) and
// the leaves it opened live in device memory, one region per workgroup of the dispatch
// (tree_scratch, cull.comp; the host dispatches level 2 in chunks of at most SCRATCH_SLOTS
// tiles): lavapipe's 32 KiB of shared memory held a frontier of 512 nodes, and from 100,000
// lights on no tile's cut fitted it (docs/many-lights.md, "Light hierarchy"). A region:
//   [0, 2 TREE_WAVE)            the two planes of node indices (current wave, next)
//   [2 TREE_WAVE, 4 TREE_WAVE)  their costs, as bits
//   [4 TREE_WAVE, + TREE_NEAR)  the opened leaves, in light order once compacted
//   then one bit per leaf of the hierarchy: the opened leaves as they are found
// Its entries are written and read by different invocations between barriers: the buffer is
// coherent and each barrier is preceded by memoryBarrierBuffer (scratch_barrier).
shared uint s_wave_n[2];
shared uint s_near_n, s_walk_fail;
shared uint s_walk_loops;   // the largest invocation's walk loops (cut_hierarchy)
uint g_scratch = 0u;        // this workgroup's region (cull.comp's main)
// A wave's places and the opened leaves a region holds: TREE_WAVE and TREE_NEAR, or fewer
// where the hierarchy has fewer nodes (roots last) or leaves, so that a small tree's scratch
// is small (plan::defines::tree_scratch_words).
uint wave_cap() {
    return min(uint(TREE_WAVE), pc.roots_first + pc.roots_count);
}
uint near_cap() {
    return min(uint(TREE_NEAR), (frame.counts.x + RUN - 1u) / RUN);
}
uint leaf_words() {
    return ((frame.counts.x + RUN - 1u) / RUN + 31u) / 32u;
}
// Words of one region: the host's plan::defines::tree_scratch_words computes the same.
uint scratch_words() {
    return 4u * wave_cap() + near_cap() + leaf_words();
}
uint wave_node(uint plane, uint i) {
    return tree_scratch[g_scratch + plane * wave_cap() + i];
}
float wave_cost(uint plane, uint i) {
    return uintBitsToFloat(tree_scratch[g_scratch + (2u + plane) * wave_cap() + i]);
}
void set_wave(uint plane, uint i, uint node, float cost) {
    tree_scratch[g_scratch + plane * wave_cap() + i] = node;
    tree_scratch[g_scratch + (2u + plane) * wave_cap() + i] = floatBitsToUint(cost);
}
// Where the region's opened leaves start, and its bit per leaf.
uint near_at() {
    return g_scratch + 4u * wave_cap();
}
uint near_bits_at() {
    return near_at() + near_cap();
}
uint near_leaf(uint i) {
    return tree_scratch[near_at() + i];
}
void scratch_barrier() {
    memoryBarrierBuffer();
    barrier();
}
uint g_walk = 0u;            // this invocation's walk loops, and their share of the limit
uint g_walk_allowance = 0u;
bool walk_within() {
    return uint(LOOP_LIMIT) == 0u || g_walk <= g_walk_allowance;
}
// Whether n more passes of loops every invocation runs alike fit the walk's share.
bool walk_fits(uint n) {
    return uint(LOOP_LIMIT) == 0u || (g_walk <= g_walk_allowance && n <= g_walk_allowance - g_walk);
}
shared float s_tree_far[3u * FAR_TERMS];
#endif

#endif
