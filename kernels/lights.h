/* The one light evaluation: each light kind gives, at a work-item's VEC shaded points, a
 * light_sample_t (direction L, N.L, attenuation); diffuse_weight and specular_weight turn
 * any sample into the model's unit-radiance weights (conventions.py):
 *     wd = att * max(0, N.L),   ws = att * [N.L > 0] * lobe,
 * so a light of radiance I*C adds I*C * (Cd * wd + Cs * ws). Brute force (brute.cl) and
 * every light-tree kernel (lighttree.h, for leaves and node representatives) evaluate
 * lights only through these, or through light_terms_t, the same weights with the lobe's
 * power still to take (sample_terms, spread_terms, mixture_terms: brute.cl takes a block
 * of lights' powers together).
 *
 * Needs -D LIGHT_KINDS_USED (bit k: kind k present; default all): a kernel dispatching on
 * a run-time kind compiles only the kinds the scene has. */
#ifndef MANYLIGHTS_LIGHTS_H
#define MANYLIGHTS_LIGHTS_H

#include "layout.h"
#include "real.h"
#include "surface.h"
#include "terms.h"

#ifndef LIGHT_KINDS_USED
#define LIGHT_KINDS_USED ((1 << LIGHT_KINDS) - 1)
#endif
#define HAS_KIND(kind) ((LIGHT_KINDS_USED >> (kind)) & 1)

/* A light as seen from the lanes: unit L (0 where it has no direction), N.L, attenuation. */
typedef struct {
    v3 l;
    realv n_dot_l, att;
} light_sample_t;

/* -D LIGHT_SPREAD=1 (the shared-cut shade pass, methods/shared_cuts.py): flagged point-light
 * records are shaded by spread_weights with their cluster's position covariance and box
 * (layout.h LIGHT_COV_*, LIGHT_BOX_*), read from a second array (SPREAD_FIELD). */
#ifndef LIGHT_SPREAD
#define LIGHT_SPREAD 0
#endif

/* -D LIGHT_MIXTURE=1 (the shared-cut shade pass of windowed lights): listed point-light
 * records are shaded by mixture_weights, their windows a two-radius mixture with its
 * second-order term, read from the rows of a second array (layout.h MIXTURE_*). */
#ifndef LIGHT_MIXTURE
#define LIGHT_MIXTURE 0
#endif
#if LIGHT_MIXTURE && (LIGHT_SPREAD || POSITION_SPLIT || ATTENUATION != ATTENUATION_WINDOWED)
#error "LIGHT_MIXTURE is for windowed lights, without LIGHT_SPREAD or POSITION_SPLIT"
#endif

/* Light records: LIGHT_STRIDE reals, or LIGHT_SPLIT_STRIDE with the low parts (layout.h);
 * LIGHT_SPREAD builds read a spread record's other fields from a second array, SPREAD_ROW
 * reals a row: field f of row `ext` is SPREAD_FIELD(ext, f). */
#if POSITION_SPLIT && LIGHT_SPREAD
#error "POSITION_SPLIT and LIGHT_SPREAD records are exclusive"
#elif POSITION_SPLIT
#define LIGHT_RECORD_STRIDE LIGHT_SPLIT_STRIDE
#else
#define LIGHT_RECORD_STRIDE LIGHT_STRIDE
#endif
#define SPREAD_ROW (LIGHT_SPREAD_STRIDE - LIGHT_STRIDE)
#define SPREAD_FIELD(ext, f) ((ext)[(f) - LIGHT_STRIDE])

/* Point light at t = light - x from the lanes, with 1/radius inv_r; 1/d from fast_rsqrt
 * with `steps` Newton steps (real.h). A light exactly at the shaded point has no direction
 * and adds nothing: its N.L is forced to 0, which zeroes both weights (select, not
 * multiply: the NaNs of 0 * inf stay out). point_direction is its L and N.L, with d^2 and
 * 1/d for the caller's attenuation (mixture_weights). */
ML_INLINE light_sample_t point_direction(const v3 t, const surface_t *p, const int steps,
                                         realv *d2, realv *inv_d)
{
    light_sample_t s;
    *d2 = dot3(t, t);
    *inv_d = fast_rsqrt(*d2, steps);
    s.l.x = t.x * *inv_d;
    s.l.y = t.y * *inv_d;
    s.l.z = t.z * *inv_d;
    s.n_dot_l = select(ZERO, dot3(p->n, t) * *inv_d, *d2 > ZERO);
    return s;
}
ML_INLINE light_sample_t point_light_at(const v3 t, const real inv_r, const surface_t *p,
                                        const int steps)
{
    realv d2, inv_d;
    light_sample_t s = point_direction(t, p, steps, &d2, &inv_d);
    s.att = attenuation(d2, inv_d, inv_r, p->d_min2);
    return s;
}

