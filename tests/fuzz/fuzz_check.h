/* fuzz_check.h - what the fuzz harnesses do with one input, and what they
 * require of the result; shared by tests/fuzz/fuzz_*.c (libFuzzer builds) and
 * tests/test_fuzz_regress.c (the normal build replays tests/fuzz/regress/).
 *
 * Each fz_* function runs one input through a core entry point and checks
 * the contract of its header beyond "no crash": a failed load leaves nothing
 * behind and says why; a loaded mesh respects the limits, has valid indices,
 * finite in-range coordinates whose stored extremes match its bounds, and
 * builds into a tree that validates and survives a write/read round trip
 * bit for bit; a tree that bvh_read accepts validates and round-trips
 * through both forms; pn_double agrees with strtod; json_out writes numbers
 * that read back exactly in the shortest form and strings that decode back.
 * They return 0, or 1
 * with a description in why. Header-only (static functions)
 * so the normal test build, which links one test object, can use it. */
#ifndef FUZZ_CHECK_H
#define FUZZ_CHECK_H

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "build.h"
#include "bvh.h"
#include "bvh_io.h"
#include "err.h"
#include "json_out.h"
#include "mesh.h"
#include "mesh_internal.h"
#include "parse_num.h"

#include <sys/mman.h>
#include <unistd.h>

/* Meshes up to this many triangles are also built, validated, serialized. */
#define FZ_BUILD_MAX_TRIS 64

#if defined(__GNUC__)
__attribute__((format(printf, 3, 4)))
#endif
static inline int fz_fail(char *why, size_t n, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, n, fmt, ap);
    va_end(ap);
    return 1;
}

/* ---- memory sink ----------------------------------------------------------- */

typedef struct fz_buf {
    unsigned char *p;
    size_t len, cap;
    int oom;
} fz_buf;

static inline int fz_buf_write(void *ctx, const void *data, size_t len)
{
    fz_buf *b = ctx;
    if (b->len + len > b->cap) {
        size_t nc = b->cap ? b->cap : 256;
        while (nc < b->len + len)
            nc *= 2;
        unsigned char *np = realloc(b->p, nc);
        if (!np) {
            b->oom = 1;
            return 1;
        }
        b->p = np;
        b->cap = nc;
    }
    if (len)
        memcpy(b->p + b->len, data, len);
    b->len += len;
    return 0;
}

/* ---- trees ----------------------------------------------------------------- */

static inline int fz_tree_empty(const bvh_t *t)
{
    return !t->nodes && !t->tris && t->nnodes == 0 && t->ntris == 0;
}

/* Bit-identical trees (boxes compared as bits, parents included). */
static inline int fz_tree_equal(const bvh_t *a, const bvh_t *b, char *why, size_t n)
{
    if (a->nnodes != b->nnodes || a->ntris != b->ntris || a->root != b->root)
        return fz_fail(why, n, "shape differs: %u/%u nodes, %u/%u tris, root %u/%u", a->nnodes,
                       b->nnodes, a->ntris, b->ntris, a->root, b->root);
    for (uint32_t i = 0; i < a->nnodes; i++) {
        const bvh_node *x = &a->nodes[i], *y = &b->nodes[i];
        if (memcmp(x->lo, y->lo, sizeof x->lo) || memcmp(x->hi, y->hi, sizeof x->hi))
            return fz_fail(why, n, "node %u: box differs", i);
        if (x->left != y->left || x->right != y->right || x->count != y->count ||
            x->parent != y->parent)
            return fz_fail(why, n, "node %u: links differ (%u,%u,%u,%u vs %u,%u,%u,%u)", i,
                           x->left, x->right, x->count, x->parent, y->left, y->right, y->count,
                           y->parent);
    }
    if (a->ntris && memcmp(a->tris, b->tris, (size_t)a->ntris * sizeof *a->tris))
        return fz_fail(why, n, "tris differ");
    return 0;
}

