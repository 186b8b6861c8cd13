/* Lightcuts (Walter et al. 2005) over a binary light tree (lighttree.h), one cut per tile.
 *
 * One work-item shades a tile of VEC pixels (4x4 in float32) as one vector. The tile shares
 * one cut, refined while any lane (pixel) fails its stopping rule, or until the cut has
 * max_cut nodes. Leaves are exact; inner cut nodes are estimated (lighttree.h, -D ESTIMATE)
 * by their representative (random, unbiased: mean T_node) or their centroid (deterministic):
 *     E_node = radiance_est * (Cd wd(light) + Cs ws(light))
 * and lie with T_node in [L, U] (node_bounds: L1 colour bounds at this lane's pixel). With
 * STRATA = k the node is estimated by the sum of its 2^k descendants k levels down (their
 * estimates: independent representatives, or centroids), and for CRITERION_HOEFFDING
 * U - L is scaled by the node's strata spread sqrt(sum I_d^2) / I_node (lighttree.py
 * strata_spread): the Hoeffding range of that sum.
 *
 * Stopping rules (-D CRITERION), per lane, E the lane's current estimate (RGB norm):
 *  CRITERION_HOEFFDING (0): sum over inner cut nodes of (U - L)^2 <= (eps' |E| / 2)^2,
 *      eps' = eps / (1 + eps). In probability, with ESTIMATE_REPRESENTATIVE only: for a
 *      fixed cut with independent representatives, Hoeffding's inequality gives
 *      P(|E - T| >= eps' |E|) <= 2 exp(-8) < 7e-4 per pixel, and |E - T| < eps' |E|
 *      implies |E - T| < eps |T| (with centroids: a heuristic, nothing is random).
 *  CRITERION_WALTER (1): every inner cut node has U <= eps * |E| (the paper's rule): no
 *      per-pixel guarantee (the nodes' errors add up); measured only.
 * |E| is floored at E_FLOOR (absolute), so a black pixel never divides by zero.
 *

 *  CRITERION_BOUND (2): sum over inner cut nodes of (U - L) <= eps' |E|. Deterministic:
 *      E and T lie in [L, U] for every node (lighttree.h, either ESTIMATE), so
 *      |E - T|_2 <= |E - T|_1 <= sum (U - L) <= eps' |E|, hence |E - T| <= eps |T|, at
 *      every pixel whose tile did not stop at max_cut (up to float rounding).
 *
 * Refinement order: a bucket queue of the cut's inner nodes keyed by max over lanes of
 * val * w (val = U - L or U), w = 1 / |E_ref| on lanes still refining (0 elsewhere). Keys
 * affect only the order, never the rules above; when an estimate drifts by more than REKEY
 * from E_ref, or a lane's status changes, the keys are recomputed from the stored vals.
 *
 * A node's representative is one of its children's, so removing the parent's estimate reuses
 * the weights its children's estimates computed. Running sums are Kahan-compensated.
 *
 * WRITE_CUT = 1 (shared cuts): the lanes are sample pixels of a block of tiles; instead of
 * shading them, the work-item writes its final cut as virtual-light indices (cutnodes.h
 * write_member) to cut_out[gid * cut_stride ...] and their count to its
 * LIGHTCUTS_STAT_MEMBERS; the brute
 * kernel then sums that list over every pixel of the block (methods/shared_cuts.py).
 *
 * Options (-D): VEC, REAL_DOUBLE, ATTENUATION, SPECULAR, SPEC_POWER (+ its constants),
 * MAX_CUT (queue capacity: the max_cut option), CRITERION, STRATA, ESTIMATE (lighttree.h),
 * WRITE_CUT. */
#ifndef MAX_CUT
#define MAX_CUT 1000
#endif
#ifndef CRITERION
#define CRITERION 0
#endif
#ifndef STRATA
#define STRATA 0
#endif
#ifndef WRITE_CUT
#define WRITE_CUT 0
#endif
#ifndef WRITE_STRATA
#define WRITE_STRATA STRATA
#endif
#include "lighttree.h"
#include "cut_queue.h"
#include "cutnodes.h"
#include "surface.h"
/* Range guard: |E| is clamped at E_CLAMP in the Hoeffding test (stricter, never looser,
 * for pixels brighter than that). */
#define E_CLAMP ((real)1e18f)
#define REKEY ((real)1.25f)