/* Point light at eye-relative (lx, ly, lz) (high parts only with POSITION_SPLIT). */
ML_INLINE light_sample_t point_light(const real lx, const real ly, const real lz,
                                     const real inv_r, const surface_t *p, const int steps)
{
    const v3 t = {lx - p->x.x, ly - p->x.y, lz - p->x.z};
    return point_light_at(t, inv_r, p, steps);
}

#if POSITION_SPLIT
/* light - x from high and low parts: (hi_l - hi_x) + (lo_l - lo_x). The first difference
 * is exact where the two are within a factor 2 (Sterbenz), the second is of low parts
 * (~2^-24 |x|), so t has one rounding, relative to |t|, not to |x|. */
ML_INLINE v3 split_difference(__global const real *rec, const surface_t *p)
{
    const v3 t = {(rec[LIGHT_X] - p->x.x) + (rec[LIGHT_X_LO] - p->x_lo.x),
                  (rec[LIGHT_Y] - p->x.y) + (rec[LIGHT_Y_LO] - p->x_lo.y),
                  (rec[LIGHT_Z] - p->x.z) + (rec[LIGHT_Z_LO] - p->x_lo.z)};
    return t;
}
#endif

/* Directional light towards unit (lx, ly, lz): no attenuation. */
ML_INLINE light_sample_t directional_light(const real lx, const real ly, const real lz,
                                           const surface_t *p)
{
    light_sample_t s;
    s.l.x = (realv)(lx);
    s.l.y = (realv)(ly);
    s.l.z = (realv)(lz);
    s.n_dot_l = dot3(p->n, s.l);
    s.att = ONE;
    return s;
}

/* The sample of a light of `kind` given by its record fields (a light record, or a tree
 * node's copy of its representative's). */
ML_INLINE light_sample_t light_sample(const int kind, const real lx, const real ly,
                                      const real lz, const real inv_r, const surface_t *p,
                                      const int steps)
{
#if HAS_KIND(LIGHT_KIND_DIRECTIONAL) && HAS_KIND(LIGHT_KIND_POINT)
    if (kind == LIGHT_KIND_DIRECTIONAL)
        return directional_light(lx, ly, lz, p);
    return point_light(lx, ly, lz, inv_r, p, steps);
#elif HAS_KIND(LIGHT_KIND_DIRECTIONAL)
    return directional_light(lx, ly, lz, p);
#else
    return point_light(lx, ly, lz, inv_r, p, steps);
#endif
}

/* light_sample of a light record (layout.h; with POSITION_SPLIT a split record). */
ML_INLINE light_sample_t record_sample(const int kind, __global const real *rec,
                                       const surface_t *p, const int steps)
{
#if POSITION_SPLIT
    if (kind == LIGHT_KIND_POINT)
        return point_light_at(split_difference(rec, p), rec[LIGHT_INV_RADIUS], p, steps);
#endif
    return light_sample(kind, rec[LIGHT_X], rec[LIGHT_Y], rec[LIGHT_Z], rec[LIGHT_INV_RADIUS],
                        p, steps);
}

/* Whether a listed point-light record can light any lane of the work-item: both of its
 * weights are 0 at a lane that has it on or below its tangent plane (the [N.L > 0] gates;
 * for a spread record, LIGHT_SPREAD, m = N.t <= -LIGHT_SPREAD_MAX: its whole spread
 * below) or, for windowed lights, at or beyond its radius (d^2 / r^2 >= 1: the window
 * is 0; LIGHT_MIXTURE: beyond both radii), and at a background lane (N = 0). A
 * work-item none of whose lanes it reaches skips it: a block's cut holds many such
 * members (what its sample pixels see nothing of, and the far half of a window's reach). */
ML_INLINE int point_reaches(__global const real *rec, __global const real *ext,
                            __global const real *mix, const surface_t *p, const int spread)
{
#if POSITION_SPLIT
    const v3 t = split_difference(rec, p);
#else
    const v3 t = {rec[LIGHT_X] - p->x.x, rec[LIGHT_Y] - p->x.y, rec[LIGHT_Z] - p->x.z};
#endif
#if LIGHT_SPREAD
    const real below = spread ? -SPREAD_FIELD(ext, LIGHT_SPREAD_MAX) : (real)0;
#else
    const real below = 0;
#endif
#if ATTENUATION == ATTENUATION_WINDOWED
#if LIGHT_MIXTURE
    /* (a mixture reaches as far as its larger radius) */
    const real inv_r = fmin(rec[LIGHT_INV_RADIUS], mix[MIXTURE_INV_RADIUS_B]);
#else
    const real inv_r = rec[LIGHT_INV_RADIUS];
#endif
    return any_lane(fmin(dot3(p->n, t) - below, ONE - dot3(t, t) * (inv_r * inv_r)) > ZERO);
#else
    return any_lane(dot3(p->n, t) > (realv)(below));
#endif
}