/* Writes t in one form, reads it back and compares. */
static inline int fz_roundtrip_one(const bvh_t *t, const double off[3], int binary, char *why,
                                   size_t n)
{
    const char *form = binary ? "binary" : "json";
    char err[256] = "";
    fz_buf b = {0};
    int rc = binary ? bvh_write_binary(t, off, fz_buf_write, &b, err, sizeof err)
                    : bvh_write_json(t, off, fz_buf_write, &b, err, sizeof err);
    if (rc) {
        free(b.p);
        if (b.oom)
            return 0;
        return fz_fail(why, n, "bvh_write_%s of a valid tree failed (%d): %s", form, rc, err);
    }
    bvh_t u;
    double off2[3] = {0, 0, 0};
    rc = bvh_read(b.p, b.len, &u, off2, err, sizeof err);
    free(b.p);
    if (rc) {
        if (rc == BVH_ENOMEM)
            return 0;
        return fz_fail(why, n, "bvh_read of what bvh_write_%s wrote failed (%d): %s", form, rc,
                       err);
    }
    double z[3] = {0, 0, 0};
    const double *o = off ? off : z;
    int bad = fz_tree_equal(t, &u, why, n);
    if (!bad && memcmp(o, off2, sizeof off2))
        bad = fz_fail(why, n, "offset differs after the %s round trip", form);
    else if (bad) {
        size_t k = strlen(why);
        snprintf(why + k, n - k, " (after the %s round trip)", form);
    }
    bvh_free(&u);
    return bad;
}

static inline int fz_roundtrip(const bvh_t *t, const double off[3], char *why, size_t n)
{
    return fz_roundtrip_one(t, off, 1, why, n) || fz_roundtrip_one(t, off, 0, why, n);
}

/* ---- meshes ---------------------------------------------------------------- */

static inline int fz_check_mesh(const mesh_t *m, char *why, size_t n)
{
    if (m->nverts == 0 || m->ntris == 0 || !m->pos || !m->idx)
        return fz_fail(why, n, "loaded mesh is empty (%u vertices, %u triangles)", m->nverts,
                       m->ntris);
    if (m->degenerate > m->ntris)
        return fz_fail(why, n, "degenerate count %u > %u triangles", m->degenerate, m->ntris);
    for (uint64_t i = 0; i < 3ull * m->ntris; i++)
        if (m->idx[i] >= m->nverts)
            return fz_fail(why, n, "triangle %llu: index %u out of range (%u vertices)",
                           (unsigned long long)(i / 3), m->idx[i], m->nverts);
    for (uint64_t i = 0; i < 3ull * m->nverts; i++)
        if (!isfinite(m->pos[i]))
            return fz_fail(why, n, "vertex %llu: stored coordinate is not finite",
                           (unsigned long long)(i / 3));
    for (int k = 0; k < 3; k++) {
        if (!(m->lo[k] <= m->hi[k]) || !(fabs(m->lo[k]) <= MESH_MAX_COORD) ||
            !(fabs(m->hi[k]) <= MESH_MAX_COORD) || !isfinite(m->offset[k]))
            return fz_fail(why, n, "bounds on axis %d are bad: [%g, %g], offset %g", k, m->lo[k],
                           m->hi[k], m->offset[k]);
    }
    /* Conversion to the mesh frame is monotone, so the stored extremes are
     * exactly the converted bounds. */
    for (int k = 0; k < 3; k++) {
        float lo = m->pos[k], hi = m->pos[k];
        for (uint32_t i = 1; i < m->nverts; i++) {
            float x = m->pos[3 * (size_t)i + k];
            lo = x < lo ? x : lo;
            hi = x > hi ? x : hi;
        }
        if (lo != (float)(m->lo[k] - m->offset[k]) || hi != (float)(m->hi[k] - m->offset[k]))
            return fz_fail(why, n,
                           "axis %d: stored vertices span [%.9g, %.9g] but the bounds [%.17g, "
                           "%.17g] - offset %.17g give [%.9g, %.9g]",
                           k, lo, hi, m->lo[k], m->hi[k], m->offset[k],
                           (float)(m->lo[k] - m->offset[k]), (float)(m->hi[k] - m->offset[k]));
    }
    uint32_t deg = 0;
    for (uint32_t t = 0; t < m->ntris; t++)
        deg += (uint32_t)mesh_tri_degenerate(m, t);
    if (deg != m->degenerate)
        return fz_fail(why, n, "degenerate count %u, but mesh_tri_degenerate finds %u",
                       m->degenerate, deg);
    return 0;
}

