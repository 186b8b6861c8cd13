/* One small pure function per term of the lighting model. Each cites its formula from
 * src/manylights/conventions.py; the NumPy reference (src/manylights/reference.py) has a
 * twin of each under the same name. All work on VEC pixels at once. */
#ifndef MANYLIGHTS_TERMS_H
#define MANYLIGHTS_TERMS_H

#include "layout.h"
#include "real.h"

/* Lambert: max(0, N.L). */
inline realv diffuse_lambert(realv n_dot_l) { return fmax(n_dot_l, ZERO); }

/* max(0, x)^s, pow(0, 0) = 1, by one of (-D SPEC_POWER=...):
 *  SPEC_POWER_POW       OpenCL pow: any real s (the slowest).
 *  SPEC_POWER_EXP2_LOG2 exp2(s * log2(x)): any real s; relative error about
 *                       |s log2 x| * 2^-23 (log2(0) = -inf gives exp2(-inf) = 0; the s = 0
 *                       lanes, where 0 * -inf = NaN, are selected to 1).
 *  SPEC_POWER_BINARY    integer s < 2^SHININESS_BITS known only at run time:
 *                       square-and-multiply up to the work-item's highest set bit; a
 *                       work-item whose lanes share one s takes uniform_power.
 *  SPEC_POWER_CONSTANT  every pixel's s is the integer constant SHININESS: squarings
 *                       the compiler unrolls completely.
 *  SPEC_POWER_TABLE     s is one of SHININESS_COUNT (<= 8) integer constants SHININESS_k:
 *                       each constant power by squarings, the lane's picked by s == c_k;
 *                       a work-item whose lanes share one s takes uniform_power.
 * Every integer path gives bitwise the same x^n (the same products in the same order).
 * With -D SHININESS_FRACTION (BINARY, CONSTANT, TABLE only) s = n + f may have a fractional
 * part f in [0, 1): x^s = x^n * x^f, x^n as above for the integer part n = floor(s) (the
 * constants are then those of n), x^f by fractional_power:
 *  SHININESS_FRACTION_NONE  (default) every s is an integer: no fractional code at all.
 *  SHININESS_FRACTION_HALF  every f is 0 or 1/2: x^f = sqrt(x) on the f = 1/2 lanes.
 *  SHININESS_FRACTION_ANY   x^f = 2^(f log2 x) on the f > 0 lanes (float32: by
 *                           power_fraction_poly; float64: the library's exp2, log2),
 *                           a square root in a work-item whose every f is 1/2.
 * Either way a work-item whose lanes all have f = 0 skips it (a branch on s, which does
 * not change over a light loop): only pixels of materials with a fractional s pay. */
#define SPEC_POWER_POW 0
#define SPEC_POWER_EXP2_LOG2 1
#define SPEC_POWER_BINARY 2
#define SPEC_POWER_CONSTANT 3
#define SPEC_POWER_TABLE 4
#ifndef SPEC_POWER
#define SPEC_POWER SPEC_POWER_POW
#endif
#define SHININESS_FRACTION_NONE 0
#define SHININESS_FRACTION_HALF 1
#define SHININESS_FRACTION_ANY 2
#ifndef SHININESS_FRACTION
#define SHININESS_FRACTION SHININESS_FRACTION_NONE
#endif

/* x^n for a compile-time constant 0 <= n < 1024 (after inlining): square-and-multiply,
 * written out bit by bit, since PoCL's compiler leaves a constant-count loop rolled (a
 * branch per bit; measured: the demo's five shininesses ran 2.2x slower that way). The
 * constant n folds every test away; the chains of squares of several n are shared. */
#define POWER_BIT(b)                                                                       \
    if ((n >> (b)) & 1)                                                                    \
        result *= x;                                                                       \
    if ((n >> (b)) > 1)                                                                    \
        x *= x;
inline realv power_by_squaring(realv x, const int n)
{
    realv result = ONE;
    POWER_BIT(0) POWER_BIT(1) POWER_BIT(2) POWER_BIT(3) POWER_BIT(4)
    POWER_BIT(5) POWER_BIT(6) POWER_BIT(7) POWER_BIT(8) POWER_BIT(9)
    return result;
}

/* x^n for a run-time integer n >= 0 that every lane shares: square-and-multiply over n's
 * bits with scalar branches (a work-item's n does not change over its light loop, so they
 * predict well). The same products in the same order as power_by_squaring and the BINARY
 * loop (result = 1, then times x^(2^b) for each set bit b, lowest first): bitwise the same
 * result as either. */
