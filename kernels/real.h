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

#define VLOAD ML_CAT(vload, VEC)
#define VSTORE ML_CAT(vstore, VEC)
#define ZERO ((realv)(0))
#define ONE ((realv)(1))

/* VEC pixels' 3-vectors, one lane per pixel. */
typedef struct {
    realv x, y, z;
} v3;

inline realv dot3(v3 a, v3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }


#endif
