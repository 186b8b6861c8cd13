/* Lightcuts refined per tile from a block's cut (methods/shared_cuts.py, cut_reuse="refine").
 *
 * lightcuts.cl built with WRITE_CUT=1, WRITE_STRATA=0 selects one cut per block of tiles at
 * the block's sample pixels and a coarser threshold (block_threshold), and writes it as tree
 * references (cutnodes.h write_member numbering: internal node q as q, leaf l as
 * n_internal + l). Here one work-item shades one tile of VEC pixels exactly as lightcuts.cl
 * does, except that its cut starts as its block's cut (cut_in[cut_lists[2 b] ...], b =
 * tile_block[tile]) plus the roots of the other light kinds (roots: the trees the block cut
 * does not cover), instead of the roots alone. Every starting member is evaluated at this
 * tile's pixels (estimate and bounds), and the tile refines while any of its pixels fails
 * its stopping rule (-D CRITERION, the rules and order of lightcuts.cl, whose refinement
 * loop this mirrors statement for statement), or until the cut has max_cut nodes. So each
 * tile pays for the block's cut once and then only for the refinements its own pixels need,
 * and the stopping rule (and what it guarantees) holds at every pixel, as per tile.
 *
 * A cut of the tree stays a cut after refinement, and any cut is an unbiased estimator, so
 * the starting cut changes the cost and the cut reached, never the rule's meaning. With the
 * block's cut selected at a tile's own pixels, at the tile's threshold, the rule already
 * holds and this reproduces lightcuts.cl's image (CRITERION_WALTER: up to a few nodes more,
 * its bucketed test re-keyed afresh here; tests/test_refine_cuts.py).
 *
 * Stats: LIGHTCUTS_STATS per tile, as lightcuts.cl; LIGHTCUTS_STAT_MEMBERS: the size of the
 * starting cut.
 *
 * Options (-D): as lightcuts.cl (VEC, REAL_DOUBLE, ATTENUATION, SPECULAR, SPEC_POWER, MAX_CUT,
 * CRITERION, STRATA). */
#ifndef MAX_CUT
#define MAX_CUT 1000
#endif
#ifndef CRITERION
#define CRITERION 0
#endif
#ifndef STRATA
#define STRATA 0
#endif
#include "lighttree.h"
#include "cut_queue.h"
#include "cutnodes.h"
#include "surface.h"
/* As lightcuts.cl. */
#define E_CLAMP ((real)1e18f)
#define REKEY ((real)1.25f)

/* Tree reference of a written cut member (inverse of write_member's numbering). */
ML_INLINE int member_ref(const int m, const int n_internal)
{
    return m < n_internal ? m : n_internal - 1 - m;
}

