/* Light lists for tiled and clustered shading (Andersson 2009; Olsson & Assarsson 2011;
 * Olsson, Billeter & Assarsson 2012). One work-item per list (a screen tile, or a tile's
 * depth slice): it tests every point light's influence sphere against the list's bounding
 * box — the axis-aligned box of the G-buffer positions the list shades, eye-relative —
 * 16 lights at a time over SoA planes.
 *
 * Two passes, so a list never overflows: count_lights writes each list's length, the host
 * turns lengths into offsets (an exclusive scan), fill_lights writes the indices (ascending,
 * so the image does not depend on scheduling).
 *
 * Sphere-box test (Arvo 1990): squared distance from the centre to the box
 * = sum over axes of max(lo - c, 0, c - hi)^2; the light reaches the box iff it is <= r^2.
 * Padding lights have r^2 = -1 and never hit. */

#define BOX_HITS(j)                                                                        \
    float16 cx = vload16((j), light_x), cy = vload16((j), light_y), cz = vload16((j), light_z); \
    float16 ex = fmax(fmax(lo_x - cx, cx - hi_x), 0.0f);                                   \
    float16 ey = fmax(fmax(lo_y - cy, cy - hi_y), 0.0f);                                   \
    float16 ez = fmax(fmax(lo_z - cz, cz - hi_z), 0.0f);                                   \
    int16 hit = (ex * ex + ey * ey + ez * ez) <= vload16((j), light_r2);

#define LOAD_BOX()                                                                         \
    const int list = get_global_id(0);                                                     \
    const float lo_x = box[6 * list + 0], lo_y = box[6 * list + 1], lo_z = box[6 * list + 2]; \
    const float hi_x = box[6 * list + 3], hi_y = box[6 * list + 4], hi_z = box[6 * list + 5];

__kernel void count_lights(__global const float *restrict box, /* 6 per list: lo xyz, hi xyz */
                           __global const float *restrict light_x,
                           __global const float *restrict light_y,
                           __global const float *restrict light_z,
                           __global const float *restrict light_r2, const int n_blocks,
                           __global int *restrict counts)
{
    LOAD_BOX()
    int16 acc = (int16)(0);
    for (int j = 0; j < n_blocks; ++j) {
        BOX_HITS(j)
        acc -= hit; /* a true comparison is -1 */
    }
    int lanes[16];
    vstore16(acc, 0, lanes);
    int total = 0;
    for (int k = 0; k < 16; ++k)
        total += lanes[k];
    counts[list] = total;
}

__kernel void fill_lights(__global const float *restrict box,
                          __global const float *restrict light_x,
                          __global const float *restrict light_y,
                          __global const float *restrict light_z,
                          __global const float *restrict light_r2, const int n_blocks,
                          __global const int *restrict offsets, /* (first, count) per list */
                          __global int *restrict light_index)
{
    LOAD_BOX()
    int w = offsets[2 * list];
    for (int j = 0; j < n_blocks; ++j) {
        BOX_HITS(j)
        if (any(hit)) {
            int lanes[16];
            vstore16(hit, 0, lanes);
            for (int k = 0; k < 16; ++k)
                if (lanes[k])
                    light_index[w++] = 16 * j + k;
        }
    }
}
