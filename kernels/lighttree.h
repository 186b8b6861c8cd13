/* Light-tree records and the per-node bounds shared by lightcuts.cl and stochastic.cl.
 * The records' layout is in layout.h (NODE_*; built by src/manylights/lighttree_pack.py). One
 * work-item shades VEC pixels (a small screen tile) as one vector; tree nodes are shared by
 * all its lanes.
 *
 * Tree references: r >= 0 is internal node r, r < 0 is leaf -1 - r. Leaves are light records
 * (layout.h LIGHT_*) in tree order; internal node r is one record of NODE_STRIDE reals
 * holding all that evaluating it needs, so refining a node reads its children's records and
 * nothing else. A node's kind (NODE_KIND) is that of all its lights (one tree per kind).
 *
 * Bounds (node_bounds: over every light of a node, at each lane's shaded point x):
 *   attenuation  at the box's nearest / farthest point: 1 / max(d^2, d_min^2), times the
 *                window there with the node's largest / smallest radius (windowed);
 *   direction    L lies in the cone from x around the box's bounding sphere (all
 *                directions when x is inside it);
 *   cosine       N.L over that cone: cos(angle(N, axis) -/+ half-angle), and for point
 *                nodes N.(p - x) over the box (linear: exact) over the near / far distance;
 *   Blinn-Phong  the smaller of (N.V + max N.L) / min |V + L| and the cone of H (around
 *                normalize(axis + V), half-angle <= theta / min |V + L|), then ^s; Phong:
 *                R.V = L.(2(N.V)N - V), a cone cosine again. Lower bound of the lobe: 0.
 * No bound divides by zero: a pixel inside a box gets the cone of all directions and the
 * attenuation at d_min, so the node is refined. */
#ifndef MANYLIGHTS_LIGHTTREE_H
#define MANYLIGHTS_LIGHTTREE_H

#include "layout.h"
#include "lights.h"
#include "real.h"
#include "surface.h"
#include "terms.h"

/* The int fields (child references, representative leaf): bit patterns in float32 records,
 * exact integer values in float64 ones. */
#if REAL_DOUBLE
#define NODE_INT(nd, k) ((int)(nd)[k])
#else
#define NODE_INT(nd, k) as_int((nd)[k])
#endif
/* The kind of internal node nd (a leaf's: lights.h record_kind). */
#define NODE_KIND_OF(nd) ((int)(nd)[NODE_KIND])

#if REAL_DOUBLE
#define REAL_MAX DBL_MAX
#define REAL_TINY DBL_MIN
typedef double8 real8_t;
typedef double4 real4_t;
typedef double2 real2_t;
#else
#define REAL_MAX FLT_MAX
#define REAL_TINY FLT_MIN
typedef float8 real8_t;
typedef float4 real4_t;
typedef float2 real2_t;
#endif

/* Horizontal max / min / sum over the VEC lanes. */
#define HREDUCE(name, op)                                                                  \
    ML_INLINE real name(realv v)                                                              \
    {                                                                                      \
        HREDUCE_BODY(op)                                                                   \
    }
#if VEC == 16
#define HREDUCE_BODY(op)                                                                   \
    real8_t a = op(v.lo, v.hi);                                                            \
    real4_t b = op(a.lo, a.hi);                                                             \
    real2_t c = op(b.lo, b.hi);                                                            \
    return op(c.x, c.y);
#elif VEC == 4
#define HREDUCE_BODY(op)                                                                   \
    real2_t c = op(v.lo, v.hi);                                                            \
    return op(c.x, c.y);
#else
#error "lighttree.h needs VEC = 16 (float32, 4x4 tiles) or 4 (float64, 2x2 tiles)"
#endif
#define ML_ADD(a, b) ((a) + (b))
HREDUCE(hmax, max)
HREDUCE(hmin, min)
HREDUCE(hsum, ML_ADD)

/* (fast_rsqrt: real.h) BOUND_MARGIN covers its error in every bound. */
#define BOUND_STEPS 2
#define BOUND_MARGIN ((real)1e-4f)

/* Unit-radiance weights of a light sample at the lanes (lights.h): diffuse wd, specular ws. */
ML_INLINE void sample_weights(const light_sample_t s, const surface_t *p, realv *wd, realv *ws)
{
    *wd = diffuse_weight(&s);
    *ws = specular_weight(&s, p);
}

