/* The C OpenMP peer: the brute-force lighting sum as plain C, the "what hand-written native
 * code reaches" line of the benchmark. Built by c_brute.py with
 *     gcc -O3 -march=native -ffast-math -fopenmp -fPIC -I kernels [-DSHININESS=s] -c, then
 *     gcc -shared -fopenmp -lm (linking without -ffast-math: see c_brute.py)
 * Model and conventions: src/manylights/conventions.py (same as kernels/terms.h).
 *
 * Inputs are exactly what manylights.device.layout packs for the OpenCL kernel (float32):
 *   pos, nrm   3 SoA planes of `stride` floats (eye-relative positions, unit or zero normals)
 *   ids        `stride` material ids (-1 = background or padding)
 *   mats       (n_mats, MATERIAL_STRIDE) records, ambient premultiplied by A
 *   point, dir LIGHT_STRIDE planes of n lights each: the layout records of each light kind,
 *              transposed to SoA
 * Output: (n_pix, 3) interleaved RGB.
 *
 * Loop structure (LOOP_OVER_LIGHTS undefined, the default, was the faster here): OpenMP
 * threads over blocks of BLOCK pixels; per block the light loop is outside and
 * `#pragma omp simd` runs over the block's pixels. -DLOOP_OVER_LIGHTS selects the
 * alternative: threads over pixels, `omp simd reduction` over the lights.
 *
 * -DSHININESS=s: every material has shininess s, a compile-time constant, so gcc with
 * -ffast-math expands powf(x, s) (integer s) into multiplications. */
#include <math.h>
#include <xmmintrin.h>

#define FTZ_DAZ 0x8040u /* MXCSR flush-to-zero (bit 15) | denormals-are-zero (bit 6) */

/* The records' layout (LIGHT_*, MATERIAL_*) and option codes: the kernels' own header,
 * found with -I (c_brute.py passes the kernel directory). */
#include "layout.h"

#ifndef BLOCK
#define BLOCK 16
#endif

#define INLINE static inline __attribute__((always_inline))

/* 1 / sqrt(x2) correctly rounded (sqrtss, divss: opaque to -ffast-math, which would use the
 * rsqrt estimate), 0 for x2 = 0. Used once per pixel for V: an exact V keeps L + V exactly 0
 * where a directional light is exactly opposite the view direction (the |L + V| = 0 rule). */
INLINE float inv_length(float x2)
{
    if (!(x2 > 0.0f))
        return 0.0f;
    return _mm_cvtss_f32(_mm_div_ss(_mm_set_ss(1.0f), _mm_sqrt_ss(_mm_set_ss(x2))));
}

/* max(0, x)^s with pow(0, 0) = 1. */
INLINE float spec_power(float x, float s)
{
#ifdef SHININESS
    (void)s;
    return powf(fmaxf(x, 0.0f), (float)(SHININESS));
#else
    /* Only positive x reach powf: glibc's vector powf takes a ~4x slower scalar path for
     * x <= 0. The final test is on the bits (x > 0 <=> int bits > 0 for finite x) because
     * gcc, seeing the same float test twice, folds the guard away and passes x as is. */
    union {
        float f;
        int i;
    } bits = {x};
    float p = powf(x > 0.0f ? x : 1.0f, s);
    return bits.i > 0 ? p : (s == 0.0f ? 1.0f : 0.0f);
#endif
}

/* The specular lobe for unit l (l = 0 where the light has no direction: n_dot_l = 0). */
INLINE float specular(const int spec, float nx, float ny, float nz, float lx, float ly, float lz,
                      float vx, float vy, float vz, float n_dot_l, float s)
{
    if (spec == SPECULAR_BLINN_PHONG) {
        float hx = lx + vx, hy = ly + vy, hz = lz + vz;
        float h2 = hx * hx + hy * hy + hz * hz;
        float inv_h = h2 > 0.0f ? 1.0f / sqrtf(h2) : 0.0f;
        float lobe = h2 > 0.0f ? spec_power((nx * hx + ny * hy + nz * hz) * inv_h, s) : 0.0f;
        return n_dot_l > 0.0f ? lobe : 0.0f;
    }
    if (spec == SPECULAR_PHONG) {
        float t = 2.0f * n_dot_l;
        float rx = t * nx - lx, ry = t * ny - ly, rz = t * nz - lz;
        return n_dot_l > 0.0f ? spec_power(rx * vx + ry * vy + rz * vz, s) : 0.0f;
    }
    return 0.0f;
}

