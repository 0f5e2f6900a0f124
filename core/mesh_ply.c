/* mesh_ply.c - PLY loader: ASCII, binary_little_endian, binary_big_endian.
 *
 * Uses the `vertex` element's x, y, z (any numeric type) and the `face`
 * element's list property `vertex_indices` (or `vertex_index`), any list
 * count / index types; polygons are fan-triangulated. Other properties and
 * elements are skipped (binary: by size, walking lists). Element counts are
 * checked against the bytes that follow the header before anything is
 * allocated, and indices against the declared vertex count. Errors name the
 * line (header, ASCII data) or byte offset (binary data). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "err.h"
#include "mesh_internal.h"
#include "parse_num.h"

enum { PT_NONE, PT_I8, PT_U8, PT_I16, PT_U16, PT_I32, PT_U32, PT_F32, PT_F64 };
static const unsigned char ply_tsize[] = {0, 1, 1, 2, 2, 4, 4, 4, 8};

enum { ROLE_NONE, ROLE_X, ROLE_Y, ROLE_Z, ROLE_VIDX };
enum { EL_OTHER, EL_VERTEX, EL_FACE };
enum { FMT_NONE, FMT_ASCII, FMT_LE, FMT_BE };

#define PLY_MAX_ELEMS 64
#define PLY_MAX_PROPS 256 /* per element */
#define PLY_DROP ((uint64_t)8 << 20) /* binary data: drop the parsed pages every 8 MiB */

typedef struct ply_prop {
    unsigned char type;  /* value type (list: item type) */
    unsigned char ctype; /* list count type, PT_NONE for a scalar */
    unsigned char role;
} ply_prop;

typedef struct ply_elem {
    char name[32];
    uint64_t count;
    int kind;
    int nprops;
    ply_prop props[PLY_MAX_PROPS];
} ply_elem;

typedef struct ply_ctx {
    const unsigned char *d;
    size_t len, data_off; /* data_off: first byte after end_header's line */
    uint64_t header_lines;
    int fmt;
    int nelems;
    ply_elem *el; /* PLY_MAX_ELEMS */
    uint64_t nverts;  /* declared vertex count */
    int mapped;       /* d is our own file mapping (see mesh_map_drop) */
    mesh_acc acc;
    char *err;
    size_t errlen;
} ply_ctx;

/* ---- header ----------------------------------------------------------------- */

typedef struct ply_tok {
    const char *s;
    size_t n;
} ply_tok;

static int ply_tok_is(const ply_tok *t, const char *w)
{
    size_t k = strlen(w);
    return t->n == k && memcmp(t->s, w, k) == 0;
}

static int ply_type(const ply_tok *t)
{
    static const char *const names[][2] = {
        {"char", "int8"},  {"uchar", "uint8"}, {"short", "int16"},   {"ushort", "uint16"},
        {"int", "int32"},  {"uint", "uint32"}, {"float", "float32"}, {"double", "float64"}};
    for (int i = 0; i < 8; i++)
        if (ply_tok_is(t, names[i][0]) || ply_tok_is(t, names[i][1]))
            return i + 1;
    return PT_NONE;
}

static int ply_is_int_type(int t) { return t >= PT_I8 && t <= PT_U32; }

static int ply_hfail(ply_ctx *c, uint64_t line, const char *what, const ply_tok *t)
{
    char ex[48];
    size_t k = 0;
    if (t) {
        for (; k < t->n && k + 1 < sizeof ex; k++) {
            unsigned char ch = (unsigned char)t->s[k];
            ex[k] = ch >= 0x20 && ch < 0x7f ? (char)ch : '?';
        }
    }
    ex[k] = 0;
    return bvh_seterr(c->err, c->errlen, BVH_EINVAL, t ? "line %llu: %s '%s'" : "line %llu: %s%s",
                      (unsigned long long)line, what, ex);
}

/* Splits [s, e) into blank-separated tokens; returns how many (<= max). */
static int ply_split(const char *s, const char *e, ply_tok *tok, int max)
{
    int n = 0;
    while (s < e && n < max) {
        while (s < e && (*s == ' ' || *s == '\t' || *s == '\r'))
            s++;
        if (s == e)
            break;
        const char *b = s;
        while (s < e && *s != ' ' && *s != '\t' && *s != '\r')
            s++;
        tok[n].s = b;
        tok[n].n = (size_t)(s - b);
        n++;
    }
    return n;
}

