/* build.c - builder options and names, bvh_build dispatch, and what the
 * builders share (build_internal.h): the triangle references and their
 * bounds, tree and large-array allocation, and an explicit task stack. */
#include "build.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "build_internal.h"
#include "err.h"

void bvh_build_opts_default(bvh_build_opts *o)
{
    memset(o, 0, sizeof *o);
    o->builder = BVH_BUILD_SAH_BINNED;
    o->max_leaf = 1;
    o->cost = BVH_COST_DEFAULT;
    o->bins = 32;
}

static const char *const builder_names[] = {"median", "sah_binned", "sah_sweep"};

const char *bvh_builder_name(bvh_builder b)
{
    if ((unsigned)b < sizeof builder_names / sizeof builder_names[0])
        return builder_names[b];
    return "unknown";
}

int bvh_builder_parse(const char *name, bvh_builder *out)
{
    if (!name)
        return -1;
    for (unsigned i = 0; i < sizeof builder_names / sizeof builder_names[0]; i++) {
        if (strcasecmp(name, builder_names[i]) == 0) {
            *out = (bvh_builder)i;
            return 0;
        }
    }
    return -1;
}

void build_refs_init(const mesh_t *m, build_ref *refs)
{
    for (uint32_t i = 0; i < m->ntris; i++) {
        build_ref *r = &refs[i];
        mesh_tri_bounds(m, i, r->lo, r->hi);
        memcpy(&r->lo[3], &i, sizeof i);
        r->hi[3] = 0;
    }
}

void build_cent_bounds(const build_ref *refs, uint32_t b, uint32_t e, float clo[3], float chi[3])
{
    /* scalar accumulators stay in registers (a vectorized one went through memory) */
    float l0 = FLT_MAX, l1 = FLT_MAX, l2 = FLT_MAX, h0 = -FLT_MAX, h1 = -FLT_MAX, h2 = -FLT_MAX;
    for (uint32_t i = b; i < e; i++) {
        const build_ref *r = &refs[i];
        float c0 = r->lo[0] + r->hi[0], c1 = r->lo[1] + r->hi[1], c2 = r->lo[2] + r->hi[2];
        l0 = c0 < l0 ? c0 : l0;
        l1 = c1 < l1 ? c1 : l1;
        l2 = c2 < l2 ? c2 : l2;
        h0 = c0 > h0 ? c0 : h0;
        h1 = c1 > h1 ? c1 : h1;
        h2 = c2 > h2 ? c2 : h2;
    }
    clo[0] = l0;
    clo[1] = l1;
    clo[2] = l2;
    chi[0] = h0;
    chi[1] = h1;
    chi[2] = h2;
}

void build_range_bounds(const build_ref *refs, uint32_t b, uint32_t e, float lo[3], float hi[3],
                        float clo[3], float chi[3])
{
    float l0 = FLT_MAX, l1 = FLT_MAX, l2 = FLT_MAX, h0 = -FLT_MAX, h1 = -FLT_MAX, h2 = -FLT_MAX;
    if (!clo) {
        for (uint32_t i = b; i < e; i++) {
            const build_ref *r = &refs[i];
            l0 = r->lo[0] < l0 ? r->lo[0] : l0;
            l1 = r->lo[1] < l1 ? r->lo[1] : l1;
            l2 = r->lo[2] < l2 ? r->lo[2] : l2;
            h0 = r->hi[0] > h0 ? r->hi[0] : h0;
            h1 = r->hi[1] > h1 ? r->hi[1] : h1;
            h2 = r->hi[2] > h2 ? r->hi[2] : h2;
        }
    } else {
        float cl0 = FLT_MAX, cl1 = FLT_MAX, cl2 = FLT_MAX;
        float ch0 = -FLT_MAX, ch1 = -FLT_MAX, ch2 = -FLT_MAX;
        for (uint32_t i = b; i < e; i++) {
            const build_ref *r = &refs[i];
            float a0 = r->lo[0], a1 = r->lo[1], a2 = r->lo[2];
            float d0 = r->hi[0], d1 = r->hi[1], d2 = r->hi[2];
            float c0 = a0 + d0, c1 = a1 + d1, c2 = a2 + d2;
            l0 = a0 < l0 ? a0 : l0;
            l1 = a1 < l1 ? a1 : l1;
            l2 = a2 < l2 ? a2 : l2;
            h0 = d0 > h0 ? d0 : h0;
            h1 = d1 > h1 ? d1 : h1;
            h2 = d2 > h2 ? d2 : h2;
            cl0 = c0 < cl0 ? c0 : cl0;
            cl1 = c1 < cl1 ? c1 : cl1;
            cl2 = c2 < cl2 ? c2 : cl2;
            ch0 = c0 > ch0 ? c0 : ch0;
            ch1 = c1 > ch1 ? c1 : ch1;
            ch2 = c2 > ch2 ? c2 : ch2;
        }
        clo[0] = cl0;
        clo[1] = cl1;
        clo[2] = cl2;
        chi[0] = ch0;
        chi[1] = ch1;
        chi[2] = ch2;
    }
    lo[0] = l0;
    lo[1] = l1;
    lo[2] = l2;
    hi[0] = h0;
    hi[1] = h1;
    hi[2] = h2;
}