/* Builds a tree over a small loaded mesh (builder and leaf size picked from
 * `pick`), validates it against the mesh and round-trips it. */
static inline int fz_build_mesh(const mesh_t *m, unsigned pick, char *why, size_t n)
{
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    o.builder = (bvh_builder)(pick % 3);
    o.max_leaf = (pick / 3) % 2 ? 4 : 1;
    char err[256] = "";
    bvh_t t;
    int rc = bvh_build(m, &o, &t, err, sizeof err);
    if (rc) {
        if (rc == BVH_ENOMEM)
            return 0;
        return fz_fail(why, n, "bvh_build (%s, leaf %u) failed on a loaded mesh: %s",
                       bvh_builder_name(o.builder), o.max_leaf, err);
    }
    int bad = 0;
    if (bvh_validate(&t, m, err, sizeof err))
        bad = fz_fail(why, n, "bvh_build (%s, leaf %u) made an invalid tree: %s",
                      bvh_builder_name(o.builder), o.max_leaf, err);
    else
        bad = fz_roundtrip(&t, m->offset, why, n);
    bvh_free(&t);
    return bad;
}

/* One input through mesh_load_memory with a fixed format or MESH_FMT_AUTO,
 * under limits like the daemon's, or (one input size in 8) tight limits of
 * a few vertices and triangles so the limit paths are exercised too. */
/* Files reach the OBJ parser through mesh_stream (mesh_load_file), memory
 * through mesh_load_obj: the same bytes must give the same code, message and
 * mesh. The input goes to a memfd and is read in blocks of 1-97 bytes, so
 * region boundaries fall everywhere a fuzzer can put a line. want is the
 * memory load's result (NULL when it failed). Empty files never get there
 * (mesh_load_file refuses them first). */
static inline int fz_obj_fd_same(const uint8_t *data, size_t size, const mesh_limits *lim,
                                 int want_rc, const char *want_err, const mesh_t *want,
                                 char *why, size_t n)
{
    if (size == 0)
        return 0;
    int fd = memfd_create("fz_obj", 0);
    if (fd < 0)
        return 0; /* no memfd here: nothing to compare */
    size_t off = 0;
    while (off < size) {
        ssize_t w = write(fd, data + off, size - off);
        if (w <= 0) {
            close(fd);
            return 0;
        }
        off += (size_t)w;
    }
    lseek(fd, 0, SEEK_SET);
    char err[512] = "";
    mesh_t m;
    int rc = mesh_load_obj_fd(fd, size, 1 + size % 97, lim, &m, err, sizeof err);
    close(fd);
    int bad = 0;
    if (rc != want_rc)
        bad = fz_fail(why, n, "streamed OBJ load returned %d (%s), memory load %d (%s)", rc,
                      err, want_rc, want_err);
    else if (rc && strcmp(err, want_err))
        bad = fz_fail(why, n, "streamed OBJ load says '%s', memory load '%s'", err, want_err);
    else if (!rc &&
             (m.nverts != want->nverts || m.ntris != want->ntris ||
              m.degenerate != want->degenerate ||
              memcmp(m.pos, want->pos, (size_t)m.nverts * 3 * sizeof *m.pos) ||
              memcmp(m.idx, want->idx, (size_t)m.ntris * 3 * sizeof *m.idx) ||
              memcmp(m.offset, want->offset, sizeof m.offset) ||
              memcmp(m.lo, want->lo, sizeof m.lo) || memcmp(m.hi, want->hi, sizeof m.hi)))
        bad = fz_fail(why, n, "streamed OBJ load gives another mesh (%u/%u vs %u/%u)",
                      m.nverts, m.ntris, want->nverts, want->ntris);
    if (!rc)
        mesh_free(&m);
    return bad;
}

