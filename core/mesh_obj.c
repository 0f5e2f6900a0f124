/* mesh_obj.c - Wavefront OBJ loader.
 *
 * Reads `v x y z [w|r g b]` and `f` statements (v, v/vt, v//vn, v/vt/vn;
 * negative indices relative to the vertices read so far; polygons
 * fan-triangulated as (i0, ik, ik+1)); every other statement (vt, vn, g, o, s,
 * usemtl, mtllib, l, p, ...) and comments are skipped. Built for speed: one
 * pass, numbers by parse_num.h, memchr only to skip ignored lines, and no
 * bounds checks inside a line because every line ends with '\n' (see
 * mesh_text and mesh_stream). Positive indices may refer to vertices defined
 * later; the largest one is checked at the end and reported with its line.
 *
 * Memory: the load stays within file size + 1.5 x the final mesh. Doubles
 * (24 bytes a vertex) and indices are reserved once for the most the input
 * can hold, the next window of each array is faulted in with one madvise
 * call, and an array moves to 2 MiB pages only once the budget covers the
 * page whatever the rest of the input holds (obj_huge_ok). Reasoning and
 * measurements: core/README.md. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include "err.h"
#include "mesh_internal.h"
#include "parse_num.h"

#define OBJ_HUGE ((size_t)2 << 20)      /* a large page */
#define OBJ_WIN_MIN ((size_t)16 << 10)  /* populate window bounds */
#define OBJ_WIN_MAX ((size_t)256 << 10)
#define OBJ_RESERVE ((uint64_t)1 << 20) /* kept back for windows, malloc and code pages */

/* One of the two arrays (vertices: 3 doubles an entry, triangles: 3 indices);
 * its pointer, count and prepared end (the hot loop's limit) live in mesh_acc. */
typedef struct obj_arr {
    size_t res;       /* entries reserved */
    size_t huge_from; /* first entry of the part advised to large pages (res: none) */
    int huge_refused; /* the kernel refused the advice: do not ask again */
} obj_arr;

typedef struct obj_ctx {
    mesh_acc acc; /* acc.vcap / acc.tcap: entries prepared (see obj_room) */
    obj_arr va, ta;
    uint64_t file_len; /* input bytes (for files: the size when opened) */
    uint64_t block;    /* bytes of the read buffer (0 for input in memory) */
    uint64_t consumed; /* input bytes before the region being parsed */
    const char *rbase, *cur; /* that region's start; where the parser is (for obj_room) */
    uint64_t line;
    uint64_t max_idx; /* largest positive (1-based) index seen */
    uint64_t max_idx_line;
    char *err;
    size_t errlen;
} obj_ctx;

static uintptr_t obj_page(void)
{
    long ps = sysconf(_SC_PAGESIZE);
    return ps > 0 ? (uintptr_t)ps : 4096;
}

/* See the top of the file. nhuge: arrays on large pages if this one switches. */
static int obj_huge_ok(const obj_ctx *c, int nhuge)
{
    uint64_t done = c->consumed + (uint64_t)(c->cur - c->rbase);
    uint64_t r = c->file_len > done ? c->file_len - done : 0;
    double have = (double)c->file_len + 6.0 * (double)c->acc.nt;
    double need = (double)(c->block + OBJ_RESERVE) + 6.0 * (double)c->acc.nv +
                  0.75 * (double)(r + 8) + (double)OBJ_HUGE * nhuge;
    return have >= need;
}

/* Reserves room for about `want` entries (at least n + 1, at most max) of
 * esz bytes for *arr, which holds n; on failure retries with less. */
static int obj_reserve(void **arr, obj_arr *A, size_t n, uint64_t want, uint64_t max, size_t esz)
{
    const uint64_t fallback[2] = {want, (uint64_t)n + n / 8 + 256};
    for (int k = 0; k < 2; k++) {
        uint64_t w = fallback[k] > max ? max : fallback[k];
        if (w <= n)
            w = (uint64_t)n + 1;
        if (w > SIZE_MAX / esz)
            continue;
        void *p = realloc(*arr, (size_t)w * esz);
        if (p) {
            *arr = p;
            A->res = (size_t)w;
            A->huge_from = A->res;
            return 0;
        }
    }
    return BVH_ENOMEM;
}

