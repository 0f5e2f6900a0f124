/* test_trace_render.c - render statistics (render.h), the camera
 * (camera.h), shadow-ray offsets (no acne, no light leaks, also far from the
 * origin) and the image helpers (image.h). */
#include "test_trace_util.h"

#include "camera.h"
#include "image.h"
#include "render.h"

static const double ORIGIN[3] = {0, 0, 0};

static int tree_for(const mesh_t *m, bvh_t *t)
{
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    return bvh_build(m, &o, t, NULL, 0);
}

static void t_render_stats(void)
{
    mesh_t m;
    CHECK(mk_sphere(&m, 32, 16, ORIGIN, 1.0) == 0);
    bvh_t t;
    CHECK(tree_for(&m, &t) == 0);
    render_params p;
    render_params_default(&p);
    CHECK(p.shadows == 1 && p.threads == 1 && p.repeats == 3 && p.tracer == RENDER_TRACER_WIDE);
    p.width = 67; /* not a multiple of the tile size */
    p.height = 45;
    p.repeats = 2;
    render_stats a, b, c;
    image_rgb ia, ib, ha;
    char err[256];
    CHECKF(render_run(&m, &t, &p, &a, &ia, &ha, err, sizeof err) == 0, "%s", err);
    /* a closed object: the default views, each of the full size, all outside */
    CHECKF(a.nviews == RENDER_DEFAULT_VIEWS, "%u views", a.nviews);
    for (uint32_t v = 0; v < a.nviews; v++)
        CHECK(!a.views[v].view.inside);
    CHECK(a.primary_rays == 67 * 45 * a.nviews);
    CHECK(a.primary_hits > 0 && a.primary_hits < a.primary_rays);
    CHECK(a.shadow_rays == a.primary_hits && a.shadow_hits > 0 && a.shadow_hits < a.shadow_rays);
    CHECK(a.diffuse_rays == a.primary_hits && a.walk[a.selected].kind[RENDER_DIFFUSE].seconds > 0 &&
          a.walk[RENDER_TRACER_BINARY].kind[RENDER_DIFFUSE].nodes_per_ray > 0);
    /* both walks timed and counted, with the same rays and hits */
    for (int k = 0; k < RENDER_KINDS; k++) {
        const render_kind_stats *f = &a.walk[RENDER_TRACER_WIDE].kind[k],
                                *bk = &a.walk[RENDER_TRACER_BINARY].kind[k];
        CHECKF(f->rays == bk->rays && f->hits == bk->hits, "kind %d: %llu/%llu rays", k,
               (unsigned long long)f->rays, (unsigned long long)bk->rays);
        CHECK(f->seconds > 0 && bk->seconds > 0 && f->nodes_per_ray > 0);
    }
    CHECK(a.seconds > 0 && a.mrays_per_s > 0 && a.walk[a.selected].kind[RENDER_PRIMARY].mrays_per_s > 0 &&
          a.walk[a.selected].kind[RENDER_SHADOW].mrays_per_s > 0);
    CHECK(a.nodes_per_ray > 0 && a.tris_per_ray > 0 && a.walk[RENDER_TRACER_BINARY].kind[RENDER_PRIMARY].nodes_per_ray > 0);
    CHECK(fabs(a.sah_cost - bvh_cost(&t, BVH_COST_DEFAULT)) < 1e-12);
    CHECK(a.threads == 1 && a.repeats == 2 && a.tracer != NULL);
    CHECK(ia.width == 67 && ia.height == 45 && ia.px && ha.width == 67 && ha.px);
    /* the render builds only what it uses (render.h): the binary tree and
     * the fast path's wide one; the binary tracer gets the binary tree alone */
    trace_bvh lf, lb, la;
    CHECK(trace_bvh_build_layout(&lf, &t, &m, TRACE_LAYOUT_BINARY | TRACE_LAYOUT_FAST, NULL, 0) ==
          0);
    CHECK(trace_bvh_build_layout(&lb, &t, &m, TRACE_LAYOUT_BINARY, NULL, 0) == 0);
    CHECK(trace_bvh_build(&la, &t, &m, NULL, 0) == 0);
    size_t fast_bytes = trace_bvh_bytes(&lf), bin_bytes = trace_bvh_bytes(&lb);
    CHECKF(a.trace_bytes == fast_bytes && fast_bytes < trace_bvh_bytes(&la), "%zu %zu %zu",
           a.trace_bytes, fast_bytes, trace_bvh_bytes(&la));
    CHECK(!strcmp(a.tracer, trace_walk_kind(&la, 1, 0)) &&
          !strcmp(a.shadow_tracer, trace_walk_kind(&la, 1, 1)));
    trace_bvh_free(&lf);
    trace_bvh_free(&lb);
    trace_bvh_free(&la);
    /* the same rays on two threads and with the binary tracer: same counts and image */
    p.threads = 2;
    p.tracer = RENDER_TRACER_BINARY;
    CHECKF(render_run(&m, &t, &p, &b, &ib, NULL, err, sizeof err) == 0, "%s", err);
    CHECK(b.primary_hits == a.primary_hits && b.shadow_hits == a.shadow_hits &&
          b.diffuse_hits == a.diffuse_hits && b.diffuse_rays == a.diffuse_rays);
    CHECK(!b.walk[RENDER_TRACER_WIDE].timed && b.walk[RENDER_TRACER_BINARY].timed);
    CHECK(b.nodes_per_ray == a.nodes_per_ray && b.tris_per_ray == a.tris_per_ray);
    CHECK(memcmp(ia.px, ib.px, (size_t)67 * 45 * 3) == 0);
    CHECK(b.threads == 2 && !strcmp(b.tracer, "bvh2") && !strcmp(b.shadow_tracer, "bvh2"));
    CHECK(b.trace_bytes == bin_bytes && bin_bytes < fast_bytes);
    image_free(&ib);
    /* shadows off */
    p.shadows = 0;
    p.threads = 1;
    CHECK(render_run(&m, &t, &p, &c, NULL, NULL, err, sizeof err) == 0);
    CHECK(c.shadow_rays == 0 && c.shadow_hits == 0 && c.primary_hits == a.primary_hits);
    image_free(&ia);
    image_free(&ha);
    bvh_free(&t);
    mesh_free(&m);
}