/* Decimal count, saturating; -1 if not all digits. */
static int ply_count(const ply_tok *t, uint64_t *v)
{
    if (t->n == 0)
        return -1;
    uint64_t x = 0;
    for (size_t i = 0; i < t->n; i++) {
        if (!pn_isdigit(t->s[i]))
            return -1;
        x = x < ((uint64_t)1 << 58) ? x * 10 + (uint64_t)(t->s[i] - '0') : (uint64_t)1 << 62;
    }
    *v = x;
    return 0;
}

static int ply_header(ply_ctx *c)
{
    const char *d = (const char *)c->d, *end = d + c->len;
    const char *s = d;
    uint64_t line = 0;
    ply_elem *cur = NULL;
    for (;;) {
        line++;
        const char *nl = memchr(s, '\n', (size_t)(end - s));
        if (!nl)
            return ply_hfail(c, line, "unexpected end of file in the header (no end_header)",
                             NULL);
        ply_tok t[8];
        int n = ply_split(s, nl, t, 8);
        s = nl + 1;
        if (line == 1) {
            if (n != 1 || !ply_tok_is(&t[0], "ply"))
                return ply_hfail(c, line, "not a PLY file (the first line must be 'ply')", NULL);
            continue;
        }
        if (n == 0)
            continue;
        if (ply_tok_is(&t[0], "end_header")) {
            c->data_off = (size_t)(s - d);
            c->header_lines = line;
            break;
        } else if (ply_tok_is(&t[0], "format")) {
            if (n < 2)
                return ply_hfail(c, line, "format line without a format", NULL);
            if (ply_tok_is(&t[1], "ascii"))
                c->fmt = FMT_ASCII;
            else if (ply_tok_is(&t[1], "binary_little_endian"))
                c->fmt = FMT_LE;
            else if (ply_tok_is(&t[1], "binary_big_endian"))
                c->fmt = FMT_BE;
            else
                return ply_hfail(c, line, "unknown PLY format", &t[1]);
        } else if (ply_tok_is(&t[0], "element")) {
            if (n < 3)
                return ply_hfail(c, line, "element line needs a name and a count", NULL);
            if (c->nelems == PLY_MAX_ELEMS)
                return ply_hfail(c, line, "too many elements", NULL);
            cur = &c->el[c->nelems++];
            memset(cur, 0, sizeof *cur);
            size_t k = t[1].n < sizeof cur->name - 1 ? t[1].n : sizeof cur->name - 1;
            memcpy(cur->name, t[1].s, k);
            if (ply_count(&t[2], &cur->count))
                return ply_hfail(c, line, "malformed element count", &t[2]);
            int kind = ply_tok_is(&t[1], "vertex") ? EL_VERTEX
                       : ply_tok_is(&t[1], "face") ? EL_FACE
                                                   : EL_OTHER;
            for (int i = 0; kind != EL_OTHER && i < c->nelems - 1; i++)
                if (c->el[i].kind == kind)
                    return ply_hfail(c, line, "duplicate element", &t[1]);
            cur->kind = kind;
        } else if (ply_tok_is(&t[0], "property")) {
            if (!cur)
                return ply_hfail(c, line, "property before any element", NULL);
            if (cur->nprops == PLY_MAX_PROPS)
                return ply_hfail(c, line, "too many properties", NULL);
            ply_prop *p = &cur->props[cur->nprops];
            const ply_tok *name;
            if (n >= 2 && ply_tok_is(&t[1], "list")) {
                if (n < 5)
                    return ply_hfail(c, line, "list property needs count type, item type, name",
                                     NULL);
                p->ctype = (unsigned char)ply_type(&t[2]);
                p->type = (unsigned char)ply_type(&t[3]);
                if (!ply_is_int_type(p->ctype))
                    return ply_hfail(c, line, "list count type must be an integer type", &t[2]);
                if (p->type == PT_NONE)
                    return ply_hfail(c, line, "unknown property type", &t[3]);
                name = &t[4];
            } else {
                if (n < 3)
                    return ply_hfail(c, line, "property needs a type and a name", NULL);
                p->type = (unsigned char)ply_type(&t[1]);
                if (p->type == PT_NONE)
                    return ply_hfail(c, line, "unknown property type", &t[1]);
                name = &t[2];
            }
            p->role = ROLE_NONE;
            if (cur->kind == EL_VERTEX && !p->ctype) {
                if (ply_tok_is(name, "x"))
                    p->role = ROLE_X;
                else if (ply_tok_is(name, "y"))
                    p->role = ROLE_Y;
                else if (ply_tok_is(name, "z"))
                    p->role = ROLE_Z;
            } else if (cur->kind == EL_FACE && p->ctype &&
                       (ply_tok_is(name, "vertex_indices") || ply_tok_is(name, "vertex_index"))) {
                p->role = ROLE_VIDX;
            }
            for (int i = 0; p->role != ROLE_NONE && i < cur->nprops; i++)
                if (cur->props[i].role == p->role)
                    return ply_hfail(c, line, "duplicate property", name);
            cur->nprops++;
        }
        /* comment, obj_info and unknown lines are skipped */
    }
    if (c->fmt == FMT_NONE)
        return ply_hfail(c, c->header_lines, "header has no format line", NULL);
    /* vertex and face elements, with the properties we need */
    ply_elem *ve = NULL, *fe = NULL;
    for (int i = 0; i < c->nelems; i++) {
        if (c->el[i].kind == EL_VERTEX)
            ve = &c->el[i];
        if (c->el[i].kind == EL_FACE)
            fe = &c->el[i];
    }
    if (!ve)
        return ply_hfail(c, c->header_lines, "no 'vertex' element in the header", NULL);
    for (int r = ROLE_X; r <= ROLE_Z; r++) {
        int found = 0;
        for (int i = 0; i < ve->nprops; i++)
            found |= ve->props[i].role == r;
        if (!found)
            return ply_hfail(c, c->header_lines,
                             r == ROLE_X   ? "vertex element has no scalar 'x' property"
                             : r == ROLE_Y ? "vertex element has no scalar 'y' property"
                                           : "vertex element has no scalar 'z' property",
                             NULL);
    }
    if (!fe || fe->count == 0)
        return ply_hfail(c, c->header_lines, "no faces (no 'face' element): the mesh is empty",
                         NULL);
    int found = 0;
    for (int i = 0; i < fe->nprops; i++)
        found |= fe->props[i].role == ROLE_VIDX;
    if (!found)
        return ply_hfail(c, c->header_lines,
                         "face element has no list property 'vertex_indices'", NULL);
    c->nverts = ve->count;
    return 0;
}