/* Slow path of the hot loop: entry n of an array is the first not prepared.
 * Reserves on first use (or when the reservation is full), switches to large
 * pages when obj_huge_ok allows, and prepares the next window. */
static int obj_room(obj_ctx *c, int tri)
{
    mesh_acc *a = &c->acc;
    void **arr = tri ? (void **)&a->t : (void **)&a->v;
    obj_arr *A = tri ? &c->ta : &c->va, *B = tri ? &c->va : &c->ta;
    size_t n = tri ? a->nt : a->nv, *prep = tri ? &a->tcap : &a->vcap;
    uint64_t max = tri ? a->max_t : a->max_v;
    size_t esz = tri ? 3 * sizeof(uint32_t) : 3 * sizeof(double);
    if (n >= max)
        return BVH_ELIMIT;
    if (!*arr || n == A->res) {
        /* most the input can hold (vertex lines >= 8 bytes, triangles >= 2),
         * plus what a growing file may add; later, 1.5x */
        uint64_t want = !*arr ? (tri ? c->file_len / 2 : c->file_len / 8) + 256
                              : (uint64_t)A->res + A->res / 2 + 256;
        if (obj_reserve(arr, A, n, want, max, esz))
            return BVH_ENOMEM;
    }
    char *base = *arr;
    uintptr_t pg = obj_page();
    if (A->huge_from == A->res && !A->huge_refused && (uint64_t)A->res * esz >= 2 * OBJ_HUGE &&
        obj_huge_ok(c, 1 + (B->huge_from < B->res))) {
        uintptr_t h = ((uintptr_t)(base + n * esz) + OBJ_HUGE - 1) & ~(uintptr_t)(OBJ_HUGE - 1);
        uintptr_t e = (uintptr_t)(base + A->res * esz) & ~(uintptr_t)(OBJ_HUGE - 1);
#if defined(MADV_HUGEPAGE)
        if (e > h && madvise((void *)h, e - h, MADV_HUGEPAGE) == 0)
            A->huge_from = (size_t)((h - (uintptr_t)base + esz - 1) / esz);
        else
            A->huge_refused = 1;
#else
        (void)e;
        A->huge_refused = 1;
#endif
    }
    size_t next;
    if (n >= A->huge_from) {
        next = A->res; /* large pages: faults are rare, nothing to prepare */
    } else {
        size_t win = n * esz / 8;
        win = win < OBJ_WIN_MIN ? OBJ_WIN_MIN : win > OBJ_WIN_MAX ? OBJ_WIN_MAX : win;
        next = n + win / esz;
        if (next > A->huge_from)
            next = A->huge_from;
        if (next > A->res)
            next = A->res;
#if defined(MADV_POPULATE_WRITE)
        uintptr_t s0 = (uintptr_t)(base + n * esz) & ~(pg - 1);
        uintptr_t e0 = ((uintptr_t)(base + next * esz) + pg - 1) & ~(pg - 1);
        uintptr_t lim = (uintptr_t)(base + A->res * esz) & ~(pg - 1);
        if (e0 > lim)
            e0 = lim;
        if (e0 > s0) /* a failure (old kernel) only means ordinary faults */
            (void)madvise((void *)s0, e0 - s0, MADV_POPULATE_WRITE);
#endif
    }
    (void)pg;
    *prep = next;
    return 0;
}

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
                c->cur = p;
                if ((rc = obj_room(c, 0)) != 0)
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
                        c->cur = p;
                        if ((rc = obj_room(c, 1)) != 0)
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

/* Parses one region of whole lines that starts `consumed` bytes into the input. */
static int obj_parse(obj_ctx *c, const char *p, const char *end, uint64_t consumed)
{
    c->consumed = consumed;
    c->rbase = c->cur = p;
    return obj_region(c, p, end);
}

