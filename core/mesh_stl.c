/* mesh_stl.c - STL loader, binary and ASCII.
 *
 * Binary: 80-byte header, u32 triangle count n, n records of 50 bytes (normal,
 * 3 vertices as little-endian float32, u16 attribute). A file is binary when
 * its size is exactly 84 + 50n (binary files may well begin with "solid"),
 * ASCII when it starts with "solid" and looks like text, and otherwise read
 * as binary so that truncation is reported. STL shares no vertices: each
 * facet stores its own 3 (no welding). Binary files are read in two passes
 * (bounds, then floats written straight into the mesh frame), so no double
 * copy of the vertices is ever held. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "err.h"
#include "mesh_internal.h"
#include "parse_num.h"

static uint32_t stl_le32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static float stl_lef32(const unsigned char *p)
{
    uint32_t u = stl_le32(p);
    float f;
    memcpy(&f, &u, 4);
    return f;
}

static int stl_load_binary(const unsigned char *d, size_t len, const mesh_limits *lim,
                           int mapped, mesh_t *out, char *err, size_t errlen)
{
    if (len < 84)
        return bvh_seterr(err, errlen, BVH_EINVAL,
                          "byte %zu: truncated binary STL header (needs 84 bytes)", len);
    uint64_t n = stl_le32(d + 80);
    if (n == 0)
        return bvh_seterr(err, errlen, BVH_EINVAL,
                          "byte 80: binary STL with 0 triangles: the mesh is empty");
    uint64_t need = 84 + 50 * n;
    if ((uint64_t)len < need) {
        uint64_t rec = ((uint64_t)len - 84) / 50;
        return bvh_seterr(err, errlen, BVH_EINVAL,
                          "byte %llu: truncated binary STL: triangle %llu of %llu is incomplete "
                          "(the header needs %llu bytes, the file has %zu)",
                          (unsigned long long)(84 + 50 * rec), (unsigned long long)rec,
                          (unsigned long long)n, (unsigned long long)need, len);
    }
    uint64_t max_v, max_t;
    mesh_limits_get(lim, &max_v, &max_t);
    if (n > max_t || 3 * n > max_v)
        return bvh_seterr(err, errlen, BVH_ELIMIT,
                          "byte 80: %llu triangles (%llu vertices) exceed the limit of %llu "
                          "triangles / %llu vertices",
                          (unsigned long long)n, (unsigned long long)(3 * n),
                          (unsigned long long)max_t, (unsigned long long)max_v);
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (uint64_t i = 0; i < n; i++) {
        const unsigned char *r = d + 84 + 50 * i + 12;
        for (int j = 0; j < 9; j++) {
            double x = stl_lef32(r + 4 * j);
            if (!mesh_coord_ok(x))
                return bvh_seterr(err, errlen, BVH_EINVAL, "byte %llu: vertex coordinate %s",
                                  (unsigned long long)(84 + 50 * i + 12 + 4 * (uint64_t)j),
                                  mesh_coord_problem(x));
            int k = j % 3;
            lo[k] = x < lo[k] ? x : lo[k];
            hi[k] = x > hi[k] ? x : hi[k];
        }
    }
    if (mesh_alloc(out, (uint32_t)(3 * n), (uint32_t)n))
        return bvh_seterr(err, errlen, BVH_ENOMEM, "byte 80: out of memory for %llu triangles",
                          (unsigned long long)n);
    mesh_set_frame(out, lo, hi);
    float *f = out->pos;
    const char *dropped = (const char *)d;
    for (uint64_t i = 0; i < n; i++) {
        const unsigned char *r = d + 84 + 50 * i + 12;
        if (mapped && (i & 0x1ffff) == 0x1ffff) /* every 6.5 MB: drop what is converted */
            mesh_map_drop(&dropped, (const char *)r);
        for (int j = 0; j < 9; j++)
            *f++ = (float)((double)stl_lef32(r + 4 * j) - out->offset[j % 3]);
    }
    for (uint32_t k = 0; k < 3 * (uint32_t)n; k++)
        out->idx[k] = k;
    mesh_count_degenerate(out);
    return 0;
}

/* ---- ASCII ------------------------------------------------------------------ */

typedef struct stl_ctx {
    mesh_text t;
    const char *q; /* position in the current line, NULL before the first */
    mesh_acc acc;
    size_t len;        /* file size */
    size_t next_check; /* offset of the next mesh_acc_drop_due check (mapped input) */
    size_t next_drop0; /* t.next_drop before mesh_text's first drop */
    char *err;
    size_t errlen;
} stl_ctx;

