/* Brute force: every light for every pixel. One work-item shades VEC pixels as one vector
 * over SoA planes (PoCL does not vectorize a work-item's light loop by itself).
 *
 * Options (-D): VEC, REAL_DOUBLE, ATTENUATION, SPECULAR, SPEC_POWER (codes in layout.h and
 * terms.h), SUM_COMPENSATED, HAS_POINT, HAS_DIRECTIONAL, LIGHT_LIST.
 *
 * LIGHT_LIST = 1 (tiled / clustered culling, shared lightcuts): work-item g shades the
 * pixels of list workitem_list[g], whose point lights are light_index[first .. first +
 * count) with (first, count) = list_offsets[2 list], list_offsets[2 list + 1]; first_point
 * / n_point are ignored. Directional lights are never culled.
 *
 * Lights come in two arrays, point and directional, each a run of LIGHT_STRIDE records;
 * one launch sums lights [first, first + count) of each. The first launch (accumulate = 0)
 * writes ambient + sum; later ones add their sum to what is there.
 *
 * Summation: per pixel, lights are summed naively in blocks of SUM_BLOCK; with
 * SUM_COMPENSATED the block sums are added Kahan-style (Kahan 1965) into the running
 * total, and across launches into `out` with its compensation plane `comp` (the host
 * subtracts comp at the end). The error then grows with SUM_BLOCK, not with the light count.
 * Kahan needs the compiler not to reassociate: never build this with -cl-fast-relaxed-math. */
#include "layout.h"
#include "material.h"
#include "real.h"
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
#ifndef HAS_POINT
#define HAS_POINT 1
#endif
#ifndef HAS_DIRECTIONAL
#define HAS_DIRECTIONAL 1
#endif
#ifndef LIGHT_LIST
#define LIGHT_LIST 0
#endif
#if LIGHT_LIST
#define POINT_INDEX(i) light_index[i]
#else
#define POINT_INDEX(i) (i)
#endif
#define SAME_INDEX(i) (i)

/* Block sums into the totals: a Kahan step (real.h), or a plain sum. */
#if SUM_COMPENSATED
#define KAHAN_ADD(sum, c, term) KAHAN(sum, c, term)
#else
#define KAHAN_ADD(sum, c, term) ((sum) += (term))
#endif

/* Per-light diffuse and specular weights, accumulated per channel: the material colours
 * Cd, Cs are constant over lights, so they multiply the block sums once (Σ I·att·diff and
 * Σ I·att·spec), not every light. */
#define ADD_LIGHT(rec, att)                                                                \
    do {                                                                                   \
        realv wd = (att) * diffuse_lambert(n_dot_l);                                       \
        dr += wd * (rec)[LIGHT_R];                                                         \
        dg += wd * (rec)[LIGHT_G];                                                         \
        db += wd * (rec)[LIGHT_B];                                                         \
        ADD_SPECULAR(rec, att);                                                            \
    } while (0)
#if SPECULAR != SPECULAR_NONE
#define ADD_SPECULAR(rec, att)                                                             \
    do {                                                                                   \
        realv ws = (att) * specular(n, l, v, n_dot_l, shininess);                          \
        sr += ws * (rec)[LIGHT_R];                                                         \
        sg += ws * (rec)[LIGHT_G];                                                         \
        sb += ws * (rec)[LIGHT_B];                                                         \
    } while (0)
#else
#define ADD_SPECULAR(rec, att) ((void)0)
#endif

/* Contribution of one point light (record rec) at the VEC pixels. A light exactly at the
 * shaded point has no direction and adds nothing: its n_dot_l is forced to 0, which zeroes
 * both terms (select, not multiply: the NaNs of 0 * inf stay out). */
#define ADD_POINT_LIGHT(rec)                                                               \
    do {                                                                                   \
        v3 to_light = {(rec)[LIGHT_X] - x.x, (rec)[LIGHT_Y] - x.y, (rec)[LIGHT_Z] - x.z};  \
        realv d2 = dot3(to_light, to_light);                                               \
        realv inv_d = fast_rsqrt(d2, DISTANCE_STEPS);                                      \
        v3 l = {to_light.x * inv_d, to_light.y * inv_d, to_light.z * inv_d};               \
        realv n_dot_l = select(ZERO, dot3(n, l), d2 > ZERO);                               \
        realv att = attenuation(d2, inv_d, (rec)[LIGHT_INV_RADIUS], d_min2);               \
        ADD_LIGHT(rec, att);                                                               \
    } while (0)

#define ADD_DIRECTIONAL_LIGHT(rec)                                                         \
    do {                                                                                   \
        v3 l = {(realv)((rec)[LIGHT_X]), (realv)((rec)[LIGHT_Y]), (realv)((rec)[LIGHT_Z])}; \
        realv n_dot_l = dot3(n, l);                                                        \
        ADD_LIGHT(rec, ONE);                                                               \
    } while (0)

/* Sum lights INDEX(first .. first + count) of `lights` with ADD(rec), in blocks of
 * SUM_BLOCK whose sums go into the totals through KAHAN_ADD. */
