/* Stochastic light-tree sampling (Conty Estevez & Kulla 2018) with a stratifying cut
 * (stochastic lightcuts, Yuksel 2019), one tile of VEC pixels per work-item.
 *
 * 1. Cut: starting from the roots, the tile refines the node with the largest
 *    max over lanes of U / U_roots (lighttree.h node_bounds: upper bound of the node's
 *    contribution) until the cut has SAMPLES nodes. Leaves in it are added exactly.
 * 2. Each inner cut node is one stratum and gets one sample: from the node down, a child is
 *    taken with probability p = the mean over lanes of U_child / (U_a + U_b) (lanes where both
 *    are 0 have nothing to gain in either child and are left out; p = 1/2 if all are), the
 *    leaf reached is evaluated exactly, and its contribution divided by the product P of the
 *    probabilities taken.
 * Unbiased: a light with a non-zero contribution at a lane has U > 0 there at every node
 * above it, so P > 0, and E[f / P] = sum of f over the stratum. The cut depends only on the
 * bounds, not on the random numbers. The tile's lanes share the path (one vector traversal);
 * uniform numbers come from a counter hash of (seed, tile, stratum slot, depth), so the image
 * does not depend on how work-items are scheduled.
 *
 * Options (-D): VEC, REAL_DOUBLE, ATTENUATION, SPECULAR, SPEC_POWER (+ constants),
 * MAX_CUT (= SAMPLES, the cut size). */
#ifndef MAX_CUT
#define MAX_CUT 16
#endif
#include "lighttree.h"
#include "cut_queue.h"
#include "surface.h"

/* 32-bit hash of four words (murmur3-style mixing): the counter-based RNG. */
ML_INLINE uint hash_mix(uint h)
{
    h ^= h >> 16;
    h *= 0x85ebca6bu;
    h ^= h >> 13;
    h *= 0xc2b2ae35u;
    h ^= h >> 16;
    return h;
}

ML_INLINE uint hash4(uint a, uint b, uint c, uint d)
{
    uint h = hash_mix(a ^ 0x9e3779b9u);
    h = hash_mix(h ^ b);
    h = hash_mix(h ^ (c * 0x27d4eb2fu));
    return hash_mix(h ^ (d * 0x165667b1u));
}

/* Uniform in [0, 1) with 24 random bits. */
ML_INLINE real uniform01(uint h) { return (real)(h >> 8) * (real)(1.0f / 16777216.0f); }

#define TREE_ARGS_UPPER nodes, leaves
/* Strata sampled in lockstep; DONE marks a finished (or empty) one. */
#define BATCH 4
#define DONE (-0x7fffffff - 1)

/* Bounds of reference r (node_bounds with the node's own radiance; a leaf: its point):
 * *u upper, *l lower. */
ML_INLINE void ref_bounds(const int r, __global const real *nodes, __global const real *leaves,
                          const surface_t *p, realv *u, realv *l)
{
    if (r >= 0) {
        __global const real *nd = nodes + r * NODE_STRIDE;
        node_bounds(nd + NODE_LO, nd + NODE_HI, nd + NODE_RADIANCE, nd[NODE_RADIANCE],
                    nd[NODE_RADIANCE + 1], nd[NODE_RADIANCE + 2], nd[NODE_MIN_INV_RADIUS],
                    nd[NODE_MAX_INV_RADIUS], NODE_KIND_OF(nd), p, u, l);
    } else {
        __global const real *lf = leaves + (-1 - r) * LIGHT_STRIDE;
        node_bounds(lf + LIGHT_X, lf + LIGHT_X, lf + LIGHT_R, lf[LIGHT_R], lf[LIGHT_G],
                    lf[LIGHT_B], lf[LIGHT_INV_RADIUS], lf[LIGHT_INV_RADIUS], record_kind(lf),
                    p, u, l);
    }
}

/* Smallest relative weight of the lobe in the sampling importance: keeps it positive
 * wherever a light of the node may reach the pixel. */
#define LOBE_FLOOR ((real)1e-3f)

/* Sampling importance of the lights in box [lo, hi] with radiance rad, per lane: not a
 * bound, a cheap estimate (Conty Estevez & Kulla 2018): attenuation at the box centre
 * clamped at the box's radius, the cosine of the box's farthest-forward point seen from the
 * centre distance, and the lobe towards the centre (floored). It is > 0 wherever some light
 * of the box may be lit (N.(p - x) > 0 somewhere in the box) and has radiance; 0 elsewhere. */
