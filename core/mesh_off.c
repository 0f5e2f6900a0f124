/* mesh_off.c - OFF loader (Geomview object file format, ASCII).
 *
 * Header keyword [ST][C][N][4]OFF (the prefixes only add values we skip),
 * then "nv nf [ne]" (on the same line or the next), nv vertex lines (first 3
 * numbers used, colours/normals/texture coordinates after them ignored), nf
 * face lines "n i0 ... in-1 [colour]" fan-triangulated. '#' starts a comment;
 * blank lines are skipped. Counts are checked against the file size before
 * anything is allocated. */
#include <stdio.h>
#include <string.h>

#include "err.h"
#include "mesh_internal.h"
#include "parse_num.h"

typedef struct off_ctx {
    mesh_text t;
    mesh_acc acc;
    char *err;
    size_t errlen;
} off_ctx;

/* Next line with content (not blank, not a comment), or NULL at the end. */
static const char *off_line(off_ctx *c)
{
    const char *s;
    while ((s = mesh_text_next(&c->t)) != NULL) {
        s = mesh_skip_space(s);
        if (*s != '\n' && *s != '#')
            return s;
    }
    return NULL;
}

static int off_fail(off_ctx *c, int code, const char *what)
{
    return bvh_seterr(c->err, c->errlen, code, "line %llu: %s", (unsigned long long)c->t.line,
                      what);
}

static int off_fail_tok(off_ctx *c, const char *tok, const char *what)
{
    char ex[48];
    return bvh_seterr(c->err, c->errlen, BVH_EINVAL, "line %llu: %s '%s'",
                      (unsigned long long)c->t.line, what, mesh_token_excerpt(tok, ex, sizeof ex));
}

/* A non-negative integer token at *pp (then skips blanks); -1 on junk. */
static int off_count(const char **pp, int64_t *v)
{
    const char *q = pn_int(*pp, v);
    if (!q || !mesh_isdelim(*q) || *v < 0)
        return -1;
    *pp = mesh_skip_space(q);
    return 0;
}