/* The kind code of a light record. */
ML_INLINE int record_kind(__global const real *rec) { return (int)rec[LIGHT_KIND]; }

/* wd = att * max(0, N.L). */
ML_INLINE realv diffuse_weight(const light_sample_t *s)
{
    return s->att * diffuse_lambert(s->n_dot_l);
}

/* A light's unit-radiance weights with the specular lobe's power still to take:
 * wd, and ws = gain * spec_power(cos, s) (terms_specular), gain 0 where the light adds no
 * specular (SPECULAR_NONE: everywhere). Kernels that sum many lights take the powers of a
 * block of them apart from the rest of the light loop (brute.cl sum_lights). */
typedef struct {
    realv wd, gain, cos;
} light_terms_t;

/* ws = gain * max(0, cos)^s. */
ML_INLINE realv terms_specular(const light_terms_t *w, const surface_t *p)
{
    return w->gain * planned_power(w->cos, &p->power);
}

/* A sample's terms: wd = diffuse_weight, gain = att * [N.L > 0] * the lobe's gate. */
ML_INLINE light_terms_t sample_terms(const light_sample_t *s, const surface_t *p)
{
    light_terms_t w;
    w.wd = diffuse_weight(s);
    const lobe_arg_t a = specular_lobe_arg(p->n, s->l, p->v, s->n_dot_l);
    w.gain = s->att * select(ZERO, a.gate, s->n_dot_l > ZERO);
    w.cos = a.cos;
    return w;
}

/* ws = att * [N.L > 0] * lobe (the lobe selected by -D SPECULAR; 0 for SPECULAR_NONE). */
ML_INLINE realv specular_weight(const light_sample_t *s, const surface_t *p)
{
#if SPECULAR == SPECULAR_NONE
    return ZERO;
#else
    const light_terms_t w = sample_terms(s, p);
    return terms_specular(&w, p);
#endif
}


/* 3 N^T C N = sum of q's coefficients times C's entries (LIGHT_COV_XX, YY, ZZ, XY, XZ, YZ),
 * and |N| for the box's extent along N: a lane's normal as spread_weights needs it, once
 * per work-item. */
typedef struct {
    realv xx, yy, zz, xy, xz, yz; /* the quadratic form */
    realv ax, ay, az;             /* |N|, per axis */
} normal_quad_t;

ML_INLINE normal_quad_t normal_quad(const surface_t *p)
{
    normal_quad_t q;
    q.xx = 3 * p->n.x * p->n.x;
    q.yy = 3 * p->n.y * p->n.y;
    q.zz = 3 * p->n.z * p->n.z;
    q.xy = 6 * p->n.x * p->n.y;
    q.xz = 6 * p->n.x * p->n.z;
    q.yz = 6 * p->n.y * p->n.z;
    q.ax = fabs(p->n.x);
    q.ay = fabs(p->n.y);
    q.az = fabs(p->n.z);
    return q;
}

/* The horizon terms of a spread record (LIGHT_SPREAD) at offsets m = N.(c - x) of its
 * centroid c: u = horizon_lit(m, a), mean = horizon_mean(m, a) (terms.h) for its spread
 * a = sqrt(3 N^T C N) across the tangent plane, C its covariance, with [m - a, m + a]
 * kept within its box's extent along N, N.(b - x) +- e (b the box's centre):
 * a <= e - |N.(b - c)|, so that a cluster wholly above (below) the plane is exact.
 * 1 / a: two Newton steps (one left the terms 1 % off near the horizon). */
ML_INLINE void spread_horizon(__global const real *ext, const surface_t *p,
                              const normal_quad_t *q, const realv m, realv *u, realv *mean)
{
#define F(f) SPREAD_FIELD(ext, f)
    const realv e = q->ax * F(LIGHT_BOX_HX) + q->ay * F(LIGHT_BOX_HY) + q->az * F(LIGHT_BOX_HZ);
    const realv off =
        p->n.x * F(LIGHT_BOX_DX) + p->n.y * F(LIGHT_BOX_DY) + p->n.z * F(LIGHT_BOX_DZ);
    const realv room = fmax(e - fabs(off), ZERO);
    const realv quad = q->xx * F(LIGHT_COV_XX) + q->yy * F(LIGHT_COV_YY) +
                       q->zz * F(LIGHT_COV_ZZ) + q->xy * F(LIGHT_COV_XY) +
                       q->xz * F(LIGHT_COV_XZ) + q->yz * F(LIGHT_COV_YZ);
#undef F
    const realv a2 = fmin(quad, room * room);
    /* (floored at the smallest normal: 1 / a stays finite, and a = 0 where C = 0) */
#if REAL_DOUBLE
    const realv inv_a = fast_rsqrt(fmax(a2, (realv)(DBL_MIN)), 2);
#else
    const realv inv_a = fast_rsqrt(fmax(a2, (realv)(FLT_MIN)), 2);
#endif
    const realv a = fmax(a2, ZERO) * inv_a;
    *u = horizon_lit(m, a, (real)0.5f * inv_a);
    *mean = horizon_mean(m, a, *u);
}