ML_INLINE realv importance(__global const real *lo, __global const real *hi,
                           __global const real *rad, const int kind, const surface_t *p)
{
    const real ex = (real)0.5 * (hi[0] - lo[0]), ey = (real)0.5 * (hi[1] - lo[1]),
               ez = (real)0.5 * (hi[2] - lo[2]);
    const real r2 = ex * ex + ey * ey + ez * ez;
    v3 c = {(real)0.5 * (lo[0] + hi[0]), (real)0.5 * (lo[1] + hi[1]),
            (real)0.5 * (lo[2] + hi[2])};
    realv att = ONE, inv_d = ONE;
    if (kind != LIGHT_KIND_DIRECTIONAL) {
        c.x -= p->x.x;
        c.y -= p->x.y;
        c.z -= p->x.z;
        const realv d2 = max(max(dot3(c, c), (realv)(r2)), (realv)(p->d_min2));
        inv_d = fast_rsqrt(d2, BOUND_STEPS);
#if ATTENUATION != ATTENUATION_NONE
        att = inv_d * inv_d;
#endif
    }
    const realv lin = dot3(p->n, c) + fabs(p->n.x) * ex + fabs(p->n.y) * ey + fabs(p->n.z) * ez;
    const realv cosv = clamp(lin * inv_d, ZERO, ONE);
    realv imp = (rad[0] * p->cd_r + rad[1] * p->cd_g + rad[2] * p->cd_b) * cosv;
#if SPECULAR != SPECULAR_NONE
    v3 h = {c.x * inv_d + p->v.x, c.y * inv_d + p->v.y, c.z * inv_d + p->v.z};
    const realv nh = dot3(p->n, h) * fast_rsqrt(max(dot3(h, h), (realv)(REAL_TINY)), BOUND_STEPS);
    const realv lobe = max(planned_power(max(nh, ZERO), &p->power), (realv)(LOBE_FLOOR));
    imp += (rad[0] * p->cs_r + rad[1] * p->cs_g + rad[2] * p->cs_b) * lobe;
#endif
    return select(att * imp, ZERO, lin <= ZERO);
}

/* importance() of reference r (a leaf: its own point). */
ML_INLINE realv ref_importance(const int r, __global const real *nodes,
                               __global const real *leaves, const surface_t *p)
{
    if (r >= 0) {
        __global const real *nd = nodes + r * NODE_STRIDE;
        return importance(nd + NODE_LO, nd + NODE_HI, nd + NODE_RADIANCE, NODE_KIND_OF(nd), p);
    }
    __global const real *lf = leaves + (-1 - r) * LIGHT_STRIDE;
    return importance(lf + LIGHT_X, lf + LIGHT_X, lf + LIGHT_R, record_kind(lf), p);
}

/* Exact colour of leaf `leaf` at the lanes, scaled by `scale`, added to (cr, cg, cb). */
ML_INLINE void add_leaf(const int leaf, __global const real *leaves, const surface_t *p,
                        const realv scale, realv *cr, realv *cg, realv *cb)
{
    __global const real *lf = leaves + leaf * LIGHT_STRIDE;
    realv wd, ws, xr, xg, xb;
    light_weights(lf, p, &wd, &ws);
    weights_rgb(lf[LIGHT_R], lf[LIGHT_G], lf[LIGHT_B], wd, ws, p, &xr, &xg, &xb);
    *cr += scale * xr;
    *cg += scale * xg;
    *cb += scale * xb;
}

