/* test_render_views.c - the renderer's automatic views (render_views.h), its
 * diffuse bounce rays (render.h) and the render errors a job keeps in its
 * result (job.h). Scenes come from gen.h: "room" is an enclosure (objects
 * inside an inward-wound box, as a game map in its sky box), "sphere" a
 * closed object. */
#include "test_trace_util.h"

#include "build.h"
#include "camera.h"
#include "gen.h"
#include "job.h"
#include "params.h"
#include "render.h"
#include "render_views.h"

static int gen_mesh_of(const char *kind, uint32_t tris, mesh_t *m)
{
    gen_mesh g;
    char err[256];
    if (gen_scene(kind, tris, 7, &g, err, sizeof err))
        return -1;
    int rc = gen_to_mesh(&g, m, err, sizeof err);
    gen_free(&g);
    return rc;
}

/* Reverses every triangle's winding (maps come with either). */
static void flip_winding(mesh_t *m)
{
    for (uint32_t t = 0; t < m->ntris; t++) {
        uint32_t x = m->idx[3 * (size_t)t + 1];
        m->idx[3 * (size_t)t + 1] = m->idx[3 * (size_t)t + 2];
        m->idx[3 * (size_t)t + 2] = x;
    }
}

static int layout_of(const mesh_t *m, bvh_t *t, trace_bvh *tb)
{
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    if (bvh_build(m, &o, t, NULL, 0))
        return -1;
    return trace_bvh_build(tb, t, m, NULL, 0);
}

static int inside_box(const mesh_t *m, const double p[3])
{
    for (int k = 0; k < 3; k++)
        if (!(p[k] > m->lo[k] && p[k] < m->hi[k]))
            return 0;
    return 1;
}

/* The room with its flat ceiling replaced by a bumpy one of fine triangles
 * facing into the room, as a cave's rock or a terrain map whose sky box
 * lacks a side (ons_reborn is open below its terrain): seen from above, the
 * scene shows detail, not a hull; from the other five sides a hull. */
static int cave_mesh(mesh_t *m)
{
    enum { N = 40 };
    gen_mesh g;
    char err[256];
    if (gen_scene("room", 20000, 7, &g, err, sizeof err))
        return -1;
    double *v = malloc((3 * (size_t)g.nverts + 3 * (N + 1) * (N + 1)) * sizeof *v);
    uint32_t *ix = malloc((3 * (size_t)g.ntris + 6 * N * N) * sizeof *ix), nt = 0;
    if (!v || !ix) {
        free(v);
        free(ix);
        gen_free(&g);
        return -1;
    }
    memcpy(v, g.v, 3 * (size_t)g.nverts * sizeof *v);
    for (uint32_t t = 0; t < g.ntris; t++) {
        const uint32_t *q = g.idx + 3 * (size_t)t;
        if (g.v[3 * q[0] + 1] == 100.0 && g.v[3 * q[1] + 1] == 100.0 &&
            g.v[3 * q[2] + 1] == 100.0)
            continue; /* the hull's ceiling */
        memcpy(ix + 3 * nt++, q, 3 * sizeof *q);
    }
    uint64_t seed = 99;
    uint32_t base = g.nverts;
    for (uint32_t z = 0; z <= N; z++)
        for (uint32_t x = 0; x <= N; x++) {
            double *p = v + 3 * (base + z * (N + 1) + x);
            seed = seed * 6364136223846793005ull + 1442695040888963407ull;
            p[0] = 100.0 * x / N;
            p[1] = 100.0 - 3.0 * (double)(seed >> 11) / 9007199254740992.0;
            p[2] = 100.0 * z / N;
        }
    for (uint32_t z = 0; z < N; z++)
        for (uint32_t x = 0; x < N; x++) {
            uint32_t a = base + z * (N + 1) + x, b = a + 1, c = a + N + 1, d = c + 1;
            uint32_t q[6] = {a, b, c, b, d, c}; /* facing -y: into the room */
            memcpy(ix + 3 * nt, q, sizeof q);
            nt += 2;
        }
    int rc = mesh_from_doubles(v, base + (N + 1) * (N + 1), ix, nt, m, err, sizeof err);
    free(v);
    free(ix);
    gen_free(&g);
    return rc;
}