INLINE float attenuation(const int att, float d2, float inv_radius, float d_min2)
{
    if (att == ATTENUATION_INVERSE_SQUARE)
        return 1.0f / fmaxf(d2, d_min2);
    if (att == ATTENUATION_WINDOWED) {
        float ratio2 = d2 * (inv_radius * inv_radius);
        float window = fminf(fmaxf(1.0f - ratio2 * ratio2, 0.0f), 1.0f);
        return window * window / fmaxf(d2, d_min2);
    }
    return 1.0f;
}

/* One light's contribution to one pixel, added to (R, G, B). is_point selects point
 * (lx..lz = eye-relative position) or directional (lx..lz = unit direction). */
#define LIGHT_TERM(is_point, L, i, X, Y, Z, NX, NY, NZ, VX, VY, VZ, CDR, CDG, CDB, CSR, CSG, \
                   CSB, S, R, G, B)                                                          \
    do {                                                                                     \
        float lx_ = L[LIGHT_X][i], ly_ = L[LIGHT_Y][i], lz_ = L[LIGHT_Z][i], w_ = 1.0f;      \
        if (is_point) {                                                                      \
            lx_ -= (X);                                                                      \
            ly_ -= (Y);                                                                      \
            lz_ -= (Z);                                                                      \
            float d2_ = lx_ * lx_ + ly_ * ly_ + lz_ * lz_;                                   \
            float inv_d_ = d2_ > 0.0f ? 1.0f / sqrtf(d2_) : 0.0f; /* d = 0: l = 0 */       \
            lx_ *= inv_d_;                                                                   \
            ly_ *= inv_d_;                                                                   \
            lz_ *= inv_d_;                                                                   \
            w_ = attenuation(att, d2_, L[LIGHT_INV_RADIUS][i], d_min2);                      \
        }                                                                                    \
        float ndl_ = (NX) * lx_ + (NY) * ly_ + (NZ) * lz_;                                   \
        float diff_ = fmaxf(ndl_, 0.0f);                                                     \
        float spec_ = specular(spec, NX, NY, NZ, lx_, ly_, lz_, VX, VY, VZ, ndl_, S);        \
        R += w_ * L[LIGHT_R][i] * ((CDR) * diff_ + (CSR) * spec_);                           \
        G += w_ * L[LIGHT_G][i] * ((CDG) * diff_ + (CSG) * spec_);                           \
        B += w_ * L[LIGHT_B][i] * ((CDB) * diff_ + (CSB) * spec_);                           \
    } while (0)

typedef struct {
    int n_pix, stride;
    const float *pos, *nrm;
    const int *ids;
    const float *mats;
    const float *P[LIGHT_STRIDE]; /* point-light planes */
    int n_point;
    const float *D[LIGHT_STRIDE]; /* directional-light planes */
    int n_dir;
    float d_min2, bg_r, bg_g, bg_b;
    float *out;
} args_t;

/* att and spec are literal constants at every call (see DEFINE_SHADE), so each of the nine
 * specializations keeps only its own terms. They must not be parameters of the function
 * holding the OpenMP region: gcc outlines that region before inlining, and would pass them
 * as runtime values (every variant then computes all terms and blends). */