/* Smallest number of bytes one instance of e takes in the data. */
static uint64_t ply_min_bytes(const ply_ctx *c, const ply_elem *e)
{
    uint64_t b = 0;
    for (int i = 0; i < e->nprops; i++) {
        const ply_prop *p = &e->props[i];
        if (c->fmt == FMT_ASCII)
            b += p->role == ROLE_VIDX ? 8 : 2; /* "3 0 1 2 " or "0 " */
        else if (p->ctype)
            b += ply_tsize[p->ctype] + (p->role == ROLE_VIDX ? 3u * ply_tsize[p->type] : 0u);
        else
            b += ply_tsize[p->type];
    }
    return b;
}

static int ply_plausible(ply_ctx *c)
{
    uint64_t avail = c->len - c->data_off, need = 0;
    if (c->fmt == FMT_ASCII)
        avail += 1; /* the last line may lack its '\n' */
    for (int i = 0; i < c->nelems; i++) {
        const ply_elem *e = &c->el[i];
        uint64_t mb = ply_min_bytes(c, e);
        if (mb && (e->count > avail / mb || need + e->count * mb > avail)) {
            if (c->fmt == FMT_ASCII)
                return bvh_seterr(c->err, c->errlen, BVH_EINVAL,
                                  "line %llu: header claims %llu '%s' elements, more than the "
                                  "%llu bytes after the header can hold",
                                  (unsigned long long)c->header_lines,
                                  (unsigned long long)e->count, e->name,
                                  (unsigned long long)(c->len - c->data_off));
            return bvh_seterr(c->err, c->errlen, BVH_EINVAL,
                              "byte %zu: truncated: header claims %llu '%s' elements (at least "
                              "%llu bytes each) but only %llu bytes follow the header",
                              c->data_off, (unsigned long long)e->count, e->name,
                              (unsigned long long)mb, (unsigned long long)avail);
        }
        need += e->count * mb;
    }
    uint64_t nf = 0;
    for (int i = 0; i < c->nelems; i++)
        if (c->el[i].kind == EL_FACE)
            nf = c->el[i].count;
    if (c->nverts > c->acc.max_v || nf > c->acc.max_t)
        return bvh_seterr(c->err, c->errlen, BVH_ELIMIT,
                          "line %llu: %llu vertices / %llu faces exceed the limit of %llu "
                          "vertices / %llu triangles",
                          (unsigned long long)c->header_lines, (unsigned long long)c->nverts,
                          (unsigned long long)nf, (unsigned long long)c->acc.max_v,
                          (unsigned long long)c->acc.max_t);
    c->acc.hint_v = c->nverts;
    c->acc.hint_t = nf;
    return 0;
}