/* sample_weights of a light record (a leaf). */
ML_INLINE void light_weights(__global const real *rec, const surface_t *p, realv *wd, realv *ws)
{
    sample_weights(record_sample(record_kind(rec), rec, p, EXACT_STEPS), p, wd, ws);
}

/* Colour of weights (wd, ws) for radiance (r, g, b): c = rgb * (Cd wd + Cs ws). */
ML_INLINE void weights_rgb(real r, real g, real b, realv wd, realv ws, const surface_t *p,
                        realv *cr, realv *cg, realv *cb)
{
    *cr = r * (p->cd_r * wd + p->cs_r * ws);
    *cg = g * (p->cd_g * wd + p->cs_g * ws);
    *cb = b * (p->cd_b * wd + p->cs_b * ws);
}

/* max and min of u.L over the cone of directions L (axis a, half-angle with cos ct, sin st);
 * `all` (x inside the bounding sphere): every direction, max 1 and min -1. */
ML_INLINE void cone_cos_range(v3 u, v3 a, realv ct, realv st, realv all, realv *hi, realv *lo)
{
    realv cp = dot3(u, a);
    realv sp2 = max(ONE - cp * cp, ZERO);
    realv sp = sp2 * fast_rsqrt(sp2, BOUND_STEPS);
    /* (BOUND_MARGIN: the approximate square roots and the not exactly unit axis) */
    *hi = select(select(cp * ct + sp * st + BOUND_MARGIN, ONE, cp >= ct), ONE, all != ZERO);
    *lo = select(select(cp * ct - sp * st - BOUND_MARGIN, -ONE, cp <= -ct), -ONE, all != ZERO);
}

/* Bounds, per lane, of the L1 colour (sum over channels) of a node's lights, holding for
 * both its true contribution and its estimate: *u >= both >= *l. lo, hi: the box; rad: the
 * node's summed radiance; est: its estimate's radiance (representative * ratio); min_ir,
 * max_ir: smallest and largest 1/radius (windowed); kind: the lights' kind (directional:
 * the box holds their unit directions, and nothing attenuates). */