static void obj_init(obj_ctx *c, const mesh_limits *lim, uint64_t file_len, uint64_t block,
                     char *err, size_t errlen)
{
    memset(c, 0, sizeof *c);
    c->err = err;
    c->errlen = errlen;
    c->file_len = file_len;
    c->block = block;
    mesh_acc_init(&c->acc, lim, 0, 0); /* arrays: obj_room */
}

/* The end of a load: the checks that need the whole file, then the mesh. */
static int obj_finish(obj_ctx *c, int rc, mesh_t *out)
{
    char *err = c->err;
    size_t errlen = c->errlen;
    if (!rc) {
        uint64_t nv = c->acc.nv;
        if (c->max_idx > nv) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL,
                            "line %llu: vertex index %llu out of range (the file has %llu "
                            "vertices)",
                            (unsigned long long)c->max_idx_line, (unsigned long long)c->max_idx,
                            (unsigned long long)nv);
        } else if (c->acc.nt == 0) {
            rc = bvh_seterr(err, errlen, BVH_EINVAL,
                            "line %llu: end of file and no faces: the mesh is empty",
                            (unsigned long long)c->line);
        }
    }
    if (!rc) {
        rc = mesh_acc_finish(&c->acc, out);
        if (rc)
            return bvh_seterr(err, errlen, rc, "line %llu: out of memory building the mesh",
                              (unsigned long long)c->line);
        return 0;
    }
    mesh_acc_free(&c->acc);
    memset(out, 0, sizeof *out);
    return rc;
}

static int obj_has_bom(const char *p, const char *end)
{
    return end - p >= 3 && memcmp(p, "\xEF\xBB\xBF", 3) == 0;
}

int mesh_load_obj(const char *data, size_t len, const mesh_limits *lim, int mapped, mesh_t *out,
                  char *err, size_t errlen)
{
    (void)mapped; /* files are streamed (mesh_load_obj_fd), not mapped */
    memset(out, 0, sizeof *out);
    obj_ctx c;
    obj_init(&c, lim, len, 0, err, errlen);
    size_t skip = obj_has_bom(data, data + len) ? 3 : 0; /* UTF-8 byte-order mark */
    mesh_text txt;
    if (mesh_text_init(&txt, data + skip, len - skip, 0))
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory");
    int rc = obj_parse(&c, txt.p, txt.end, skip);
    if (!rc && txt.tail_copy)
        rc = obj_parse(&c, txt.tail_copy, txt.tail_copy + txt.tail_len,
                       skip + (uint64_t)(txt.end - txt.p));
    mesh_text_free(&txt);
    return obj_finish(&c, rc, out);
}

int mesh_load_obj_fd(int fd, uint64_t file_len, size_t block, const mesh_limits *lim,
                     mesh_t *out, char *err, size_t errlen)
{
    memset(out, 0, sizeof *out);
    mesh_stream st;
    if (mesh_stream_init(&st, fd, file_len, block))
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory");
    obj_ctx c;
    obj_init(&c, lim, file_len, 0, err, errlen);
    const char *p, *end;
    int rc = 0, got, first = 1;
    while ((got = mesh_stream_next(&st, &p, &end)) == 1) {
        uint64_t at = st.consumed;
        if (first && obj_has_bom(p, end)) {
            p += 3;
            at += 3;
            if (st.added_nl && end - p == 1)
                break; /* nothing but the mark: no line at all, as in mesh_load_obj */
        }
        first = 0;
        c.block = st.cap + 1 + MESH_TEXT_PAD; /* a long line may have grown it */
        if ((rc = obj_parse(&c, p, end, at)) != 0)
            break;
    }
    if (got == BVH_EIO)
        rc = bvh_seterr(err, errlen, BVH_EIO, "line %llu: read error: %s",
                        (unsigned long long)c.line + 1, strerror(st.rerr));
    else if (got == BVH_ENOMEM)
        rc = bvh_seterr(err, errlen, BVH_ENOMEM, "line %llu: out of memory reading a line",
                        (unsigned long long)c.line + 1);
    mesh_stream_free(&st);
    return obj_finish(&c, rc, out);
}