/* ---- shared data helpers ------------------------------------------------------- */

static int ply_grow_fail(ply_ctx *c, int rc, const char *where, uint64_t at)
{
    if (rc == BVH_ELIMIT)
        return bvh_seterr(c->err, c->errlen, rc, "%s %llu: more than %llu triangles (limit)",
                          where, (unsigned long long)at, (unsigned long long)c->acc.max_t);
    return bvh_seterr(c->err, c->errlen, rc, "%s %llu: out of memory", where,
                      (unsigned long long)at);
}

/* ---- binary --------------------------------------------------------------------- */

static uint64_t ply_raw(const unsigned char *p, int size, int be)
{
    uint64_t v = 0;
    for (int i = 0; i < size; i++)
        v |= (uint64_t)p[be ? i : size - 1 - i] << (8 * (size - 1 - i));
    return v;
}

static double ply_bin_value(const unsigned char *p, int type, int be)
{
    uint64_t r = ply_raw(p, ply_tsize[type], be);
    switch (type) {
    case PT_I8: return (double)(int8_t)(uint8_t)r;
    case PT_U8: return (double)(uint8_t)r;
    case PT_I16: return (double)(int16_t)(uint16_t)r;
    case PT_U16: return (double)(uint16_t)r;
    case PT_I32: return (double)(int32_t)(uint32_t)r;
    case PT_U32: return (double)(uint32_t)r;
    case PT_F32: {
        uint32_t u = (uint32_t)r;
        float f;
        memcpy(&f, &u, 4);
        return f;
    }
    default: {
        double x;
        memcpy(&x, &r, 8);
        return x;
    }
    }
}

