/* Refining a tile's cut: the one refinement loop of lightcuts.cl (per tile, and the block
 * cuts of methods/shared_cuts.py) and refine_cuts.cl (per tile from a block's cut). A cut_t
 * holds one tile's state; cut_start adds its starting members (roots, or a block's cut),
 * refine_cut refines it until the stopping rule holds at every lane or it has max_cut
 * nodes, cut_write_stats and cut_store write it out. The rules, keys and re-keying are
 * stated in lightcuts.cl.
 *
 * Options (-D, defaults here): MAX_CUT (the queue's capacity: the max_cut option),
 * CRITERION, STRATA (cutnodes.h), WRITE_CUT, WRITE_STRATA (lightcuts.cl), WRITE_FINE (the
 * strata_threshold option: write_levels; 0 writes every member WRITE_STRATA down). */
#ifndef MANYLIGHTS_CUT_REFINE_H
#define MANYLIGHTS_CUT_REFINE_H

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
#ifndef WRITE_FINE
#define WRITE_FINE 0
#endif

#include "lighttree.h"
#include "cut_queue.h"
#include "cutnodes.h"
#include "surface.h"

/* Range guard: |E| is clamped at E_CLAMP in the sum rules (stricter, never looser, for
 * pixels brighter than that). */
#define E_CLAMP ((real)1e18f)
/* The queue is re-keyed when a refining lane's estimate drifts by more than REKEY from the
 * one its keys were computed with (lightcuts.cl, "Refinement order"). */
#define REKEY ((real)1.25f)
/* The rules that test a sum over the cut's inner nodes (CRITERION_HOEFFDING, _BOUND), and
 * one inner node's term of it: (U - L)^2 or U - L from its val (lightcuts.cl). SUM_TERM
 * stays a macro: the Kahan sums see it in one expression, as the kernels always had it. */
#define SUM_RULE (CRITERION != CRITERION_WALTER)
#if CRITERION == CRITERION_BOUND
#define SUM_TERM(v) (v)
#else
#define SUM_TERM(v) ((v) * (v))
#endif

/* One tile's cut while it is refined. */
typedef struct {
    totals_t t;     /* the lanes' running totals (exact leaves, estimated inner nodes) */
    queue_t q;      /* the cut's inner nodes: tree reference, val; keyed for refinement */
    realv s2, cs2;  /* sum of SUM_TERM(val) over the cut's inner nodes (Kahan) */
    realv s2_fresh; /* its last recomputed value */
    int cut;        /* nodes in the cut (LIGHTCUTS_STAT_CUT) */
    int rekeys;     /* re-keyings of the queue (LIGHTCUTS_STAT_REKEYS) */
    int unmet;      /* 1: refinement stopped at max_cut (LIGHTCUTS_STAT_UNMET) */
#if WRITE_CUT
    __global int *members; /* the final cut, as write_member numbers it */
    int n_members, n_internal;
    real reach2; /* lanes_reach2 of the lanes */
#endif
} cut_t;

/* An empty cut (no node, zero totals). */
ML_INLINE void cut_init(cut_t *c)
{
    totals_t *t = &c->t;
    t->xr = t->xg = t->xb = t->cxr = t->cxg = t->cxb = ZERO;
    t->er = t->eg = t->eb = t->cer = t->ceg = t->ceb = ZERO;
    queue_init(&c->q);
    c->s2 = c->cs2 = c->s2_fresh = ZERO;
    c->cut = c->rekeys = c->unmet = 0;
#if WRITE_CUT
    c->n_members = 0;
#endif
}

/* The sum rules' tolerance: eps' = eps / (1 + eps) (CRITERION_BOUND), eps' / 2
 * (CRITERION_HOEFFDING: half the Hoeffding range). */
ML_INLINE real sum_tol(const real eps)
{
#if CRITERION == CRITERION_BOUND
    return eps / (1 + eps);
#else
    return eps / (1 + eps) * (real)0.5;
#endif
}

/* The sum rules' limit at the clamped estimate ec = min(|E|, E_CLAMP): eps' |E|
 * (CRITERION_BOUND), (eps' |E| / 2)^2 (CRITERION_HOEFFDING; ec * ec stays finite). */