ML_INLINE void node_bounds(__global const real *lo, __global const real *hi,
                        __global const real *rad, const real est_r, const real est_g,
                        const real est_b, const real min_ir, const real max_ir,
                        const int kind, const surface_t *p, realv *u, realv *l)
{
    const real cx = (real)0.5 * (lo[0] + hi[0]), cy = (real)0.5 * (lo[1] + hi[1]),
               cz = (real)0.5 * (lo[2] + hi[2]);
    const real ex = hi[0] - lo[0], ey = hi[1] - lo[1], ez = hi[2] - lo[2];
    const real r2 = (real)0.25 * (ex * ex + ey * ey + ez * ez);
    v3 c;
    realv att_hi = ONE, att_lo = ONE;
    /* the linear bound: N.(p - x) over the box is N.c +- lin_e */
    const real lin_ex = (real)0.5 * ex, lin_ey = (real)0.5 * ey, lin_ez = (real)0.5 * ez;
    const realv lin_e = fabs(p->n.x) * lin_ex + fabs(p->n.y) * lin_ey + fabs(p->n.z) * lin_ez;
    realv inv_near = ONE, inv_far = ONE, near2 = ZERO, far2 = ZERO; /* (nearest, farthest) */
    if (kind == LIGHT_KIND_DIRECTIONAL) {
        c.x = (realv)(cx);
        c.y = (realv)(cy);
        c.z = (realv)(cz);
    } else {
        c.x = cx - p->x.x;
        c.y = cy - p->x.y;
        c.z = cz - p->x.z;
        /* nearest and farthest points of the box */
        realv ax = lo[0] - p->x.x, bx = p->x.x - hi[0];
        realv ay = lo[1] - p->x.y, by = p->x.y - hi[1];
        realv az = lo[2] - p->x.z, bz = p->x.z - hi[2];
        realv gx = max(max(ax, bx), ZERO), gy = max(max(ay, by), ZERO),
              gz = max(max(az, bz), ZERO);
        realv fx = max(fabs(ax), fabs(bx)), fy = max(fabs(ay), fabs(by)),
              fz = max(fabs(az), fabs(bz));
        near2 = gx * gx + gy * gy + gz * gz;
        far2 = fx * fx + fy * fy + fz * fz;
        /* (huge inside the box) */
        inv_near = fast_rsqrt(max(near2, (realv)(REAL_TINY)), BOUND_STEPS) * (1 + BOUND_MARGIN);
        inv_far = fast_rsqrt(max(far2, (realv)(REAL_TINY)), BOUND_STEPS) * (1 - BOUND_MARGIN);
#if ATTENUATION != ATTENUATION_NONE
        att_hi = min(inv_near * inv_near, (realv)(1 / p->d_min2));
        att_lo = min(inv_far * inv_far, (realv)(1 / p->d_min2));
#if ATTENUATION == ATTENUATION_WINDOWED
        realv q = near2 * (min_ir * min_ir);
        realv win = clamp(ONE - q * q, ZERO, ONE);
        att_hi *= win * win;
        q = far2 * (max_ir * max_ir);
        win = clamp(ONE - q * q, ZERO, ONE);
        att_lo *= win * win;
#endif
#endif
    }
    realv dc2 = dot3(c, c);
    realv all = select(ZERO, ONE, dc2 <= (realv)(r2));
    realv inv_dc = fast_rsqrt(max(dc2, (realv)(REAL_TINY)), BOUND_STEPS);
    v3 a = {c.x * inv_dc, c.y * inv_dc, c.z * inv_dc};
    realv st = min(sqrt(r2) * inv_dc, ONE);
    realv ct2 = max(ONE - st * st, ZERO), rs_ct = fast_rsqrt(ct2, BOUND_STEPS);
    realv ct = ct2 * rs_ct;
    realv cos_hi, cos_lo;
    cone_cos_range(p->n, a, ct, st, all, &cos_hi, &cos_lo);
    /* N.L <= max N.(p - x) / min |p - x| where positive, >= min N.(p - x) / max |p - x|
     * (directional: unit L in the box, N.L within N.c +- lin_e) */
    const realv lin_c = dot3(p->n, c);
    cos_hi = min(cos_hi, (lin_c + lin_e) * select(inv_near, ONE, lin_c + lin_e < ZERO));
    cos_hi = max(cos_hi, ZERO);
    cos_lo = max(max(cos_lo, (lin_c - lin_e) * inv_far), ZERO);
    const real hr = max(rad[0], est_r), hg = max(rad[1], est_g), hb = max(rad[2], est_b);
    const real lr = min(rad[0], est_r), lg = min(rad[1], est_g), lb = min(rad[2], est_b);
    realv uh = (hr * p->cd_r + hg * p->cd_g + hb * p->cd_b) * cos_hi;
    realv ul = (lr * p->cd_r + lg * p->cd_g + lb * p->cd_b) * cos_lo;
#if SPECULAR != SPECULAR_NONE
    /* The lobe: an upper bound only (its lower bound is left at 0; measured, computing it
     * shrank no cut and cost 6 %). */
#if SPECULAR == SPECULAR_BLINN_PHONG
    /* N.H = (N.V + N.L) / |V + L| <= (N.V + max N.L) / min |V + L| ... */
    realv vl_hi, vl_lo;
    cone_cos_range(p->v, a, ct, st, all, &vl_hi, &vl_lo);
    const realv inv_vl = /* 1 / min |V + L|, |V + L|^2 = 2 + 2 V.L */
        fast_rsqrt(max(2 + 2 * vl_lo, (realv)(REAL_TINY)), BOUND_STEPS) * (1 + BOUND_MARGIN);
    realv nh_hi = min(max(dot3(p->n, p->v) + cos_hi, ZERO) * inv_vl, ONE);
    /* ... and H stays within angle theta / min |V + L| of H_a = normalize(a + V)
     * (|dH| <= |dL| / |L + V|), with theta <= tan(theta): a cone bound, far tighter near
     * the highlight, where the first is about 1 (tests/test_lighttree.py checks both). */
    v3 ha = {a.x + p->v.x, a.y + p->v.y, a.z + p->v.z};
    const realv inv_ha = fast_rsqrt(max(dot3(ha, ha), (realv)(REAL_TINY)), BOUND_STEPS);
    const realv sh_raw = st * inv_vl * rs_ct * (1 + BOUND_MARGIN);
    const realv sh = min(sh_raw, ONE), ch2 = max(ONE - sh * sh, ZERO);
    const realv ch = ch2 * fast_rsqrt(ch2, BOUND_STEPS);
    const realv cph = dot3(p->n, ha) * inv_ha, sph2 = max(ONE - cph * cph, ZERO);
    const realv sph = sph2 * fast_rsqrt(sph2, BOUND_STEPS);
    const realv nh_cone = select(cph * ch + sph * sh + BOUND_MARGIN, ONE,
                                 (cph >= ch) | (sh_raw >= ONE) | (all != ZERO));
    nh_hi = min(nh_hi, nh_cone);
#else
    /* R.V = L.(2 (N.V) N - V) */
    realv two_nv = 2 * dot3(p->n, p->v);
    v3 rv = {two_nv * p->n.x - p->v.x, two_nv * p->n.y - p->v.y, two_nv * p->n.z - p->v.z};
    realv nh_hi, nh_lo;
    cone_cos_range(rv, a, ct, st, all, &nh_hi, &nh_lo);
#endif
    uh += (hr * p->cs_r + hg * p->cs_g + hb * p->cs_b) * planned_power(nh_hi, &p->power);
#endif
    /* [N.L > 0] gates both terms: no light of the node is lit when cos_hi = 0. */
    *u = select(att_hi * uh, ZERO, cos_hi <= ZERO);
    *l = att_lo * ul;
}

