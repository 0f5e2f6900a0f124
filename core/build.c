/* build.c - builder options and names, bvh_build dispatch, and what the
 * builders share (build_internal.h): the triangle references and their
 * bounds, tree and large-array allocation, and an explicit task stack.
 * The depth-first loop itself is build_drive.c. */
#include "build.h"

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

/* Each loop keeps its boxes in registers (build_box) and stores them once;
 * small ranges are common, so the loops stay separate rather than one loop
 * with flags. */
void build_cent_bounds(const build_ref *refs, uint32_t b, uint32_t e, float clo[3], float chi[3])
{
    build_box c;
    build_box_empty(&c);
    for (uint32_t i = b; i < e; i++) {
        const build_ref *r = &refs[i];
        const float s[3] = {r->lo[0] + r->hi[0], r->lo[1] + r->hi[1], r->lo[2] + r->hi[2]};
        build_box_grow(&c, s, s);
    }
    build_box_store(&c, clo, chi);
}

void build_range_bounds(const build_ref *refs, uint32_t b, uint32_t e, float lo[3], float hi[3],
                        float clo[3], float chi[3])
{
    build_box x, c;
    build_box_empty(&x);
    if (!clo) {
        for (uint32_t i = b; i < e; i++)
            build_box_grow(&x, refs[i].lo, refs[i].hi);
    } else {
        build_box_empty(&c);
        for (uint32_t i = b; i < e; i++) {
            const build_ref *r = &refs[i];
            const float s[3] = {r->lo[0] + r->hi[0], r->lo[1] + r->hi[1], r->lo[2] + r->hi[2]};
            build_box_grow(&x, r->lo, r->hi);
            build_box_grow(&c, s, s);
        }
        build_box_store(&c, clo, chi);
    }
    build_box_store(&x, lo, hi);
}

void build_task_split(const build_ref *refs, uint32_t b, uint32_t m, uint32_t e, int cent,
                      build_task *L, build_task *R)
{
    build_range_bounds(refs, b, m, L->lo, L->hi, cent ? L->clo : NULL, cent ? L->chi : NULL);
    build_range_bounds(refs, m, e, R->lo, R->hi, cent ? R->clo : NULL, cent ? R->chi : NULL);
    L->b = b;
    L->e = R->b = m;
    R->e = e;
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