inline realv uniform_power(realv x, int n)
{
    realv result = ONE;
    for (;;) {
        if (n & 1)
            result *= x;
        n >>= 1;
        if (n == 0)
            return result;
        x *= x;
    }
}

#define POWER_CASE(k)                                                                      \
    result = select(result, power_by_squaring(x, SHININESS_##k), s == (realv)(SHININESS_##k));

/* x^s for x >= 0 by the SPEC_POWER code (for an integer s with SHININESS_FRACTION). */
inline realv integer_power(realv x, realv s)
{
#if SPEC_POWER == SPEC_POWER_EXP2_LOG2
    return select(exp2(s * log2(x)), ONE, s == ZERO);
#elif SPEC_POWER == SPEC_POWER_BINARY
    /* s holds integers. A work-item whose lanes share one s (one material: most of them)
     * takes the scalar loop; the others, bit b of s picks the factor x^(2^b). */
    const real s0 = s.s0;
    if (all_lanes(s == (realv)(s0)))
        return uniform_power(x, (int)s0);
    realv result = ONE;
    realv bits = s;
    for (int b = 0; b < SHININESS_BITS; ++b) {
        /* (the lanes of a work-item mostly share a material: stop at its highest bit) */
        if (!any_lane(bits > ZERO))
            break;
        realv high = floor(bits * (real)0.5);
        result = select(result, result * x, bits - 2 * high > ZERO);
        bits = high;
        x = x * x;
    }
    return result;
#elif SPEC_POWER == SPEC_POWER_CONSTANT
    return power_by_squaring(x, SHININESS);
#elif SPEC_POWER == SPEC_POWER_TABLE
    /* (one material's work-item: the scalar loop for its s alone, not every constant) */
    const real s0 = s.s0;
    if (all_lanes(s == (realv)(s0)))
        return uniform_power(x, (int)s0);
    realv result = ZERO;
    POWER_CASE(0)
#if SHININESS_COUNT > 1
    POWER_CASE(1)
#endif
#if SHININESS_COUNT > 2
    POWER_CASE(2)
#endif
#if SHININESS_COUNT > 3
    POWER_CASE(3)
#endif
#if SHININESS_COUNT > 4
    POWER_CASE(4)
#endif
#if SHININESS_COUNT > 5
    POWER_CASE(5)
#endif
#if SHININESS_COUNT > 6
    POWER_CASE(6)
#endif
#if SHININESS_COUNT > 7
    POWER_CASE(7)
#endif
    return result;
#else
    return pow(x, s);
#endif
}

#if !REAL_DOUBLE
/* 2^(f log2 x) for float32 x >= 0 and 0 <= f < 1 without the library's exp2 and log2
 * (measured: those two took over half the shading time of the glossy family): x = m 2^e
 * with m in [sqrt(1/2), sqrt(2)), log2 m = u P(u) at u = m - 1 (exact) by a degree-8
 * polynomial (|error| <= 1.2 2^-24 in float32), y = f (e + log2 m), y = k + r with
 * k = rint(y), 2^r by a degree-6 polynomial (relative error <= 1.7 2^-24 on
 * [-1/2, 1/2]) and 2^k from its bits. With u = 2^-24, the relative error is about
 * 1.4 |y| u (the rounding of e + log2 m and of y, times ln 2) + 4 u, within the
 * (2 |y| + 8) u that tests/test_shininess_split.py allows for x^f (and for exp2/log2).
 * Exact at x = 1 (u = 0, r = 0: 1); 0 below FLT_MIN (flushed, as log2 gives -inf there);
 * k >= -126 since f < 1 and x >= FLT_MIN, so 2^k is a normal float. Coefficients: fits of
 * log2(1 + u) / u and 2^r (tests/test_shininess_fast.py checks the result against float64). */
#define IV ML_CAT(int, VEC)
inline realv power_fraction_poly(realv x, realv f)
{
    const IV bits = ML_CAT(as_int, VEC)(x);
    IV e = (bits >> 23) - 127;
    realv m = ML_CAT(as_float, VEC)((bits & 0x007fffff) | 0x3f800000); /* [1, 2) */
    const IV big = m > (realv)(1.41421356f);                              /* -1 where true */
    m = select(m, m * 0.5f, big);
    e -= big;
    const realv u = m - 1;
    realv p = (realv)(0.12122853845357895f);
    p = p * u - 0.20310643315315247f;
    p = p * u + 0.21547691524028778f;
    p = p * u - 0.23949599266052246f;
    p = p * u + 0.2879942059516907f;
    p = p * u - 0.36068278551101685f;
    p = p * u + 0.48090797662734985f;
    p = p * u - 0.7213475704193115f;
    p = p * u + 1.4426950216293335f;
    const realv y = f * (ML_CAT(convert_float, VEC)(e) + u * p);
    const realv k = rint(y), r = y - k;
    realv q = (realv)(0.00015332507609855384f);
    q = q * r + 0.0013394701527431607f;
    q = q * r + 0.009618490934371948f;
    q = q * r + 0.055503424257040024f;
    q = q * r + 0.24022647738456726f;
    q = q * r + 0.6931471824645996f;
    q = q * r + 1.0f;
    const realv scale = ML_CAT(as_float, VEC)((ML_CAT(convert_int, VEC)(k) + 127) << 23);
    return select(q * scale, ZERO, x < (realv)(FLT_MIN));
}
#undef IV
#endif

/* x^f for x >= 0 and the fractional parts 0 <= f < 1 of a work-item's shininess
 * (SHININESS_FRACTION); 1 on f = 0 lanes, and everywhere when no lane has f > 0. */
inline realv fractional_power(realv x, realv f)
{
#if SHININESS_FRACTION == SHININESS_FRACTION_NONE
    return ONE;
#else
    if (!any_lane(f > ZERO))
        return ONE;
#if SHININESS_FRACTION == SHININESS_FRACTION_HALF
    return select(ONE, sqrt(x), f > ZERO);
#else
    if (all_lanes(f == (realv)(0.5f)))
        return sqrt(x); /* (a work-item of one material with a half: as FRACTION_HALF) */
#if REAL_DOUBLE
    /* log2(0) = -inf: exp2(-inf) = 0 = 0^f for f > 0 */
    return select(ONE, exp2(f * log2(x)), f > ZERO);
#else
    return select(ONE, power_fraction_poly(x, f), f > ZERO);
#endif
#endif
#endif
}

inline realv spec_power(realv x, realv s)
{
    x = fmax(x, ZERO);
#if SHININESS_FRACTION == SHININESS_FRACTION_NONE
    return integer_power(x, s);
#else
    const realv n = floor(s);
    return integer_power(x, n) * fractional_power(x, s - n);
#endif
}

/* The Blinn-Phong lobe max(0, N.H)^s, H = normalize(L + V); 0 where |L + V| = 0.
 * Guard: |L + V| = 0 has no H (fast_rsqrt(0) is huge), so the lobe is selected away there. */
inline realv lobe_blinn_phong(v3 n, v3 l, v3 v, realv s)
{
    v3 h = {l.x + v.x, l.y + v.y, l.z + v.z};
    realv h2 = dot3(h, h);
    realv n_dot_h = dot3(n, h) * fast_rsqrt(h2, EXACT_STEPS);
    return select(ZERO, spec_power(n_dot_h, s), h2 > ZERO);
}

/* Blinn-Phong: [N.L > 0] * max(0, N.H)^s. */
inline realv specular_blinn_phong(v3 n, v3 l, v3 v, realv n_dot_l, realv s)
{
    return select(ZERO, lobe_blinn_phong(n, l, v, s), n_dot_l > ZERO);
}

/* The Phong lobe max(0, R.V)^s with R = 2(N.L)N - L. */
inline realv lobe_phong(v3 n, v3 l, v3 v, realv n_dot_l, realv s)
{
    realv two_ndl = 2 * n_dot_l;
    v3 r = {two_ndl * n.x - l.x, two_ndl * n.y - l.y, two_ndl * n.z - l.z};
    return spec_power(dot3(r, v), s);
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

/* The specular lobe selected by -D SPECULAR, without its [N.L > 0] gate. */
inline realv specular_lobe(v3 n, v3 l, v3 v, realv n_dot_l, realv s)
{
#if SPECULAR == SPECULAR_BLINN_PHONG
    return lobe_blinn_phong(n, l, v, s);
#elif SPECULAR == SPECULAR_PHONG
    return lobe_phong(n, l, v, n_dot_l, s);
#else
    return ZERO;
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