static inline int fz_mesh(const uint8_t *data, size_t size, mesh_format fmt, char *why,
                          size_t n)
{
    mesh_limits lim = {.max_triangles = 1u << 20, .max_vertices = 1u << 21};
    if (size % 8 == 7) {
        lim.max_triangles = 1 + size % 5;
        lim.max_vertices = 3 + size % 7;
    }
    char err[512] = "";
    mesh_t m;
    memset(&m, 0x5a, sizeof m); /* the loader must zero it */
    int rc = mesh_load_memory(data, size, fmt, &lim, &m, err, sizeof err);
    if (fmt == MESH_FMT_OBJ && fz_obj_fd_same(data, size, &lim, rc, err, rc ? NULL : &m, why, n)) {
        if (!rc)
            mesh_free(&m);
        return 1;
    }
    if (rc) {
        if (rc != BVH_EINVAL && rc != BVH_ENOMEM && rc != BVH_ELIMIT)
            return fz_fail(why, n, "mesh_load_memory returned unexpected code %d: %s", rc, err);
        if (!err[0])
            return fz_fail(why, n, "mesh_load_memory failed (%d) without a message", rc);
        if (m.pos || m.idx || m.nverts || m.ntris)
            return fz_fail(why, n, "mesh_load_memory failed (%d) but left a mesh behind", rc);
        return 0;
    }
    int bad = fz_check_mesh(&m, why, n);
    if (!bad && (m.ntris > lim.max_triangles || m.nverts > lim.max_vertices))
        bad = fz_fail(why, n, "mesh of %u vertices, %u triangles exceeds the limits %llu, %llu",
                      m.nverts, m.ntris, (unsigned long long)lim.max_vertices,
                      (unsigned long long)lim.max_triangles);
    if (!bad && m.ntris <= FZ_BUILD_MAX_TRIS)
        bad = fz_build_mesh(&m, (unsigned)size, why, n);
    mesh_free(&m);
    return bad;
}

/* ---- bvh_read --------------------------------------------------------------- */

static inline int fz_bvh(const uint8_t *data, size_t size, char *why, size_t n)
{
    char err[512] = "";
    bvh_t t;
    double off[3] = {-1, -1, -1};
    memset(&t, 0x5a, sizeof t);
    int rc = bvh_read(data, size, &t, off, err, sizeof err);
    if (rc) {
        if (rc != BVH_EINVAL && rc != BVH_ENOMEM && rc != BVH_ELIMIT)
            return fz_fail(why, n, "bvh_read returned unexpected code %d: %s", rc, err);
        if (!err[0])
            return fz_fail(why, n, "bvh_read failed (%d) without a message", rc);
        if (!fz_tree_empty(&t))
            return fz_fail(why, n, "bvh_read failed (%d) but left a tree behind", rc);
        return 0;
    }
    int bad = 0;
    for (int k = 0; k < 3 && !bad; k++)
        if (!isfinite(off[k]))
            bad = fz_fail(why, n, "bvh_read accepted a non-finite offset");
    if (!bad && bvh_validate(&t, NULL, err, sizeof err))
        bad = fz_fail(why, n, "bvh_read accepted a tree that bvh_validate rejects: %s", err);
    if (!bad && bvh_depth(&t) == 0)
        bad = fz_fail(why, n, "accepted tree has depth 0");
    if (!bad)
        bad = fz_roundtrip(&t, off, why, n);
    bvh_free(&t);
    return bad;
}

/* ---- pn_double vs strtod ------------------------------------------------------ */

/* The token of the input (up to the first delimiter, at most 400 bytes) is
 * parsed by pn_double in a '\n'-terminated, padded copy, as the loaders call
 * it. When pn_double accepts a number that ends at a delimiter, strtod must
 * read the same bytes as one number with the bit-identical value; when it
 * rejects the token, strtod must not read the whole token as a decimal. */
