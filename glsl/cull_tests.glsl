// cull_tests.glsl: the light tests of one tile (or slice) in cull.comp, after its bounds and
// limit are known: which candidates are kept, the list they are written to, and the bound of
// what the rest could add; then the tile's record. One function per rule, picked by the push
// constant `mode` (the same for the whole workgroup, so every barrier in them is reached by
// all its invocations):
//   blockwise_tests  exact and cutoff: a light's verdict is its own (passes A and B)
//   budget_tests     a budget: the cheapest bins of candidates while they fit (passes A, B)
//   write_record     the tile's Tile record: its list and the sums of what it left out
// Both tests end with the tile's list allocated (s_offset, s_kept), or the tile flagged
// TILE_OVERFLOW where the list buffer is full. Included by cull.comp after cull_tile.glsl.

#ifndef CULL_TESTS_GLSL
#define CULL_TESTS_GLSL

// A record whose tests the driver's loop limit left no room for (cull_shared.glsl): counted
// (counters_b.x); the caller flags it TILE_OVERFLOW, so its pixels evaluate the parent's list,
// or every light, and nothing is dropped.
void cut_short() {
    atomicAdd(counters_b.x, 1u);
}

// Exact and cutoff (`mode` CULL_EXACT, CULL_CUTOFF): each light's verdict is its own, so
// pass A's are final. Fills the tile's list (s_offset, s_kept) and returns whether it
// overflowed; da, dd, ds: this invocation's part of the dropped lights' bounds.
bool blockwise_tests(uint tid, Bounds t, float limit, uint candidates, bool all_lights,
                     uint parent_first, inout vec3 da, inout vec3 dd, inout vec3 ds) {
    // Pass A: count the kept lights (a budget bins the droppable ones below).
    // Each invocation counts its own kept lights; one shared atomic per invocation at the
    // end (shared atomics per light were a large part of the pass on lavapipe).
    uint my_kept = 0u;
    // Candidates go RUN at a time (run w: candidates w * RUN ..). Against a cutoff a whole
    // run is dropped at once where its brightest member's bound is below it (run_bound):
    // the same lights go as one by one, for one test instead of RUN, and the dropped bound
    // is that of the run's summed intensities; exactly, where the run adds exactly 0
    // (every member's cone misses, or all lie behind with no ambient term). Otherwise
    // every member gets its verdict.
    //
    // Cutoff and exact decide each light by its own bound, so pass A's verdicts are final:
    // invocation k takes the k-th block of runs, sums what it drops and counts what it
    // keeps, and pass B writes its kept entries after those of the blocks before it. The
    // verdicts travel in s_keep as bits where they fit (per_light; pass B only copies),
    // else s_keep marks the runs dropped whole (per_run) and pass B gives the other runs'
    // members their verdicts again. (Walking every candidate in chunks of 256 with a
    // barrier each cost 3.5 s of level 2 at 1M lights, against 0.2 s for the verdicts
    // once runs are dropped whole.)
    uint runs = (candidates + RUN - 1u) / RUN;
    bool per_light = runs <= KEEP_WORDS;
    bool per_run = !per_light && runs <= KEEP_WORDS * 32u;
    uint block = (runs + WG - 1u) / WG;
    if (per_run) {   // (per_light writes every word it uses)
        for (uint k = tid; k < (runs + 31u) / 32u; k += WG) s_keep[k] = 0u;
        barrier();
    }
    uint w0 = min(tid * block, runs);
    uint w1 = min(w0 + block, runs);
    // The driver's loop limit (cull_shared.glsl): passes A and B, each up to block runs of
    // RUN members (and level 1's runs of its list); where they would not fit, nothing is
    // tested and the record falls back as an overflowed one.
    bool cut = !loops_take(blockwise_loops(candidates));
    if (cut) w1 = w0;
    for (uint w = w0; w < w1; ++w) {
        uint n = min(RUN, candidates - w * RUN);
        float one;
        vec3 RA, RD, RS;
        // (an if, not ?: : selecting between the two buffers' struct types failed
        // glslang's optimizer)
        Run R;
#if LIGHT_TREE && CULL_LEVEL == 2
        if (g_source == FROM_TREE) {   // run w: the w-th opened leaf (a run of the buffer)
            R = all_runs[near_leaf(w)];
        } else
#endif
        if (all_lights) {
            R = all_runs[w];
        } else {
            R = list_runs[parent_first / RUN + w];
        }
        // exact: only a run that adds exactly 0 (cones that miss, behind without ambient)
        bool ok = run_bound(R, t, one, RA, RD, RS);
        if (ok && (pc.mode == CULL_CUTOFF ? one < limit : one == 0.0)) {
            da += RA;
            dd += RD;
            ds += RS;
            if (per_light) s_keep[w] = 0u;
            if (per_run) atomicOr(s_keep[w / 32u], 1u << (w % 32u));
            continue;
        }
        uint bits = 0u;
        for (uint j = 0u; j < n; ++j) {
            uint c = w * RUN + j;
            vec3 A, D, S;
            bool far;
            uint v = verdict(lights[candidate(c)], t, limit, A, D, S,
                             far);
            if (v == VERDICT_KEEP) {
                bits |= 1u << j;
                my_kept += 1u;
            } else if (v == VERDICT_DROP) {
                da += A;
                dd += D;
                ds += S;
            }
        }
        if (per_light) s_keep[w] = bits;
    }
    s_scan[tid] = my_kept;
    barrier();
    if (tid == 0u && !cut) scan_and_allocate();
    barrier();
    bool overflow = cut || s_flags != 0u;
    if (cut && tid == 0u) cut_short();

    // Pass B: write the kept lights, sum the dropped lights' bounds (unless pass A did).
    // Every list is sorted by light index (level 1 takes the lights in order; level 2 a
    // sorted parent list), which the culled lighting's uniform-buffer windows rely on.
    //
    // Blockwise: the scan of the blocks' kept counts (above) places each block's entries.
    if (!overflow) {
        uint pos = s_offset + s_scan[tid];
        for (uint w = w0; w < w1; ++w) {
            uint n = min(RUN, candidates - w * RUN);
            uint bits = 0u;
            if (per_light) {
                bits = s_keep[w];
            } else if (!per_run || (s_keep[w / 32u] & (1u << (w % 32u))) == 0u) {
                for (uint j = 0u; j < n; ++j) {   // the same verdicts as in pass A
                    uint c = w * RUN + j;
                    vec3 A, D, S;
                    bool far;
                    uint v = verdict(lights[candidate(c)], t, limit,
                                     A, D, S, far);
                    if (v == VERDICT_KEEP) bits |= 1u << j;
                }
            }
            while (bits != 0u) {
                uint c = w * RUN + uint(findLSB(bits));
                bits &= bits - 1u;
                lists[pos++] = candidate(c);
            }
        }
    }
    // Level 1, cutoff or exact: the runs of this list, for level 2 (run_bound), once the
    // whole list is written.
    if (pc.parent_base == ~0u) {
        memoryBarrierBuffer();
        barrier();
        if (!overflow) {
            for (uint r = tid; r * RUN < s_kept; r += WG) {
                list_runs[s_offset / RUN + r] =
                    run_of(s_offset + r * RUN, min(RUN, s_kept - r * RUN));
            }
        }
    }
    return overflow;
}

