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
 * The loop: cut_refine.h refine_cut (shared with refine_cuts.cl).
 *
 * WRITE_CUT = 1 (shared cuts): the lanes are sample pixels of a block of tiles; instead of
 * shading them, the work-item writes its final cut as virtual-light indices (cutnodes.h
 * write_member) to cut_out[gid * cut_stride ...] and their count to its
 * LIGHTCUTS_STAT_MEMBERS; the brute
 * kernel then sums that list over every pixel of the block (methods/shared_cuts.py).
 *
 * Options (-D): VEC, REAL_DOUBLE, ATTENUATION, SPECULAR, SPEC_POWER (+ its constants),
 * MAX_CUT (queue capacity: the max_cut option), CRITERION, STRATA, ESTIMATE (lighttree.h),
 * WRITE_CUT, WRITE_STRATA, WRITE_FINE (cut_refine.h). */
#include "cut_refine.h"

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
    const int base = tile * VEC;
    int ids[VEC];
    const surface_t p =
        load_surface(position, normal, material_id, materials, plane_stride, base, d_min2, ids);
    cut_t c;
    cut_init(&c);
#if WRITE_CUT
    /* (the members that are never refined are written as they come, the rest at the end) */
    c.members = cut_out + (long)get_global_id(0) * cut_stride;
    c.n_internal = n_internal;
    c.reach2 = p.any_active ? lanes_reach2(&p) : 0;
#endif
    if (p.any_active) {
        for (int i = 0; i < n_roots; ++i)
            cut_start(&c, roots[i], TREE_ARGS, &p);
        refine_cut(&c, TREE_ARGS, &p, eps, max_cut);
    }
    __global int *st = tile_stats + LIGHTCUTS_STATS * tile;
#if WRITE_CUT
    const realv e_final = norm_e(p.amb_r, p.amb_g, p.amb_b, &c.t);
    for (int i = 0; i < c.q.n_slots; ++i)
        if (c.q.ref[i] >= 0) {
            cut_final(&c, nodes, c.q.ref[i], hmax(c.q.val[i] / e_final) / eps, &p);
        }
    cut_write_stats(st, &c, c.n_members);
#else
    cut_write_stats(st, &c, 0);
    cut_store(&c, &p, out, base, plane_stride, ids, bg_r, bg_g, bg_b);
#endif
}