static int ply_binary(ply_ctx *c)
{
    const unsigned char *d = c->d;
    const int be = c->fmt == FMT_BE;
    uint64_t off = c->data_off, len = c->len, next_drop = off + PLY_DROP;
    const char *dropped = (const char *)d;
    int rc;
    for (int ei = 0; ei < c->nelems; ei++) {
        const ply_elem *e = &c->el[ei];
        if (e->nprops == 0)
            continue; /* takes no bytes */
        for (uint64_t i = 0; i < e->count; i++) {
            if (c->mapped && off >= next_drop) { /* keep only a window of the file resident */
                mesh_map_drop(&dropped, (const char *)d + off);
                next_drop = off + PLY_DROP;
            }
            double xyz[3] = {0, 0, 0};
            for (int pi = 0; pi < e->nprops; pi++) {
                const ply_prop *p = &e->props[pi];
                if (!p->ctype) {
                    unsigned sz = ply_tsize[p->type];
                    if (len - off < sz)
                        return bvh_seterr(c->err, c->errlen, BVH_EINVAL,
                                          "byte %llu: truncated '%s' data (element %llu of %llu)",
                                          (unsigned long long)off, e->name,
                                          (unsigned long long)i, (unsigned long long)e->count);
                    if (p->role >= ROLE_X && p->role <= ROLE_Z) {
                        double x = ply_bin_value(d + off, p->type, be);
                        if (!mesh_coord_ok(x))
                            return bvh_seterr(c->err, c->errlen, BVH_EINVAL,
                                              "byte %llu: vertex coordinate %s",
                                              (unsigned long long)off, mesh_coord_problem(x));
                        xyz[p->role - ROLE_X] = x;
                    }
                    off += sz;
                    continue;
                }
                unsigned csz = ply_tsize[p->ctype], isz = ply_tsize[p->type];
                if (len - off < csz)
                    return bvh_seterr(c->err, c->errlen, BVH_EINVAL,
                                      "byte %llu: truncated %s list (element %llu of %llu)",
                                      (unsigned long long)off,
                                      p->role == ROLE_VIDX ? "face" : e->name,
                                      (unsigned long long)i, (unsigned long long)e->count);
                double cnt = ply_bin_value(d + off, p->ctype, be);
                uint64_t list_off = off;
                off += csz;
                if (cnt < 0)
                    return bvh_seterr(c->err, c->errlen, BVH_EINVAL,
                                      "byte %llu: negative list length %.0f",
                                      (unsigned long long)list_off, cnt);
                uint64_t k = (uint64_t)cnt;
                if ((len - off) / isz < k)
                    return bvh_seterr(c->err, c->errlen, BVH_EINVAL,
                                      "byte %llu: truncated %s list: it claims %llu entries, "
                                      "the file ends first",
                                      (unsigned long long)list_off,
                                      p->role == ROLE_VIDX ? "face" : e->name,
                                      (unsigned long long)k);
                if (p->role != ROLE_VIDX) {
                    off += k * isz;
                    continue;
                }
                if (k < 3)
                    return bvh_seterr(c->err, c->errlen, BVH_EINVAL,
                                      "byte %llu: face %llu has %llu vertices (needs at least 3)",
                                      (unsigned long long)list_off, (unsigned long long)i,
                                      (unsigned long long)k);
                uint32_t first = 0, prev = 0;
                for (uint64_t j = 0; j < k; j++, off += isz) {
                    double x = ply_bin_value(d + off, p->type, be);
                    if (!(x >= 0 && x < (double)c->nverts && x == floor(x)))
                        return bvh_seterr(c->err, c->errlen, BVH_EINVAL,
                                          "byte %llu: face %llu: vertex index %.17g out of range "
                                          "(%llu vertices)",
                                          (unsigned long long)off, (unsigned long long)i, x,
                                          (unsigned long long)c->nverts);
                    uint32_t id = (uint32_t)x;
                    if (j == 0)
                        first = id;
                    else if (j >= 2 && (rc = mesh_acc_tri(&c->acc, first, prev, id)) != 0)
                        return ply_grow_fail(c, rc, "byte", off);
                    prev = id;
                }
            }
            if (e->kind == EL_VERTEX &&
                (rc = mesh_acc_vertex(&c->acc, xyz[0], xyz[1], xyz[2])) != 0)
                return bvh_seterr(c->err, c->errlen, rc, "byte %llu: %s",
                                  (unsigned long long)off,
                                  rc == BVH_ELIMIT ? "too many vertices" : "out of memory");
        }
    }
    return 0;
}

/* ---- ASCII ------------------------------------------------------------------------ */

static int ply_afail(ply_ctx *c, const mesh_text *t, const char *tok, const char *what)
{
    char ex[48];
    if (!tok || *tok == '\n')
        return bvh_seterr(c->err, c->errlen, BVH_EINVAL, "line %llu: %s",
                          (unsigned long long)t->line, what);
    return bvh_seterr(c->err, c->errlen, BVH_EINVAL, "line %llu: %s '%s'",
                      (unsigned long long)t->line, what, mesh_token_excerpt(tok, ex, sizeof ex));
}