ML_INLINE realv sum_limit(const real tol, const realv ec)
{
#if CRITERION == CRITERION_BOUND
    return tol * ec;
#else
    return (tol * tol) * (ec * ec);
#endif
}

/* 1 on the active lanes whose sum exceeds the limit (they fail the rule), else 0. */
ML_INLINE realv lanes_over(const realv sum, const realv limit, const realv active)
{
    return select(ZERO, ONE, (sum > limit) & (active != ZERO));
}

/* Recompute the running sum from the queued vals (it cancels as nodes leave the cut). */
ML_INLINE void cut_resum(cut_t *c)
{
    c->s2 = c->cs2 = ZERO;
    for (int i = 0; i < c->q.n_slots; ++i)
        if (c->q.ref[i] >= 0)
            KAHAN(c->s2, c->cs2, SUM_TERM(c->q.val[i]));
    c->s2_fresh = c->s2 - c->cs2;
}

/* min and max over the keyed lanes (w > 0, w = 1 / |E_ref|) of |E| / |E_ref|: how far the
 * estimates drifted since the queue was keyed. */
ML_INLINE void key_drift(const realv e, const realv w, real *lo, real *hi)
{
    realv rel = e * w;
    *lo = hmin(select((realv)(REAL_MAX), rel, w > ZERO));
    *hi = hmax(select(ZERO, rel, w > ZERO));
}

/* Levels a member is written down (shared cuts), `ratio` its max over lanes of
 * val / (eps |E|): WRITE_STRATA at ratio >= WRITE_FINE, one fewer per halving below, down
 * to WRITE_MIN_LEVELS, and WRITE_STRATA for any node in the near field (near:
 * lane_near_field). By default 1 (its two children), never the node alone: one centroid
 * for a node no sample lane saw lit, or saw dim, left pixels between the samples 20-50 %
 * off (160x120, 1e4 lights, clusters and glossy seeds 3-5: up to 1 in 300 pixels; none at
 * one level). Windowed lights' window mixtures (-D WRITE_MIN_LEVELS=0,
 * methods/shared_cuts.py) carry their children's radii and may go down to the node. */
#ifndef WRITE_MIN_LEVELS
#define WRITE_MIN_LEVELS 1
#endif
ML_INLINE int write_levels(const real ratio, const int near)
{
    int lv = WRITE_STRATA;
    real lim = (real)WRITE_FINE;
    while (!near && lv > WRITE_MIN_LEVELS && ratio < lim) {
        lv--;
        lim *= (real)0.5f;
    }
    return lv;
}

/* 1 if internal point node r's box is within `reach2` (squared) of an active lane: a
 * pixel between the lanes may then be far nearer to it than any lane, and its small
 * val at the lanes says nothing there. */
ML_INLINE int lane_near_field(__global const real *nodes, const int r, const surface_t *p,
                              const real reach2)
{
    __global const real *nd = nodes + r * NODE_STRIDE;
    if (NODE_KIND_OF(nd) == LIGHT_KIND_DIRECTIONAL)
        return 0;
    const __global real *lo = nd + NODE_LO, *hi = nd + NODE_HI;
    realv gx = max(max(lo[0] - p->x.x, p->x.x - hi[0]), ZERO);
    realv gy = max(max(lo[1] - p->x.y, p->x.y - hi[1]), ZERO);
    realv gz = max(max(lo[2] - p->x.z, p->x.z - hi[2]), ZERO);
    realv d2 = select((realv)(REAL_MAX), gx * gx + gy * gy + gz * gz, p->active != ZERO);
    return hmin(d2) < reach2;
}

/* -D WRITE_SPREAD=1 (shared cuts with horizon_spread): members that may straddle a pixel's
 * horizon (lane_straddle) are written flagged (write_member), so that the shade pass
 * evaluates their spread only there. */
#ifndef WRITE_SPREAD
#define WRITE_SPREAD 0
#endif

/* 1 if internal point node r's box straddles an active lane's tangent plane,
 * |N.(b - x)| < sum_i |N_i| h_i (b, h its centre and half extents). */