/* Start of the next token (across lines), or NULL at the end of the file. */
static const char *stl_tok(stl_ctx *c)
{
    for (;;) {
        if (c->q) {
            c->q = mesh_skip_space(c->q);
            if (*c->q != '\n')
                return c->q;
        }
        c->q = mesh_text_next(&c->t);
        if (!c->q)
            return NULL;
    }
}

static size_t stl_toklen(const char *s)
{
    size_t n = 0;
    while (!mesh_isdelim(s[n]))
        n++;
    return n;
}

/* Consumes the next token if it is kw (case-insensitive); 1 if so. */
static int stl_word(stl_ctx *c, const char *kw)
{
    const char *s = stl_tok(c);
    if (!s)
        return 0;
    size_t n = stl_toklen(s), k = strlen(kw);
    if (n != k)
        return 0;
    for (size_t i = 0; i < n; i++)
        if ((s[i] | 0x20) != kw[i])
            return 0;
    c->q = s + n;
    return 1;
}

static void stl_skip_line(stl_ctx *c)
{
    while (*c->q != '\n')
        c->q++;
}

static int stl_expected(stl_ctx *c, const char *what)
{
    const char *s = stl_tok(c);
    if (!s)
        return bvh_seterr(c->err, c->errlen, BVH_EINVAL,
                          "line %llu: unexpected end of file (expected %s)",
                          (unsigned long long)c->t.line, what);
    char ex[48];
    return bvh_seterr(c->err, c->errlen, BVH_EINVAL, "line %llu: expected %s, found '%s'",
                      (unsigned long long)c->t.line, what, mesh_token_excerpt(s, ex, sizeof ex));
}

static int stl_num(stl_ctx *c, double *x)
{
    const char *s = stl_tok(c);
    if (!s)
        return stl_expected(c, "a number");
    const char *e = pn_double(s, x);
    if (!e || !mesh_isdelim(*e)) {
        char ex[48];
        return bvh_seterr(c->err, c->errlen, BVH_EINVAL, "line %llu: malformed number '%s'",
                          (unsigned long long)c->t.line, mesh_token_excerpt(s, ex, sizeof ex));
    }
    c->q = e;
    return 0;
}

static int stl_facet(stl_ctx *c)
{
    int rc;
    double v[3];
    if (stl_word(c, "normal"))
        for (int k = 0; k < 3; k++)
            if ((rc = stl_num(c, v + k)) != 0)
                return rc;
    if (!stl_word(c, "outer"))
        return stl_expected(c, "'outer loop'");
    if (!stl_word(c, "loop"))
        return stl_expected(c, "'loop'");
    uint32_t n = 0, first = 0, prev = 0;
    while (stl_word(c, "vertex")) {
        for (int k = 0; k < 3; k++)
            if ((rc = stl_num(c, v + k)) != 0)
                return rc;
        for (int k = 0; k < 3; k++)
            if (!mesh_coord_ok(v[k]))
                return bvh_seterr(c->err, c->errlen, BVH_EINVAL,
                                  "line %llu: vertex coordinate %s",
                                  (unsigned long long)c->t.line, mesh_coord_problem(v[k]));
        uint32_t id = (uint32_t)c->acc.nv;
        if ((rc = mesh_acc_vertex(&c->acc, v[0], v[1], v[2])) != 0)
            return rc == BVH_ELIMIT
                       ? bvh_seterr(c->err, c->errlen, rc, "line %llu: more than %llu vertices "
                                    "(limit)", (unsigned long long)c->t.line,
                                    (unsigned long long)c->acc.max_v)
                       : bvh_seterr(c->err, c->errlen, rc, "line %llu: out of memory",
                                    (unsigned long long)c->t.line);
        if (n == 0)
            first = id;
        else if (n >= 2 && (rc = mesh_acc_tri(&c->acc, first, prev, id)) != 0)
            return rc == BVH_ELIMIT
                       ? bvh_seterr(c->err, c->errlen, rc, "line %llu: more than %llu triangles "
                                    "(limit)", (unsigned long long)c->t.line,
                                    (unsigned long long)c->acc.max_t)
                       : bvh_seterr(c->err, c->errlen, rc, "line %llu: out of memory",
                                    (unsigned long long)c->t.line);
        prev = id;
        n++;
    }
    if (!stl_word(c, "endloop"))
        return stl_expected(c, n < 3 ? "'vertex'" : "'vertex' or 'endloop'");
    if (n < 3)
        return bvh_seterr(c->err, c->errlen, BVH_EINVAL,
                          "line %llu: facet has %u vertices (needs at least 3)",
                          (unsigned long long)c->t.line, n);
    if (!stl_word(c, "endfacet"))
        return stl_expected(c, "'endfacet'");
    return 0;
}