/* An enclosure, in either winding, closed on every side or (cave) showing
 * detail to one side: inside views, each seeing geometry with at least 90 %
 * of its primary rays, lit (shadow rays cast and some lit), eyes apart. */
static void check_enclosure(int flipped, int cave)
{
    mesh_t m;
    CHECK((cave ? cave_mesh(&m) : gen_mesh_of("room", 20000, &m)) == 0);
    if (flipped)
        flip_winding(&m);
    bvh_t t;
    trace_bvh tb;
    CHECK(layout_of(&m, &t, &tb) == 0);
    render_view v[RENDER_MAX_VIEWS];
    uint32_t nv = 0;
    char err[256];
    CHECKF(render_views_pick(&m, &tb, 4, 45, 64, 48, v, &nv, err, sizeof err) == 0, "%s", err);
    CHECKF(nv == 4, "flipped %d cave %d: %u views", flipped, cave, nv);
    for (uint32_t i = 0; i < nv; i++) {
        CHECKF(v[i].inside && v[i].front >= RENDER_ENCLOSED, "flipped %d cave %d view %u: inside %d %g",
               flipped, cave, i, v[i].inside, v[i].front);
        CHECK(inside_box(&m, v[i].eye) && inside_box(&m, v[i].light));
        CHECK(v[i].fov_deg == RENDER_INSIDE_FOV);
        for (uint32_t j = 0; j < i; j++) {
            double d = 0;
            for (int k = 0; k < 3; k++)
                d += (v[i].eye[k] - v[j].eye[k]) * (v[i].eye[k] - v[j].eye[k]);
            CHECK(d > 0);
        }
    }
    render_params p;
    render_params_default(&p);
    p.width = 48;
    p.height = 32;
    p.repeats = 1;
    render_stats st;
    CHECKF(render_run(&m, &t, &p, &st, NULL, NULL, err, sizeof err) == 0, "%s", err);
    CHECK(st.nviews == 4);
    for (uint32_t i = 0; i < st.nviews; i++) {
        const render_kind_stats *k = st.views[i].walk[RENDER_TRACER_BINARY].kind;
        CHECKF(k[RENDER_PRIMARY].hits * 10 >= k[RENDER_PRIMARY].rays * 9,
               "flipped %d view %u: %llu of %llu primary hits", flipped, i,
               (unsigned long long)k[RENDER_PRIMARY].hits,
               (unsigned long long)k[RENDER_PRIMARY].rays);
        CHECK(k[RENDER_SHADOW].rays == k[RENDER_PRIMARY].hits);
        CHECKF(k[RENDER_SHADOW].hits < k[RENDER_SHADOW].rays, "view %u: all in shadow", i);
        CHECK(k[RENDER_DIFFUSE].rays == k[RENDER_PRIMARY].hits);
        /* a closed room: every bounce stays inside and hits */
        CHECK(k[RENDER_DIFFUSE].hits * 100 >= k[RENDER_DIFFUSE].rays * 99);
    }
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
}

static void t_views_enclosure(void)
{
    check_enclosure(0, 0);
    check_enclosure(1, 0);
    check_enclosure(0, 1);
    check_enclosure(1, 1);
}

