/* The shaded points of one work-item: VEC lanes (pixels) loaded from the SoA G-buffer
 * planes with their materials into one surface_t, and their colours stored back. Shared by
 * every shading kernel (brute.cl, lightcuts.cl, stochastic.cl). */
#ifndef MANYLIGHTS_SURFACE_H
#define MANYLIGHTS_SURFACE_H

#include "layout.h"
#include "real.h"
#include "terms.h"

/* -D POSITION_SPLIT=1 (brute force only, kernel_config.py): positions come as high + low
 * parts (6 position planes, layout.h), x_lo holds the low parts, and point lights subtract
 * hi and lo parts apart (lights.h), so p - x is exact wherever p and x are close. */
#ifndef POSITION_SPLIT
#define POSITION_SPLIT 0
#endif

/* VEC shaded points and their materials (layout.h material records). */
typedef struct {
    v3 x, n, v;                         /* eye-relative positions, unit (or zero) normals, V */
#if POSITION_SPLIT
    v3 x_lo;                            /* low parts of the positions: x + x_lo */
#endif
    realv cd_r, cd_g, cd_b, cs_r, cs_g, cs_b, s; /* Cd, Cs, shininess */
    power_plan_t power;                 /* s taken apart for the powers (terms.h) */
    realv amb_r, amb_g, amb_b;          /* the ambient term Ca * A */
    realv active;                       /* 1 on lanes with a material and a non-zero normal */
    int any_active;
    real d_min2;                        /* the distance clamp d_min^2 */
} surface_t;

/* 1 if any lane of base .. base + VEC has a material (a pixel to shade). */
ML_INLINE int any_foreground(__global const int *material_id, const int base)
{
    int any = 0;
    for (int k = 0; k < VEC; ++k)
        any |= material_id[base + k] >= 0;
    return any;
}

/* Lanes base .. base + VEC of the planes (position, normal: 3 planes of plane_stride each),
 * with their materials; ids[k] gets lane k's material id (-1: background, which reads
 * material 0 and is overwritten by store_surface). V = normalize(eye - x) with the eye at
 * the origin; x = 0 (a pixel at the eye) gives rsqrt(0) = inf, guarded to V = 0. */
ML_INLINE surface_t load_surface(__global const real *position, __global const real *normal,
                                 __global const int *material_id,
                                 __global const real *materials, const int plane_stride,
                                 const int base, const real d_min2, int *ids)
{
    real m[MATERIAL_SHININESS + 1][VEC], act[VEC];
    int any_active = 0;
    for (int k = 0; k < VEC; ++k) {
        const int id = material_id[base + k];
        ids[k] = id;
        __global const real *rec = materials + (id < 0 ? 0 : id) * MATERIAL_STRIDE;
        for (int f = 0; f <= MATERIAL_SHININESS; ++f)
            m[f][k] = rec[f];
        const real nx = normal[base + k], ny = normal[plane_stride + base + k],
                   nz = normal[2 * plane_stride + base + k];
        const int on = id >= 0 && (nx != 0 || ny != 0 || nz != 0);
        act[k] = on ? 1 : 0;
        any_active |= on;
    }
    /* Inactive lanes (N = 0: every light's terms are gated off there) take an active
     * lane's shininess, so that a work-item of one material shares one exponent with its
     * background and padding lanes (power_plan's scalar paths). */
    int first = 0;
    while (first < VEC - 1 && act[first] == 0)
        ++first;
    for (int k = 0; k < VEC; ++k)
        m[MATERIAL_SHININESS][k] = act[k] != 0 ? m[MATERIAL_SHININESS][k]
                                               : m[MATERIAL_SHININESS][first];
    surface_t p;
    p.amb_r = VLOAD(0, m[MATERIAL_AMBIENT_R]);
    p.amb_g = VLOAD(0, m[MATERIAL_AMBIENT_G]);
    p.amb_b = VLOAD(0, m[MATERIAL_AMBIENT_B]);
    p.cd_r = VLOAD(0, m[MATERIAL_DIFFUSE_R]);
    p.cd_g = VLOAD(0, m[MATERIAL_DIFFUSE_G]);
    p.cd_b = VLOAD(0, m[MATERIAL_DIFFUSE_B]);
    p.cs_r = VLOAD(0, m[MATERIAL_SPECULAR_R]);
    p.cs_g = VLOAD(0, m[MATERIAL_SPECULAR_G]);
    p.cs_b = VLOAD(0, m[MATERIAL_SPECULAR_B]);
    p.s = VLOAD(0, m[MATERIAL_SHININESS]);
    p.power = power_plan(p.s);
    p.active = VLOAD(0, act);
    p.any_active = any_active;
    p.d_min2 = d_min2;
    p.x.x = VLOAD(0, position + base);
    p.x.y = VLOAD(0, position + plane_stride + base);
    p.x.z = VLOAD(0, position + 2 * plane_stride + base);
#if POSITION_SPLIT
    p.x_lo.x = VLOAD(0, position + 3 * plane_stride + base);
    p.x_lo.y = VLOAD(0, position + 4 * plane_stride + base);
    p.x_lo.z = VLOAD(0, position + 5 * plane_stride + base);
#endif
    p.n.x = VLOAD(0, normal + base);
    p.n.y = VLOAD(0, normal + plane_stride + base);
    p.n.z = VLOAD(0, normal + 2 * plane_stride + base);
    const realv x2 = dot3(p.x, p.x);
    const realv inv_x = select(ZERO, rsqrt(x2), x2 > ZERO);
    p.v.x = -p.x.x * inv_x;
    p.v.y = -p.x.y * inv_x;
    p.v.z = -p.x.z * inv_x;
    return p;
}

/* Store plane values v (one channel) at lanes base.., `fill` on background lanes. */
ML_INLINE void store_channel(__global real *plane, const int base, const int *ids,
                             const realv v, const real fill)
{
    real t[VEC];
    VSTORE(v, 0, t);
    for (int k = 0; k < VEC; ++k)
        if (ids[k] < 0)
            t[k] = fill;
    VSTORE(VLOAD(0, t), 0, plane + base);
}

/* Store colours (r, g, b) at lanes base.., the background on background lanes. */
ML_INLINE void store_surface(__global real *out, const int base, const int plane_stride,
                             const int *ids, const realv r, const realv g, const realv b,
                             const real bg_r, const real bg_g, const real bg_b)
{
    store_channel(out, base, ids, r, bg_r);
    store_channel(out + plane_stride, base, ids, g, bg_g);
    store_channel(out + 2 * plane_stride, base, ids, b, bg_b);
}

#endif