// A budget (`mode` CULL_BUDGET): the candidates are binned by what leaving each out costs, and
// the cheapest bins go while they fit the limit. Fills the tile's list (s_offset, s_kept) and
// returns whether it overflowed; da, dd, ds: this invocation's part of the bounds of what it
// left out; acc, my_far: with the far field, the expansion of the far lights it took, and sm
// the specular midpoints of what it left out (verdict_order's M).
bool budget_tests(uint tid, Bounds t, float limit, uint candidates, inout vec3 da,
                  inout vec3 dd, inout vec3 ds, inout FarSum acc, inout FarK kacc,
                  inout uint my_far, inout vec3 sm) {
    // Pass A bins the candidates by what leaving each out would cost (its
    // bound, or with the far field its far-field cost where smaller), and the bins are
    // dropped from the smallest up while their summed upper edges fit the limit. To save
    // most of pass A's verdicts it first bins every SAMPLE-th candidate (counts scaled up)
    // aiming at 3/4 of the limit, and pass B then sums exactly what that choice leaves
    // out: where the sum exceeds the limit, both run again over every candidate, whose
    // exact counts make it fit by construction. So the certified bound never exceeds the
    // budget, and a sample only costs time when it misjudges.
    //
    // Pass B gives every candidate its verdict again (strided, so neighbouring
    // invocations read neighbouring lights), sums what it drops (and adds what joins the
    // far field to the expansion) and marks what it keeps in s_keep where the bits fit
    // (KEEP_WORDS * 32 candidates). Then each invocation counts the marks of its block of
    // words, a scan places the blocks, the list is allocated, and each invocation writes
    // its entries in candidate order (sorted, as the lighting's windows need). Where the
    // bits do not fit, invocations take blocks of candidates and ask for the verdicts a
    // third time as they write. (Chunks of WG candidates with a barrier each, and blocks
    // read by every invocation at once, both cost more on lavapipe.)
    bool bits_fit = candidates <= KEEP_WORDS * 32u;
    uint words = (candidates + 31u) / 32u;
    // blocks: of words (bits fit) or of candidates (else)
    uint units = bits_fit ? words : candidates;
    uint per = (units + WG - 1u) / WG;
    uint u0 = min(tid * per, units), u1 = min(u0 + per, units);
    uint my_kept_b = 0u;
    uint stride = candidates >= 16u * WG ? SAMPLE : 1u;
    bool cut = !loops_take(budget_loops(candidates));   // the loop limit's: cut_short
    for (uint attempt = 0u; attempt < 2u && !cut; ++attempt) {
        for (uint k = tid; k < BINS; k += WG) s_bins[k] = 0u;
        barrier();
        for (uint c = tid * stride; c < candidates; c += WG * stride) {
            vec3 A, D, S;
            bool far;
            uint v = verdict(lights[candidate(c)], t, limit, A, D, S, far);
            if (v >= VERDICT_BIN) atomicAdd(s_bins[v - VERDICT_BIN], stride);
        }
        barrier();
        if (tid == 0u) {
            float target = stride > 1u ? 0.75 * limit : limit;
            float sum = 0.0;
            uint first_dropped = BINS;   // bins >= this index are dropped
            for (int k = int(BINS) - 1; k >= 0; --k) {
                // 1 + 1e-4: the rounding of log2 and of exp2 at a fractional exponent may put
                // a bound a hair above its bin's edge
                float next = sum + float(s_bins[k]) * bin_edge(uint(k), limit) * (1.0 + 1e-4);
                if (next > target) break;
                sum = next;
                first_dropped = uint(k);
            }
            s_drop_limit = first_dropped < BINS ? bin_edge(first_dropped, limit) : 0.0;
        }
        if (bits_fit) {
            for (uint k = tid; k < words; k += WG) s_keep[k] = 0u;
        }
        barrier();
        float drop_limit = s_drop_limit;
        da = vec3(0.0);
        dd = vec3(0.0);
        ds = vec3(0.0);
        my_kept_b = 0u;
#if FAR_FIELD && CULL_LEVEL == 2
        acc = far_sum_zero();
        kacc = far_k_zero();
        my_far = 0u;
        sm = vec3(0.0);
#endif
        uint first = bits_fit ? tid : u0, last = bits_fit ? candidates : u1;
        uint step = bits_fit ? WG : 1u;
        for (uint c = first; c < last; c += step) {
            uint idx = candidate(c);
            vec3 A, D, S, M;
            bool far, cubic;
            uint v = verdict_order(lights[idx], t, limit, A, D, S, far, cubic, M);
            bool dropped = left_out(v, limit, drop_limit);
            if (dropped) {
                da += A;
                dd += D;
                ds += S;
#if FAR_FIELD && CULL_LEVEL == 2
                sm += M;
                if (far) {
                    far_sum_light(lights[idx], t.c, acc);
                    if (cubic) far_k_accumulate(lights[idx], t.c, kacc);
                    my_far += 1u;
                }
#endif
            } else if (v != VERDICT_SKIP) {
                my_kept_b += 1u;
                if (bits_fit) atomicOr(s_keep[c / 32u], 1u << (c % 32u));
            }
        }
        if (stride == 1u) break;   // exact counts: the choice fits by construction
        // The exact sum of what the sampled choice leaves out (rounded up as the tile
        // record's is), against the limit.
        workgroup_sums(da, dd, ds, candidates, true);
        vec3 tot[3];
        for (uint k = 0u; k < 9u; ++k) tot[k / 3u][k % 3u] = s_total[k];
        bool fits = scalar_bound(tot[0], tot[1], tot[2], t) <= limit;
        barrier();
        if (fits) break;
        stride = 1u;
        cut = !loops_take(budget_refit_loops(candidates));
    }
    if (bits_fit) {
        my_kept_b = 0u;
        for (uint k = u0; k < u1; ++k) my_kept_b += uint(bitCount(s_keep[k]));
    }
    s_scan[tid] = my_kept_b;
    barrier();
    if (tid == 0u && !cut) scan_and_allocate();
    barrier();
    bool overflow = cut || s_flags != 0u;
    if (cut && tid == 0u) cut_short();
#if FAR_FIELD && CULL_LEVEL == 2
    if (overflow) {   // the tile keeps no list of its own: nothing was left out of it
        acc = far_sum_zero();
        kacc = far_k_zero();
        my_far = 0u;
        sm = vec3(0.0);
    }
#endif
    if (!overflow) {
        uint pos = s_offset + s_scan[tid];
        if (bits_fit) {
            for (uint k = u0; k < u1; ++k) {
                uint bits = s_keep[k];
                while (bits != 0u) {
                    uint c = k * 32u + uint(findLSB(bits));
                    bits &= bits - 1u;
                    lists[pos++] = candidate(c);
                }
            }
        } else {
            float drop_limit = s_drop_limit;
            for (uint c = u0; c < u1; ++c) {
                vec3 A, D, S;
                bool far;
                uint v = verdict(lights[candidate(c)], t, limit, A, D,
                                 S, far);
                if (!left_out(v, limit, drop_limit) && v != VERDICT_SKIP) {
                    lists[pos++] = candidate(c);
                }
            }
        }
    }
    return overflow;
}