/* A mapped file's parsed pages go when the budget needs it: the doubles and
 * indices (84 bytes a facet) exceed 1.5x the stored mesh (72), which only
 * the file's share of the budget covers (a facet takes 70+ bytes of text). */
static void stl_maybe_drop(stl_ctx *c)
{
    mesh_text *t = &c->t;
    if (!t->mapped || t->in_tail || (size_t)(c->q - t->base) < c->next_check)
        return;
    c->next_check = (size_t)(c->q - t->base) + MESH_DROP_CHECK;
    /* once mesh_text_next has dropped, it has also mapped up to its next drop */
    size_t res_end = (size_t)(c->q - t->base);
    if (t->next_drop != c->next_drop0 && t->next_drop > res_end)
        res_end = t->next_drop < c->len ? t->next_drop : c->len;
    if (mesh_acc_drop_due(&c->acc, res_end - (size_t)(t->dropped - t->base), c->len))
        mesh_map_drop(&t->dropped, c->q);
}

static int stl_ascii_body(stl_ctx *c)
{
    int rc;
    if (!stl_word(c, "solid"))
        return stl_expected(c, "'solid'");
    stl_skip_line(c); /* the solid's name */
    for (;;) {
        stl_maybe_drop(c);
        if (stl_word(c, "facet")) {
            if ((rc = stl_facet(c)) != 0)
                return rc;
        } else if (stl_word(c, "endsolid")) {
            stl_skip_line(c);
            if (!stl_tok(c))
                return 0;
            if (!stl_word(c, "solid"))
                return stl_expected(c, "'solid' or the end of the file");
            stl_skip_line(c);
        } else {
            return stl_expected(c, "'facet' or 'endsolid'");
        }
    }
}

static int stl_load_ascii(const char *data, size_t len, const mesh_limits *lim, int mapped,
                          mesh_t *out, char *err, size_t errlen)
{
    stl_ctx c;
    memset(&c, 0, sizeof c);
    c.err = err;
    c.errlen = errlen;
    if (mesh_text_init(&c.t, data, len, mapped))
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory");
    c.len = len;
    c.next_check = MESH_DROP_CHECK;
    c.next_drop0 = c.t.next_drop;
    /* an ASCII facet takes at least ~100 bytes */
    mesh_acc_init(&c.acc, lim, len / 100 * 3 + 16, len / 100 + 16);
    int rc = stl_ascii_body(&c);
    if (!rc && c.acc.nt == 0)
        rc = bvh_seterr(err, errlen, BVH_EINVAL, "line %llu: no facets: the mesh is empty",
                        (unsigned long long)c.t.line);
    if (!rc && (rc = mesh_acc_finish(&c.acc, out)) != 0)
        rc = bvh_seterr(err, errlen, rc, "out of memory building the mesh");
    mesh_text_free(&c.t);
    if (rc)
        mesh_acc_free(&c.acc);
    return rc;
}

/* "solid" at the start (after blanks) and no binary bytes in the first 512. */
static int stl_looks_ascii(const unsigned char *d, size_t len)
{
    size_t i = 0;
    while (i < len && (d[i] == ' ' || d[i] == '\t' || d[i] == '\r' || d[i] == '\n'))
        i++;
    if (len - i < 5 || memcmp(d + i, "solid", 5) != 0)
        return 0;
    size_t n = len < 512 ? len : 512;
    for (size_t k = 0; k < n; k++)
        if (d[k] < 0x09 || (d[k] > 0x0d && d[k] < 0x20) || d[k] == 0x7f)
            return 0;
    return 1;
}

int mesh_load_stl(const char *data, size_t len, const mesh_limits *lim, int mapped, mesh_t *out,
                  char *err, size_t errlen)
{
    const unsigned char *d = (const unsigned char *)data;
    memset(out, 0, sizeof *out);
    int binary = len >= 84 && (uint64_t)len == 84 + 50 * (uint64_t)stl_le32(d + 80);
    if (!binary && stl_looks_ascii(d, len))
        return stl_load_ascii(data, len, lim, mapped, out, err, errlen);
    return stl_load_binary(d, len, lim, mapped, out, err, errlen);
}