static void t_render_camera_light(void)
{
    mesh_t m;
    const double cen[3] = {100, 200, -50};
    CHECK(mk_cube(&m, 4, cen, 1.0) == 0);
    bvh_t t;
    CHECK(tree_for(&m, &t) == 0);
    render_params p;
    render_params_default(&p);
    p.width = 32;
    p.height = 32;
    p.repeats = 1;
    p.has_camera = 1;
    const double eye[3] = {100, 200, -45}, up[3] = {0, 1, 0};
    memcpy(p.eye, eye, sizeof eye);
    memcpy(p.target, cen, sizeof cen);
    memcpy(p.up, up, sizeof up);
    p.fov_deg = 40;
    render_stats st;
    char err[256];
    CHECKF(render_run(&m, &t, &p, &st, NULL, NULL, err, sizeof err) == 0, "%s", err);
    CHECK(st.primary_hits > 32 * 32 / 4);
    /* up parallel to the view: replaced, still renders */
    const double up2[3] = {0, 0, 1};
    memcpy(p.up, up2, sizeof up2);
    CHECK(render_run(&m, &t, &p, &st, NULL, NULL, err, sizeof err) == 0 && st.primary_hits > 0);
    /* a light inside the cube: shadow rays leave from the light's side of the
     * surface (inside) and see it, but the visible outside is unlit */
    p.has_light = 1;
    memcpy(p.light, cen, sizeof cen);
    image_rgb im;
    CHECK(render_run(&m, &t, &p, &st, &im, NULL, err, sizeof err) == 0);
    CHECKF(st.shadow_hits == 0 && st.shadow_rays > 0, "%llu of %llu", (unsigned long long)st.shadow_hits,
           (unsigned long long)st.shadow_rays);
    uint8_t amb[3], bg[3];
    image_shade(0, 1, amb);
    image_background(bg);
    for (size_t i = 0; i < (size_t)32 * 32; i++)
        CHECK(memcmp(im.px + 3 * i, amb, 3) == 0 || memcmp(im.px + 3 * i, bg, 3) == 0);
    image_free(&im);
    /* and outside, above the cube, the top is lit, the rest is not occluded
     * but faces away */
    const double above[3] = {100, 210, -50};
    memcpy(p.light, above, sizeof above);
    CHECK(render_run(&m, &t, &p, &st, NULL, NULL, err, sizeof err) == 0);
    /* errors */
    memcpy(p.eye, cen, sizeof cen);
    CHECK(render_run(&m, &t, &p, &st, NULL, NULL, err, sizeof err) == BVH_EINVAL);
    memcpy(p.eye, eye, sizeof eye);
    p.light[0] = NAN;
    CHECK(render_run(&m, &t, &p, &st, NULL, NULL, err, sizeof err) == BVH_EINVAL);
    p.has_light = 0;
    p.width = 0;
    image_rgb img;
    CHECK(render_run(&m, &t, &p, &st, &img, NULL, err, sizeof err) == BVH_EINVAL && !img.px);
    p.width = 8;
    p.fov_deg = 180;
    CHECK(render_run(&m, &t, &p, &st, NULL, NULL, err, sizeof err) == BVH_EINVAL);
    bvh_free(&t);
    mesh_free(&m);
}

