/* Brute force: every light for every pixel. One work-item shades VEC pixels as one vector
 * over SoA planes (PoCL does not vectorize a work-item's light loop by itself).
 *
 * Options (-D): VEC, REAL_DOUBLE, ATTENUATION, SPECULAR (codes in layout.h).
 * Lights come in two arrays, point and directional, each a run of LIGHT_STRIDE records;
 * one launch sums lights [first, first + count) of each and either writes
 * ambient + sum (accumulate = 0) or adds the sum to what is there (accumulate = 1). */
#include "layout.h"
#include "real.h"
#include "terms.h"

#ifndef ATTENUATION
#define ATTENUATION ATTENUATION_NONE
#endif
#ifndef SPECULAR
#define SPECULAR SPECULAR_BLINN_PHONG
#endif

/* Contribution of one light with unit direction l (n_dot_l already forced to 0 where the
 * light has no direction) and per-pixel weight att: att * (Cd*diffuse + Cs*specular). */
#define ACCUMULATE_LIGHT(rec, att)                                                       \
    do {                                                                                 \
        realv diff = diffuse_lambert(n_dot_l);                                           \
        realv spec = specular(n, l, v, n_dot_l, shininess);                              \
        realv wr = (att) * (rec)[LIGHT_R], wg = (att) * (rec)[LIGHT_G],                  \
              wb = (att) * (rec)[LIGHT_B];                                               \
        sum_r += wr * (cd_r * diff + cs_r * spec);                                       \
        sum_g += wg * (cd_g * diff + cs_g * spec);                                       \
        sum_b += wb * (cd_b * diff + cs_b * spec);                                       \
    } while (0)

__kernel void shade_brute(__global const real *restrict position, /* 3 planes, eye-relative */
                          __global const real *restrict normal,   /* 3 planes, unit or zero */
                          __global const int *restrict material_id,
                          __global const real *restrict materials,
                          __global const real *restrict point_lights, const int first_point,
                          const int n_point, __global const real *restrict dir_lights,
                          const int first_dir, const int n_dir, const real d_min2,
                          const real bg_r, const real bg_g, const real bg_b,
                          const int accumulate, const int plane_stride,
                          __global real *restrict out /* 3 planes */)
{
    const int base = (int)get_global_id(0) * VEC;

    /* Gather each lane's material once; background lanes use material 0 and are
     * overwritten at the end. */
    int ids[VEC];
    real a_r[VEC], a_g[VEC], a_b[VEC], d_r[VEC], d_g[VEC], d_b[VEC];
    real s_r[VEC], s_g[VEC], s_b[VEC], s_exp[VEC];
    for (int k = 0; k < VEC; ++k) {
        int id = material_id[base + k];
        ids[k] = id;
        __global const real *m = materials + (id < 0 ? 0 : id) * MATERIAL_STRIDE;
        a_r[k] = m[MATERIAL_AMBIENT_R];
        a_g[k] = m[MATERIAL_AMBIENT_G];
        a_b[k] = m[MATERIAL_AMBIENT_B];
        d_r[k] = m[MATERIAL_DIFFUSE_R];
        d_g[k] = m[MATERIAL_DIFFUSE_G];
        d_b[k] = m[MATERIAL_DIFFUSE_B];
        s_r[k] = m[MATERIAL_SPECULAR_R];
        s_g[k] = m[MATERIAL_SPECULAR_G];
        s_b[k] = m[MATERIAL_SPECULAR_B];
        s_exp[k] = m[MATERIAL_SHININESS];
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

    realv sum_r = ZERO, sum_g = ZERO, sum_b = ZERO;

    for (int i = first_point; i < first_point + n_point; ++i) {
        __global const real *rec = point_lights + i * LIGHT_STRIDE;
        v3 to_light = {rec[LIGHT_X] - x.x, rec[LIGHT_Y] - x.y, rec[LIGHT_Z] - x.z};
        realv d2 = dot3(to_light, to_light);
        /* A light exactly at the shaded point has no direction and adds nothing: its
         * n_dot_l is forced to 0, which zeroes both terms (select, not multiply: the
         * NaNs of 0 * inf stay out). */
        realv inv_d = rsqrt(d2);
        v3 l = {to_light.x * inv_d, to_light.y * inv_d, to_light.z * inv_d};
        realv n_dot_l = select(ZERO, dot3(n, l), d2 > ZERO);
        realv att = attenuation(d2, rec[LIGHT_INV_RADIUS], d_min2);
        ACCUMULATE_LIGHT(rec, att);
    }
    for (int i = first_dir; i < first_dir + n_dir; ++i) {
        __global const real *rec = dir_lights + i * LIGHT_STRIDE;
        v3 l = {(realv)(rec[LIGHT_X]), (realv)(rec[LIGHT_Y]), (realv)(rec[LIGHT_Z])};
        realv n_dot_l = dot3(n, l);
        ACCUMULATE_LIGHT(rec, ONE);
    }

    real r[VEC], g[VEC], b[VEC];
    VSTORE(sum_r, 0, r);
    VSTORE(sum_g, 0, g);
    VSTORE(sum_b, 0, b);
    __global real *out_r = out + base, *out_g = out + plane_stride + base,
                  *out_b = out + 2 * plane_stride + base;
    for (int k = 0; k < VEC; ++k) {
        if (ids[k] < 0) {
            if (!accumulate) {
                out_r[k] = bg_r;
                out_g[k] = bg_g;
                out_b[k] = bg_b;
            }
        } else if (accumulate) {
            out_r[k] += r[k];
            out_g[k] += g[k];
            out_b[k] += b[k];
        } else {
            out_r[k] = a_r[k] + r[k];
            out_g[k] = a_g[k] + g[k];
            out_b[k] = a_b[k] + b[k];
        }
    }
}