/* CRITERION_WALTER's val of internal node nd of bounds u >= l at a lane (cutnodes.h
 * add_ref): U, and STRADDLE_WEIGHT * U where l = 0 < u, i.e. where the node straddles the
 * pixel's horizon (the cosine's lower bound is 0). There max(0, N.L) is convex over the
 * node, so the one estimate at the centroid or representative is biased low, the same way
 * at neighbouring pixels, and such nodes are refined to eps / STRADDLE_WEIGHT. Measured
 * (tuning seeds 0-3, 1e6 lights, 480x256 mosaic): volume seed 2 from 97.9 % to 99.4 % of
 * pixels within 2 %, cuts +2-4 % on the other families, at weight 1.5. Weight 2.5
 * (1920x1080, 1e6 lights, 2048 sample pixels): volume seed 100, whose flat top of a box
 * was 2.1-2.4 % low on its whole face, from 98.4 % to 99.9 % within 2 %, cuts +5 % (vpl
 * seed 0), +2.5 % (glossy seed 1), +5 % (volume 100); weight 4 gained nothing more.
 *
 * Windowed lights: l = 0 also where a window closes (the plain weight cost them 1.44x), so
 * with -D WINDOW_STRADDLE=1 (their summed shared cuts, methods/shared_cuts.py) the horizon
 * is told from the box instead (box_plane_gap): STRADDLE_WEIGHT * U where the node's box
 * straddles the pixel's tangent plane. The window mixture's estimate has no horizon spread
 * and was biased low there (seed 1100: -0.43 % over the image, 98.6 % within 2 %).
 * Measured (1920x1080, 1e6 lights, 2048 sample pixels against float64, cut_block 6, eps
 * 3 %, seeds 0 / 601 / 700 / 1100 / 1104 / 1108 / 1109; within 2 %, virtual lights per
 * pixel): without, 100 / 100 / 99.90 / 99.12 / 99.76 / 100 / 98.68 %, 2582 / 2371 / 2104 /
 * 2314 / 2139 / 2410 / 2189; with, 100 / 100 / 100 / 100 / 100 / 100 / 99.17 %, 2815 /
 * 2513 / 2297 / 2499 / 2235 / 2571 / 2329 (1.04-1.09x). Refining the others less to pay
 * for it failed: eps 6 % off the horizon and 1.5 % across it gave 98.68 % on seed 1108
 * (held out until then), 4 % and 1.5 % 98.88 % on 1109. */
#ifndef WINDOW_STRADDLE
#define WINDOW_STRADDLE 0
#endif
#define STRADDLE_WEIGHT ((real)2.5f)

/* |N.(b - x)| - e for node nd's box of centre b and half extent e = |N|.h along N (h its
 * half sizes): negative at the lanes whose tangent plane the box straddles. */
