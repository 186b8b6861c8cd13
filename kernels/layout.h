/* Host <-> kernel records: the one place their layouts live. Mirrored by
 * src/manylights/layout.py; tests/test_layout.py parses this file and checks that both
 * agree. Change both together. Plain C: the C peer (peers/brute_omp.c) includes it too. */
#ifndef MANYLIGHTS_LAYOUT_H
#define MANYLIGHTS_LAYOUT_H

/* Light kinds: a light record's LIGHT_KIND field holds one of these codes. */
#define LIGHT_KIND_POINT 0
#define LIGHT_KIND_DIRECTIONAL 1
#define LIGHT_KINDS 2
/* X(code) for every kind, in code order (brute force sums each kind with its own loop). */
#define FOR_EACH_LIGHT_KIND(X) X(LIGHT_KIND_POINT) X(LIGHT_KIND_DIRECTIONAL)

/* One light record: `real` values, LIGHT_STRIDE per light.
 * Point lights:       xyz = position relative to the eye, RGB = I*C, INV_RADIUS = 1/r (windowed).
 * Directional lights: xyz = unit direction towards the light,  RGB = I*C.
 * KIND: the LIGHT_KIND_* code (a small integer as a real). Arrays of records are sorted
 * by kind; a kernel taking them gets each kind's (first, count) in light_ranges. */
#define LIGHT_STRIDE 8
#define LIGHT_X 0
#define LIGHT_Y 1
#define LIGHT_Z 2
#define LIGHT_KIND 3
#define LIGHT_R 4
#define LIGHT_G 5
#define LIGHT_B 6
#define LIGHT_INV_RADIUS 7
/* Split positions (-D POSITION_SPLIT=1: float32 brute force, kernel_config.py): records are
 * LIGHT_SPLIT_STRIDE long, the first LIGHT_STRIDE as above (xyz the high parts), then the low
 * parts of point lights' eye-relative positions (x = hi + lo; 0 for directions). */
#define LIGHT_SPLIT_STRIDE 12
#define LIGHT_X_LO 8
#define LIGHT_Y_LO 9
#define LIGHT_Z_LO 10
/* Spread records (-D LIGHT_SPREAD=1: the shared-cut shade pass, methods/shared_cuts.py):
 * LIGHT_SPREAD_STRIDE long, the first LIGHT_STRIDE as above, then, for the lights a point
 * record stands for (a light-tree node's, lighttree_spread.py; 0 for one light): the
 * intensity-weighted covariance of their positions, their box's centre relative to the
 * record's position, the box's half extents, and a bound on their spread across any plane
 * (lights.h spread_weights: min(sqrt(3 trace C), |half extents|)). The device holds them
 * as two arrays, row for row: the first LIGHT_STRIDE fields in the light records, the
 * other LIGHT_SPREAD_STRIDE - LIGHT_STRIDE (field f at f - LIGHT_STRIDE) in light_spread,
 * read only for the rows shaded with their spread (the shade pass took 0.82x the time of
 * 21-real rows in one array: windowed seed 0, 2293 virtual lights a pixel). */
#define LIGHT_SPREAD_STRIDE 21
#define LIGHT_COV_XX 8
#define LIGHT_COV_YY 9
#define LIGHT_COV_ZZ 10
#define LIGHT_COV_XY 11
#define LIGHT_COV_XZ 12
#define LIGHT_COV_YZ 13
#define LIGHT_BOX_DX 14
#define LIGHT_BOX_DY 15
#define LIGHT_BOX_DZ 16
#define LIGHT_BOX_HX 17
#define LIGHT_BOX_HY 18
#define LIGHT_BOX_HZ 19
#define LIGHT_SPREAD_MAX 20
/* Window mixtures (-D LIGHT_MIXTURE=1: the shared-cut shade pass of windowed lights,
 * methods/virtual_lights.py mixture_fields): MIXTURE_STRIDE reals per light record, row
 * for row in an array of their own (light_mixture). A record standing for a light-tree
 * node shades its window as (1 - f) W(d, r_a) + f W(d, r_b): r_a (the record's
 * LIGHT_INV_RADIUS) and r_b the representatives' radii of its two children, f the second
 * child's share of the node's intensity; each window with its second-order term over the
 * node's spread, CURVATURE_* = 4 sigma^2 / r^2 (terms.h window_second_order). One light:
 * f = 0, curvatures 0. */
#define MIXTURE_STRIDE 4
#define MIXTURE_INV_RADIUS_B 0
#define MIXTURE_FRACTION_B 1
#define MIXTURE_CURVATURE_A 2
#define MIXTURE_CURVATURE_B 3

