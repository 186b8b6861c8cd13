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
 * its stopping rule (-D CRITERION, the rules and order of lightcuts.cl: the same loop,
 * cut_refine.h refine_cut), or until the cut has max_cut nodes. So each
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
#include "cut_refine.h"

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
    const int block = tile_block[tile];
    __global const int *start = cut_in + cut_lists[2 * block];
    const int n_start = cut_lists[2 * block + 1];
    cut_t c;
    cut_init(&c);
    if (p.any_active) {
        /* the starting cut: the block's members, then the other kinds' roots */
        for (int i = 0; i < n_start + n_roots; ++i)
            cut_start(&c, i < n_start ? member_ref(start[i], n_internal) : roots[i - n_start],
                      TREE_ARGS, &p);
        refine_cut(&c, TREE_ARGS, &p, eps, max_cut);
    }
    cut_write_stats(tile_stats + LIGHTCUTS_STATS * tile, &c, n_start + n_roots);
    cut_store(&c, &p, out, base, plane_stride, ids, bg_r, bg_g, bg_b);
}