ML_INLINE realv box_plane_gap(__global const real *nd, const surface_t *p)
{
    const real hx = (real)0.5f * (nd[NODE_HI] - nd[NODE_LO]),
               hy = (real)0.5f * (nd[NODE_HI + 1] - nd[NODE_LO + 1]),
               hz = (real)0.5f * (nd[NODE_HI + 2] - nd[NODE_LO + 2]);
    const v3 b = {nd[NODE_LO] + hx - p->x.x, nd[NODE_LO + 1] + hy - p->x.y,
                  nd[NODE_LO + 2] + hz - p->x.z};
    const realv e = fabs(p->n.x) * hx + fabs(p->n.y) * hy + fabs(p->n.z) * hz;
    return fabs(dot3(p->n, b)) - e;
}

ML_INLINE realv walter_val(const realv u, const realv l, __global const real *nd,
                           const surface_t *p)
{
#if ATTENUATION == ATTENUATION_WINDOWED
    (void)l;
#if WINDOW_STRADDLE
    return select(u, u * STRADDLE_WEIGHT, (box_plane_gap(nd, p) < ZERO) & (u > ZERO));
#else
    (void)nd;
    (void)p;
    return u;
#endif
#else
    (void)nd;
    (void)p;
    return select(u, u * STRADDLE_WEIGHT, (l <= ZERO) & (u > ZERO));
#endif
}

/* How an inner node is estimated (-D ESTIMATE, layout.h codes):
 *  ESTIMATE_REPRESENTATIVE: its representative leaf's radiance times the node's ratio
 *      I_node / I_rep, at the representative's position (random over the tree's seeded
 *      choice, unbiased: mean T_node);
 *  ESTIMATE_CENTROID: the node's summed radiance at its intensity-weighted centroid
 *      (lighttree_moments.py: deterministic, the colour sum exact, the first-order Taylor
 *      term about the centroid zero; the centroid is in the node's box and its 1/radius
 *      within the node's range, so the estimate obeys node_bounds like the truth).
 * Either way L <= E_node <= U and L <= T_node <= U at every lane (node_bounds), so
 * |E_node - T_node|_1 <= U - L per lane, deterministically. */
#ifndef ESTIMATE
#define ESTIMATE ESTIMATE_REPRESENTATIVE
#endif

/* Radiance of internal node nd's estimate (ESTIMATE above). */
ML_INLINE void node_est_rgb(__global const real *nd, real *er, real *eg, real *eb)
{
#if ESTIMATE == ESTIMATE_CENTROID
    *er = nd[NODE_RADIANCE];
    *eg = nd[NODE_RADIANCE + 1];
    *eb = nd[NODE_RADIANCE + 2];
#else
    real ratio = nd[NODE_RATIO];
    *er = nd[NODE_REP_RGB] * ratio;
    *eg = nd[NODE_REP_RGB + 1] * ratio;
    *eb = nd[NODE_REP_RGB + 2] * ratio;
#endif
}

/* sample_weights of internal node nd's estimate light: its representative (a copy of its
 * leaf record) or its centroid (ESTIMATE above). */
ML_INLINE void rep_weights(__global const real *nd, const surface_t *p, realv *wd, realv *ws)
{
#if ESTIMATE == ESTIMATE_CENTROID
    const light_sample_t s =
        light_sample(NODE_KIND_OF(nd), nd[NODE_CENTROID], nd[NODE_CENTROID + 1],
                     nd[NODE_CENTROID + 2], nd[NODE_CENTROID_INV_RADIUS], p, EXACT_STEPS);
#else
    const light_sample_t s =
        light_sample(NODE_KIND_OF(nd), nd[NODE_REP_POS], nd[NODE_REP_POS + 1],
                     nd[NODE_REP_POS + 2], nd[NODE_REP_INV_RADIUS], p, EXACT_STEPS);
#endif
    sample_weights(s, p, wd, ws);
}

/* node_bounds of internal node nd for an estimate of radiance (er, eg, eb). */
ML_INLINE void inner_bounds(__global const real *nd, const real er, const real eg,
                            const real eb, const surface_t *p, realv *u, realv *l)
{
    node_bounds(nd + NODE_LO, nd + NODE_HI, nd + NODE_RADIANCE, er, eg, eb,
                nd[NODE_MIN_INV_RADIUS], nd[NODE_MAX_INV_RADIUS], NODE_KIND_OF(nd), p, u, l);
}

#endif
