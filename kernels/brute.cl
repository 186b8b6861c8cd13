/* Brute force: every light for every pixel. One work-item shades VEC pixels as one vector
 * over SoA planes (PoCL does not vectorize a work-item's light loop by itself).
 *
 * Options (-D): VEC, REAL_DOUBLE, ATTENUATION, SPECULAR, SPEC_POWER, SHININESS_FRACTION
 * (codes in layout.h and terms.h), SUM_COMPENSATED, LIGHT_KINDS_USED (lights.h), LIGHT_LIST,
 * DISTANCE_STEPS, POSITION_SPLIT (surface.h: 6 position planes, split light records),
 * LIGHT_SPREAD (lights.h: listed point records shaded with their spread, spread_weights,
 * take its fields from light_spread, row for row), LIGHT_MIXTURE (lights.h: listed windowed
 * records shaded with their window mixture, mixture_weights, from light_mixture's rows).
 *
 * Lights are one array of LIGHT_STRIDE records sorted by kind; one launch sums lights
 * [first, first + count) of each kind k, with (first, count) = light_ranges[2k], [2k + 1],
 * each kind in a loop of its own (the kind is a compile-time constant there). The first
 * launch (accumulate = 0) writes ambient + sum; later ones add their sum to what is there.
 *
 * LIGHT_LIST = 1 (tiled / clustered culling, shared lightcuts): work-item g shades the
 * pixels of list workitem_list[g], whose lights of kind LIST_KIND (point lights: the ones
 * with finite reach) are lights[light_index[first .. first + count)] with (first, count) =
 * list_offsets[2 list], list_offsets[2 list + 1]; that kind's light_ranges entry is
 * ignored. Other kinds are never culled.
 *
 * Summation: per pixel, lights are summed naively in blocks of SUM_BLOCK; with
 * SUM_COMPENSATED the block sums are added Kahan-style (Kahan 1965) into the running
 * total, and across launches into `out` with its compensation plane `comp` (the host
 * subtracts comp at the end). The error then grows with SUM_BLOCK, not with the light count.
 * Kahan needs the compiler not to reassociate: never build this with -cl-fast-relaxed-math. */
#include "layout.h"
#include "lights.h"
#include "real.h"
#include "surface.h"
#include "terms.h"

#ifndef ATTENUATION
#define ATTENUATION ATTENUATION_NONE
#endif
#ifndef SPECULAR
#define SPECULAR SPECULAR_BLINN_PHONG
#endif
#ifndef SUM_COMPENSATED
#define SUM_COMPENSATED 1
#endif
#ifndef SUM_BLOCK
#define SUM_BLOCK 64
#endif
#ifndef LIGHT_LIST
#define LIGHT_LIST 0
#endif
#define LIST_KIND LIGHT_KIND_POINT

/* A pixel's running sums (VEC lanes): the total and its Kahan compensation, per channel. */
typedef struct {
    realv r, g, b, cr, cg, cb;
} sums_t;

/* Add one block's sum into the totals: a Kahan step (real.h), or a plain sum. */
ML_INLINE void add_block(sums_t *t, const realv r, const realv g, const realv b)
{
#if SUM_COMPENSATED
    KAHAN(t->r, t->cr, r);
    KAHAN(t->g, t->cg, g);
    KAHAN(t->b, t->cb, b);
#else
    t->r += r;
    t->g += g;
    t->b += b;
#endif
}

/* Sum lights [first, first + count) of `kind` (a constant where it is called, so each
 * kind's loop is compiled apart) into t, in blocks of SUM_BLOCK. Lights are indexed
 * through light_index for LIST_KIND in LIGHT_LIST builds. Per light, its weights
 * (lights.h) are accumulated per channel: the material colours Cd, Cs are constant over
 * lights, so they multiply the block sums once (sum I*wd and sum I*ws), not every light. */
ML_INLINE void sum_lights(const int kind, __global const real *lights,
                          __global const real *light_spread,
                          __global const real *light_mixture, const int first,
                          const int count, __global const int *light_index,
                          const surface_t *p, sums_t *t)
{
    const int listed = LIGHT_LIST && kind == LIST_KIND;
#if LIGHT_SPREAD
    const normal_quad_t q = normal_quad(p);
#endif
    for (int b0 = first; b0 < first + count; b0 += SUM_BLOCK) {
        const int b1 = min(b0 + SUM_BLOCK, first + count);
        realv dr = ZERO, dg = ZERO, db = ZERO, sr = ZERO, sg = ZERO, sb = ZERO;
        for (int i = b0; i < b1; ++i) {
            int row = listed ? light_index[i] : i;
            /* (LIGHT_SPREAD: a listed row < 0 is ~row, to be shaded with its spread) */
            const int spread = LIGHT_SPREAD && row < 0;
            row = spread ? ~row : row;
            __global const real *rec = lights + row * LIGHT_RECORD_STRIDE;
            __global const real *ext = light_spread + row * SPREAD_ROW;
            __global const real *mix = light_mixture + row * MIXTURE_STRIDE;
            if (listed && !point_reaches(rec, ext, mix, p, spread))
                continue;
            realv wd, ws;
#if LIGHT_MIXTURE
            if (listed) {
                mixture_weights(rec, mix, p, DISTANCE_STEPS, &wd, &ws);
            } else
#endif
#if LIGHT_SPREAD
            if (kind == LIGHT_KIND_POINT && spread) {
                spread_weights(rec, ext, p, &q, DISTANCE_STEPS, &wd, &ws);
            } else
#endif
            {
                const light_sample_t s = record_sample(kind, rec, p, DISTANCE_STEPS);
                wd = diffuse_weight(&s);
                ws = specular_weight(&s, p);
            }
            dr += wd * rec[LIGHT_R];
            dg += wd * rec[LIGHT_G];
            db += wd * rec[LIGHT_B];
#if SPECULAR != SPECULAR_NONE
            sr += ws * rec[LIGHT_R];
            sg += ws * rec[LIGHT_G];
            sb += ws * rec[LIGHT_B];
#endif
        }
        add_block(t, p->cd_r * dr + p->cs_r * sr, p->cd_g * dg + p->cs_g * sg,
                  p->cd_b * db + p->cs_b * sb);
    }
}