ML_INLINE int lane_straddle(__global const real *nodes, const int r, const surface_t *p)
{
    __global const real *nd = nodes + r * NODE_STRIDE;
    if (NODE_KIND_OF(nd) == LIGHT_KIND_DIRECTIONAL)
        return 0;
    const __global real *lo = nd + NODE_LO, *hi = nd + NODE_HI;
    const v3 b = {(real)0.5f * (lo[0] + hi[0]) - p->x.x, (real)0.5f * (lo[1] + hi[1]) - p->x.y,
                  (real)0.5f * (lo[2] + hi[2]) - p->x.z};
    const realv e = (real)0.5f * (fabs(p->n.x) * (hi[0] - lo[0]) + fabs(p->n.y) * (hi[1] - lo[1]) +
                                  fabs(p->n.z) * (hi[2] - lo[2]));
    return any_lane((fabs(dot3(p->n, b)) < e) & (p->active != ZERO));
}

/* Reference r leaves the refinement for good: with WRITE_CUT it is written to the cut,
 * write_levels(ratio) levels down; with WRITE_SPREAD flagged where it is near the lanes
 * (lane_near_field: a pixel between them may see it straddle) or straddles one. */
ML_INLINE void cut_final(cut_t *c, __global const real *nodes, const int r, const real ratio,
                         const surface_t *p)
{
#if WRITE_CUT
    const int near = r >= 0 && (WRITE_FINE > 0 || WRITE_SPREAD) &&
                     lane_near_field(nodes, r, p, c->reach2);
    const int spread = WRITE_SPREAD && r >= 0 && (near || lane_straddle(nodes, r, p));
    write_member(nodes, r, c->n_internal, write_levels(ratio, near && WRITE_FINE > 0), spread,
                 c->members, &c->n_members);
#endif
}

/* The near field's reach (lane_near_field), squared: the diagonal of the active lanes'
 * bounding box (the block's sample pixels in space). */
ML_INLINE real lanes_reach2(const surface_t *p)
{
    const realv big = (realv)(REAL_MAX), on = p->active;
    real e2 = 0;
    const realv *axes[3] = {&p->x.x, &p->x.y, &p->x.z};
    for (int k = 0; k < 3; ++k) {
        const real a = hmax(select(-big, *axes[k], on != ZERO));
        const real b = hmin(select(big, *axes[k], on != ZERO));
        e2 += (a - b) * (a - b);
    }
    return e2;
}

/* Add reference r to the cut (add_ref, at the active lanes): an inner node with val > 0 at
 * some lane joins the queue, keyed max(val * w) (keyed = 0: key 0), anything else is
 * final. reps, wds, wss: as add_ref. */
ML_INLINE void cut_add(cut_t *c, const int r, __global const real *nodes,
                       __global const real *leaves, const surface_t *p, const realv w,
                       const int keyed, int *reps, realv *wds, realv *wss)
{
    realv v = select(ZERO, add_ref(r, TREE_ARGS, p, &c->t, reps, wds, wss), p->active != ZERO);
    if (r >= 0 && any_lane(v > ZERO)) {
        queue_push(&c->q, r, v, keyed ? hmax(v * w) : 0);
        KAHAN(c->s2, c->cs2, SUM_TERM(v));
    } else {
        cut_final(c, nodes, r, 0, p);
    }
}

/* A starting member r of the cut (a root, or a member of a block's cut): added unkeyed
 * (refine_cut keys the queue first). */
ML_INLINE void cut_start(cut_t *c, const int r, __global const real *nodes,
                         __global const real *leaves, const surface_t *p)
{
    int rep[N_STRATA];
    realv wd[N_STRATA], ws[N_STRATA];
    cut_add(c, r, TREE_ARGS, p, ZERO, 0, rep, wd, ws);
    c->cut++;
}

/* Refine the queued node in `slot`: its two children replace it (keys from w), and its
 * estimate leaves the totals (remove_ref reuses the children's weights). */
