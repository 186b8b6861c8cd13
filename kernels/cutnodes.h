/* Cut nodes of the light tree for lightcuts.cl: evaluating a cut member (its estimate, its
 * bounds' val) into a tile's running totals, removing it when it is refined, and naming its
 * strata (the descendants STRATA levels down that estimate it).
 *
 * Needs -D STRATA and CRITERION (lightcuts.cl defines the defaults). */
#ifndef MANYLIGHTS_CUTNODES_H
#define MANYLIGHTS_CUTNODES_H

#include "lighttree.h"

#define CRITERION_HOEFFDING 0
#define CRITERION_WALTER 1
#define CRITERION_BOUND 2
#define E_FLOOR ((real)1e-15f)
/* Range guard: a val is clamped at VAL_MAX (so the sum of squares of up to 65536 stays
 * finite; such a node is refined first anyway). */
#define VAL_MAX ((real)1e15f)

/* The running totals of one tile: exact part (leaves) and estimated part (inner cut nodes). */
typedef struct {
    realv xr, xg, xb, cxr, cxg, cxb; /* exact, with Kahan compensation */
    realv er, eg, eb, cer, ceg, ceb; /* estimates of the cut's inner nodes */
} totals_t;

/* max(|E|, E_FLOOR): RGB norm of a lane's current estimate (ambient + exact + estimated). */
ML_INLINE realv norm_e(realv amb_r, realv amb_g, realv amb_b, const totals_t *t)
{
    realv r = amb_r + (t->xr - t->cxr) + (t->er - t->cer);
    realv g = amb_g + (t->xg - t->cxg) + (t->eg - t->ceg);
    realv b = amb_b + (t->xb - t->cxb) + (t->eb - t->ceb);
    return fmax(sqrt(r * r + g * g + b * b), (realv)(E_FLOOR));
}


#define TREE_ARGS nodes, leaves

/* Estimate of internal node or leaf q, added to (cr, cg, cb); its radiance to (er, eg, eb).
 * Inner nodes: their representative; leaves: exact. */
ML_INLINE void add_estimate(const int q, __global const real *nodes,
                         __global const real *leaves, const surface_t *p, realv *cr, realv *cg,
                         realv *cb, real *er, real *eg, real *eb, int *rep, realv *rwd,
                         realv *rws)
{
    realv wd, ws, xr, xg, xb;
    real rr, rg, rb;
    if (q < 0) {
        __global const real *lf = leaves + (-1 - q) * LIGHT_STRIDE;
        *rep = -1 - q;
        light_weights(lf, p, &wd, &ws);
        rr = lf[LIGHT_R];
        rg = lf[LIGHT_G];
        rb = lf[LIGHT_B];
    } else {
        __global const real *nd = nodes + q * NODE_STRIDE;
#if ESTIMATE == ESTIMATE_CENTROID
        *rep = -2 - q; /* (its own light: matches no other node's, nor any leaf) */
#else
        *rep = NODE_INT(nd, NODE_REP);
#endif
        rep_weights(nd, p, &wd, &ws);
        node_est_rgb(nd, &rr, &rg, &rb);
    }
    *rwd = wd;
    *rws = ws;
    weights_rgb(rr, rg, rb, wd, ws, p, &xr, &xg, &xb);
    *cr += xr;
    *cg += xg;
    *cb += xb;
    *er += rr;
    *eg += rg;
    *eb += rb;
}

#define N_STRATA (1 << STRATA)

/* The stratum of node r on `path` (STRATA bits, first level highest): the descendant STRATA
 * levels down, or a leaf reached earlier (counted on one path only; NO_STRATUM on the
 * others). The first two levels come from r's grandchild references (one load, not two). */
ML_INLINE int stratum(__global const real *nodes, const int r, const int path)
{
#if STRATA == 0
    return r;
#else
    __global const real *nd = nodes + r * NODE_STRIDE;
#if STRATA == 1
    int q = NODE_INT(nd, NODE_CHILD_A + path), level = 1;
#else
    int q = NODE_INT(nd, NODE_GRANDCHILD + ((path >> (STRATA - 2)) & 3)), level = 2;
    if (q == NO_STRATUM)
        return q;
#endif
    while (level < STRATA && q >= 0) {
        q = NODE_INT(nodes + q * NODE_STRIDE,
                     NODE_CHILD_A + ((path >> (STRATA - 1 - level)) & 1));
        level++;
    }
    const int rest = STRATA - level; /* a leaf reached early: count it on one path */
    return rest > 0 && (path & ((1 << rest) - 1)) != 0 ? NO_STRATUM : q;
#endif
}

/* Estimate of internal node r: the sum of the estimates of its descendants STRATA levels
 * down (leaves reached earlier count once), each path through the tree one stratum. Each
 * stratum's representative leaf and weights go to reps[i], wds[i], wss[i] (-1: no stratum). */
ML_INLINE void node_estimate(const int r, __global const real *nodes, __global const real *leaves, const surface_t *p, realv *cr, realv *cg, realv *cb, real *er,
                             real *eg, real *eb, int *reps, realv *wds, realv *wss)
{
    *cr = *cg = *cb = ZERO;
    *er = *eg = *eb = 0;
    for (int path = 0; path < N_STRATA; ++path) {
        reps[path] = -1;
        const int q = stratum(nodes, r, path);
        if (q == NO_STRATUM)
            continue;
        add_estimate(q, TREE_ARGS, p, cr, cg, cb, er, eg, eb, &reps[path], &wds[path],
                     &wss[path]);
    }
}

