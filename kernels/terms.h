/* One small pure function per term of the lighting model. Each cites its formula from
 * src/manylights/conventions.py; the NumPy reference (src/manylights/reference.py) has a
 * twin of each under the same name. All work on VEC pixels at once. */
#ifndef MANYLIGHTS_TERMS_H
#define MANYLIGHTS_TERMS_H

#include "layout.h"
#include "power.h"
#include "real.h"

/* Lambert: max(0, N.L). */
inline realv diffuse_lambert(realv n_dot_l) { return fmax(n_dot_l, ZERO); }

/* A specular lobe as its cosine and a gate (0 or 1): lobe = gate * spec_power(cos, s), so
 * that a kernel summing many lights can raise their cosines to the power apart from the
 * rest of its light loop (brute.cl sum_lights). The kernels take every lobe this way
 * (lights.h sample_terms, through specular_lobe_arg); lobe_blinn_phong, specular_phong and
 * the rest state the whole terms, the twins of reference.py's. */
typedef struct {
    realv cos, gate;
} lobe_arg_t;

/* The Blinn-Phong lobe's cosine N.H, H = normalize(L + V), gated off where |L + V| = 0:
 * there is no H there (fast_rsqrt(0) is huge; N.H is 0 * huge = 0, finite). */
inline lobe_arg_t lobe_arg_blinn_phong(v3 n, v3 l, v3 v)
{
    v3 h = {l.x + v.x, l.y + v.y, l.z + v.z};
    realv h2 = dot3(h, h);
    lobe_arg_t a;
    a.cos = dot3(n, h) * fast_rsqrt(h2, EXACT_STEPS);
    a.gate = select(ZERO, ONE, h2 > ZERO);
    return a;
}

/* The Blinn-Phong lobe max(0, N.H)^s, H = normalize(L + V); 0 where |L + V| = 0. */
inline realv lobe_blinn_phong(v3 n, v3 l, v3 v, realv s)
{
    const lobe_arg_t a = lobe_arg_blinn_phong(n, l, v);
    return a.gate * spec_power(a.cos, s);
}

/* Blinn-Phong: [N.L > 0] * max(0, N.H)^s. */
inline realv specular_blinn_phong(v3 n, v3 l, v3 v, realv n_dot_l, realv s)
{
    return select(ZERO, lobe_blinn_phong(n, l, v, s), n_dot_l > ZERO);
}

/* The Phong lobe's cosine R.V, R = 2(N.L)N - L (never gated off). */
inline lobe_arg_t lobe_arg_phong(v3 n, v3 l, v3 v, realv n_dot_l)
{
    realv two_ndl = 2 * n_dot_l;
    v3 r = {two_ndl * n.x - l.x, two_ndl * n.y - l.y, two_ndl * n.z - l.z};
    lobe_arg_t a;
    a.cos = dot3(r, v);
    a.gate = ONE;
    return a;
}

/* The Phong lobe max(0, R.V)^s with R = 2(N.L)N - L. */
inline realv lobe_phong(v3 n, v3 l, v3 v, realv n_dot_l, realv s)
{
    const lobe_arg_t a = lobe_arg_phong(n, l, v, n_dot_l);
    return a.gate * spec_power(a.cos, s);
}

/* Phong: [N.L > 0] * max(0, R.V)^s. */
inline realv specular_phong(v3 n, v3 l, v3 v, realv n_dot_l, realv s)
{
    return select(ZERO, lobe_phong(n, l, v, n_dot_l, s), n_dot_l > ZERO);
}

/* Horizon terms of a light cluster whose offsets above the tangent plane, z = N.(p - x),
 * spread as a uniform variable on [m - a, m + a] (m = N.(c - x) at its centroid c,
 * a = sqrt(3 N^T C N) for its position covariance C: the same mean and variance):
 *   horizon_lit(m, a)  = P(z > 0)     = u = clamp((m + a) / (2a), 0, 1),
 *   horizon_mean(m, a) = E[max(0, z)] = a u^2 + max(0, m - a)
 * (= (m + a)^2 / (4a) where |m| < a, max(0, m) elsewhere; for a Gaussian z both are
 * within 0.04 a of these). The one centroid's [m > 0] and max(0, m) are their a = 0
 * values: by Jensen's inequality it is biased low wherever the cluster straddles the
 * horizon. half_inv_a = 1 / (2a), huge but finite at a = 0, where u is 0 or 1 (m = 0: 0). */