static int off_body(off_ctx *c, size_t len)
{
    char msg[160];
    const char *s = off_line(c);
    if (!s)
        return off_fail(c, BVH_EINVAL, "empty file: no OFF header");
    const char *w = s;
    size_t n = 0;
    while (!mesh_isdelim(w[n]))
        n++;
    if (n < 3 || memcmp(w + n - 3, "OFF", 3) != 0)
        return off_fail_tok(c, w, "not an OFF file: expected the 'OFF' keyword, found");
    for (size_t i = 0; i + 3 < n; i++)
        if (!strchr("STCN4", w[i]))
            return off_fail_tok(c, w, "unsupported OFF variant");
    const char *p = mesh_skip_space(w + n);
    if (p[0] == 'B' && !strncmp(p, "BINARY", 6))
        return off_fail(c, BVH_EINVAL, "binary OFF is not supported");
    int four = n >= 4 && w[n - 4] == '4';
    if (*p == '\n' || *p == '#') {
        if (!(p = off_line(c)))
            return off_fail(c, BVH_EINVAL, "unexpected end of file: no vertex/face counts");
    }
    int64_t nv, nf, ne = 0;
    if (off_count(&p, &nv) || off_count(&p, &nf))
        return off_fail_tok(c, p, "malformed counts (expected 'vertices faces [edges]'), at");
    if (*p != '\n' && *p != '#' && off_count(&p, &ne))
        return off_fail_tok(c, p, "malformed edge count");
    /* Each vertex line takes >= 6 bytes ("0 0 0\n"), each face >= 8. */
    uint64_t unv = (uint64_t)nv, unf = (uint64_t)nf;
    if (unv > len / 6 + 1 || unf > len / 8 + 1 || unv * 6 + unf * 8 > (uint64_t)len + 2) {
        snprintf(msg, sizeof msg,
                 "header claims %llu vertices and %llu faces, more than a %zu-byte file can hold",
                 (unsigned long long)unv, (unsigned long long)unf, len);
        return off_fail(c, BVH_EINVAL, msg);
    }
    if (unv > c->acc.max_v || unf > c->acc.max_t) {
        snprintf(msg, sizeof msg,
                 "%llu vertices / %llu faces exceed the limit of %llu vertices / %llu triangles",
                 (unsigned long long)unv, (unsigned long long)unf,
                 (unsigned long long)c->acc.max_v, (unsigned long long)c->acc.max_t);
        return off_fail(c, BVH_ELIMIT, msg);
    }
    if (nf == 0)
        return off_fail(c, BVH_EINVAL, "the header declares 0 faces: the mesh is empty");
    c->acc.hint_v = unv;
    c->acc.hint_t = unf;
    int rc;
    for (uint64_t i = 0; i < unv; i++) {
        if (!(p = off_line(c))) {
            snprintf(msg, sizeof msg, "unexpected end of file after %llu of %llu vertices",
                     (unsigned long long)i, (unsigned long long)unv);
            return off_fail(c, BVH_EINVAL, msg);
        }
        double v[4];
        for (int k = 0; k < (four ? 4 : 3); k++) {
            p = mesh_skip_space(p);
            if (*p == '\n' || *p == '#') {
                snprintf(msg, sizeof msg, "vertex has %d coordinates (needs %d)", k,
                         four ? 4 : 3);
                return off_fail(c, BVH_EINVAL, msg);
            }
            const char *q = pn_double(p, v + k);
            if (!q || !mesh_isdelim(*q))
                return off_fail_tok(c, p, "malformed number");
            p = q;
        }
        for (int k = 0; k < 3; k++)
            if (!mesh_coord_ok(v[k])) {
                snprintf(msg, sizeof msg, "vertex coordinate %s", mesh_coord_problem(v[k]));
                return off_fail(c, BVH_EINVAL, msg);
            }
        if ((rc = mesh_acc_vertex(&c->acc, v[0], v[1], v[2])) != 0)
            return off_fail(c, rc, rc == BVH_ELIMIT ? "too many vertices" : "out of memory");
    }
    for (uint64_t f = 0; f < unf; f++) {
        if (!(p = off_line(c))) {
            snprintf(msg, sizeof msg, "unexpected end of file after %llu of %llu faces",
                     (unsigned long long)f, (unsigned long long)unf);
            return off_fail(c, BVH_EINVAL, msg);
        }
        int64_t k;
        const char *tok = p;
        if (off_count(&p, &k))
            return off_fail_tok(c, tok, "malformed face vertex count");
        if (k < 3) {
            snprintf(msg, sizeof msg, "face has %lld vertices (needs at least 3)", (long long)k);
            return off_fail(c, BVH_EINVAL, msg);
        }
        uint32_t first = 0, prev = 0;
        for (int64_t j = 0; j < k; j++) {
            int64_t id;
            if (*p == '\n' || *p == '#') {
                snprintf(msg, sizeof msg, "face lists %lld vertices but has only %lld indices",
                         (long long)k, (long long)j);
                return off_fail(c, BVH_EINVAL, msg);
            }
            tok = p;
            const char *q = pn_int(p, &id);
            if (!q || !mesh_isdelim(*q))
                return off_fail_tok(c, tok, "malformed vertex index");
            if (id < 0 || (uint64_t)id >= unv) {
                snprintf(msg, sizeof msg, "vertex index %lld out of range (%llu vertices)",
                         (long long)id, (unsigned long long)unv);
                return off_fail(c, BVH_EINVAL, msg);
            }
            p = mesh_skip_space(q);
            if (j == 0)
                first = (uint32_t)id;
            else if (j >= 2 && (rc = mesh_acc_tri(&c->acc, first, prev, (uint32_t)id)) != 0)
                return off_fail(c, rc,
                                rc == BVH_ELIMIT ? "too many triangles (limit)" : "out of memory");
            prev = (uint32_t)id;
        }
        /* optional colour values after the indices are ignored */
    }
    return 0;
}

int mesh_load_off(const char *data, size_t len, const mesh_limits *lim, int mapped, mesh_t *out,
                  char *err, size_t errlen)
{
    memset(out, 0, sizeof *out);
    off_ctx c;
    memset(&c, 0, sizeof c);
    c.err = err;
    c.errlen = errlen;
    if (mesh_text_init(&c.t, data, len, mapped))
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory");
    mesh_acc_init(&c.acc, lim, 0, 0);
    int rc = off_body(&c, len);
    if (!rc && (rc = mesh_acc_finish(&c.acc, out)) != 0)
        rc = bvh_seterr(err, errlen, rc, "out of memory building the mesh");
    mesh_text_free(&c.t);
    if (rc)
        mesh_acc_free(&c.acc);
    return rc;
}
