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
 * Per light, the loop takes every term but the specular lobe's power (diffuse_sums); the
 * powers of up to LOBE_BLOCK lights are taken after it (specular_sums), in a loop that
 * keeps little else in registers.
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

/* The terms (lights.h) of lights [c0, c1) of `kind` at the lanes: their diffuse weights
 * summed into (dr, dg, db) per channel, their specular terms that are not gated off at
 * every lane kept in lobe_cos, lobe_gain, lobe_row [0 .. *n) for specular_sums. Lights
 * are indexed through light_index for LIST_KIND in LIGHT_LIST builds. */
ML_INLINE void diffuse_sums(const int kind, __global const real *lights,
                            __global const real *light_spread,
                            __global const real *light_mixture, const int c0, const int c1,
                            __global const int *light_index, const surface_t *p,
                            const normal_quad_t *q, realv *dr, realv *dg, realv *db,
                            realv *lobe_cos, realv *lobe_gain, int *lobe_row, int *n)
{
    const int listed = LIGHT_LIST && kind == LIST_KIND;
    for (int i = c0; i < c1; ++i) {
        int row = listed ? light_index[i] : i;
        /* (LIGHT_SPREAD: a listed row < 0 is ~row, to be shaded with its spread) */
        const int spread = LIGHT_SPREAD && row < 0;
        row = spread ? ~row : row;
        __global const real *rec = lights + row * LIGHT_RECORD_STRIDE;
        __global const real *ext = light_spread + row * SPREAD_ROW;
        __global const real *mix = light_mixture + row * MIXTURE_STRIDE;
        if (listed && !point_reaches(rec, ext, mix, p, spread))
            continue;
        light_terms_t w;
#if LIGHT_MIXTURE
        if (listed) {
            w = mixture_terms(rec, mix, p, DISTANCE_STEPS);
        } else
#endif
#if LIGHT_SPREAD
        if (kind == LIGHT_KIND_POINT && spread) {
            w = spread_terms(rec, ext, p, q, DISTANCE_STEPS);
        } else
#endif
        {
            const light_sample_t s = record_sample(kind, rec, p, DISTANCE_STEPS);
            w = sample_terms(&s, p);
        }
        *dr += w.wd * rec[LIGHT_R];
        *dg += w.wd * rec[LIGHT_G];
        *db += w.wd * rec[LIGHT_B];
#if SPECULAR != SPECULAR_NONE
        lobe_cos[*n] = w.cos;
        lobe_gain[*n] = w.gain;
        lobe_row[*n] = row;
        *n += any_lane(w.gain > ZERO);
#endif
    }
}

/* The specular weights ws = gain * max(0, cos)^s of diffuse_sums' kept terms, summed
 * into (sr, sg, sb) per channel in their lights' order. */
ML_INLINE void specular_sums(__global const real *lights, const realv *lobe_cos,
                             const realv *lobe_gain, const int *lobe_row, const int n,
                             const surface_t *p, realv *sr, realv *sg, realv *sb)
{
    for (int k = 0; k < n; ++k) {
        const realv ws = lobe_gain[k] * planned_power(lobe_cos[k], &p->power);
        __global const real *rec = lights + lobe_row[k] * LIGHT_RECORD_STRIDE;
        *sr += ws * rec[LIGHT_R];
        *sg += ws * rec[LIGHT_G];
        *sb += ws * rec[LIGHT_B];
    }
}

/* Lights of a block whose specular powers are taken together (specular_sums), after the
 * loop over their other terms (diffuse_sums). With the power inside that loop, PoCL's
 * build called it out of line and every live vector spilled around the call (inlined
 * there, it ran slower still). Measured (glossy family, seed 1400, 1920x1080, two
 * interleaved rounds), with the power plan of terms.h: brute force with 1000 lights 0.52 /
 * 0.65 -> 0.69 / 0.87 G pixel-lights/s; lightcuts' list pass at 1e5 lights 3.18 / 2.57 s
 * -> 2.13 / 1.86 s; the same images, bit for bit. */
#ifndef LOBE_BLOCK
#define LOBE_BLOCK 32
#endif

/* Sum lights [first, first + count) of `kind` (a constant where it is called, so each
 * kind's loop is compiled apart) into t, in blocks of SUM_BLOCK, each in chunks of
 * LOBE_BLOCK: the chunk's diffuse terms, then its specular powers. Per light, its weights
 * (lights.h) are accumulated per channel: the material colours Cd, Cs are constant over
 * lights, so they multiply the block sums once (sum I*wd and sum I*ws), not every light;
 * each sum adds its lights in their order. */
ML_INLINE void sum_lights(const int kind, __global const real *lights,
                          __global const real *light_spread,
                          __global const real *light_mixture, const int first,
                          const int count, __global const int *light_index,
                          const surface_t *p, sums_t *t)
{
    normal_quad_t q; /* (LIGHT_SPREAD's, once per work-item) */
#if LIGHT_SPREAD
    q = normal_quad(p);
#endif
    realv lobe_cos[LOBE_BLOCK], lobe_gain[LOBE_BLOCK];
    int lobe_row[LOBE_BLOCK];
    for (int b0 = first; b0 < first + count; b0 += SUM_BLOCK) {
        const int b1 = min(b0 + SUM_BLOCK, first + count);
        realv dr = ZERO, dg = ZERO, db = ZERO, sr = ZERO, sg = ZERO, sb = ZERO;
        for (int c0 = b0; c0 < b1; c0 += LOBE_BLOCK) {
            int n = 0;
            diffuse_sums(kind, lights, light_spread, light_mixture, c0, min(c0 + LOBE_BLOCK, b1),
                         light_index, p, &q, &dr, &dg, &db, lobe_cos, lobe_gain, lobe_row,
                         &n);
#if SPECULAR != SPECULAR_NONE
            specular_sums(lights, lobe_cos, lobe_gain, lobe_row, n, p, &sr, &sg, &sb);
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