/* The weights (wd, ws) of a spread record (LIGHT_SPREAD; spread_terms: with ws as
 * gain = att * u * gate and the lobe's cosine): the cluster of lights it stands for at its
 * centroid c, with the horizon terms of spread_horizon:
 *     wd = att * mean / d,   ws = att * u * lobe,
 * t = c - x, d = |t|, L = t / d, m = N.t. Its spread a never exceeds LIGHT_SPREAD_MAX
 * (at any normal), and where |m| >= a the terms are the plain [m > 0] and max(0, m):
 * a work-item whose lanes all have |m| >= LIGHT_SPREAD_MAX takes those (most records
 * are far from every lane beside their size; single lights, LIGHT_SPREAD_MAX = 0,
 * always), and so gets diffuse_weight and specular_weight's values. */
ML_INLINE light_terms_t spread_terms(__global const real *rec, __global const real *ext,
                                     const surface_t *p, const normal_quad_t *q,
                                     const int steps)
{
    const v3 t = {rec[LIGHT_X] - p->x.x, rec[LIGHT_Y] - p->x.y, rec[LIGHT_Z] - p->x.z};
    const realv d2 = dot3(t, t);
    const realv inv_d = fast_rsqrt(d2, steps);
    const realv m = dot3(p->n, t);
    realv u, mean;
    if (any_lane(fabs(m) < (realv)(SPREAD_FIELD(ext, LIGHT_SPREAD_MAX)))) {
        spread_horizon(ext, p, q, m, &u, &mean);
    } else {
        u = select(ZERO, ONE, m > ZERO);
        mean = fmax(m, ZERO);
    }
    /* (a light at the shaded point adds nothing, as in point_light_at) */
    const realv att =
        select(ZERO, attenuation(d2, inv_d, rec[LIGHT_INV_RADIUS], p->d_min2), d2 > ZERO);
    light_terms_t w;
    w.wd = att * (mean * inv_d);
    const v3 l = {t.x * inv_d, t.y * inv_d, t.z * inv_d};
    const lobe_arg_t a = specular_lobe_arg(p->n, l, p->v, m * inv_d);
    w.gain = att * u * a.gate;
    w.cos = a.cos;
    return w;
}
ML_INLINE void spread_weights(__global const real *rec, __global const real *ext,
                              const surface_t *p, const normal_quad_t *q, const int steps,
                              realv *wd, realv *ws)
{
    const light_terms_t w = spread_terms(rec, ext, p, q, steps);
    *wd = w.wd;
    *ws = terms_specular(&w, p);
}

#if LIGHT_MIXTURE
/* The weights (wd, ws) of a windowed record with its mixture row `mix` (layout.h
 * MIXTURE_*; mixture_terms: as sample_terms): the point light at the record's position
 * whose window is
 *     (1 - f) W2(d, r_a, kappa_a) + f W2(d, r_b, kappa_b),
 * W2 = window_second_order (terms.h), in both weights: the node's lights' window at its
 * centroid taken at two of their radii (f = 1/2: a quadrature of their log radii,
 * methods/virtual_lights.py radius_points), to second order in the spread of the node's
 * lights (mixture_reference.py mixture_weights is its twin). */
ML_INLINE light_terms_t mixture_terms(__global const real *rec, __global const real *mix,
                                      const surface_t *p, const int steps)
{
    const v3 t = {rec[LIGHT_X] - p->x.x, rec[LIGHT_Y] - p->x.y, rec[LIGHT_Z] - p->x.z};
    realv d2, inv_d;
    light_sample_t s = point_direction(t, p, steps, &d2, &inv_d);
    const realv wa = window_second_order(d2, rec[LIGHT_INV_RADIUS], mix[MIXTURE_CURVATURE_A]);
    const realv wb = window_second_order(d2, mix[MIXTURE_INV_RADIUS_B], mix[MIXTURE_CURVATURE_B]);
    const realv window = wa + mix[MIXTURE_FRACTION_B] * (wb - wa);
    s.att = window * attenuation_inverse_square(d2, inv_d, p->d_min2);
    return sample_terms(&s, p);
}
ML_INLINE void mixture_weights(__global const real *rec, __global const real *mix,
                               const surface_t *p, const int steps, realv *wd, realv *ws)
{
    const light_terms_t w = mixture_terms(rec, mix, p, steps);
    *wd = w.wd;
    *ws = terms_specular(&w, p);
}
#endif

#endif
