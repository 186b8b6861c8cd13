/* FMA throughput: CHAINS independent fma chains per work-item on explicit 512-bit vectors
 * (float16, or double8 with -DREAL_DOUBLE=1), so the only limit is the FMA units. Each
 * chain step is x = fma(x, a, b) (2 flops per lane) with 0 < a < 1, so x stays bounded
 * (it tends to b / (1 - a)); the chains' sum is written to out so nothing is optimized
 * away. Options (-D): REAL_DOUBLE (0/1), CHAINS (1..16). Used by src/manylights/peers/peak.py. */
#ifndef CHAINS
#define CHAINS 12
#endif

#if REAL_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real;
typedef double8 realv;
#else
typedef float real;
typedef float16 realv;
#endif

#define STEP(k) if (CHAINS > k) x##k = fma(x##k, a, b)

__kernel void fma_peak(__global real *out, const int iterations, const real a, const real b)
{
    const real seed = (real)get_global_id(0) * (real)1e-3;
    realv x0 = (realv)(seed), x1 = x0 + (real)1, x2 = x0 + (real)2, x3 = x0 + (real)3;
    realv x4 = x0 + (real)4, x5 = x0 + (real)5, x6 = x0 + (real)6, x7 = x0 + (real)7;
    realv x8 = x0 + (real)8, x9 = x0 + (real)9, x10 = x0 + (real)10, x11 = x0 + (real)11;
    realv x12 = x0 + (real)12, x13 = x0 + (real)13, x14 = x0 + (real)14, x15 = x0 + (real)15;
    for (int i = 0; i < iterations; ++i) {
        STEP(0); STEP(1); STEP(2); STEP(3); STEP(4); STEP(5); STEP(6); STEP(7);
        STEP(8); STEP(9); STEP(10); STEP(11); STEP(12); STEP(13); STEP(14); STEP(15);
    }
    realv s = x0;
    if (CHAINS > 1) s += x1;
    if (CHAINS > 2) s += x2;
    if (CHAINS > 3) s += x3;
    if (CHAINS > 4) s += x4;
    if (CHAINS > 5) s += x5;
    if (CHAINS > 6) s += x6;
    if (CHAINS > 7) s += x7;
    if (CHAINS > 8) s += x8;
    if (CHAINS > 9) s += x9;
    if (CHAINS > 10) s += x10;
    if (CHAINS > 11) s += x11;
    if (CHAINS > 12) s += x12;
    if (CHAINS > 13) s += x13;
    if (CHAINS > 14) s += x14;
    if (CHAINS > 15) s += x15;
#if REAL_DOUBLE
    out[get_global_id(0)] = s.s0 + s.s1 + s.s2 + s.s3 + s.s4 + s.s5 + s.s6 + s.s7;
#else
    out[get_global_id(0)] = s.s0 + s.s1 + s.s2 + s.s3 + s.s4 + s.s5 + s.s6 + s.s7 + s.s8 +
                            s.s9 + s.sa + s.sb + s.sc + s.sd + s.se + s.sf;
#endif
}
