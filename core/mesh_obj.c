/* mesh_obj.c - Wavefront OBJ loader.
 *
 * Reads `v x y z [w|r g b]` and `f` statements (v, v/vt, v//vn, v/vt/vn;
 * negative indices relative to the vertices read so far; polygons
 * fan-triangulated as (i0, ik, ik+1)); every other statement (vt, vn, g, o, s,
 * usemtl, mtllib, l, p, ...) and comments are skipped. Built for speed: one
 * pass, numbers by parse_num.h, memchr only to skip ignored lines, and no
 * bounds checks inside a line because every line ends with '\n' (see
 * mesh_text). Positive indices may refer to vertices defined later; the
 * largest one is checked at the end and reported with its line. */
#include <stdio.h>
#include <string.h>

#include "err.h"
#include "mesh_internal.h"
#include "parse_num.h"

typedef struct obj_ctx {
    mesh_acc acc;
    uint64_t line;
    uint64_t max_idx; /* largest positive (1-based) index seen */
    uint64_t max_idx_line;
    char *err;
    size_t errlen;
} obj_ctx;


static int obj_fail_grow(obj_ctx *c, int rc, const char *what, uint64_t lim)
{
    if (rc == BVH_ELIMIT)
        return bvh_seterr(c->err, c->errlen, rc, "line %llu: more than %llu %s (limit)",
                          (unsigned long long)c->line, (unsigned long long)lim, what);
    return bvh_seterr(c->err, c->errlen, BVH_ENOMEM, "line %llu: out of memory storing %s",
                      (unsigned long long)c->line, what);
}

static int obj_fail_token(obj_ctx *c, const char *tok, const char *what)
{
    char ex[48];
    return bvh_seterr(c->err, c->errlen, BVH_EINVAL, "line %llu: %s '%s'",
                      (unsigned long long)c->line, what, mesh_token_excerpt(tok, ex, sizeof ex));
}

static int obj_fail(obj_ctx *c, const char *what)
{
    return bvh_seterr(c->err, c->errlen, BVH_EINVAL, "line %llu: %s",
                      (unsigned long long)c->line, what);
}

/* Rest of a `v` line after x y z: optional numbers (w, or r g b), a comment. */
static int obj_vertex_rest(obj_ctx *c, const char **pp)
{
    const char *p = *pp;
    for (;;) {
        while (mesh_isspace(*p))
            p++;
        if (*p == '\n' || *p == '#')
            break;
        double x;
        const char *q = pn_double(p, &x);
        if (!q || !mesh_isdelim(*q))
            return obj_fail_token(c, p, "malformed number");
        p = q;
    }
    *pp = p;
    return 0;
}

/* The error of a `v` line whose coordinate k did not parse at p. */
static int obj_fail_coord(obj_ctx *c, const char *p, int k)
{
    if (*p == '\n' || *p == '#') {
        char msg[64];
        snprintf(msg, sizeof msg, "vertex has %d coordinates (needs 3)", k);
        return obj_fail(c, msg);
    }
    return obj_fail_token(c, p, "malformed number");
}

static int obj_fail_value(obj_ctx *c, const double *d)
{
    double bad = !mesh_coord_ok(d[0]) ? d[0] : !mesh_coord_ok(d[1]) ? d[1] : d[2];
    char msg[96];
    snprintf(msg, sizeof msg, "vertex coordinate %s", mesh_coord_problem(bad));
    return obj_fail(c, msg);
}

/* Index v (sign neg) on the current line -> 0-based index in *idx. */
static int obj_index(obj_ctx *c, uint64_t v, int neg, uint64_t nv, uint32_t *idx)
{
    char msg[128];
    if (v == 0)
        return obj_fail(c, "vertex index 0 (OBJ indices start at 1)");
    if (!neg) {
        if (v > MESH_HARD_LIMIT) {
            snprintf(msg, sizeof msg, "vertex index %llu out of range", (unsigned long long)v);
            return obj_fail(c, msg);
        }
        if (v > c->max_idx) {
            c->max_idx = v;
            c->max_idx_line = c->line;
        }
        *idx = (uint32_t)(v - 1);
        return 0;
    }
    if (v > nv) {
        snprintf(msg, sizeof msg,
                 "relative vertex index -%llu refers before the first vertex (%llu so far)",
                 (unsigned long long)v, (unsigned long long)nv);
        return obj_fail(c, msg);
    }
    *idx = (uint32_t)(nv - v);
    return 0;
}

/* Parses one region whose last byte is '\n'. The hot state lives in locals
 * (written back to c->acc before anything that reads it). */