/* A closed object: outside views around it, view 0 the default view. */
static void t_views_object(void)
{
    mesh_t m;
    CHECK(gen_mesh_of("sphere", 5000, &m) == 0);
    bvh_t t;
    trace_bvh tb;
    CHECK(layout_of(&m, &t, &tb) == 0);
    render_view v[RENDER_MAX_VIEWS];
    uint32_t nv = 0;
    char err[256];
    for (uint32_t want = 1; want <= RENDER_MAX_VIEWS; want = want < 8 ? want + 3 : want * 2) {
        CHECKF(render_views_pick(&m, &tb, want, 45, 64, 48, v, &nv, err, sizeof err) == 0, "%s",
               err);
        CHECKF(nv == want, "%u of %u views", nv, want);
        for (uint32_t i = 0; i < nv; i++)
            CHECK(!v[i].inside && !inside_box(&m, v[i].eye) && v[i].front > 0);
    }
    double eye[3], target[3], up[3], light[3];
    camera_default_view(&m, 45, 64, 48, eye, target, up);
    render_default_light(&m, light);
    CHECK(!memcmp(eye, v[0].eye, sizeof eye) && !memcmp(target, v[0].target, sizeof target) &&
          !memcmp(light, v[0].light, sizeof light));
    CHECK(render_views_pick(&m, &tb, 0, 45, 64, 48, v, &nv, err, sizeof err) == BVH_EINVAL);
    CHECK(render_views_pick(&m, &tb, 65, 45, 64, 48, v, &nv, err, sizeof err) == BVH_EINVAL &&
          strstr(err, "views"));
    /* the choice depends on the hits only: the same from another tree */
    bvh_t t2;
    trace_bvh tb2;
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    o.builder = BVH_BUILD_MEDIAN;
    CHECK(bvh_build(&m, &o, &t2, NULL, 0) == 0 && trace_bvh_build(&tb2, &t2, &m, NULL, 0) == 0);
    render_view w[RENDER_MAX_VIEWS];
    uint32_t nw = 0;
    CHECK(render_views_pick(&m, &tb, 4, 45, 64, 48, v, &nv, err, sizeof err) == 0);
    CHECK(render_views_pick(&m, &tb2, 4, 45, 64, 48, w, &nw, err, sizeof err) == 0);
    CHECK(nv == nw && !memcmp(v, w, nv * sizeof *v));
    trace_bvh_free(&tb2);
    bvh_free(&t2);
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
}

/* Bounce rays: deterministic, into the hemisphere on the viewer's side,
 * cosine-weighted (mean cos = 2/3), and their hits agree with the double-
 * precision brute force. */
static void t_bounce_rays(void)
{
    mesh_t m;
    CHECK(gen_mesh_of("room", 3000, &m) == 0);
    bvh_t t;
    trace_bvh tb;
    CHECK(layout_of(&m, &t, &tb) == 0);
    trace_ray r = {{50.0f - (float)m.offset[0], 50.0f - (float)m.offset[1],
                    50.0f - (float)m.offset[2]},
                   {0.0f, -1.0f, 0.0f},
                   INFINITY};
    trace_hit h;
    CHECK(trace_closest(&tb, &r, &h, NULL) == 1);
    double sum = 0;
    int n = 2000, bad = 0, mism = 0;
    for (int i = 0; i < n; i++) {
        trace_ray b, b2;
        render_bounce_ray(&m, &h, r.d, render_bounce_key(0, (uint64_t)i, 1), &b);
        render_bounce_ray(&m, &h, r.d, render_bounce_key(0, (uint64_t)i, 1), &b2);
        CHECK(!memcmp(&b, &b2, sizeof b));
        double l = sqrt((double)b.d[0] * b.d[0] + (double)b.d[1] * b.d[1] + (double)b.d[2] * b.d[2]);
        double c = (double)b.d[1] / l; /* the floor's viewer side is +y */
        bad += !(c > 0) || fabs(l - 1) > 1e-5 || !(b.o[1] > r.o[1] - 50.0f);
        sum += c;
        trace_hit bh, bf;
        int hit = trace_closest(&tb, &b, &bh, NULL), hitf = trace_closest4(&tb, &b, &bf, NULL);
        double o[3] = {b.o[0], b.o[1], b.o[2]}, d[3] = {b.d[0], b.d[1], b.d[2]};
        trace_ref_hit ref;
        int hr = trace_ref_closest(&m, o, d, INFINITY, &ref);
        mism += hit != hitf || bh.tri != bf.tri || bh.t != bf.t;
        mism += hit != hr || (hit && bh.tri != ref.tri && fabs(bh.t - ref.t) > 1e-4 * ref.t);
    }
    CHECKF(!bad, "%d bounce rays off the hemisphere", bad);
    CHECKF(!mism, "%d hit mismatches", mism);
    CHECKF(fabs(sum / n - 2.0 / 3.0) < 0.03, "mean cosine %g", sum / n);
    uint64_t k1 = render_bounce_key(0, 5, 1), k2 = render_bounce_key(1, 5, 1),
             k3 = render_bounce_key(0, 5, 2), k4 = render_bounce_key(0, 6, 1);
    CHECK(k1 != k2 && k1 != k3 && k1 != k4);
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
}

/* Bounce depth: each bounce ray of depth d+1 starts from a hit of depth d;
 * no bounces means no diffuse rays; an explicit camera is the one view. */