/* The lights of `kind` in this launch's range (light_ranges), or, for LIST_KIND in a
 * LIGHT_LIST build, in this work-item's list, into t. */
ML_INLINE void sum_kind(const int kind, __global const real *lights,
                        __global const real *light_spread,
                        __global const real *light_mixture,
                        __global const int *light_ranges, __global const int *light_index,
                        __global const int *list_offsets, __global const int *workitem_list,
                        const surface_t *p, sums_t *t)
{
    if (!HAS_KIND(kind))
        return;
    int first = light_ranges[2 * kind], count = light_ranges[2 * kind + 1];
    if (LIGHT_LIST && kind == LIST_KIND) {
        const int list = workitem_list[get_global_id(0)];
        first = list_offsets[2 * list];
        count = list_offsets[2 * list + 1];
    }
    sum_lights(kind, lights, light_spread, light_mixture, first, count, light_index, p, t);
}

__kernel void shade_brute(__global const real *restrict position, /* 3 (6) planes, eye-relative */
                          __global const real *restrict normal,   /* 3 planes, unit or zero */
                          __global const int *restrict material_id,
                          __global const real *restrict materials,
                          __global const real *restrict lights, /* sorted by kind */
                          __global const int *restrict light_ranges, /* (first, count) per kind */
                          const real d_min2, const real bg_r, const real bg_g,
                          const real bg_b, const int accumulate, const int plane_stride,
                          __global real *restrict out,  /* 3 planes */
                          __global real *restrict comp, /* 3 planes: Kahan compensation */
                          __global const int *restrict light_index,
                          __global const int *restrict list_offsets,
                          __global const int *restrict workitem_list,
                          __global const real *restrict light_spread, /* LIGHT_SPREAD */
                          __global const real *restrict light_mixture) /* LIGHT_MIXTURE */
{
    const int base = (int)get_global_id(0) * VEC;

    /* A work-item whose pixels are all background only writes the background. */
    if (!any_foreground(material_id, base)) {
        if (!accumulate) {
            VSTORE((realv)(bg_r), 0, out + base);
            VSTORE((realv)(bg_g), 0, out + plane_stride + base);
            VSTORE((realv)(bg_b), 0, out + 2 * plane_stride + base);
#if SUM_COMPENSATED
            VSTORE(ZERO, 0, comp + base);
            VSTORE(ZERO, 0, comp + plane_stride + base);
            VSTORE(ZERO, 0, comp + 2 * plane_stride + base);
#endif
        }
        return;
    }

    int ids[VEC];
    const surface_t p =
        load_surface(position, normal, material_id, materials, plane_stride, base, d_min2, ids);

    /* Running sums start from what earlier launches left (or the ambient term). */
    sums_t t;
    t.cr = t.cg = t.cb = ZERO;
    if (accumulate) {
        t.r = VLOAD(0, out + base);
        t.g = VLOAD(0, out + plane_stride + base);
        t.b = VLOAD(0, out + 2 * plane_stride + base);
#if SUM_COMPENSATED
        t.cr = VLOAD(0, comp + base);
        t.cg = VLOAD(0, comp + plane_stride + base);
        t.cb = VLOAD(0, comp + 2 * plane_stride + base);
#endif
    } else {
        t.r = p.amb_r;
        t.g = p.amb_g;
        t.b = p.amb_b;
    }

#define SUM_KIND(kind)                                                                     \
    sum_kind(kind, lights, light_spread, light_mixture, light_ranges, light_index, list_offsets, \
             workitem_list, &p, &t);
    FOR_EACH_LIGHT_KIND(SUM_KIND)

    /* Background lanes keep the background colour (and zero compensation). */
    store_surface(out, base, plane_stride, ids, t.r, t.g, t.b, bg_r, bg_g, bg_b);
#if SUM_COMPENSATED
    store_surface(comp, base, plane_stride, ids, t.cr, t.cg, t.cb, 0, 0, 0);
#endif
}