__kernel void shade_refine_cuts(__global const real *restrict position, /* 3 planes */
                                __global const real *restrict normal,   /* 3 planes */
                                __global const int *restrict material_id,
                                __global const real *restrict materials,
                                __global const real *restrict nodes,
                                __global const real *restrict leaves,
                                __global const int *restrict roots, /* the other kinds' */
                                const int n_roots, const real d_min2, const real eps,
                                const int max_cut, const real bg_r, const real bg_g,
                                const real bg_b, const int plane_stride, const int first_tile,
                                __global real *restrict out,       /* 3 planes */
                                __global int *restrict tile_stats, /* LIGHTCUTS_STATS each */
                                __global const int *restrict cut_in,
                                __global const int *restrict cut_lists, /* (offset, count) */
                                __global const int *restrict tile_block,
                                const int n_internal)
{
    const int tile = first_tile + (int)get_global_id(0);
    const int base = tile * VEC;
    int ids[VEC];
    const surface_t p =
        load_surface(position, normal, material_id, materials, plane_stride, base, d_min2, ids);
    const realv amb_r = p.amb_r, amb_g = p.amb_g, amb_b = p.amb_b, active = p.active;
    const int block = tile_block[tile];
    __global const int *start = cut_in + cut_lists[2 * block];
    const int n_start = cut_lists[2 * block + 1];

    totals_t t;
    t.xr = t.xg = t.xb = t.cxr = t.cxg = t.cxb = ZERO;
    t.er = t.eg = t.eb = t.cer = t.ceg = t.ceb = ZERO;
    queue_t q;
    queue_init(&q);
    realv s2 = ZERO, cs2 = ZERO; /* sum of val^2 over the cut's inner nodes (Kahan) */
    realv s2_fresh = ZERO;       /* its last recomputed value */
    int cut = 0, rekeys = 0, unmet = 0, since_rekey = 0;
    const real tol = eps / (1 + eps) * (real)0.5; /* Hoeffding: eps' / 2 */
    if (p.any_active) {
        realv w = select(ZERO, ONE / norm_e(amb_r, amb_g, amb_b, &t), active != ZERO);
        /* the starting cut: the block's members, then the other kinds' roots */
        for (int i = 0; i < n_start + n_roots; ++i) {
            const int r = i < n_start ? member_ref(start[i], n_internal) : roots[i - n_start];
            int rep[N_STRATA];
            realv wd[N_STRATA], ws[N_STRATA];
            realv v = select(ZERO, add_ref(r, TREE_ARGS, &p, &t, rep, wd, ws), active != ZERO);
            cut++;
            if (r >= 0 && any(v > ZERO)) {
                queue_push(&q, r, v, 0);
                KAHAN(s2, cs2, v * v);
            }
        }
        realv refining = ZERO; /* lanes in w (all active ones for CRITERION_WALTER) */
        for (int first = 1; q.size > 0; first = 0) {
            const realv e = norm_e(amb_r, amb_g, amb_b, &t);
            const realv ec = min(e, (realv)(E_CLAMP)); /* (e * e stays finite) */
#if CRITERION == CRITERION_HOEFFDING
            realv need = select(ZERO, ONE, (s2 - cs2 > (tol * tol) * (ec * ec)) &
                                               (active != ZERO));
            if (!any(need != ZERO) || any(s2 - cs2 < s2_fresh * (real)0x1p-10f)) {
                s2 = cs2 = ZERO;
                for (int i = 0; i < q.n_slots; ++i)
                    if (q.ref[i] >= 0)
                        KAHAN(s2, cs2, q.val[i] * q.val[i]);
                s2_fresh = s2 - cs2;
                need = select(ZERO, ONE, (s2_fresh > (tol * tol) * (ec * ec)) & (active != ZERO));
            }
            if (!any(need != ZERO))
                break;
#else
            const realv need = active;
#endif
            realv rel = e * w;
            real lo = hmin(select((realv)(REAL_MAX), rel, w > ZERO));
            real hi = hmax(select(ZERO, rel, w > ZERO));
            if (first || ((any(need != refining) || lo < 1 / REKEY || hi > REKEY) &&
                          4 * since_rekey >= q.size)) {
                since_rekey = 0;
                refining = need;
                w = select(ZERO, ONE / e, need != ZERO);
                queue_rekey(&q, w);
                lo = 1;
                rekeys++;
            }
            const int slot = queue_peek(&q);
#if CRITERION == CRITERION_WALTER
            if (bucket_top(q.top) <= eps * lo)
                break;
#endif
            if (cut >= max_cut) {
                unmet = 1;
                break;
            }
            /* refine the node: its two children replace it */
            const int r = q.ref[slot];
            KAHAN(s2, cs2, -(q.val[slot] * q.val[slot]));
            queue_pop(&q, slot);
            int reps[2 * N_STRATA];
            realv wds[2 * N_STRATA], wss[2 * N_STRATA];
            for (int c = 0; c < 2; ++c) {
                int ch = NODE_INT(nodes + r * NODE_STRIDE, NODE_CHILD_A + c);
                realv v = select(ZERO,
                                 add_ref(ch, TREE_ARGS, &p, &t, reps + c * N_STRATA,
                                         wds + c * N_STRATA, wss + c * N_STRATA),
                                 active != ZERO);
                if (ch >= 0 && any(v > ZERO)) {
                    queue_push(&q, ch, v, hmax(v * w));
                    KAHAN(s2, cs2, v * v);
                }
            }
            remove_ref(r, TREE_ARGS, &p, &t, reps, wds, wss);
            cut++;
            since_rekey++;
        }
    }
    __global int *st = tile_stats + LIGHTCUTS_STATS * tile;
    st[LIGHTCUTS_STAT_CUT] = cut;
    st[LIGHTCUTS_STAT_QUEUE] = q.size;
    st[LIGHTCUTS_STAT_REKEYS] = rekeys;
    st[LIGHTCUTS_STAT_UNMET] = unmet;
    st[LIGHTCUTS_STAT_MEMBERS] = n_start + n_roots;
    store_surface(out, base, plane_stride, ids, amb_r + ((t.xr - t.cxr) + (t.er - t.cer)),
                  amb_g + ((t.xg - t.cxg) + (t.eg - t.ceg)),
                  amb_b + ((t.xb - t.cxb) + (t.eb - t.ceb)), bg_r, bg_g, bg_b);
}
