/* camera.h - the renderer's pinhole camera.
 *
 * Eye, target and up are doubles in the INPUT's frame; rays come out in the
 * mesh frame (eye - m->offset computed in double, then float), one through the
 * centre of each pixel, pixel (0, 0) at the top left. fov_deg is the vertical
 * field of view. */
#ifndef BVH_CAMERA_H
#define BVH_CAMERA_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "mesh.h"
#include "trace.h"

typedef struct camera {
    uint32_t width, height;
    double eye[3], fwd[3], right[3], up[3]; /* input frame, orthonormal basis */
    float o[3];      /* eye in the mesh frame */
    float corner[3]; /* direction through the top-left image corner */
    float du[3];     /* direction step per pixel to the right */
    float dv[3];     /* direction step per pixel down */
} camera;

/* The default view used when none is given (documented in render.h): looks
 * at the centre of the mesh's box from direction CAMERA_DEFAULT_DIR (front,
 * right, above), up = +y, from the nearest distance at which every vertex of
 * every triangle projects inside the central 95% of the image (so the
 * geometry itself, not its box, fills the frame: its widest extent reaches
 * 95% of the width or height), and at least 1.05 times the radius of the
 * sphere around the centre that holds those vertices (the eye never sits
 * inside the geometry's bounding sphere). O(triangles). */
#define CAMERA_DEFAULT_DIR {0.45, 0.35, 1.0}
void camera_default_view(const mesh_t *m, double fov_deg, uint32_t w, uint32_t h, double eye[3],
                         double target[3], double up[3]);

/* The same fit looking at the box centre from direction view_dir (need not
 * be unit; from the centre towards the eye); up = +y, or +z when view_dir is
 * within 2.6 degrees of the y axis. camera_default_view is this with
 * CAMERA_DEFAULT_DIR. */
void camera_fit_view(const mesh_t *m, const double view_dir[3], double fov_deg, uint32_t w,
                     uint32_t h, double eye[3], double target[3], double up[3]);

/* Sets up the camera. Fails (BVH_EINVAL) when eye == target, a value is not
 * finite, fov_deg is outside (0, 180) or the size is empty. An up vector that
 * is zero or parallel to the view direction is replaced by +y (or +z when the
 * view is along y). */
int camera_init(camera *c, const double eye[3], const double target[3], const double up[3],
                double fov_deg, uint32_t w, uint32_t h, const double offset[3], char *err,
                size_t errlen);

/* The primary ray through the centre of pixel (x, y); direction not
 * normalized, tmax = +inf. */
static inline void camera_ray(const camera *c, uint32_t x, uint32_t y, trace_ray *r)
{
    float fx = (float)x + 0.5f, fy = (float)y + 0.5f;
    for (int k = 0; k < 3; k++) {
        r->o[k] = c->o[k];
        r->d[k] = c->corner[k] + fx * c->du[k] + fy * c->dv[k];
    }
    r->tmax = (float)INFINITY;
}

#endif