static int obj_region(obj_ctx *c, const char *p, const char *end)
{
    mesh_acc *a = &c->acc;
    double *V = a->v;
    size_t nv = a->nv, vcap = a->vcap;
    uint32_t *T = a->t;
    size_t nt = a->nt, tcap = a->tcap;
    uint64_t max_idx = c->max_idx;
    double lo0 = a->lo[0], lo1 = a->lo[1], lo2 = a->lo[2];
    double hi0 = a->hi[0], hi1 = a->hi[1], hi2 = a->hi[2];
    int rc = 0;
#define OBJ_SYNC()                                                                                 \
    do {                                                                                           \
        a->nv = nv;                                                                                \
        a->nt = nt;                                                                                \
        a->lo[0] = lo0, a->lo[1] = lo1, a->lo[2] = lo2;                                            \
        a->hi[0] = hi0, a->hi[1] = hi1, a->hi[2] = hi2;                                            \
        if (max_idx > c->max_idx)                                                                  \
            c->max_idx = max_idx;                                                                  \
    } while (0)

    while (p < end) {
        c->line++;
        while (mesh_isspace(*p))
            p++;
        char c0 = *p;
        if (c0 == 'v' && mesh_isdelim(p[1])) {
            p++;
            if (nv == vcap) {
                OBJ_SYNC();
                if ((rc = mesh_acc_vgrow(a)) != 0)
                    return obj_fail_grow(c, rc, "vertices", a->max_v);
                V = a->v;
                vcap = a->vcap;
            }
            double *d = V + 3 * nv;
            const char *q;
            while (mesh_isspace(*p))
                p++;
            if (!(q = pn_double(p, d)) || !mesh_isdelim(*q)) {
                OBJ_SYNC();
                return obj_fail_coord(c, p, 0);
            }
            p = q;
            while (mesh_isspace(*p))
                p++;
            if (!(q = pn_double(p, d + 1)) || !mesh_isdelim(*q)) {
                OBJ_SYNC();
                return obj_fail_coord(c, p, 1);
            }
            p = q;
            while (mesh_isspace(*p))
                p++;
            if (!(q = pn_double(p, d + 2)) || !mesh_isdelim(*q)) {
                OBJ_SYNC();
                return obj_fail_coord(c, p, 2);
            }
            p = q;
            double x = d[0], y = d[1], z = d[2];
            if (!(mesh_coord_ok(x) && mesh_coord_ok(y) && mesh_coord_ok(z))) {
                OBJ_SYNC();
                return obj_fail_value(c, d);
            }
            nv++;
            lo0 = x < lo0 ? x : lo0;
            hi0 = x > hi0 ? x : hi0;
            lo1 = y < lo1 ? y : lo1;
            hi1 = y > hi1 ? y : hi1;
            lo2 = z < lo2 ? z : lo2;
            hi2 = z > hi2 ? z : hi2;
            while (mesh_isspace(*p))
                p++;
            if (*p != '\n') {
                if ((rc = obj_vertex_rest(c, &p)) != 0) {
                    OBJ_SYNC();
                    return rc;
                }
                if (*p != '\n')
                    p = memchr(p, '\n', (size_t)(end - p));
            }
            p++;
        } else if (c0 == 'f' && mesh_isdelim(p[1])) {
            p++;
            uint32_t n = 0, i0 = 0, iprev = 0;
            for (;;) {
                while (mesh_isspace(*p))
                    p++;
                if (*p == '\n' || *p == '#')
                    break;
                const char *tok = p;
                int neg = 0;
                if (*p == '-') {
                    neg = 1;
                    p++;
                }
                uint64_t v = 0;
                long nd = pn_digit_run(&p, &v);
                if (nd == 0) {
                    OBJ_SYNC();
                    return obj_fail_token(c, tok, "malformed face index");
                }
                if (nd > 10) { /* more digits than any valid index: saturate */
                    v = 0;
                    for (const char *w = p - nd; w < p && v <= MESH_HARD_LIMIT; w++)
                        v = v * 10u + (uint64_t)(*w - '0');
                }
                if (*p == '/') { /* v/vt, v//vn, v/vt/vn: texture and normal ignored */
                    p++;
                    if (*p == '-')
                        p++;
                    while (pn_isdigit(*p))
                        p++;
                    if (*p == '/') {
                        p++;
                        if (*p == '-')
                            p++;
                        while (pn_isdigit(*p))
                            p++;
                    }
                }
                if (!mesh_isdelim(*p)) {
                    OBJ_SYNC();
                    return obj_fail_token(c, tok, "malformed face index");
                }
                uint32_t idx = 0;
                if (!neg && v - 1 < MESH_HARD_LIMIT) { /* the common case */
                    if (v > max_idx) {
                        max_idx = v;
                        c->max_idx_line = c->line;
                    }
                    idx = (uint32_t)(v - 1);
                } else {
                    OBJ_SYNC();
                    if ((rc = obj_index(c, v, neg, nv, &idx)) != 0)
                        return rc;
                }
                if (n >= 2) {
                    if (nt == tcap) {
                        OBJ_SYNC();
                        if ((rc = mesh_acc_tgrow(a)) != 0)
                            return obj_fail_grow(c, rc, "triangles", a->max_t);
                        T = a->t;
                        tcap = a->tcap;
                    }
                    uint32_t *t = T + 3 * nt++;
                    t[0] = i0;
                    t[1] = iprev;
                    t[2] = idx;
                } else if (n == 0) {
                    i0 = idx;
                }
                iprev = idx;
                n++;
            }
            if (n < 3) {
                char msg[64];
                snprintf(msg, sizeof msg, "face has %u vertices (needs at least 3)", n);
                OBJ_SYNC();
                return obj_fail(c, msg);
            }
            if (*p != '\n')
                p = memchr(p, '\n', (size_t)(end - p));
            p++;
        } else if (c0 == '\n') {
            p++;
        } else if (c0 == '#') {
            p = (const char *)memchr(p, '\n', (size_t)(end - p)) + 1;
        } else if ((c0 >= 'a' && c0 <= 'z') || (c0 >= 'A' && c0 <= 'Z') || c0 == '_') {
            /* another statement (vt, vn, g, o, s, usemtl, l, p, ...): skipped */
            const char *k = p;
            while ((*k >= 'a' && *k <= 'z') || (*k >= 'A' && *k <= 'Z') || *k == '_' ||
                   pn_isdigit(*k))
                k++;
            if (!mesh_isdelim(*k)) {
                OBJ_SYNC();
                return obj_fail_token(c, p, "malformed statement");
            }
            p = (const char *)memchr(k, '\n', (size_t)(end - k)) + 1;
        } else {
            char msg[96];
            snprintf(msg, sizeof msg, "unexpected byte 0x%02x (not OBJ text)",
                     (unsigned)(unsigned char)c0);
            OBJ_SYNC();
            return obj_fail(c, msg);
        }
    }
    OBJ_SYNC();
    return 0;
#undef OBJ_SYNC
}