// The tile's record (invocation 0), once every invocation has its part of the dropped bounds:
// its list, box, the sums of what it dropped (its parent's included: pa, pd, ps) and, for a
// relative budget, the certified lower bound of its pixels' values. An overflowed tile keeps
// nothing of its own: only the parent's drops count. Every invocation must call it.
void write_record(uint tid, uint out_index, bool overflow, uint candidates, Bounds t,
                  float zmin, float zmax, vec3 da, vec3 dd, vec3 ds, vec3 pa, vec3 pd,
                  vec3 ps, float lower) {
    // the dropped bounds summed over the workgroup (upper bounds)
    workgroup_sums(da, dd, ds, candidates, true);
    vec3 total[3];
    for (uint k = 0u; k < 9u; ++k) total[k / 3u][k % 3u] = s_total[k];
    if (tid == 0u) {
        Tile r;
        r.list = uvec4(s_offset, overflow ? 0u : s_kept, overflow ? TILE_OVERFLOW : 0u,
                       candidates);
        r.box_min = vec4(t.bmin, zmin);
        r.box_max = vec4(t.bmax, zmax);
        r.dropped_a = vec4(pa + (overflow ? vec3(0.0) : total[0]), 0.0);
        // (w: the certified lower bound of its pixels' values, for a relative budget)
        r.dropped_d = vec4(pd + (overflow ? vec3(0.0) : total[1]), lower);
        r.dropped_s = vec4(ps + (overflow ? vec3(0.0) : total[2]), 0.0);
        tiles[out_index] = r;
    }
}

#endif