void *build_big_alloc(size_t bytes)
{
    const size_t huge = (size_t)2 << 20;
    if (bytes < 2 * huge)
        return malloc(bytes ? bytes : 1);
    /* Large arrays are touched once each, page by page: on Linux ask for
     * transparent huge pages, which makes first-touch faults 512x rarer. */
    size_t size = (bytes + huge - 1) / huge * huge;
    void *p = aligned_alloc(huge, size);
    if (!p)
        return malloc(bytes);
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    (void)madvise(p, size, MADV_HUGEPAGE);
#endif
    return p;
}

int build_tree_alloc(bvh_t *t, uint32_t ntris, char *err, size_t errlen)
{
    /* As bvh_init, with the node array from build_big_alloc (still freed by free). */
    memset(t, 0, sizeof *t);
    uint32_t cap = 2 * ntris - 1;
    t->nodes = build_big_alloc((size_t)cap * sizeof *t->nodes);
    t->tris = build_big_alloc((size_t)ntris * sizeof *t->tris);
    if (!t->nodes || !t->tris) {
        bvh_free(t);
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for a BVH of %u nodes", cap);
    }
    t->cap = cap;
    t->ntris = ntris;
    t->root = BVH_NONE;
    return BVH_OK;
}

void build_stack_init(build_stack *s, size_t elem)
{
    s->data = NULL;
    s->len = s->cap = 0;
    s->elem = elem;
}

void build_stack_free(build_stack *s)
{
    free(s->data);
    s->data = NULL;
    s->len = s->cap = 0;
}

void *build_stack_push(build_stack *s)
{
    if (s->len == s->cap) {
        size_t nc = s->cap ? 2 * s->cap : 64;
        unsigned char *d = realloc(s->data, nc * s->elem);
        if (!d)
            return NULL;
        s->data = d;
        s->cap = nc;
    }
    return s->data + s->elem * s->len++;
}

int build_stack_pop(build_stack *s, void *out)
{
    if (!s->len)
        return 0;
    s->len--;
    memcpy(out, s->data + s->elem * s->len, s->elem);
    return 1;
}

int bvh_build(const mesh_t *m, const bvh_build_opts *o, bvh_t *out, char *err, size_t errlen)
{
    memset(out, 0, sizeof *out);
    out->root = BVH_NONE;
    bvh_build_opts def;
    if (!o) {
        bvh_build_opts_default(&def);
        o = &def;
    }
    if (!m || m->ntris == 0)
        return bvh_seterr(err, errlen, BVH_EINVAL, "cannot build a BVH over an empty mesh");
    if (m->ntris > (UINT32_MAX >> 1))
        return bvh_seterr(err, errlen, BVH_ELIMIT, "%u triangles exceed the BVH limit of %u",
                          m->ntris, UINT32_MAX >> 1);
    build_cfg c;
    c.max_leaf = o->max_leaf ? o->max_leaf : 1;
    c.bins = o->bins ? o->bins : 32;
    c.ct = o->cost.ct;
    c.ci = o->cost.ci;
    if (c.bins < 2 || c.bins > 1024)
        return bvh_seterr(err, errlen, BVH_EINVAL, "bins must be in 2..1024 (got %u)", c.bins);
    if (!isfinite(c.ct) || !isfinite(c.ci) || c.ct < 0 || c.ci < 0)
        return bvh_seterr(err, errlen, BVH_EINVAL,
                          "cost model C_T=%g C_I=%g must be finite and non-negative", c.ct, c.ci);
    int rc = build_tree_alloc(out, m->ntris, err, errlen);
    if (rc)
        return rc;
    switch (o->builder) {
    case BVH_BUILD_MEDIAN:
        rc = build_median(m, &c, out, err, errlen);
        break;
    case BVH_BUILD_SAH_BINNED:
        rc = build_sah_binned(m, &c, out, err, errlen);
        break;
    case BVH_BUILD_SAH_SWEEP:
        rc = build_sah_sweep(m, &c, out, err, errlen);
        break;
    default:
        rc = bvh_seterr(err, errlen, BVH_EINVAL, "unknown builder %d", (int)o->builder);
        break;
    }
    if (rc) {
        bvh_free(out);
        memset(out, 0, sizeof *out);
    }
    return rc;
}
