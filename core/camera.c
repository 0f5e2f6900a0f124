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

/* One point p (relative to the target) into the fit: the distance along dir
 * at which p projects inside the central `margin` of the image. */
static double fit_point(const double p[3], const double dir[3], const double right[3],
                        const double cup[3], double th, double tv, double dist)
{
    const double margin = 0.95;
    double along = dot3(p, dir), x = fabs(dot3(p, right)), y = fabs(dot3(p, cup));
    dist = fmax(dist, along + x / (th * margin));
    return fmax(dist, along + y / (tv * margin));
}

void camera_fit_view(const mesh_t *m, const double view_dir[3], double fov_deg, uint32_t w,
                     uint32_t h, double eye[3], double target[3], double up[3])
{
    double dir[3] = {view_dir[0], view_dir[1], view_dir[2]}, yup[3] = {0, 1, 0}, right[3], cup[3];
    if (normalize3(dir))
        dir[0] = 0, dir[1] = 0, dir[2] = 1;
    if (fabs(dir[1]) > 0.999) /* looking along y: +z is up */
        yup[1] = 0, yup[2] = 1;
    double cmax = 0, ctr[3]; /* ctr: the box centre in the mesh frame */
    for (int k = 0; k < 3; k++) {
        target[k] = 0.5 * (m->lo[k] + m->hi[k]);
        ctr[k] = target[k] - m->offset[k];
        cmax = fmax(cmax, fabs(target[k]));
    }
    /* camera basis: forward = -dir, right = forward x up, up' = right x forward */
    double fwd[3] = {-dir[0], -dir[1], -dir[2]};
    cross3(fwd, yup, right);
    normalize3(right);
    cross3(right, fwd, cup);
    double tv = tan(0.5 * fov_deg * CAM_PI / 180.0), th = tv * (h ? (double)w / h : 1.0);
    /* The smallest distance at which every vertex of a triangle projects into
     * the image (p at depth dist - p.dir must satisfy |p.right| <= th' (dist -
     * p.dir) and |p.up| <= tv' (dist - p.dir)), and r: the radius of the
     * sphere around the centre that holds them. Unreferenced vertices do not
     * count: they are not drawn. */
    double dist = 0, r2 = 0;
    for (size_t i = 0; i < 3 * (size_t)m->ntris; i++) {
        const float *v = m->pos + 3 * (size_t)m->idx[i];
        double p[3] = {(double)v[0] - ctr[0], (double)v[1] - ctr[1], (double)v[2] - ctr[2]};
        dist = fit_point(p, dir, right, cup, th, tv, dist);
        r2 = fmax(r2, dot3(p, p));
    }
    double r = sqrt(r2);
    if (!(r > 0)) { /* a point (or no triangles): a small box around it */
        r = fmax(1e-3 * cmax, 1e-3);
        for (int i = 0; i < 8; i++) {
            double c[3] = {(i & 1 ? r : -r), (i & 2 ? r : -r), (i & 4 ? r : -r)};
            dist = fit_point(c, dir, right, cup, th, tv, dist);
        }
    }
    dist = fmax(dist, 1.05 * r); /* the eye stays outside that sphere */
    for (int k = 0; k < 3; k++) {
        eye[k] = target[k] + dist * dir[k];
        up[k] = yup[k];
    }
}

void camera_default_view(const mesh_t *m, double fov_deg, uint32_t w, uint32_t h, double eye[3],
                         double target[3], double up[3])
{
    const double dir[3] = CAMERA_DEFAULT_DIR;
    camera_fit_view(m, dir, fov_deg, w, h, eye, target, up);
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