#ifndef LOOP_OVER_LIGHTS
/* One block of BLOCK pixels: light loop outside, simd over the block's pixels. */
#define N_UNITS(a) (((a)->n_pix + BLOCK - 1) / BLOCK)
INLINE void shade_unit(const int att, const int spec, const args_t *a, const int blk)
{
    const int stride = a->stride, base = blk * BLOCK; /* stride: a multiple of BLOCK */
    const float d_min2 = a->d_min2;
    const float *x = a->pos + base, *y = x + stride, *z = y + stride;
    const float *nx = a->nrm + base, *ny = nx + stride, *nz = ny + stride;
    float vx[BLOCK], vy[BLOCK], vz[BLOCK], s[BLOCK];
    float cdr[BLOCK], cdg[BLOCK], cdb[BLOCK], csr[BLOCK], csg[BLOCK], csb[BLOCK];
    float r[BLOCK], g[BLOCK], b[BLOCK];
    int any = 0;
    for (int k = 0; k < BLOCK; ++k)
        any |= a->ids[base + k] >= 0;
    if (!any) { /* an all-background block costs nothing */
        const int end = base + BLOCK < a->n_pix ? BLOCK : a->n_pix - base;
        for (int k = 0; k < end; ++k) {
            float *o = a->out + 3 * (base + k);
            o[0] = a->bg_r, o[1] = a->bg_g, o[2] = a->bg_b;
        }
        return;
    }
    for (int k = 0; k < BLOCK; ++k) {
        int id = a->ids[base + k];
        const float *m = a->mats + (id < 0 ? 0 : id) * MATERIAL_STRIDE;
        cdr[k] = m[MATERIAL_DIFFUSE_R], cdg[k] = m[MATERIAL_DIFFUSE_G];
        cdb[k] = m[MATERIAL_DIFFUSE_B], csr[k] = m[MATERIAL_SPECULAR_R];
        csg[k] = m[MATERIAL_SPECULAR_G], csb[k] = m[MATERIAL_SPECULAR_B];
        s[k] = m[MATERIAL_SHININESS];
        float inv_x = inv_length(x[k] * x[k] + y[k] * y[k] + z[k] * z[k]);
        vx[k] = -x[k] * inv_x, vy[k] = -y[k] * inv_x, vz[k] = -z[k] * inv_x;
        r[k] = g[k] = b[k] = 0.0f;
    }
    for (int i = 0; i < a->n_point; ++i) {
#pragma omp simd
        for (int k = 0; k < BLOCK; ++k)
            LIGHT_TERM(1, a->P, i, x[k], y[k], z[k], nx[k], ny[k], nz[k], vx[k], vy[k], vz[k],
                       cdr[k], cdg[k], cdb[k], csr[k], csg[k], csb[k], s[k], r[k], g[k], b[k]);
    }
    for (int i = 0; i < a->n_dir; ++i) {
#pragma omp simd
        for (int k = 0; k < BLOCK; ++k)
            LIGHT_TERM(0, a->D, i, x[k], y[k], z[k], nx[k], ny[k], nz[k], vx[k], vy[k], vz[k],
                       cdr[k], cdg[k], cdb[k], csr[k], csg[k], csb[k], s[k], r[k], g[k], b[k]);
    }
    const int end = base + BLOCK < a->n_pix ? BLOCK : a->n_pix - base;
    for (int k = 0; k < end; ++k) {
        int id = a->ids[base + k];
        float *o = a->out + 3 * (base + k);
        if (id < 0) {
            o[0] = a->bg_r, o[1] = a->bg_g, o[2] = a->bg_b;
        } else {
            const float *m = a->mats + id * MATERIAL_STRIDE;
            o[0] = m[MATERIAL_AMBIENT_R] + r[k], o[1] = m[MATERIAL_AMBIENT_G] + g[k];
            o[2] = m[MATERIAL_AMBIENT_B] + b[k];
        }
    }
}
#else
/* One pixel: simd over the lights with a reduction. */
#define N_UNITS(a) ((a)->n_pix)
INLINE void shade_unit(const int att, const int spec, const args_t *a, const int p)
{
    const int stride = a->stride, id = a->ids[p];
    if (id < 0) {
        float *o = a->out + 3 * p;
        o[0] = a->bg_r, o[1] = a->bg_g, o[2] = a->bg_b;
        return;
    }
    const float d_min2 = a->d_min2;
    const float *m = a->mats + id * MATERIAL_STRIDE;
    const float cdr = m[MATERIAL_DIFFUSE_R], cdg = m[MATERIAL_DIFFUSE_G];
    const float cdb = m[MATERIAL_DIFFUSE_B], csr = m[MATERIAL_SPECULAR_R];
    const float csg = m[MATERIAL_SPECULAR_G], csb = m[MATERIAL_SPECULAR_B];
    const float s = m[MATERIAL_SHININESS];
    const float x = a->pos[p], y = a->pos[stride + p], z = a->pos[2 * stride + p];
    const float nx = a->nrm[p], ny = a->nrm[stride + p], nz = a->nrm[2 * stride + p];
    const float inv_x = inv_length(x * x + y * y + z * z);
    const float vx = -x * inv_x, vy = -y * inv_x, vz = -z * inv_x;
    float r = 0.0f, g = 0.0f, b = 0.0f;
#pragma omp simd reduction(+ : r, g, b)
    for (int i = 0; i < a->n_point; ++i)
        LIGHT_TERM(1, a->P, i, x, y, z, nx, ny, nz, vx, vy, vz, cdr, cdg, cdb, csr, csg, csb, s,
                   r, g, b);
#pragma omp simd reduction(+ : r, g, b)
    for (int i = 0; i < a->n_dir; ++i)
        LIGHT_TERM(0, a->D, i, x, y, z, nx, ny, nz, vx, vy, vz, cdr, cdg, cdb, csr, csg, csb, s,
                   r, g, b);
    float *o = a->out + 3 * p;
    o[0] = m[MATERIAL_AMBIENT_R] + r, o[1] = m[MATERIAL_AMBIENT_G] + g;
    o[2] = m[MATERIAL_AMBIENT_B] + b;
}
#endif