/* Convex meshes cannot shadow themselves: from a hit facing the light the
 * shadow ray must be clear (no acne), from a hit facing away it must be
 * blocked by the mesh itself (no leak). */
static void acne_case(const mesh_t *m, const char *what)
{
    bvh_t t;
    CHECK(tree_for(m, &t) == 0);
    trace_bvh tb;
    CHECK(trace_bvh_build(&tb, &t, m, NULL, 0) == 0);
    uint32_t W = 96, H = 72, acne = 0, leak = 0, lit = 0, dark = 0;
    double eye[3], target[3], up[3];
    camera_default_view(m, 45, W, H, eye, target, up);
    camera cam;
    CHECK(camera_init(&cam, eye, target, up, 45, W, H, m->offset, NULL, 0) == 0);
    double r = 0;
    for (int k = 0; k < 3; k++)
        r = fmax(r, m->hi[k] - m->lo[k]);
    const double dirs[3][3] = {{0.5, 2.5, 1.5}, {-1, 0.2, -0.3}, {0.1, -1, 2}};
    for (int li = 0; li < 3; li++) {
        double light[3];
        for (int k = 0; k < 3; k++)
            light[k] = 0.5 * (m->lo[k] + m->hi[k]) + 2 * r * dirs[li][k] - m->offset[k];
        for (uint32_t y = 0; y < H; y++)
            for (uint32_t x = 0; x < W; x++) {
                trace_ray pr, sr;
                trace_hit h;
                camera_ray(&cam, x, y, &pr);
                if (!trace_closest4(&tb, &pr, &h, NULL))
                    continue;
                double nv[3], ld[3];
                render_shadow_ray(m, &h, pr.d, light, &sr, nv, ld);
                /* outward normal of the hit triangle */
                double n[3], e1[3], e2[3], dot = 0;
                for (int k = 0; k < 3; k++) {
                    e1[k] = (double)tri_vert(m, h.tri, 1)[k] - tri_vert(m, h.tri, 0)[k];
                    e2[k] = (double)tri_vert(m, h.tri, 2)[k] - tri_vert(m, h.tri, 0)[k];
                }
                n[0] = e1[1] * e2[2] - e1[2] * e2[1];
                n[1] = e1[2] * e2[0] - e1[0] * e2[2];
                n[2] = e1[0] * e2[1] - e1[1] * e2[0];
                double nl = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
                for (int k = 0; k < 3; k++)
                    dot += n[k] / nl * ld[k];
                int occ = trace_occluded4(&tb, &sr, NULL, NULL);
                CHECK(occ == trace_occluded(&tb, &sr, NULL, NULL));
                if (dot > 1e-3) {
                    lit++;
                    acne += (uint32_t)occ;
                } else if (dot < -1e-3) {
                    dark++;
                    leak += (uint32_t)!occ;
                }
            }
    }
    trace_bvh_free(&tb);
    bvh_free(&t);
    CHECKF(acne == 0 && leak == 0 && lit > 100 && dark > 100,
           "%s: %u acne of %u lit, %u leaks of %u dark", what, acne, lit, leak, dark);
}

static void t_shadow_acne(void)
{
    mesh_t m;
    CHECK(mk_sphere(&m, 64, 32, ORIGIN, 1.0) == 0);
    acne_case(&m, "sphere");
    mesh_free(&m);
    if (test_failed())
        return;
    const double far[3] = {1e7, -1e7, 1e7};
    CHECK(mk_sphere(&m, 64, 32, far, 2.0) == 0);
    acne_case(&m, "sphere at 1e7");
    mesh_free(&m);
    if (test_failed())
        return;
    CHECK(mk_cube(&m, 10, far, 0.01) == 0);
    acne_case(&m, "small cube at 1e7");
    mesh_free(&m);
    if (test_failed())
        return;
    CHECK(mk_cube(&m, 10, ORIGIN, 1e4) == 0);
    acne_case(&m, "large cube");
    mesh_free(&m);
}