__kernel void shade_lightcuts(__global const real *restrict position, /* 3 planes */
                              __global const real *restrict normal,   /* 3 planes */
                              __global const int *restrict material_id,
                              __global const real *restrict materials,
                              __global const real *restrict nodes,
                              __global const real *restrict leaves,
                              __global const int *restrict roots, /* one tree per kind */
                              const int n_roots, const real d_min2, const real eps,
                              const int max_cut, const real bg_r, const real bg_g,
                              const real bg_b, const int plane_stride, const int first_tile,
                              __global real *restrict out,       /* 3 planes */
                              __global int *restrict tile_stats, /* LIGHTCUTS_STATS each */
                              __global int *restrict cut_out, const int cut_stride,
                              const int n_internal)
{
    const int tile = first_tile + (int)get_global_id(0);
#if WRITE_CUT
    /* (the members that are never refined are written as they come, the rest at the end) */
    __global int *members = cut_out + (long)get_global_id(0) * cut_stride;
    int n_members = 0;
#define FINAL_MEMBER(r) write_member(nodes, (r), n_internal, WRITE_STRATA, members, &n_members)
#else
#define FINAL_MEMBER(r) ((void)0)
#endif
    const int base = tile * VEC;
    int ids[VEC];
    const surface_t p =
        load_surface(position, normal, material_id, materials, plane_stride, base, d_min2, ids);
    const realv amb_r = p.amb_r, amb_g = p.amb_g, amb_b = p.amb_b, active = p.active;

    totals_t t;
    t.xr = t.xg = t.xb = t.cxr = t.cxg = t.cxb = ZERO;
    t.er = t.eg = t.eb = t.cer = t.ceg = t.ceb = ZERO;
    queue_t q;
    queue_init(&q);
    realv s2 = ZERO, cs2 = ZERO; /* sum of SUM_TERM(val) over the cut's inner nodes (Kahan) */
    realv s2_fresh = ZERO;       /* its last recomputed value */
    int cut = 0, rekeys = 0, unmet = 0, since_rekey = 0;
#if CRITERION == CRITERION_BOUND
    const real tol = eps / (1 + eps); /* eps' */
#define SUM_TERM(v) (v)
#define SUM_LIMIT(ec) (tol * (ec))
#else
    const real tol = eps / (1 + eps) * (real)0.5; /* Hoeffding: eps' / 2 */
#define SUM_TERM(v) ((v) * (v))
#define SUM_LIMIT(ec) ((tol * tol) * ((ec) * (ec)))
#endif
    if (p.any_active) {
        realv w = select(ZERO, ONE / norm_e(amb_r, amb_g, amb_b, &t), active != ZERO);
        for (int i = 0; i < n_roots; ++i) {
            int rep[N_STRATA];
            realv wd[N_STRATA], ws[N_STRATA];
            realv v = select(ZERO, add_ref(roots[i], TREE_ARGS, &p, &t, rep, wd, ws),
                             active != ZERO);
            cut++;
            if (roots[i] >= 0 && any(v > ZERO)) {
                queue_push(&q, roots[i], v, 0);
                KAHAN(s2, cs2, SUM_TERM(v));
            } else {
                FINAL_MEMBER(roots[i]);
            }
        }
        realv refining = ZERO; /* lanes in w (all active ones for CRITERION_WALTER) */
        for (int first = 1; q.size > 0; first = 0) {
            const realv e = norm_e(amb_r, amb_g, amb_b, &t);
            const realv ec = min(e, (realv)(E_CLAMP)); /* (e * e stays finite) */
#if CRITERION != CRITERION_WALTER
            /* The running sum cancels: recompute it when it has fallen far below its last
             * recomputed value, and before every stop. */
            realv need = select(ZERO, ONE, (s2 - cs2 > SUM_LIMIT(ec)) & (active != ZERO));
            if (!any(need != ZERO) || any(s2 - cs2 < s2_fresh * (real)0x1p-10f)) {
                s2 = cs2 = ZERO;
                for (int i = 0; i < q.n_slots; ++i)
                    if (q.ref[i] >= 0)
                        KAHAN(s2, cs2, SUM_TERM(q.val[i]));
                s2_fresh = s2 - cs2;
                need = select(ZERO, ONE, (s2_fresh > SUM_LIMIT(ec)) & (active != ZERO));
            }
            if (!any(need != ZERO))
                break;
#else
            const realv need = active;
#endif
            realv rel = e * w;
            real lo = hmin(select((realv)(REAL_MAX), rel, w > ZERO));
            real hi = hmax(select(ZERO, rel, w > ZERO));
            /* (re-keying costs the cut's size: at most once per size / 4 refinements) */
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
            KAHAN(s2, cs2, -SUM_TERM(q.val[slot]));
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
                    KAHAN(s2, cs2, SUM_TERM(v));
                } else {
                    FINAL_MEMBER(ch);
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
#if WRITE_CUT
    for (int i = 0; i < q.n_slots; ++i)
        if (q.ref[i] >= 0)
            write_member(nodes, q.ref[i], n_internal, WRITE_STRATA, members, &n_members);
    st[LIGHTCUTS_STAT_MEMBERS] = n_members;
    return;
#else
    st[LIGHTCUTS_STAT_MEMBERS] = 0;
#endif
    store_surface(out, base, plane_stride, ids, amb_r + ((t.xr - t.cxr) + (t.er - t.cer)),
               amb_g + ((t.xg - t.cxg) + (t.eg - t.ceg)),
               amb_b + ((t.xb - t.cxb) + (t.eb - t.ceb)), bg_r, bg_g, bg_b);
}