/* Add the contribution of reference r to the totals and return its val: 0 for leaves
 * (exact), else (U - L) * strata spread (CRITERION_HOEFFDING), U (CRITERION_WALTER;
 * lighttree.h walter_val) or
 * U - L (CRITERION_BOUND).
 * reps, wds, wss: N_STRATA entries, as node_estimate (a leaf: itself, then -1s). */
ML_INLINE realv add_ref(const int r, __global const real *nodes,
                        __global const real *leaves, const surface_t *p, totals_t *t, int *reps,
                        realv *wds, realv *wss)
{
    realv cr = ZERO, cg = ZERO, cb = ZERO;
    real er = 0, eg = 0, eb = 0;
    if (r < 0) {
        for (int i = 1; i < N_STRATA; ++i)
            reps[i] = -1;
        add_estimate(r, TREE_ARGS, p, &cr, &cg, &cb, &er, &eg, &eb, reps, wds, wss);
        KAHAN(t->xr, t->cxr, cr);
        KAHAN(t->xg, t->cxg, cg);
        KAHAN(t->xb, t->cxb, cb);
        return ZERO;
    }
    node_estimate(r, TREE_ARGS, p, &cr, &cg, &cb, &er, &eg, &eb, reps, wds, wss);
    KAHAN(t->er, t->cer, cr);
    KAHAN(t->eg, t->ceg, cg);
    KAHAN(t->eb, t->ceb, cb);
    realv u, l;
    __global const real *nd = nodes + r * NODE_STRIDE;
    inner_bounds(nd, er, eg, eb, p, &u, &l);
#if CRITERION == CRITERION_HOEFFDING
    return min(max(u - l, ZERO) * nd[NODE_STRATA_SPREAD], (realv)(VAL_MAX));
#elif CRITERION == CRITERION_BOUND
    return min(max(u - l, ZERO), (realv)(VAL_MAX));
#else
    return min(walter_val(u, l, nd, p), (realv)(VAL_MAX));
#endif
}

/* Remove internal node r's estimate from the totals. Each of its strata (STRATA levels down)
 * has the representative of one of its children, which are among r's children's strata:
 * their weights (reps, wds, wss: 2 N_STRATA entries) are reused; a leaf stratum (not
 * recorded as a representative) is evaluated again. ESTIMATE_CENTROID: every node has its
 * own light (its centroid), so each stratum is evaluated again. */
ML_INLINE void remove_ref(const int r, __global const real *nodes,
                          __global const real *leaves, const surface_t *p, totals_t *t,
                          const int *reps, const realv *wds, const realv *wss)
{
    realv cr = ZERO, cg = ZERO, cb = ZERO;
    real er = 0, eg = 0, eb = 0;
    for (int path = 0; path < N_STRATA; ++path) {
        const int q = stratum(nodes, r, path);
        if (q == NO_STRATUM)
            continue;
        int found = -1;
#if ESTIMATE == ESTIMATE_REPRESENTATIVE
        if (q >= 0) {
            const int rep = NODE_INT(nodes + q * NODE_STRIDE, NODE_REP);
            for (int j = 0; j < 2 * N_STRATA; ++j)
                found = reps[j] == rep ? j : found;
        }
#endif
        if (found >= 0) {
            real rr, rg, rb;
            realv xr, xg, xb;
            node_est_rgb(nodes + q * NODE_STRIDE, &rr, &rg, &rb);
            weights_rgb(rr, rg, rb, wds[found], wss[found], p, &xr, &xg, &xb);
            cr += xr;
            cg += xg;
            cb += xb;
            continue;
        }
        int rp;
        realv wd, ws;
        add_estimate(q, TREE_ARGS, p, &cr, &cg, &cb, &er, &eg, &eb, &rp, &wd, &ws);
    }
    KAHAN(t->er, t->cer, -cr);
    KAHAN(t->eg, t->ceg, -cg);
    KAHAN(t->eb, t->ceb, -cb);
}


/* Write cut member r as virtual lights (shared cuts, -D WRITE_CUT): its strata `levels`
 * levels down (as stratum(); 0: r itself) as indices into the virtual-light table of
 * methods/virtual_lights.py (internal node q: q, its representative with the node's
 * estimate; leaf l: n_internal + l); `spread`: internal nodes as ~q (< 0), to be shaded
 * with their spread (brute.cl, LIGHT_SPREAD). At most 2^levels of them. */
ML_INLINE void write_member(__global const real *nodes, const int r, const int n_internal,
                            const int levels, const int spread, __global int *out,
                            int *n_out)
{
    for (int path = 0; path < (1 << levels); ++path) {
        int q = r, level = 0;
        for (; level < levels && q >= 0; ++level)
            q = NODE_INT(nodes + q * NODE_STRIDE,
                         NODE_CHILD_A + ((path >> (levels - 1 - level)) & 1));
        const int rest = levels - level; /* a leaf reached early: on one path only */
        if (rest > 0 && (path & ((1 << rest) - 1)) != 0)
            continue;
        out[(*n_out)++] = q >= 0 ? (spread ? ~q : q) : n_internal - 1 - q;
    }
}

#endif
