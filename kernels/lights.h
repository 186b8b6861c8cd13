/* The one light evaluation: each light kind gives, at a work-item's VEC shaded points, a
 * light_sample_t (direction L, N.L, attenuation); diffuse_weight and specular_weight turn
 * any sample into the model's unit-radiance weights (conventions.py):
 *     wd = att * max(0, N.L),   ws = att * [N.L > 0] * lobe,
 * so a light of radiance I*C adds I*C * (Cd * wd + Cs * ws). Brute force (brute.cl) and
 * every light-tree kernel (lighttree.h, for leaves and node representatives) evaluate
 * lights only through these.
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

/* Light records: LIGHT_STRIDE reals, LIGHT_SPLIT_STRIDE with the low parts (layout.h). */
#if POSITION_SPLIT
#define LIGHT_RECORD_STRIDE LIGHT_SPLIT_STRIDE
#else
#define LIGHT_RECORD_STRIDE LIGHT_STRIDE
#endif

/* Point light at t = light - x from the lanes, with 1/radius inv_r; 1/d from fast_rsqrt
 * with `steps` Newton steps (real.h). A light exactly at the shaded point has no direction
 * and adds nothing: its N.L is forced to 0, which zeroes both weights (select, not
 * multiply: the NaNs of 0 * inf stay out). */
ML_INLINE light_sample_t point_light_at(const v3 t, const real inv_r, const surface_t *p,
                                        const int steps)
{
    light_sample_t s;
    realv d2 = dot3(t, t);
    realv inv_d = fast_rsqrt(d2, steps);
    s.l.x = t.x * inv_d;
    s.l.y = t.y * inv_d;
    s.l.z = t.z * inv_d;
    s.n_dot_l = select(ZERO, dot3(p->n, s.l), d2 > ZERO);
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

/* The kind code of a light record. */
ML_INLINE int record_kind(__global const real *rec) { return (int)rec[LIGHT_KIND]; }

/* wd = att * max(0, N.L). */
ML_INLINE realv diffuse_weight(const light_sample_t *s)
{
    return s->att * diffuse_lambert(s->n_dot_l);
}

/* ws = att * [N.L > 0] * lobe (the lobe selected by -D SPECULAR; 0 for SPECULAR_NONE). */
ML_INLINE realv specular_weight(const light_sample_t *s, const surface_t *p)
{
#if SPECULAR == SPECULAR_NONE
    return ZERO;
#else
    return s->att * specular(p->n, s->l, p->v, s->n_dot_l, p->s);
#endif
}

#endif
