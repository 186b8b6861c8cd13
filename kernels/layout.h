/* Host <-> kernel data layout. Mirrored by src/manylights/layout.py; tests/test_layout.py
 * parses this file and checks that both agree. Change both together. */
#ifndef MANYLIGHTS_LAYOUT_H
#define MANYLIGHTS_LAYOUT_H

/* One light record: `real` values, LIGHT_STRIDE per light.
 * Point lights:       xyz = position relative to the eye, RGB = I*C, INV_RADIUS = 1/r (windowed).
 * Directional lights: xyz = unit direction towards the light,  RGB = I*C. */
#define LIGHT_STRIDE 8
#define LIGHT_X 0
#define LIGHT_Y 1
#define LIGHT_Z 2
#define LIGHT_R 4
#define LIGHT_G 5
#define LIGHT_B 6
#define LIGHT_INV_RADIUS 7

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

/* Option codes for -D ATTENUATION=... and -D SPECULAR=... */
#define ATTENUATION_NONE 0
#define ATTENUATION_INVERSE_SQUARE 1
#define ATTENUATION_WINDOWED 2
#define SPECULAR_NONE 0
#define SPECULAR_BLINN_PHONG 1
#define SPECULAR_PHONG 2

/* G-buffer and output planes (SoA): plane k of an array starts at k * plane_stride, with
 * plane_stride a multiple of VEC; pixels past the image are padding (material id -1). */

#endif