static int ply_ascii(ply_ctx *c)
{
    mesh_text t;
    if (mesh_text_init(&t, (const char *)c->d + c->data_off, c->len - c->data_off, c->mapped))
        return bvh_seterr(c->err, c->errlen, BVH_ENOMEM, "out of memory");
    t.line = c->header_lines;
    int rc = 0;
    char msg[128];
    for (int ei = 0; ei < c->nelems && !rc; ei++) {
        const ply_elem *e = &c->el[ei];
        if (e->nprops == 0)
            continue; /* has no data lines */
        for (uint64_t i = 0; i < e->count && !rc; i++) {
            const char *p;
            do {
                p = mesh_text_next(&t);
                if (p)
                    p = mesh_skip_space(p);
            } while (p && *p == '\n'); /* blank lines are tolerated */
            if (!p) {
                snprintf(msg, sizeof msg, "unexpected end of file after %llu of %llu '%s' elements",
                         (unsigned long long)i, (unsigned long long)e->count, e->name);
                rc = ply_afail(c, &t, NULL, msg);
                break;
            }
            double xyz[3] = {0, 0, 0};
            for (int pi = 0; pi < e->nprops && !rc; pi++) {
                const ply_prop *pr = &e->props[pi];
                double x;
                p = mesh_skip_space(p);
                const char *q = *p == '\n' ? NULL : pn_double(p, &x);
                if (!q || !mesh_isdelim(*q)) {
                    rc = ply_afail(c, &t, p, *p == '\n' ? "too few values" : "malformed number");
                    break;
                }
                if (!pr->ctype) {
                    if (pr->role >= ROLE_X && pr->role <= ROLE_Z) {
                        if (!mesh_coord_ok(x)) {
                            snprintf(msg, sizeof msg, "vertex coordinate %s",
                                     mesh_coord_problem(x));
                            rc = ply_afail(c, &t, NULL, msg);
                            break;
                        }
                        xyz[pr->role - ROLE_X] = x;
                    }
                    p = q;
                    continue;
                }
                if (!(x >= 0 && x == floor(x) && x < 1e15)) {
                    rc = ply_afail(c, &t, p, "malformed list length");
                    break;
                }
                uint64_t k = (uint64_t)x;
                p = q;
                if (pr->role == ROLE_VIDX && k < 3) {
                    snprintf(msg, sizeof msg, "face has %llu vertices (needs at least 3)",
                             (unsigned long long)k);
                    rc = ply_afail(c, &t, NULL, msg);
                    break;
                }
                uint32_t first = 0, prev = 0;
                for (uint64_t j = 0; j < k; j++) {
                    p = mesh_skip_space(p);
                    if (*p == '\n') {
                        snprintf(msg, sizeof msg, "list claims %llu entries but has %llu",
                                 (unsigned long long)k, (unsigned long long)j);
                        rc = ply_afail(c, &t, NULL, msg);
                        break;
                    }
                    q = pn_double(p, &x);
                    if (!q || !mesh_isdelim(*q)) {
                        rc = ply_afail(c, &t, p, "malformed number");
                        break;
                    }
                    if (pr->role == ROLE_VIDX) {
                        if (!(x >= 0 && x < (double)c->nverts && x == floor(x))) {
                            snprintf(msg, sizeof msg,
                                     "vertex index %.17g out of range (%llu vertices)", x,
                                     (unsigned long long)c->nverts);
                            rc = ply_afail(c, &t, NULL, msg);
                            break;
                        }
                        uint32_t id = (uint32_t)x;
                        if (j == 0) {
                            first = id;
                        } else if (j >= 2 && (rc = mesh_acc_tri(&c->acc, first, prev, id)) != 0) {
                            rc = ply_grow_fail(c, rc, "line", t.line);
                            break;
                        }
                        prev = id;
                    }
                    p = q;
                }
            }
            if (rc)
                break;
            p = mesh_skip_space(p);
            if (*p != '\n') {
                snprintf(msg, sizeof msg, "extra value after the %llu declared properties of '%s'",
                         (unsigned long long)e->nprops, e->name);
                rc = ply_afail(c, &t, p, msg);
                break;
            }
            if (e->kind == EL_VERTEX &&
                (rc = mesh_acc_vertex(&c->acc, xyz[0], xyz[1], xyz[2])) != 0) {
                rc = bvh_seterr(c->err, c->errlen, rc, "line %llu: %s",
                                (unsigned long long)t.line,
                                rc == BVH_ELIMIT ? "too many vertices" : "out of memory");
                break;
            }
        }
    }
    mesh_text_free(&t);
    return rc;
}

int mesh_load_ply(const char *data, size_t len, const mesh_limits *lim, int mapped, mesh_t *out,
                  char *err, size_t errlen)
{
    memset(out, 0, sizeof *out);
    ply_ctx c;
    memset(&c, 0, sizeof c);
    c.d = (const unsigned char *)data;
    c.len = len;
    c.mapped = mapped;
    c.err = err;
    c.errlen = errlen;
    c.el = malloc(PLY_MAX_ELEMS * sizeof *c.el);
    if (!c.el)
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory");
    mesh_acc_init(&c.acc, lim, 0, 0);
    int rc = ply_header(&c);
    if (!rc)
        rc = ply_plausible(&c);
    if (!rc)
        rc = c.fmt == FMT_ASCII ? ply_ascii(&c) : ply_binary(&c);
    if (!rc && c.acc.nt == 0)
        rc = bvh_seterr(err, errlen, BVH_EINVAL, "byte %zu: no triangles: the mesh is empty", len);
    if (!rc && (rc = mesh_acc_finish(&c.acc, out)) != 0)
        rc = bvh_seterr(err, errlen, rc, "out of memory building the mesh");
    if (rc)
        mesh_acc_free(&c.acc);
    free(c.el);
    return rc;
}