/* Each thread flushes subnormals to zero (FTZ | DAZ in MXCSR) while it shades, and restores
 * its MXCSR after: without it, lobes like (R.V)^32 that underflow cost a microcode assist
 * each (4x slower Phong). This is what -ffast-math's crtfastmath.o does process-wide; here
 * it is confined to the call (see c_brute.py on linking). */
#define DEFINE_SHADE(A, S)                                                                   \
    static void shade_##A##_##S(const args_t *a)                                             \
    {                                                                                        \
        const int n = N_UNITS(a);                                                            \
        _Pragma("omp parallel")                                                              \
        {                                                                                    \
            const unsigned int csr = _mm_getcsr();                                           \
            _mm_setcsr(csr | FTZ_DAZ);                                                       \
            _Pragma("omp for schedule(dynamic, 4)") for (int u = 0; u < n; ++u)              \
                shade_unit(A, S, a, u);                                                      \
            _mm_setcsr(csr);                                                                 \
        }                                                                                    \
    }
DEFINE_SHADE(0, 0)
DEFINE_SHADE(0, 1)
DEFINE_SHADE(0, 2)
DEFINE_SHADE(1, 0)
DEFINE_SHADE(1, 1)
DEFINE_SHADE(1, 2)
DEFINE_SHADE(2, 0)
DEFINE_SHADE(2, 1)
DEFINE_SHADE(2, 2)

/* Pixels per block: the pixel planes' stride must be a multiple of this. */
int ml_block(void) { return BLOCK; }

/* Shade with attenuation code att and specular code spec (codes as in layout.h); returns 0,
 * or -1 for an unknown code. Background pixels are skipped where a whole
 * unit (block, or pixel with LOOP_OVER_LIGHTS) is background. */
int ml_shade(int att, int spec, int n_pix, int stride, const float *pos, const float *nrm,
             const int *ids, const float *mats, const float *point, int n_point,
             const float *dir, int n_dir, float d_min2, float bg_r, float bg_g, float bg_b,
             float *out)
{
    args_t a = {n_pix, stride, pos, nrm, ids, mats, {0}, n_point, {0}, n_dir,
                d_min2, bg_r, bg_g, bg_b, out};
    for (int c = 0; c < LIGHT_STRIDE; ++c) {
        a.P[c] = point + c * n_point;
        a.D[c] = dir + c * n_dir;
    }
    static void (*const table[3][3])(const args_t *) = {
        {shade_0_0, shade_0_1, shade_0_2},
        {shade_1_0, shade_1_1, shade_1_2},
        {shade_2_0, shade_2_1, shade_2_2},
    };
    if (att < 0 || att > 2 || spec < 0 || spec > 2)
        return -1;
    table[att][spec](&a);
    return 0;
}