static void t_camera_default(void)
{
    mesh_t m;
    const double c[3] = {5, 5, 5};
    CHECK(mk_cube(&m, 2, c, 1.0) == 0);
    double eye[3], target[3], up[3];
    camera_default_view(&m, 45, 64, 48, eye, target, up);
    CHECK(fabs(target[0] - 5) < 1e-9 && fabs(target[1] - 5) < 1e-9 && up[1] == 1);
    CHECK(eye[2] > 6 && eye[1] > 5 && eye[0] > 5); /* in front, above, right */
    camera cam;
    CHECK(camera_init(&cam, eye, target, up, 45, 64, 48, m.offset, NULL, 0) == 0);
    /* every box corner projects inside the image: the corner rays of the
     * image pass outside the box */
    bvh_t t;
    trace_bvh tb;
    CHECK(mk_tree(&m, BVH_BUILD_SAH_BINNED, 1, &t, &tb) == 0);
    trace_ray r;
    uint32_t cx[4] = {0, 63, 0, 63}, cy[4] = {0, 0, 47, 47};
    for (int i = 0; i < 4; i++) {
        camera_ray(&cam, cx[i], cy[i], &r);
        CHECK(!trace_occluded(&tb, &r, NULL, NULL));
    }
    camera_ray(&cam, 32, 24, &r);
    CHECK(trace_occluded(&tb, &r, NULL, NULL));
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
    const double zero[3] = {0, 0, 0};
    CHECK(camera_init(&cam, zero, zero, up, 45, 8, 8, NULL, NULL, 0) == BVH_EINVAL);
    CHECK(camera_init(&cam, eye, target, up, 0, 8, 8, NULL, NULL, 0) == BVH_EINVAL);
    CHECK(camera_init(&cam, eye, target, up, 45, 0, 8, NULL, NULL, 0) == BVH_EINVAL);
}

/* The default view fits the geometry, not its box: every vertex projects
 * inside the central 95% of the image, one reaches that border (the framing
 * is tight), and a sphere (whose box corners lie far outside it) covers about
 * half of a 4:3 image. */
static void fit_case(const mesh_t *m, uint32_t w, uint32_t h, double *hit_frac)
{
    *hit_frac = 0;
    double eye[3], target[3], up[3];
    camera_default_view(m, 45, w, h, eye, target, up);
    camera cam;
    CHECK(camera_init(&cam, eye, target, up, 45, w, h, m->offset, NULL, 0) == 0);
    double tv = tan(0.5 * 45 * 3.14159265358979323846 / 180), th = tv * w / h, worst = 0;
    int inside = 1;
    for (uint32_t i = 0; i < m->nverts; i++) {
        double d[3], z = 0, x = 0, y = 0;
        for (int k = 0; k < 3; k++)
            d[k] = (double)m->pos[3 * i + k] + m->offset[k] - cam.eye[k];
        for (int k = 0; k < 3; k++) {
            z += d[k] * cam.fwd[k];
            x += d[k] * cam.right[k];
            y += d[k] * cam.up[k];
        }
        double e = fmax(fabs(x / z) / th, fabs(y / z) / tv);
        inside &= z > 0 && e <= 0.95 * (1 + 1e-9);
        worst = fmax(worst, e);
    }
    CHECKF(inside && worst > 0.95 * (1 - 1e-6), "largest projected extent %.6f of the image", worst);
    bvh_t t;
    CHECK(tree_for(m, &t) == 0);
    trace_bvh tb;
    CHECK(trace_bvh_build(&tb, &t, m, NULL, 0) == 0);
    uint32_t hits = 0;
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++) {
            trace_ray r;
            camera_ray(&cam, x, y, &r);
            hits += (uint32_t)trace_occluded(&tb, &r, NULL, NULL);
        }
    *hit_frac = (double)hits / ((double)w * h);
    trace_bvh_free(&tb);
    bvh_free(&t);
}