#define SUM_LIGHTS(lights, first, count, INDEX, ADD)                                       \
    for (int b0 = (first); b0 < (first) + (count); b0 += SUM_BLOCK) {                      \
        const int b1 = min(b0 + SUM_BLOCK, (first) + (count));                             \
        realv dr = ZERO, dg = ZERO, db = ZERO, sr = ZERO, sg = ZERO, sb = ZERO;            \
        for (int i = b0; i < b1; ++i) {                                                    \
            __global const real *rec = (lights) + INDEX(i) * LIGHT_STRIDE;                 \
            ADD(rec);                                                                      \
        }                                                                                  \
        KAHAN_ADD(tot_r, c_r, cd_r * dr + cs_r * sr);                                      \
        KAHAN_ADD(tot_g, c_g, cd_g * dg + cs_g * sg);                                      \
        KAHAN_ADD(tot_b, c_b, cd_b * db + cs_b * sb);                                      \
    }

__kernel void shade_brute(__global const real *restrict position, /* 3 planes, eye-relative */
                          __global const real *restrict normal,   /* 3 planes, unit or zero */
                          __global const int *restrict material_id,
                          __global const real *restrict materials,
                          __global const real *restrict point_lights, const int first_point,
                          const int n_point, __global const real *restrict dir_lights,
                          const int first_dir, const int n_dir, const real d_min2,
                          const real bg_r, const real bg_g, const real bg_b,
                          const int accumulate, const int plane_stride,
                          __global real *restrict out,  /* 3 planes */
                          __global real *restrict comp, /* 3 planes: Kahan compensation */
                          __global const int *restrict light_index,
                          __global const int *restrict list_offsets,
                          __global const int *restrict workitem_list)
{
    const int base = (int)get_global_id(0) * VEC;

    /* A work-item whose pixels are all background only writes the background. */
    int any_foreground = 0;
    for (int k = 0; k < VEC; ++k)
        any_foreground |= material_id[base + k] >= 0;
    if (!any_foreground) {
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

    /* Gather each lane's material once; background lanes use material 0 and are
     * overwritten at the end. */
    int ids[VEC];
    MATERIAL_LANES;
    for (int k = 0; k < VEC; ++k) {
        int id = material_id[base + k];
        ids[k] = id;
        LOAD_MATERIAL_LANE(materials, k, id);
    }
    const realv cd_r = VLOAD(0, d_r), cd_g = VLOAD(0, d_g), cd_b = VLOAD(0, d_b);
    const realv cs_r = VLOAD(0, s_r), cs_g = VLOAD(0, s_g), cs_b = VLOAD(0, s_b);
    const realv shininess = VLOAD(0, s_exp);

    const v3 x = {VLOAD(0, position + base), VLOAD(0, position + plane_stride + base),
                  VLOAD(0, position + 2 * plane_stride + base)};
    const v3 n = {VLOAD(0, normal + base), VLOAD(0, normal + plane_stride + base),
                  VLOAD(0, normal + 2 * plane_stride + base)};
    /* V = normalize(eye - x) with the eye at the origin; x = 0 (pixel at the eye) gives
     * rsqrt(0) = inf, guarded to V = 0. */
    const realv x2 = dot3(x, x);
    const realv inv_x = select(ZERO, rsqrt(x2), x2 > ZERO);
    const v3 v = {-x.x * inv_x, -x.y * inv_x, -x.z * inv_x};

    /* Running totals start from what earlier launches left (or the ambient term). */
    realv tot_r, tot_g, tot_b, c_r = ZERO, c_g = ZERO, c_b = ZERO;
    if (accumulate) {
        tot_r = VLOAD(0, out + base);
        tot_g = VLOAD(0, out + plane_stride + base);
        tot_b = VLOAD(0, out + 2 * plane_stride + base);
#if SUM_COMPENSATED
        c_r = VLOAD(0, comp + base);
        c_g = VLOAD(0, comp + plane_stride + base);
        c_b = VLOAD(0, comp + 2 * plane_stride + base);
#endif
    } else {
        tot_r = VLOAD(0, a_r);
        tot_g = VLOAD(0, a_g);
        tot_b = VLOAD(0, a_b);
    }

#if HAS_POINT
#if LIGHT_LIST
    const int list = workitem_list[get_global_id(0)];
    const int list_first = list_offsets[2 * list], list_count = list_offsets[2 * list + 1];
    SUM_LIGHTS(point_lights, list_first, list_count, POINT_INDEX, ADD_POINT_LIGHT)
#else
    SUM_LIGHTS(point_lights, first_point, n_point, POINT_INDEX, ADD_POINT_LIGHT)
#endif
#endif
#if HAS_DIRECTIONAL
    SUM_LIGHTS(dir_lights, first_dir, n_dir, SAME_INDEX, ADD_DIRECTIONAL_LIGHT)
#endif

    /* Background lanes keep the background colour (and zero compensation). */
    real bg[3] = {bg_r, bg_g, bg_b};
    realv totals[3] = {tot_r, tot_g, tot_b}, comps[3] = {c_r, c_g, c_b};
    for (int ch = 0; ch < 3; ++ch) {
        real t[VEC], c[VEC];
        VSTORE(totals[ch], 0, t);
        VSTORE(comps[ch], 0, c);
        for (int k = 0; k < VEC; ++k) {
            if (ids[k] < 0) {
                t[k] = bg[ch];
                c[k] = 0;
            }
        }
        VSTORE(VLOAD(0, t), 0, out + ch * plane_stride + base);
#if SUM_COMPENSATED
        VSTORE(VLOAD(0, c), 0, comp + ch * plane_stride + base);
#endif
    }
}