static inline int fz_parse_num(const uint8_t *data, size_t size, char *why, size_t n)
{
    size_t k = 0;
    while (k < size && k < 400 && data[k] != '\n' && data[k] != ' ' && data[k] != '\t' &&
           data[k] != '\r' && data[k] != '\v' && data[k] != '\f' && data[k] != 0)
        k++;
    char buf[400 + 1 + PN_PAD + 8];
    memcpy(buf, data, k);
    buf[k] = '\n';
    memset(buf + k + 1, 0, sizeof buf - k - 1);
    double v = 0;
    const char *q = pn_double(buf, &v);
    /* strtod on a NUL-terminated copy of the token; hex floats and "nan(...)"
     * are outside pn_double's syntax, so tokens with x, p or '(' are only
     * checked for crashes. */
    char tok[401];
    memcpy(tok, data, k);
    tok[k] = 0;
    if (strpbrk(tok, "xXpP(") || !k)
        return 0;
    char *end = NULL;
    double w = strtod(tok, &end);
    size_t used = (size_t)(end - tok);
    if (q) {
        size_t got = (size_t)(q - buf);
        if (got > k)
            return fz_fail(why, n, "pn_double read past the token ('%s': %zu > %zu bytes)", tok,
                           got, k);
        if (got != k)
            return 0; /* the loaders reject a number not followed by a delimiter */
        if (used != k)
            return fz_fail(why, n, "pn_double accepts '%s' but strtod reads %zu of %zu bytes",
                           tok, used, k);
        if (memcmp(&v, &w, sizeof v) && !(isnan(v) && isnan(w)))
            return fz_fail(why, n, "pn_double('%s') = %.17g but strtod gives %.17g", tok, v, w);
        return 0;
    }
    if (used == k)
        return fz_fail(why, n, "pn_double rejects '%s' but strtod reads it all as %.17g", tok, w);
    return 0;
}

/* ---- json_out: numbers and strings ------------------------------------------------ */

/* Strict JSON number grammar over the whole of s. */
static inline int fz_json_number_ok(const char *s)
{
    const char *p = s;
    if (*p == '-')
        p++;
    if (*p == '0')
        p++;
    else if (*p >= '1' && *p <= '9')
        while (*p >= '0' && *p <= '9')
            p++;
    else
        return 0;
    if (*p == '.') {
        p++;
        if (!(*p >= '0' && *p <= '9'))
            return 0;
        while (*p >= '0' && *p <= '9')
            p++;
    }
    if (*p == 'e' || *p == 'E') {
        p++;
        if (*p == '+' || *p == '-')
            p++;
        if (!(*p >= '0' && *p <= '9'))
            return 0;
        while (*p >= '0' && *p <= '9')
            p++;
    }
    return *p == 0;
}

/* Significant digits of a decimal number text (leading and trailing zeros of
 * the mantissa dropped). */
static inline int fz_sig_digits(const char *s)
{
    char d[64];
    int n = 0;
    for (const char *p = s; *p && *p != 'e' && *p != 'E' && n < 63; p++)
        if (*p >= '0' && *p <= '9')
            d[n++] = *p;
    int a = 0, b = n;
    while (a < b && d[a] == '0')
        a++;
    while (b > a && d[b - 1] == '0')
        b--;
    return b - a;
}

/* Renders one value with a fresh writer into buf (NUL-terminated). */
typedef struct fz_text {
    char s[256];
    size_t len;
} fz_text;

static inline int fz_text_write(void *ctx, const void *data, size_t len)
{
    fz_text *t = ctx;
    if (t->len + len >= sizeof t->s)
        return 1;
    memcpy(t->s + t->len, data, len);
    t->len += len;
    t->s[t->len] = 0;
    return 0;
}

/* Fewest significant digits (%.*e) with which strtof / strtod reads back
 * the value; *tie set when that shortest candidate is exactly halfway to a
 * neighbour (json_float documents that it may then print one digit more). */
static inline int fz_min_digits(double v, int is_float, int *tie)
{
    char b[64];
    *tie = 0;
    for (int p = 1; p <= 17; p++) {
        snprintf(b, sizeof b, "%.*e", p - 1, v);
        if (is_float ? strtof(b, NULL) == (float)v : strtod(b, NULL) == v) {
            if (is_float) {
                float f = (float)v;
                double c = strtod(b, NULL);
                double lo = ((double)nextafterf(f, -INFINITY) + (double)f) / 2;
                double hi = ((double)nextafterf(f, INFINITY) + (double)f) / 2;
                *tie = c == lo || c == hi;
            }
            return p;
        }
    }
    return 17;
}