inline realv horizon_lit(realv m, realv a, realv half_inv_a)
{
    return clamp((m + a) * half_inv_a, ZERO, ONE);
}
inline realv horizon_mean(realv m, realv a, realv u)
{
    return (a * u) * u + fmax(m - a, ZERO);
}

/* Inverse square: 1 / max(d^2, d_min^2), from inv_d = 1/d (already computed for L):
 * 1/d^2 = inv_d^2 saves a division; below d_min the constant 1/d_min^2. */
inline realv attenuation_inverse_square(realv d2, realv inv_d, real d_min2)
{
    return select(inv_d * inv_d, (realv)(1 / d_min2), d2 < (realv)(d_min2));
}

/* The window of a windowed light (Karis 2013): clamp(1 - q^2, 0, 1)^2, q = d^2 / r^2. */
inline realv window_factor(realv d2, real inv_radius)
{
    realv ratio2 = d2 * (inv_radius * inv_radius);
    realv window = clamp(ONE - ratio2 * ratio2, ZERO, ONE);
    return window * window;
}

/* Windowed (Karis 2013): clamp(1 - (d/r)^4, 0, 1)^2 / max(d^2, d_min^2). */
inline realv attenuation_windowed(realv d2, realv inv_d, real inv_radius, real d_min2)
{
    return window_factor(d2, inv_radius) * attenuation_inverse_square(d2, inv_d, d_min2);
}

/* The window of lights spread about a point (offsets of intensity-weighted covariance C,
 * sigma^2 = tr C / 3) to second order, for the diffuse weight W g, g = N.t / d^3:
 *     E[W g] ~ W g + sigma^2 / 2 * laplacian(W g),
 *     laplacian(W g) = g laplacian(W) + 2 grad(W).grad(g)   (g is harmonic)
 *                    = 8 q (5 q^2 - 1) g / r^2              (q = d^2 / r^2 < 1),
 * so the window to shade with is W + kappa q (5 q^2 - 1), kappa = curvature = 4 sigma^2 / r^2,
 * inside the window and W (= 0) beyond it, never below 0 (spread_reference.py
 * window_second_order; the isotropic part of C only). Centroid lights without it come
 * out 0.2-0.5 % low: W is convex in position near its edge. */
inline realv window_second_order(realv d2, real inv_radius, real curvature)
{
    realv q = d2 * (inv_radius * inv_radius);
    realv window = fmax(ONE - q * q, ZERO); /* (q >= 0: at most 1) */
    realv term = select(ZERO, q * ((real)5 * q * q - ONE), q < ONE);
    return fmax(curvature * term + window * window, ZERO);
}

/* The attenuation selected by -D ATTENUATION (directional lights never attenuate). */
inline realv attenuation(realv d2, realv inv_d, real inv_radius, real d_min2)
{
#if ATTENUATION == ATTENUATION_INVERSE_SQUARE
    return attenuation_inverse_square(d2, inv_d, d_min2);
#elif ATTENUATION == ATTENUATION_WINDOWED
    return attenuation_windowed(d2, inv_d, inv_radius, d_min2);
#else
    return ONE;
#endif
}

/* The cosine and gate of the specular lobe selected by -D SPECULAR, without its
 * [N.L > 0] gate (SPECULAR_NONE: gated off). */
inline lobe_arg_t specular_lobe_arg(v3 n, v3 l, v3 v, realv n_dot_l)
{
#if SPECULAR == SPECULAR_BLINN_PHONG
    return lobe_arg_blinn_phong(n, l, v);
#elif SPECULAR == SPECULAR_PHONG
    return lobe_arg_phong(n, l, v, n_dot_l);
#else
    lobe_arg_t a;
    a.cos = a.gate = ZERO;
    return a;
#endif
}

#endif