__kernel void shade_stochastic(__global const real *restrict position, /* 3 planes */
                               __global const real *restrict normal,   /* 3 planes */
                               __global const int *restrict material_id,
                               __global const real *restrict materials,
                               __global const real *restrict nodes,
                               __global const real *restrict leaves,
                               __global const int *restrict roots, /* one tree per kind */
                               const int n_roots, const real d_min2, const uint seed,
                               const int samples, const real bg_r, const real bg_g,
                               const real bg_b, const int plane_stride, const int first_tile,
                               __global real *restrict out,       /* 3 planes */
                               __global int *restrict tile_stats) /* STOCHASTIC_STATS each */
{
    const int tile = first_tile + (int)get_global_id(0);
    const int base = tile * VEC;
    int ids[VEC];
    const surface_t p =
        load_surface(position, normal, material_id, materials, plane_stride, base, d_min2, ids);
    const realv active = p.active;

    realv cr = ZERO, cg = ZERO, cb = ZERO;
    queue_t q;
    queue_init(&q);
    int cut = 0, depth_sum = 0;
    if (p.any_active) {
        /* 1. the cut, by refining the largest bound range U - L (the stratum's spread),
         * relative to the roots' upper bound at each lane */
        realv u_root[LIGHT_KINDS], l_root[LIGHT_KINDS], u_sum = ZERO; /* (a root per kind) */
        for (int i = 0; i < n_roots; ++i) {
            ref_bounds(roots[i], TREE_ARGS_UPPER, &p, &u_root[i], &l_root[i]);
            u_root[i] = select(ZERO, min(u_root[i], (realv)(1e30f)), active != ZERO);
            u_sum += u_root[i];
        }
        const realv w = select(ZERO, ONE / u_sum, u_sum > ZERO);
        for (int i = 0; i < n_roots; ++i) {
            cut++;
            const realv v = max(u_root[i] - l_root[i], ZERO);
            if (roots[i] < 0)
                add_leaf(-1 - roots[i], leaves, &p, ONE, &cr, &cg, &cb);
            else if (any_lane(u_root[i] > ZERO))
                queue_push(&q, roots[i], v, hmax(v * w));
        }
        while (q.size > 0 && cut < samples) {
            const int slot = queue_peek(&q);
            const int r = q.ref[slot];
            queue_pop(&q, slot);
            for (int c = 0; c < 2; ++c) {
                int ch = NODE_INT(nodes + r * NODE_STRIDE, NODE_CHILD_A + c);
                if (ch < 0) {
                    add_leaf(-1 - ch, leaves, &p, ONE, &cr, &cg, &cb);
                    continue;
                }
                realv u, l;
                ref_bounds(ch, TREE_ARGS_UPPER, &p, &u, &l);
                u = select(ZERO, min(u, (realv)(1e30f)), active != ZERO);
                const realv v = max(u - l, ZERO);
                if (any_lane(u > ZERO))
                    queue_push(&q, ch, v, hmax(v * w));
            }
            cut++;
        }
        /* 2. one sample per stratum (slot order: deterministic), BATCH strata stepped in
         * lockstep so that their (independent) node loads overlap */
        for (int s0 = 0; s0 < q.n_slots; s0 += BATCH) {
            int r[BATCH], depth[BATCH];
            real prob[BATCH];
            int live = 0;
            for (int j = 0; j < BATCH; ++j) {
                r[j] = s0 + j < q.n_slots ? q.ref[s0 + j] : -1;
                r[j] = r[j] < 0 ? DONE : r[j]; /* (popped slots hold -1: no stratum) */
                depth[j] = 0;
                prob[j] = 1;
                live |= r[j] >= 0;
            }
            while (live) {
                live = 0;
                for (int j = 0; j < BATCH; ++j) {
                    if (r[j] < 0)
                        continue;
                    const int a = NODE_INT(nodes + r[j] * NODE_STRIDE, NODE_CHILD_A);
                    const int b = NODE_INT(nodes + r[j] * NODE_STRIDE, NODE_CHILD_B);
                    /* (clamped: an overflowing importance must not turn p into NaN) */
                    const realv ua = min(ref_importance(a, TREE_ARGS_UPPER, &p), (realv)(1e30f));
                    const realv ub = min(ref_importance(b, TREE_ARGS_UPPER, &p), (realv)(1e30f));
                    const realv sum = ua + ub;
                    const realv use = select(ZERO, ONE, (sum > ZERO) & (active != ZERO));
                    const real n_use = hsum(use);
                    const real pa =
                        n_use > 0 ? hsum(select(ZERO, ua / sum, use != ZERO)) / n_use : (real)0.5f;
                    const real rnd =
                        uniform01(hash4(seed, (uint)tile, (uint)(s0 + j), (uint)depth[j]));
                    const int take_a = rnd < pa;
                    r[j] = take_a ? a : b;
                    prob[j] *= take_a ? pa : 1 - pa;
                    depth[j]++;
                    if (r[j] < 0) { /* a leaf: the sample */
                        depth_sum += depth[j];
                        if (prob[j] > (real)1e-30f) /* (keeps 1 / P finite) */
                            add_leaf(-1 - r[j], leaves, &p, (realv)(1 / prob[j]), &cr, &cg, &cb);
                        r[j] = DONE;
                    } else {
                        live = 1;
                    }
                }
            }
        }
    }
    __global int *st = tile_stats + STOCHASTIC_STATS * tile;
    for (int k = 0; k < STOCHASTIC_STATS; ++k)
        st[k] = 0;
    st[STOCHASTIC_STAT_CUT] = cut;
    st[STOCHASTIC_STAT_STRATA] = q.size;
    st[STOCHASTIC_STAT_DEPTH] = depth_sum;
    store_surface(out, base, plane_stride, ids, p.amb_r + cr, p.amb_g + cg, p.amb_b + cb, bg_r,
                  bg_g, bg_b);
}