static inline int fz_check_float(float f, char *why, size_t n)
{
    json_out j;
    fz_text t = {{0}, 0};
    json_init(&j, fz_text_write, &t, 0);
    json_float(&j, f);
    if (json_finish(&j))
        return fz_fail(why, n, "json_float: write failed");
    if (!isfinite(f))
        return strcmp(t.s, "null") ? fz_fail(why, n, "json_float(%a) = '%s', not null",
                                             (double)f, t.s)
                                   : 0;
    if (!fz_json_number_ok(t.s))
        return fz_fail(why, n, "json_float(%a) = '%s' is not a JSON number", (double)f, t.s);
    float g = strtof(t.s, NULL);
    if (memcmp(&f, &g, sizeof f))
        return fz_fail(why, n, "json_float(%a) = '%s' reads back as %a", (double)f, t.s,
                       (double)g);
    int tie, p = fz_min_digits(f, 1, &tie), k = fz_sig_digits(t.s);
    if (f != 0 && k > p + tie)
        return fz_fail(why, n, "json_float(%a) = '%s' has %d digits, %d suffice", (double)f,
                       t.s, k, p);
    return 0;
}

static inline int fz_check_double(double v, char *why, size_t n)
{
    json_out j;
    fz_text t = {{0}, 0};
    json_init(&j, fz_text_write, &t, 0);
    json_num(&j, v);
    if (json_finish(&j))
        return fz_fail(why, n, "json_num: write failed");
    if (!isfinite(v))
        return strcmp(t.s, "null") ? fz_fail(why, n, "json_num(%a) = '%s', not null", v, t.s)
                                   : 0;
    if (!fz_json_number_ok(t.s))
        return fz_fail(why, n, "json_num(%a) = '%s' is not a JSON number", v, t.s);
    double w = strtod(t.s, NULL);
    if (memcmp(&v, &w, sizeof v))
        return fz_fail(why, n, "json_num(%a) = '%s' reads back as %a", v, t.s, w);
    int tie, p = fz_min_digits(v, 0, &tie), k = fz_sig_digits(t.s);
    if (v != 0 && k > p)
        return fz_fail(why, n, "json_num(%a) = '%s' has %d digits, %d suffice", v, t.s, k, p);
    return 0;
}

/* Decodes the JSON string at *pp (strict: no raw control bytes, known
 * escapes only; \u escapes must be < 0x80 here, as json_str writes only
 * those) and compares it with the n bytes of want. */
static inline int fz_check_string_text(const char **pp, const char *want, size_t wn, char *why,
                                       size_t n)
{
    const char *p = *pp;
    if (*p++ != '"')
        return fz_fail(why, n, "json_str output does not start with '\"'");
    size_t k = 0;
    for (;;) {
        unsigned char c = (unsigned char)*p++;
        if (c == 0)
            return fz_fail(why, n, "json_str output is unterminated");
        if (c == '"')
            break;
        if (c < 0x20)
            return fz_fail(why, n, "json_str output holds raw control byte 0x%02x", c);
        if (c == '\\') {
            char e = *p++;
            switch (e) {
            case '"': c = '"'; break;
            case '\\': c = '\\'; break;
            case '/': c = '/'; break;
            case 'b': c = '\b'; break;
            case 'f': c = '\f'; break;
            case 'n': c = '\n'; break;
            case 'r': c = '\r'; break;
            case 't': c = '\t'; break;
            case 'u': {
                unsigned u = 0;
                for (int i = 0; i < 4; i++) {
                    char h = *p++;
                    int d = h >= '0' && h <= '9'   ? h - '0'
                            : h >= 'a' && h <= 'f' ? h - 'a' + 10
                            : h >= 'A' && h <= 'F' ? h - 'A' + 10
                                                   : -1;
                    if (d < 0)
                        return fz_fail(why, n, "json_str output has a bad \\u escape");
                    u = u * 16 + (unsigned)d;
                }
                if (u == 0 || u >= 0x80)
                    return fz_fail(why, n, "json_str wrote \\u%04x", u);
                c = (unsigned char)u;
                break;
            }
            default: return fz_fail(why, n, "json_str output has a bad escape '\\%c'", e);
            }
        }
        if (k >= wn || (unsigned char)want[k] != c)
            return fz_fail(why, n, "json_str output decodes to other bytes (at byte %zu)", k);
        k++;
    }
    if (k != wn)
        return fz_fail(why, n, "json_str output decodes to %zu of %zu bytes", k, wn);
    *pp = p;
    return 0;
}