/* Parses [p, end) in blocks of about OBJ_BLOCK bytes; with a file mapping,
 * the pages of each finished block are dropped (they are clean file pages, so
 * this only lowers the resident size; the kernel can reread them). */
#define OBJ_BLOCK ((size_t)8 << 20)

static int obj_blocks(obj_ctx *c, const char *data, const char *p, const char *end, int mapped)
{
    const char *dropped = data;
    while (p < end) {
        const char *be = end;
        if (mapped && (size_t)(end - p) > OBJ_BLOCK + OBJ_BLOCK / 2) {
            be = p + OBJ_BLOCK;
            while (be > p && be[-1] != '\n')
                be--;
            if (be == p) /* one line longer than a block */
                be = (const char *)memchr(p + OBJ_BLOCK, '\n', (size_t)(end - p - OBJ_BLOCK)) + 1;
        }
        if (mapped)
            mesh_map_prefault(p, be);
        int rc = obj_region(c, p, be);
        if (rc)
            return rc;
        p = be;
        if (mapped)
            mesh_map_drop(&dropped, be);
    }
    return 0;
}

int mesh_load_obj(const char *data, size_t len, const mesh_limits *lim, int mapped, mesh_t *out,
                  char *err, size_t errlen)
{
    const char *file = data;
    memset(out, 0, sizeof *out);
    obj_ctx c;
    memset(&c, 0, sizeof c);
    c.err = err;
    c.errlen = errlen;
    if (len >= 3 && memcmp(data, "\xEF\xBB\xBF", 3) == 0) { /* UTF-8 byte-order mark */
        data += 3;
        len -= 3;
    }
    mesh_text txt;
    if (mesh_text_init(&txt, data, len, 0)) /* blocks drop pages themselves */
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory");
    /* Reserve for a typical text density (>= 24 bytes a vertex, >= 12 bytes a
     * triangle); the arrays grow past it if needed. */
    mesh_acc_init(&c.acc, lim, len / 24 + 16, len / 12 + 16);
    int rc = obj_blocks(&c, file, txt.p, txt.end, mapped);
    if (!rc && txt.tail_copy)
        rc = obj_region(&c, txt.tail_copy, txt.tail_copy + txt.tail_len);
    mesh_text_free(&txt);
    if (!rc) {
        uint64_t nv = c.acc.nv;
        if (c.max_idx > nv) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL,
                            "line %llu: vertex index %llu out of range (the file has %llu "
                            "vertices)",
                            (unsigned long long)c.max_idx_line, (unsigned long long)c.max_idx,
                            (unsigned long long)nv);
        } else if (c.acc.nt == 0) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL,
                            "line %llu: end of file and no faces: the mesh is empty",
                            (unsigned long long)c.line);
        }
    }
    if (!rc) {
        rc = mesh_acc_finish(&c.acc, out);
        if (rc)
            return bvh_seterr(err, errlen, rc, "line %llu: out of memory building the mesh",
                              (unsigned long long)c.line);
        return 0;
    }
    mesh_acc_free(&c.acc);
    memset(out, 0, sizeof *out);
    return rc;
}