static void t_bounce_depth_and_camera(void)
{
    mesh_t m;
    CHECK(gen_mesh_of("room", 3000, &m) == 0);
    bvh_t t;
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    CHECK(bvh_build(&m, &o, &t, NULL, 0) == 0);
    render_params p;
    render_params_default(&p);
    p.width = 32;
    p.height = 24;
    p.repeats = 1;
    p.views = 2;
    render_stats s0, s1, s3;
    char err[256];
    p.bounces = 0;
    CHECKF(render_run(&m, &t, &p, &s0, NULL, NULL, err, sizeof err) == 0, "%s", err);
    p.bounces = 1;
    CHECK(render_run(&m, &t, &p, &s1, NULL, NULL, err, sizeof err) == 0);
    p.bounces = 3;
    CHECK(render_run(&m, &t, &p, &s3, NULL, NULL, err, sizeof err) == 0);
    CHECK(s0.diffuse_rays == 0 && s0.nviews == 2 && s0.primary_rays == 2u * 32 * 24);
    CHECK(s1.diffuse_rays == s1.primary_hits);
    CHECK(s3.diffuse_rays > 2 * s1.diffuse_rays && s3.diffuse_rays <= 3 * s1.diffuse_rays);
    CHECK(s1.primary_hits == s0.primary_hits && s1.shadow_hits == s0.shadow_hits);
    p.bounces = RENDER_MAX_BOUNCES + 1;
    CHECK(render_run(&m, &t, &p, &s0, NULL, NULL, err, sizeof err) == BVH_EINVAL &&
          strstr(err, "bounces"));
    p.bounces = 1;
    p.views = RENDER_MAX_VIEWS + 1;
    CHECK(render_run(&m, &t, &p, &s0, NULL, NULL, err, sizeof err) == BVH_EINVAL &&
          strstr(err, "views"));
    p.views = 4;
    p.has_camera = 1;
    for (int k = 0; k < 3; k++) {
        p.eye[k] = 50;
        p.target[k] = k == 0 ? 60 : 50;
    }
    CHECK(render_run(&m, &t, &p, &s0, NULL, NULL, err, sizeof err) == 0);
    CHECK(s0.nviews == 1 && !s0.views[0].view.inside && s0.views[0].view.eye[0] == 50 &&
          s0.primary_rays == 32u * 24);
    bvh_free(&t);
    mesh_free(&m);
}

/* Nothing visible from any eye (every triangle degenerate): the render
 * fails with a clear message, the job keeps its result and says why. */
static void t_nothing_visible(void)
{
    double v[9 * 4];
    uint32_t idx[3 * 4];
    for (int t = 0; t < 4; t++)
        for (int i = 0; i < 3; i++) {
            v[9 * t + 3 * i + 0] = t + (double)i;
            v[9 * t + 3 * i + 1] = 2.0 * t + 2.0 * i; /* collinear: zero area */
            v[9 * t + 3 * i + 2] = 0;
            idx[3 * t + i] = (uint32_t)(3 * t + i);
        }
    mesh_t m;
    char err[256];
    CHECK(mesh_from_doubles(v, 12, idx, 4, &m, err, sizeof err) == 0 && m.degenerate == 4);
    job_params p;
    job_params_default(&p);
    p.render = 1;
    p.rp.width = 16;
    p.rp.height = 16;
    p.rp.repeats = 1;
    p.opt.max_iterations = 2;
    job_result r;
    CHECKF(job_run(&m, &p, &r, err, sizeof err) == 0, "%s", err);
    CHECK(!r.rendered && strstr(r.render_error, "no geometry is visible"));
    CHECK(r.tree.nnodes > 0);
    job_result_free(&r);
    p.rp.views = 0;
    CHECK(job_params_check(&p, err, sizeof err) == PARAM_VIEWS && strstr(err, "render.views"));
    p.rp.views = 1;
    p.rp.bounces = 5;
    CHECK(job_params_check(&p, err, sizeof err) == PARAM_BOUNCES && strstr(err, "render.bounces"));
    mesh_free(&m);
}

static const test_case cases[] = {
    {"views_enclosure", t_views_enclosure},
    {"views_object", t_views_object},
    {"bounce_rays", t_bounce_rays},
    {"bounce_depth_and_camera", t_bounce_depth_and_camera},
    {"render_nothing_visible", t_nothing_visible},
    {NULL, NULL},
};

TEST_MAIN(cases)