/* Input layout: byte 0 picks how many floats (low nibble) and doubles (high
 * nibble) follow; then the floats (4 bytes each) and doubles (8 bytes), and
 * the rest, up to its first NUL, as a string. All are written into one
 * array (long inputs make a long string: the writer's buffer flushes), whose
 * text must be exactly the values' own texts joined by commas; each number
 * must read back bit for bit in the shortest form and the string (also used
 * as a key) must decode back to its bytes. */
static inline int fz_json_out(const uint8_t *data, size_t size, char *why, size_t n)
{
    if (size == 0)
        return 0;
    size_t nf = data[0] & 15, nd = data[0] >> 4, off = 1;
    if (off + 4 * nf > size)
        nf = (size - off) / 4;
    float fv[16];
    memcpy(fv, data + off, 4 * nf);
    off += 4 * nf;
    if (off + 8 * nd > size)
        nd = (size - off) / 8;
    double dv[16];
    memcpy(dv, data + off, 8 * nd);
    off += 8 * nd;
    size_t sl = 0;
    while (off + sl < size && data[off + sl])
        sl++;
    char *str = malloc(sl + 1);
    if (!str)
        return 0;
    memcpy(str, data + off, sl);
    str[sl] = 0;

    int bad = 0;
    for (size_t i = 0; i < nf && !bad; i++)
        bad = fz_check_float(fv[i], why, n);
    for (size_t i = 0; i < nd && !bad; i++)
        bad = fz_check_double(dv[i], why, n);
    if (bad) {
        free(str);
        return bad;
    }

    /* The whole document: [f..., d..., {"<str>": "<str>"}]. */
    fz_buf doc = {0};
    json_out j;
    json_init(&j, fz_buf_write, &doc, 0);
    json_arr_begin(&j);
    for (size_t i = 0; i < nf; i++)
        json_float(&j, fv[i]);
    for (size_t i = 0; i < nd; i++)
        json_num(&j, dv[i]);
    json_obj_begin(&j);
    json_key(&j, str);
    json_str(&j, str);
    json_obj_end(&j);
    json_arr_end(&j);
    if (json_finish(&j) || doc.oom) {
        free(doc.p);
        free(str);
        return doc.oom ? 0 : fz_fail(why, n, "json_finish failed");
    }
    fz_buf_write(&doc, "", 1);
    const char *p = (const char *)doc.p;
    if (*p++ != '[')
        bad = fz_fail(why, n, "document does not start with '['");
    for (size_t i = 0; i < nf + nd && !bad; i++) {
        json_out one;
        fz_text t = {{0}, 0};
        json_init(&one, fz_text_write, &t, 0);
        if (i < nf)
            json_float(&one, fv[i]);
        else
            json_num(&one, dv[i - nf]);
        json_finish(&one);
        if (strncmp(p, t.s, t.len) || p[t.len] != ',')
            bad = fz_fail(why, n, "value %zu: document text differs from '%s,'", i, t.s);
        p += t.len + 1;
    }
    if (!bad && *p++ != '{')
        bad = fz_fail(why, n, "document: no '{' before the string");
    if (!bad)
        bad = fz_check_string_text(&p, str, sl, why, n);
    if (!bad && *p++ != ':')
        bad = fz_fail(why, n, "document: no ':' after the key");
    if (!bad)
        bad = fz_check_string_text(&p, str, sl, why, n);
    if (!bad && strcmp(p, "}]"))
        bad = fz_fail(why, n, "document ends with '%.20s', not '}]'", p);
    free(doc.p);
    free(str);
    return bad;
}

#endif