/* One material record: `real` values, MATERIAL_STRIDE per material.
 * AMBIENT_* hold Ca*A (the ambient term, premultiplied on the host). */
#define MATERIAL_STRIDE 12
#define MATERIAL_AMBIENT_R 0
#define MATERIAL_AMBIENT_G 1
#define MATERIAL_AMBIENT_B 2
#define MATERIAL_DIFFUSE_R 3
#define MATERIAL_DIFFUSE_G 4
#define MATERIAL_DIFFUSE_B 5
#define MATERIAL_SPECULAR_R 6
#define MATERIAL_SPECULAR_G 7
#define MATERIAL_SPECULAR_B 8
#define MATERIAL_SHININESS 9

/* One light-tree internal node (lighttree.h; built by lighttree.py): NODE_STRIDE `real`
 * values (128 bytes in float32) holding all that evaluating it needs: its box (point
 * nodes: eye-relative positions; directional ones: unit directions), summed radiance,
 * its intensity-weighted centroid (lighttree_moments.py; directional nodes: one light's
 * direction) and mean 1/radius, the ratio I_node / I_rep, smallest and largest 1/radius, the strata spread, a copy of
 * its representative's record (position, radiance, 1/radius), its kind, and int fields
 * (child and grandchild references, the representative's leaf index) stored as bit
 * patterns (float32) or values (float64). Tree references: r >= 0 is internal node r,
 * r < 0 is leaf -1 - r; leaves are light records in tree order. */
#define NODE_STRIDE 32
#define NODE_LO 0
#define NODE_HI 3
#define NODE_RADIANCE 6
#define NODE_CENTROID 9
#define NODE_RATIO 12
#define NODE_MIN_INV_RADIUS 13
#define NODE_MAX_INV_RADIUS 14
#define NODE_KIND 15
#define NODE_STRATA_SPREAD 16
#define NODE_REP_POS 17
#define NODE_REP_RGB 20
#define NODE_REP_INV_RADIUS 23
#define NODE_CHILD_A 24
#define NODE_CHILD_B 25
#define NODE_REP 26
#define NODE_GRANDCHILD 27 /* 4 references: children of child a, then of child b */
#define NODE_CENTROID_INV_RADIUS 31
#define NO_STRATUM (-2147483647 - 1) /* a grandchild slot under a leaf child */

/* Per-tile statistics, ints. lightcuts.cl: LIGHTCUTS_STATS per tile (or block); with
 * WRITE_CUT the cut itself goes to cut_out as entries of the virtual-light table
 * (methods/virtual_lights.py): internal node q is entry q (~q: flagged for its spread,
 * WRITE_SPREAD), leaf l entry n_internal + l. */
#define LIGHTCUTS_STATS 5
#define LIGHTCUTS_STAT_CUT 0     /* nodes the cut reached */
#define LIGHTCUTS_STAT_QUEUE 1   /* inner nodes left in it */
#define LIGHTCUTS_STAT_REKEYS 2  /* re-keyings of the refinement queue */
#define LIGHTCUTS_STAT_UNMET 3   /* 1: stopped at max_cut */
#define LIGHTCUTS_STAT_MEMBERS 4 /* cut entries written (WRITE_CUT) */
/* stochastic.cl: STOCHASTIC_STATS per tile. */
#define STOCHASTIC_STATS 4
#define STOCHASTIC_STAT_CUT 0    /* nodes of the stratifying cut */
#define STOCHASTIC_STAT_STRATA 1 /* inner nodes in it (one sample each) */
#define STOCHASTIC_STAT_DEPTH 2  /* tree levels descended, summed over samples */

/* Option codes for -D ATTENUATION=..., -D SPECULAR=... and -D ESTIMATE=... (lighttree.h) */
#define ATTENUATION_NONE 0
#define ATTENUATION_INVERSE_SQUARE 1
#define ATTENUATION_WINDOWED 2
#define SPECULAR_NONE 0
#define SPECULAR_BLINN_PHONG 1
#define SPECULAR_PHONG 2
#define ESTIMATE_REPRESENTATIVE 0
#define ESTIMATE_CENTROID 1

/* G-buffer and output planes (SoA): plane k of an array starts at k * plane_stride, with
 * plane_stride a multiple of VEC; pixels past the image are padding (material id -1).
 * With POSITION_SPLIT the position array has 6 planes: high parts xyz, then low parts xyz. */

#endif