static void t_camera_fits_geometry(void)
{
    mesh_t m;
    const double c[3] = {100, -50, 20};
    CHECK(mk_sphere(&m, 48, 24, c, 3.0) == 0);
    double frac;
    fit_case(&m, 64, 48, &frac);
    CHECKF(frac > 0.45 && frac < 0.6, "sphere covers %.3f of the image", frac);
    mesh_free(&m);
    CHECK(mk_grid(&m, 12) == 0); /* nearly flat: a low wave over a square */
    fit_case(&m, 48, 64, &frac);
    CHECK(frac > 0.2);
    mesh_free(&m);
}

static void t_image(void)
{
    image_rgb img;
    CHECK(image_init(&img, 0, 5, NULL, 0) == BVH_EINVAL && img.px == NULL);
    image_free(&img);
    uint32_t counts[6] = {0, 1, 2, 3, 4, 8};
    CHECK(image_heatmap(&img, counts, 3, 2, 0, NULL, 0) == 0);
    uint8_t lo[3], hi[3];
    image_heat_color(0, lo);
    image_heat_color(1, hi);
    CHECK(memcmp(img.px, lo, 3) == 0 && memcmp(img.px + 15, hi, 3) == 0);
    image_free(&img);
    CHECK(image_heatmap(&img, counts, 3, 2, 4, NULL, 0) == 0); /* 4 and 8 at the top */
    CHECK(memcmp(img.px + 12, hi, 3) == 0 && memcmp(img.px + 15, hi, 3) == 0 &&
          memcmp(img.px + 9, hi, 3) != 0);
    image_heat_color(NAN, lo);
    image_heat_color(-3, hi);
    CHECK(memcmp(lo, hi, 3) == 0);
    image_free(&img);
    CHECK(img.px == NULL);
    uint8_t a[3], b[3];
    image_shade(1, 1, a);
    image_shade(1, 0, b);
    CHECK(a[0] > b[0] && a[1] > b[1]);
}

/* The shaded image depends on the hits only, so two trees give the same
 * pixels (one image serves before and after); heat maps of two trees share
 * one scale through heat_top. */
static void t_image_and_heat_scale(void)
{
    mesh_t m;
    CHECK(mk_sphere(&m, 40, 20, ORIGIN, 1.0) == 0);
    bvh_t ta, tm;
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    CHECK(bvh_build(&m, &o, &ta, NULL, 0) == 0);
    o.builder = BVH_BUILD_MEDIAN;
    CHECK(bvh_build(&m, &o, &tm, NULL, 0) == 0);
    render_params p;
    render_params_default(&p);
    p.width = 40;
    p.height = 30;
    p.repeats = 1;
    render_stats sa, sm, s2;
    image_rgb ia, im, ha, hm, h2;
    char err[256];
    CHECKF(render_run(&m, &ta, &p, &sa, &ia, &ha, err, sizeof err) == 0, "%s", err);
    CHECK(render_run(&m, &tm, &p, &sm, &im, &hm, err, sizeof err) == 0);
    CHECK(sa.primary_hits == sm.primary_hits && memcmp(ia.px, im.px, (size_t)40 * 30 * 3) == 0);
    CHECK(sa.heat_max > 0 && sm.heat_max > 0);
    /* on its own scale a map reaches the top of the ramp; on twice its
     * largest count no pixel does, and the darkest stay as they were */
    uint8_t top[3];
    image_heat_color(1, top);
    int own = 0, scaled = 0;
    p.heat_top = 2 * sm.heat_max;
    CHECK(render_run(&m, &tm, &p, &s2, NULL, &h2, err, sizeof err) == 0);
    CHECK(s2.heat_max == sm.heat_max);
    for (size_t i = 0; i < (size_t)40 * 30; i++) {
        own += !memcmp(hm.px + 3 * i, top, 3);
        scaled += !memcmp(h2.px + 3 * i, top, 3);
    }
    CHECKF(own > 0 && scaled == 0, "top pixels: own scale %d, doubled scale %d", own, scaled);
    image_free(&ia);
    image_free(&im);
    image_free(&ha);
    image_free(&hm);
    image_free(&h2);
    bvh_free(&ta);
    bvh_free(&tm);
    mesh_free(&m);
}

static const test_case cases[] = {
    {"render_stats", t_render_stats},
    {"image_and_heat_scale", t_image_and_heat_scale},
    {"render_camera_light", t_render_camera_light},
    {"shadow_acne_and_leaks", t_shadow_acne},
    {"camera_default", t_camera_default},
    {"camera_fits_geometry", t_camera_fits_geometry},
    {"image", t_image},
    {NULL, NULL},
};

TEST_MAIN(cases)
