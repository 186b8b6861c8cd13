/* One work-item's tile of VEC lanes for the light-tree kernels (lightcuts.cl,
 * stochastic.cl): loading its shading points and writing its colours. */
#ifndef MANYLIGHTS_TILE_H
#define MANYLIGHTS_TILE_H

#include "lighttree.h"
#include "material.h"

/* Declares, for lanes base .. base + VEC of the SoA planes: int ids[VEC] (material ids,
 * -1 background), the per-lane materials (material.h MATERIAL_LANES: a_r .. for the
 * ambient term), shading_t p (points, normals, V, materials), realv active (1 on lanes
 * with a material and a non-zero normal, else 0) and int any_active. Needs position,
 * normal, material_id, materials, plane_stride and d_min2 in scope. */
#define LOAD_TILE(base)                                                                    \
    int ids[VEC];                                                                          \
    MATERIAL_LANES;                                                                        \
    real act_[VEC];                                                                        \
    int any_active = 0;                                                                    \
    for (int k = 0; k < VEC; ++k) {                                                        \
        int id = material_id[(base) + k];                                                  \
        ids[k] = id;                                                                       \
        LOAD_MATERIAL_LANE(materials, k, id);                                              \
        real nx = normal[(base) + k], ny = normal[plane_stride + (base) + k],              \
             nz = normal[2 * plane_stride + (base) + k];                                   \
        int on = id >= 0 && (nx != 0 || ny != 0 || nz != 0);                               \
        act_[k] = on ? 1 : 0;                                                              \
        any_active |= on;                                                                  \
    }                                                                                      \
    shading_t p;                                                                           \
    p.cd_r = VLOAD(0, d_r);                                                                \
    p.cd_g = VLOAD(0, d_g);                                                                \
    p.cd_b = VLOAD(0, d_b);                                                                \
    p.cs_r = VLOAD(0, s_r);                                                                \
    p.cs_g = VLOAD(0, s_g);                                                                \
    p.cs_b = VLOAD(0, s_b);                                                                \
    p.s = VLOAD(0, s_exp);                                                                 \
    p.d_min2 = d_min2;                                                                     \
    p.x.x = VLOAD(0, position + (base));                                                   \
    p.x.y = VLOAD(0, position + plane_stride + (base));                                    \
    p.x.z = VLOAD(0, position + 2 * plane_stride + (base));                                \
    p.n.x = VLOAD(0, normal + (base));                                                     \
    p.n.y = VLOAD(0, normal + plane_stride + (base));                                      \
    p.n.z = VLOAD(0, normal + 2 * plane_stride + (base));                                  \
    /* V = normalize(eye - x), eye at the origin; x = 0 gives V = 0 */                     \
    const realv x2_ = dot3(p.x, p.x);                                                      \
    const realv inv_x_ = select(ZERO, rsqrt(x2_), x2_ > ZERO);                             \
    p.v.x = -p.x.x * inv_x_;                                                               \
    p.v.y = -p.x.y * inv_x_;                                                               \
    p.v.z = -p.x.z * inv_x_;                                                               \
    const realv active = VLOAD(0, act_);

/* Store colours (r, g, b) of the tile at lanes base.., the background on background lanes. */
ML_INLINE void store_tile(__global real *out, const int base, const int plane_stride,
                          const int *ids, const realv r, const realv g, const realv b,
                          const real bg_r, const real bg_g, const real bg_b)
{
    const real bg[3] = {bg_r, bg_g, bg_b};
    const realv tot[3] = {r, g, b};
    for (int ch = 0; ch < 3; ++ch) {
        real v[VEC];
        VSTORE(tot[ch], 0, v);
        for (int k = 0; k < VEC; ++k)
            if (ids[k] < 0)
                v[k] = bg[ch];
        VSTORE(VLOAD(0, v), 0, out + ch * plane_stride + base);
    }
}

#endif
