/* Scalar and vector types for the chosen precision and pixels-per-work-item width.
 * -D REAL_DOUBLE=1 selects float64 (needs cl_khr_fp64); -D VEC=n (2, 4, 8, 16) the number
 * of pixels one work-item shades as one vector. */
#ifndef MANYLIGHTS_REAL_H
#define MANYLIGHTS_REAL_H

#ifndef VEC
#define VEC 16
#endif

#define ML_CAT_(a, b) a##b
#define ML_CAT(a, b) ML_CAT_(a, b)

#if REAL_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real;
typedef ML_CAT(double, VEC) realv;
#else
typedef float real;
typedef ML_CAT(float, VEC) realv;
#endif

/* Force inlining: PoCL leaves calls out of line otherwise, passing vectors in memory. */
#define ML_INLINE inline __attribute__((always_inline))

#define VLOAD ML_CAT(vload, VEC)
#define VSTORE ML_CAT(vstore, VEC)
#define ZERO ((realv)(0))
#define ONE ((realv)(1))

/* VEC pixels' 3-vectors, one lane per pixel. */
typedef struct {
    realv x, y, z;
} v3;

inline realv dot3(v3 a, v3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

/* A comparison of realv values: -1 (every bit) in the lanes where it holds, 0 elsewhere. */
#if REAL_DOUBLE
#define MASK_SCALAR long
#else
#define MASK_SCALAR int
#endif
typedef ML_CAT(MASK_SCALAR, VEC) maskv;

/* any(m) and all(m) of a comparison m, as a tree of vector ORs (ANDs) down to two lanes.
 * PoCL's any() and all() test the lanes one pair at a time: on AVX2, 16 lanes took about
 * 45 instructions and 8 branches, a tenth of the list shade pass's loop over lights. */
#if VEC == 16
#define MASK_HALVES(m, op)                                                                 \
    const ML_CAT(MASK_SCALAR, 8) h8_ = (m).lo op (m).hi;                                   \
    const ML_CAT(MASK_SCALAR, 4) h4_ = h8_.lo op h8_.hi;                                   \
    const ML_CAT(MASK_SCALAR, 2) h2_ = h4_.lo op h4_.hi;
#elif VEC == 8
#define MASK_HALVES(m, op)                                                                 \
    const ML_CAT(MASK_SCALAR, 4) h4_ = (m).lo op (m).hi;                                   \
    const ML_CAT(MASK_SCALAR, 2) h2_ = h4_.lo op h4_.hi;
#elif VEC == 4
#define MASK_HALVES(m, op) const ML_CAT(MASK_SCALAR, 2) h2_ = (m).lo op (m).hi;
#elif VEC == 2
#define MASK_HALVES(m, op) const ML_CAT(MASK_SCALAR, 2) h2_ = (m);
#else
#error "VEC must be 2, 4, 8 or 16"
#endif
ML_INLINE int any_lane(const maskv m)
{
    MASK_HALVES(m, |)
    return (h2_.x | h2_.y) < 0;
}
ML_INLINE int all_lanes(const maskv m)
{
    MASK_HALVES(m, &)
    return (h2_.x & h2_.y) < 0;
}

/* Kahan step (Kahan 1965): sum += term, c carrying the rounding error lost so far
 * (negated). Needs a compiler that does not reassociate: no -cl-fast-relaxed-math. */
#define KAHAN(sum, c, term)                                                                \
    do {                                                                                   \
        realv y_ = (term) - (c);                                                           \
        realv t_ = (sum) + y_;                                                             \
        (c) = (t_ - (sum)) - y_;                                                           \
        (sum) = t_;                                                                        \
    } while (0)

/* 1/sqrt(x), x >= 0, to `steps` accuracy: 2, relative error < 5e-6; 3, a few float32 ulp.
 * PoCL expands rsqrt into a square root and a division, which cost about ten multiplies
 * (measured: brute force 12 % faster with 3 steps), so the result is a seed and Newton
 * steps: on x86 with AVX the hardware's estimate (vrsqrtps, relative error <= 1.5 2^-12)
 * and steps - 1 of them (the first leaves < 2e-7), elsewhere a bit-trick seed (error
 * < 3.5 %) and `steps` (< 5e-6 after 2). x = 0 gives a huge finite value (so
 * 0 * fast_rsqrt(0) = 0; callers select it away): x is clamped to [FLT_MIN, FLT_MAX], so
 * inf gives about 5e-20, not NaN. float64: rsqrt. */
#if REAL_DOUBLE
#define fast_rsqrt(x, steps) rsqrt(x)
#else
/* (-D RSQRT_SEED_HARDWARE=0 forces the bit trick: tests/test_fast_rsqrt.py) */
#ifndef RSQRT_SEED_HARDWARE
#if defined(__AVX__) && (VEC == 4 || VEC == 8 || VEC == 16)
#define RSQRT_SEED_HARDWARE 1
#else
#define RSQRT_SEED_HARDWARE 0
#endif
#endif
/* The seed: the hardware estimate, or the bit trick (0x5f375a86: Lomont 2003). */
ML_INLINE realv rsqrt_seed(const realv x)
{
#if RSQRT_SEED_HARDWARE && VEC == 16
    realv y;
    y.lo = __builtin_ia32_rsqrtps256(x.lo);
    y.hi = __builtin_ia32_rsqrtps256(x.hi);
    return y;
#elif RSQRT_SEED_HARDWARE && VEC == 8
    return __builtin_ia32_rsqrtps256(x);
#elif RSQRT_SEED_HARDWARE
    return __builtin_ia32_rsqrtps(x);
#else
    return ML_CAT(as_float, VEC)((ML_CAT(int, VEC))(0x5f375a86) - (ML_CAT(as_int, VEC)(x) >> 1));
#endif
}
ML_INLINE realv fast_rsqrt(realv x, const int steps)
{
    x = clamp(x, (realv)(FLT_MIN), (realv)(FLT_MAX));
    realv y = rsqrt_seed(x);
    const realv hx = (real)0.5f * x;
    /* (written out: PoCL's compiler leaves even constant-count loops rolled) */
    y = y * ((real)1.5f - hx * y * y);
#if RSQRT_SEED_HARDWARE
    if (steps > 2)
        y = y * ((real)1.5f - hx * y * y);
#else
    y = y * ((real)1.5f - hx * y * y);
    if (steps > 2)
        y = y * ((real)1.5f - hx * y * y);
#endif
    return y;
}
#endif
#define EXACT_STEPS 3
/* The accuracy of brute force's 1/d (-D DISTANCE_STEPS, fast_rsqrt's steps): 2 where the
 * result is an estimate anyway, as for shared lightcuts' virtual lights (relative error
 * < 5e-6 in L and 1e-5 in 1/d^2 per light; < 2e-7 and 4e-7 with the hardware seed). H
 * keeps EXACT_STEPS: the lobe raises its error to the power s. */
#ifndef DISTANCE_STEPS
#define DISTANCE_STEPS EXACT_STEPS
#endif


#endif
