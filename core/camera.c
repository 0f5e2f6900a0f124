/* camera.c - pinhole camera set-up and the default view (camera.h). */
#include "camera.h"

#include <math.h>
#include <string.h>

#include "err.h"

#define CAM_PI 3.14159265358979323846

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void cross3(const double a[3], const double b[3], double o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

static int normalize3(double v[3])
{
    double l = sqrt(dot3(v, v));
    if (!(l > 0) || !isfinite(l))
        return -1;
    for (int k = 0; k < 3; k++)
        v[k] /= l;
    return 0;
}

void camera_default_view(const mesh_t *m, double fov_deg, uint32_t w, uint32_t h, double eye[3],
                         double target[3], double up[3])
{
    double dir[3] = CAMERA_DEFAULT_DIR, yup[3] = {0, 1, 0}, right[3], cup[3];
    normalize3(dir);
    double ext[3], r2 = 0, cmax = 0;
    for (int k = 0; k < 3; k++) {
        target[k] = 0.5 * (m->lo[k] + m->hi[k]);
        ext[k] = 0.5 * (m->hi[k] - m->lo[k]);
        r2 += ext[k] * ext[k];
        cmax = fmax(cmax, fabs(target[k]));
    }
    double r = sqrt(r2);
    if (!(r > 0)) { /* a point: any small box around it */
        r = fmax(1e-3 * cmax, 1e-3);
        ext[0] = ext[1] = ext[2] = r;
    }
    /* camera basis: forward = -dir, right = forward x up, up' = right x forward */
    double fwd[3] = {-dir[0], -dir[1], -dir[2]};
    cross3(fwd, yup, right);
    normalize3(right);
    cross3(right, fwd, cup);
    double tv = tan(0.5 * fov_deg * CAM_PI / 180.0), th = tv * (h ? (double)w / h : 1.0);
    /* the smallest distance at which all eight box corners project into the
     * image (with a 5% margin): corner c at depth dist - c.dir must satisfy
     * |c.right| <= th' (dist - c.dir) and |c.up| <= tv' (dist - c.dir) */
    double dist = 0;
    const double margin = 0.95;
    for (int i = 0; i < 8; i++) {
        double c[3] = {(i & 1 ? 1 : -1) * ext[0], (i & 2 ? 1 : -1) * ext[1],
                       (i & 4 ? 1 : -1) * ext[2]};
        double along = dot3(c, dir), x = fabs(dot3(c, right)), y = fabs(dot3(c, cup));
        dist = fmax(dist, along + x / (th * margin));
        dist = fmax(dist, along + y / (tv * margin));
    }
    dist = fmax(dist, 1.05 * r); /* the eye stays outside the bounding sphere */
    for (int k = 0; k < 3; k++)
        eye[k] = target[k] + dist * dir[k];
    up[0] = 0, up[1] = 1, up[2] = 0;
}

int camera_init(camera *c, const double eye[3], const double target[3], const double up[3],
                double fov_deg, uint32_t w, uint32_t h, const double offset[3], char *err,
                size_t errlen)
{
    memset(c, 0, sizeof *c);
    if (w < 1 || h < 1)
        return bvh_seterr(err, errlen, BVH_EINVAL, "camera: image size %ux%u is empty", w, h);
    if (!(fov_deg > 0 && fov_deg < 180))
        return bvh_seterr(err, errlen, BVH_EINVAL, "camera: fov %g is not in (0, 180) degrees",
                          fov_deg);
    double f[3], u[3], r[3];
    for (int k = 0; k < 3; k++) {
        if (!isfinite(eye[k]) || !isfinite(target[k]) || !isfinite(up[k]))
            return bvh_seterr(err, errlen, BVH_EINVAL, "camera: eye, target and up must be finite");
        f[k] = target[k] - eye[k];
        u[k] = up[k];
    }
    if (normalize3(f))
        return bvh_seterr(err, errlen, BVH_EINVAL, "camera: eye and target coincide");
    cross3(f, u, r);
    if (normalize3(r) || dot3(r, r) < 0.5) {
        double alt[3] = {0, fabs(f[1]) > 0.99 ? 0 : 1, fabs(f[1]) > 0.99 ? 1 : 0};
        cross3(f, alt, r);
        normalize3(r);
    }
    cross3(r, f, u);
    double th = tan(0.5 * fov_deg * CAM_PI / 180.0), aspect = (double)w / h;
    c->width = w;
    c->height = h;
    for (int k = 0; k < 3; k++) {
        c->eye[k] = eye[k];
        c->fwd[k] = f[k];
        c->right[k] = r[k];
        c->up[k] = u[k];
        c->o[k] = (float)(eye[k] - (offset ? offset[k] : 0.0));
        c->corner[k] = (float)(f[k] - r[k] * th * aspect + u[k] * th);
        c->du[k] = (float)(r[k] * 2.0 * th * aspect / w);
        c->dv[k] = (float)(-u[k] * 2.0 * th / h);
    }
    return BVH_OK;
}
