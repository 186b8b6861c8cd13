/* One small pure function per term of the lighting model. Each cites its formula from
 * src/manylights/conventions.py; the NumPy reference (src/manylights/reference.py) has a
 * twin of each under the same name. All work on VEC pixels at once. */
#ifndef MANYLIGHTS_TERMS_H
#define MANYLIGHTS_TERMS_H

#include "layout.h"
#include "real.h"

/* Lambert: max(0, N.L). */
inline realv diffuse_lambert(realv n_dot_l) { return fmax(n_dot_l, ZERO); }

/* max(0, x)^s. OpenCL's pow gives pow(0, 0) = 1 as the convention asks. */
inline realv spec_power(realv x, realv s) { return pow(fmax(x, ZERO), s); }

/* Blinn-Phong: [N.L > 0] * max(0, N.H)^s, H = normalize(L + V); 0 where |L + V| = 0.
 * Guard: rsqrt(0) = inf would give 0 * inf = NaN, so the lobe is selected away there. */
inline realv specular_blinn_phong(v3 n, v3 l, v3 v, realv n_dot_l, realv s)
{
    v3 h = {l.x + v.x, l.y + v.y, l.z + v.z};
    realv h2 = dot3(h, h);
    realv n_dot_h = dot3(n, h) * rsqrt(h2);
    realv lobe = select(ZERO, spec_power(n_dot_h, s), h2 > ZERO);
    return select(ZERO, lobe, n_dot_l > ZERO);
}

/* Phong: [N.L > 0] * max(0, R.V)^s with R = 2(N.L)N - L. */
inline realv specular_phong(v3 n, v3 l, v3 v, realv n_dot_l, realv s)
{
    realv two_ndl = 2 * n_dot_l;
    v3 r = {two_ndl * n.x - l.x, two_ndl * n.y - l.y, two_ndl * n.z - l.z};
    return select(ZERO, spec_power(dot3(r, v), s), n_dot_l > ZERO);
}

/* Inverse square: 1 / max(d^2, d_min^2). */
inline realv attenuation_inverse_square(realv d2, real d_min2)
{
    return ONE / fmax(d2, (realv)(d_min2));
}

/* Windowed (Karis 2013): clamp(1 - (d/r)^4, 0, 1)^2 / max(d^2, d_min^2). */
inline realv attenuation_windowed(realv d2, real inv_radius, real d_min2)
{
    realv ratio2 = d2 * (inv_radius * inv_radius);
    realv window = clamp(ONE - ratio2 * ratio2, ZERO, ONE);
    return window * window / fmax(d2, (realv)(d_min2));
}

/* The attenuation selected by -D ATTENUATION (directional lights never attenuate). */
inline realv attenuation(realv d2, real inv_radius, real d_min2)
{
#if ATTENUATION == ATTENUATION_INVERSE_SQUARE
    return attenuation_inverse_square(d2, d_min2);
#elif ATTENUATION == ATTENUATION_WINDOWED
    return attenuation_windowed(d2, inv_radius, d_min2);
#else
    return ONE;
#endif
}

/* The specular lobe selected by -D SPECULAR. */
inline realv specular(v3 n, v3 l, v3 v, realv n_dot_l, realv s)
{
#if SPECULAR == SPECULAR_BLINN_PHONG
    return specular_blinn_phong(n, l, v, n_dot_l, s);
#elif SPECULAR == SPECULAR_PHONG
    return specular_phong(n, l, v, n_dot_l, s);
#else
    return ZERO;
#endif
}

#endif
