/* Per-lane material gather shared by every shading kernel: each of a work-item's VEC
 * pixels reads its material record once (layout.h), into private arrays that the caller
 * turns into vectors with VLOAD. Background lanes (id < 0) read material 0; the kernels
 * overwrite them with the background colour at the end. */
#ifndef MANYLIGHTS_MATERIAL_H
#define MANYLIGHTS_MATERIAL_H

#include "layout.h"
#include "real.h"

/* Declares a_* (ambient term Ca·A), d_* (Cd), s_* (Cs) and s_exp (shininess), VEC each. */
#define MATERIAL_LANES                                                                     \
    real a_r[VEC], a_g[VEC], a_b[VEC], d_r[VEC], d_g[VEC], d_b[VEC];                       \
    real s_r[VEC], s_g[VEC], s_b[VEC], s_exp[VEC]

/* Fills lane k of the MATERIAL_LANES arrays from `materials` for material id `id`. */
#define LOAD_MATERIAL_LANE(materials, k, id)                                               \
    do {                                                                                   \
        __global const real *m_ = (materials) + ((id) < 0 ? 0 : (id)) * MATERIAL_STRIDE;   \
        a_r[k] = m_[MATERIAL_AMBIENT_R];                                                   \
        a_g[k] = m_[MATERIAL_AMBIENT_G];                                                   \
        a_b[k] = m_[MATERIAL_AMBIENT_B];                                                   \
        d_r[k] = m_[MATERIAL_DIFFUSE_R];                                                   \
        d_g[k] = m_[MATERIAL_DIFFUSE_G];                                                   \
        d_b[k] = m_[MATERIAL_DIFFUSE_B];                                                   \
        s_r[k] = m_[MATERIAL_SPECULAR_R];                                                  \
        s_g[k] = m_[MATERIAL_SPECULAR_G];                                                  \
        s_b[k] = m_[MATERIAL_SPECULAR_B];                                                  \
        s_exp[k] = m_[MATERIAL_SHININESS];                                                 \
    } while (0)

#endif