ML_INLINE void cut_split(cut_t *c, const int slot, __global const real *nodes,
                         __global const real *leaves, const surface_t *p, const realv w)
{
    const int r = c->q.ref[slot];
    KAHAN(c->s2, c->cs2, -SUM_TERM(c->q.val[slot]));
    queue_pop(&c->q, slot);
    int reps[2 * N_STRATA];
    realv wds[2 * N_STRATA], wss[2 * N_STRATA];
    for (int k = 0; k < 2; ++k)
        cut_add(c, NODE_INT(nodes + r * NODE_STRIDE, NODE_CHILD_A + k), TREE_ARGS, p, w, 1,
                reps + k * N_STRATA, wds + k * N_STRATA, wss + k * N_STRATA);
    remove_ref(r, TREE_ARGS, p, &c->t, reps, wds, wss);
    c->cut++;
}

/* Refine cut c (its starting members added by cut_start) while any lane fails its stopping
 * rule (-D CRITERION), the node of the highest key first, or until it has max_cut nodes
 * (c->unmet = 1). Rules, keys and re-keying: lightcuts.cl. */
ML_INLINE void refine_cut(cut_t *c, __global const real *nodes, __global const real *leaves,
                          const surface_t *p, const real eps, const int max_cut)
{
    const realv active = p->active;
    const real tol = sum_tol(eps);
    realv w = ZERO;        /* key weights: 1 / |E_ref| on refining lanes (first pass keys) */
    realv refining = ZERO; /* lanes in w (all active ones for CRITERION_WALTER) */
    int since_rekey = 0;
    for (int first = 1; c->q.size > 0; first = 0) {
        const realv e = norm_e(p->amb_r, p->amb_g, p->amb_b, &c->t);
#if SUM_RULE
        /* The running sum cancels: recompute it when it has fallen far below its last
         * recomputed value, and before every stop. */
        const realv limit = sum_limit(tol, min(e, (realv)(E_CLAMP)));
        realv need = lanes_over(c->s2 - c->cs2, limit, active);
        if (!any_lane(need != ZERO) || any_lane(c->s2 - c->cs2 < c->s2_fresh * (real)0x1p-10f)) {
            cut_resum(c);
            need = lanes_over(c->s2_fresh, limit, active);
        }
        if (!any_lane(need != ZERO))
            break;
#else
        const realv need = active;
#endif
        real lo, hi;
        key_drift(e, w, &lo, &hi);
        /* (re-keying costs the cut's size: at most once per size / 4 refinements) */
        if (first || ((any_lane(need != refining) || lo < 1 / REKEY || hi > REKEY) &&
                      4 * since_rekey >= c->q.size)) {
            since_rekey = 0;
            refining = need;
            w = select(ZERO, ONE / e, need != ZERO);
            queue_rekey(&c->q, w);
            lo = 1;
            c->rekeys++;
        }
        const int slot = queue_peek(&c->q);
#if CRITERION == CRITERION_WALTER
        if (bucket_top(c->q.top) <= eps * lo)
            break;
#endif
        if (c->cut >= max_cut) {
            c->unmet = 1;
            break;
        }
        cut_split(c, slot, TREE_ARGS, p, w);
        since_rekey++;
    }
}

/* The tile's LIGHTCUTS_STATS (layout.h) at st; `members`: LIGHTCUTS_STAT_MEMBERS. */
ML_INLINE void cut_write_stats(__global int *st, const cut_t *c, const int members)
{
    st[LIGHTCUTS_STAT_CUT] = c->cut;
    st[LIGHTCUTS_STAT_QUEUE] = c->q.size;
    st[LIGHTCUTS_STAT_REKEYS] = c->rekeys;
    st[LIGHTCUTS_STAT_UNMET] = c->unmet;
    st[LIGHTCUTS_STAT_MEMBERS] = members;
}

/* Store the tile's lanes: ambient + exact + estimated (surface.h store_surface). */
ML_INLINE void cut_store(const cut_t *c, const surface_t *p, __global real *out,
                         const int base, const int plane_stride, const int *ids,
                         const real bg_r, const real bg_g, const real bg_b)
{
    const totals_t *t = &c->t;
    store_surface(out, base, plane_stride, ids, p->amb_r + ((t->xr - t->cxr) + (t->er - t->cer)),
                  p->amb_g + ((t->xg - t->cxg) + (t->eg - t->ceg)),
                  p->amb_b + ((t->xb - t->cxb) + (t->eb - t->ceb)), bg_r, bg_g, bg_b);
}

#endif
