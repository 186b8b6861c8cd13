/* The specular lobe's power max(0, x)^s of terms.h, for the shininess s of a work-item's
 * VEC pixels. */
#ifndef MANYLIGHTS_POWER_H
#define MANYLIGHTS_POWER_H

#include "layout.h"
#include "real.h"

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
 * not change over a light loop): only pixels of materials with a fractional s pay.
 * These branches are taken once per work-item (power_plan, kept in surface.h's surface_t)
 * and planned_power raises to the plan's s; spec_power(x, s) plans s for one power. */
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

#if SPEC_POWER == SPEC_POWER_BINARY || SPEC_POWER == SPEC_POWER_TABLE
/* x^s for x >= 0 and integers s that may differ between lanes (BINARY: bit b of s picks
 * the factor x^(2^b); TABLE: each constant's power, the lane's picked by s == c_k). */
inline realv integer_power_lanes(realv x, realv s)
{
#if SPEC_POWER == SPEC_POWER_BINARY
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
#else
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
#endif
}
#endif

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

/* A work-item's shininess s = n + f, taken apart once for the many powers its loops raise
 * to it: what spec_power's branches test is the same for every x. */
typedef struct {
    realv n, f;   /* integer and fractional parts (without SHININESS_FRACTION: s and 0) */
    int shared_n; /* BINARY, TABLE: the n every lane shares, or -1 */
    int fraction; /* 0: no lane has f > 0; 1: every lane has f = 1/2; 2: other */
} power_plan_t;

ML_INLINE power_plan_t power_plan(const realv s)
{
    power_plan_t pl;
#if SHININESS_FRACTION == SHININESS_FRACTION_NONE
    pl.n = s;
    pl.f = ZERO;
    pl.fraction = 0;
#else
    pl.n = floor(s);
    pl.f = s - pl.n;
    pl.fraction = !any_lane(pl.f > ZERO) ? 0 : all_lanes(pl.f == (realv)(0.5f)) ? 1 : 2;
#endif
    pl.shared_n = -1;
#if SPEC_POWER == SPEC_POWER_BINARY || SPEC_POWER == SPEC_POWER_TABLE
    const real n0 = pl.n.s0;
    if (all_lanes(pl.n == (realv)(n0)))
        pl.shared_n = (int)n0;
#endif
    return pl;
}

/* x^f for x >= 0 and the plan's fractional parts 0 <= f < 1 (SHININESS_FRACTION); 1 on
 * f = 0 lanes, and everywhere when no lane has f > 0. */
ML_INLINE realv fractional_power(realv x, const power_plan_t *pl)
{
#if SHININESS_FRACTION == SHININESS_FRACTION_NONE
    return ONE;
#else
    if (pl->fraction == 0)
        return ONE;
#if SHININESS_FRACTION == SHININESS_FRACTION_HALF
    return select(ONE, sqrt(x), pl->f > ZERO);
#else
    if (pl->fraction == 1)
        return sqrt(x); /* (a work-item of one material with a half: as FRACTION_HALF) */
#if REAL_DOUBLE
    /* log2(0) = -inf: exp2(-inf) = 0 = 0^f for f > 0 */
    return select(ONE, exp2(pl->f * log2(x)), pl->f > ZERO);
#else
    return select(ONE, power_fraction_poly(x, pl->f), pl->f > ZERO);
#endif
#endif
#endif
}

/* max(0, x)^s for the shininess of plan pl (power_plan). */
ML_INLINE realv planned_power(realv x, const power_plan_t *pl)
{
    x = fmax(x, ZERO);
#if SPEC_POWER == SPEC_POWER_EXP2_LOG2
    const realv xn = select(exp2(pl->n * log2(x)), ONE, pl->n == ZERO);
#elif SPEC_POWER == SPEC_POWER_BINARY || SPEC_POWER == SPEC_POWER_TABLE
    /* (a work-item whose lanes share one n: the scalar loop for its n alone) */
    const realv xn = pl->shared_n >= 0 ? uniform_power(x, pl->shared_n)
                                       : integer_power_lanes(x, pl->n);
#elif SPEC_POWER == SPEC_POWER_CONSTANT
    const realv xn = power_by_squaring(x, SHININESS);
#else
    const realv xn = pow(x, pl->n);
#endif
#if SHININESS_FRACTION == SHININESS_FRACTION_NONE
    return xn;
#else
    return xn * fractional_power(x, pl);
#endif
}

/* max(0, x)^s (planned_power of s's plan). */
inline realv spec_power(realv x, realv s)
{
    const power_plan_t pl = power_plan(s);
    return planned_power(x, &pl);
}

#endif
