/* bvh_io_read_json.c - reads the JSON form of bvh_io.h back into a tree.
 *
 * Hand-written because core/ has no dependencies (no cJSON), and because a
 * reader for exactly this document can be small, strict and streaming: it
 * walks the bytes once, keeps only the growing node and tris arrays, and
 * never recurses, so deeply nested input cannot exhaust the stack. It accepts
 * any white space between tokens and the keys of the top-level object and of
 * each node in any order; it rejects everything else (unknown or duplicate
 * keys, string escapes, values of the wrong type, numbers out of range,
 * trailing bytes) with a message naming the byte offset. The input need not
 * be NUL-terminated and is never read past len. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bvh_io.h"
#include "bvh_io_internal.h"
#include "err.h"

typedef struct jr {
    const unsigned char *p;
    size_t len, pos;
    char *err;
    size_t errlen;
} jr;

#if defined(__GNUC__)
__attribute__((format(printf, 3, 4)))
#endif
static int jr_fail_at(jr *r, size_t at, const char *fmt, ...)
{
    char msg[200];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    return bvh_seterr(r->err, r->errlen, BVH_EINVAL, "byte %zu: %s", at, msg);
}

#define jr_fail(r, ...) jr_fail_at((r), (r)->pos, __VA_ARGS__)

static void ws(jr *r)
{
    while (r->pos < r->len) {
        unsigned char c = r->p[r->pos];
        if (c != ' ' && c != '\t' && c != '\n' && c != '\r')
            break;
        r->pos++;
    }
}

/* Describes the byte at the cursor for error messages. */
static const char *here(jr *r, char buf[16])
{
    if (r->pos >= r->len)
        return "end of input";
    unsigned char c = r->p[r->pos];
    if (c >= 0x21 && c < 0x7f)
        snprintf(buf, 16, "'%c'", c);
    else
        snprintf(buf, 16, "byte 0x%02x", c);
    return buf;
}

static int expect(jr *r, char c)
{
    ws(r);
    if (r->pos < r->len && r->p[r->pos] == (unsigned char)c) {
        r->pos++;
        return 0;
    }
    char b[16];
    return jr_fail(r, "expected '%c', found %s", c, here(r, b));
}

/* After an element: 1 if a ',' follows (consumed), 0 if `close` follows
 * (consumed), else an error (-1, message set). */
static int next_or_close(jr *r, char close, int *rc)
{
    ws(r);
    if (r->pos < r->len && r->p[r->pos] == ',') {
        r->pos++;
        return 1;
    }
    if (r->pos < r->len && r->p[r->pos] == (unsigned char)close) {
        r->pos++;
        return 0;
    }
    char b[16];
    *rc = jr_fail(r, "expected ',' or '%c', found %s", close, here(r, b));
    return -1;
}

/* A string without escapes, copied into buf (cap bytes incl. NUL). */
static int read_string(jr *r, char *buf, size_t cap)
{
    int rc = expect(r, '"');
    if (rc)
        return rc;
    size_t start = r->pos, n = 0;
    for (;;) {
        if (r->pos >= r->len)
            return jr_fail_at(r, start - 1, "unterminated string");
        unsigned char c = r->p[r->pos];
        if (c == '"')
            break;
        if (c == '\\')
            return jr_fail(r, "escape sequences are not used in this format");
        if (c < 0x20)
            return jr_fail(r, "control character 0x%02x in a string", c);
        if (n + 1 >= cap)
            return jr_fail_at(r, start - 1, "string too long for this format");
        buf[n++] = (char)c;
        r->pos++;
    }
    buf[n] = 0;
    r->pos++;
    return 0;
}

static int read_key(jr *r, char *buf, size_t cap, size_t *at)
{
    ws(r);
    *at = r->pos;
    int rc = read_string(r, buf, cap);
    return rc ? rc : expect(r, ':');
}

/* A non-negative integer that fits in 32 bits. */
static int read_u32(jr *r, uint32_t *v)
{
    ws(r);
    size_t start = r->pos;
    if (r->pos < r->len && r->p[r->pos] == '-')
        return jr_fail(r, "expected a non-negative integer, found a negative number");
    uint64_t x = 0;
    size_t nd = 0;
    while (r->pos < r->len && r->p[r->pos] >= '0' && r->p[r->pos] <= '9') {
        if (nd == 1 && x == 0)
            return jr_fail_at(r, start, "number with a leading zero");
        x = x * 10 + (uint64_t)(r->p[r->pos] - '0');
        if (x > UINT32_MAX)
            return jr_fail_at(r, start, "integer too large (limit %u)", UINT32_MAX);
        nd++;
        r->pos++;
    }
    char b[16];
    if (nd == 0)
        return jr_fail(r, "expected a non-negative integer, found %s", here(r, b));
    if (r->pos < r->len &&
        (r->p[r->pos] == '.' || r->p[r->pos] == 'e' || r->p[r->pos] == 'E'))
        return jr_fail_at(r, start, "expected an integer, found a fraction or exponent");
    *v = (uint32_t)x;
    return 0;
}

static int is_digit(jr *r) { return r->pos < r->len && r->p[r->pos] >= '0' && r->p[r->pos] <= '9'; }

/* A JSON number (strict grammar), copied NUL-terminated into buf for strtod. */
static int scan_number(jr *r, char *buf, size_t cap, size_t *start)
{
    ws(r);
    *start = r->pos;
    if (r->pos < r->len && r->p[r->pos] == '-')
        r->pos++;
    char b[16];
    if (!is_digit(r)) {
        if (r->pos + 4 <= r->len && memcmp(r->p + r->pos, "null", 4) == 0)
            return jr_fail(r, "null where a finite number is required");
        return jr_fail(r, "expected a number, found %s", here(r, b));
    }
    if (r->p[r->pos] == '0') {
        r->pos++;
        if (is_digit(r))
            return jr_fail_at(r, *start, "number with a leading zero");
    } else {
        while (is_digit(r))
            r->pos++;
    }
    if (r->pos < r->len && r->p[r->pos] == '.') {
        r->pos++;
        if (!is_digit(r))
            return jr_fail(r, "expected a digit after '.'");
        while (is_digit(r))
            r->pos++;
    }
    if (r->pos < r->len && (r->p[r->pos] == 'e' || r->p[r->pos] == 'E')) {
        r->pos++;
        if (r->pos < r->len && (r->p[r->pos] == '+' || r->p[r->pos] == '-'))
            r->pos++;
        if (!is_digit(r))
            return jr_fail(r, "expected a digit in the exponent");
        while (is_digit(r))
            r->pos++;
    }
    size_t n = r->pos - *start;
    if (n >= cap)
        return jr_fail_at(r, *start, "number too long (%zu characters)", n);
    memcpy(buf, r->p + *start, n);
    buf[n] = 0;
    return 0;
}

static int read_float(jr *r, float *v)
{
    char buf[128];
    size_t start;
    int rc = scan_number(r, buf, sizeof buf, &start);
    if (rc)
        return rc;
    float f = strtof(buf, NULL);
    if (!isfinite(f))
        return jr_fail_at(r, start, "number %.40s out of range for a float", buf);
    *v = f;
    return 0;
}

static int read_double(jr *r, double *v)
{
    char buf[128];
    size_t start;
    int rc = scan_number(r, buf, sizeof buf, &start);
    if (rc)
        return rc;
    double d = strtod(buf, NULL);
    if (!isfinite(d))
        return jr_fail_at(r, start, "number %.40s out of range for a double", buf);
    *v = d;
    return 0;
}

static int read_vec3f(jr *r, float v[3])
{
    int rc = expect(r, '[');
    for (int k = 0; k < 3 && !rc; k++) {
        rc = read_float(r, &v[k]);
        if (!rc)
            rc = expect(r, k < 2 ? ',' : ']');
    }
    return rc;
}

/* One node object into *n (left/right/count; parent left for the check). */
static int read_node(jr *r, bvh_node *n, size_t index)
{
    enum { LO = 1, HI = 2, CHILDREN = 4, FIRST = 8, COUNT = 16 };
    ws(r);
    size_t start = r->pos;
    int rc = expect(r, '{');
    if (rc)
        return rc;
    unsigned have = 0;
    uint32_t a = 0, b = 0, first = 0, count = 0;
    ws(r);
    if (r->pos < r->len && r->p[r->pos] == '}') {
        r->pos++;
    } else {
        for (;;) {
            char key[16];
            size_t at;
            rc = read_key(r, key, sizeof key, &at);
            if (rc)
                return rc;
            unsigned bit;
            if (!strcmp(key, "lo")) {
                bit = LO;
                rc = read_vec3f(r, n->lo);
            } else if (!strcmp(key, "hi")) {
                bit = HI;
                rc = read_vec3f(r, n->hi);
            } else if (!strcmp(key, "children")) {
                bit = CHILDREN;
                rc = expect(r, '[');
                if (!rc)
                    rc = read_u32(r, &a);
                if (!rc)
                    rc = expect(r, ',');
                if (!rc)
                    rc = read_u32(r, &b);
                if (!rc)
                    rc = expect(r, ']');
            } else if (!strcmp(key, "first")) {
                bit = FIRST;
                rc = read_u32(r, &first);
            } else if (!strcmp(key, "count")) {
                bit = COUNT;
                rc = read_u32(r, &count);
            } else {
                return jr_fail_at(r, at, "node %zu: unknown key \"%s\"", index, key);
            }
            if (have & bit)
                return jr_fail_at(r, at, "node %zu: duplicate key \"%s\"", index, key);
            have |= bit;
            if (rc)
                return rc;
            int more = next_or_close(r, '}', &rc);
            if (more < 0)
                return rc;
            if (!more)
                break;
        }
    }
    if ((have & (LO | HI)) != (LO | HI))
        return jr_fail_at(r, start, "node %zu: missing \"%s\"", index, have & LO ? "hi" : "lo");
    if (have & CHILDREN) {
        if (have & (FIRST | COUNT))
            return jr_fail_at(r, start, "node %zu: has both \"children\" and a leaf range", index);
        n->left = a;
        n->right = b;
        n->count = 0;
    } else {
        if ((have & (FIRST | COUNT)) != (FIRST | COUNT))
            return jr_fail_at(r, start, "node %zu: needs \"children\" or \"first\" and \"count\"",
                              index);
        if (count == 0)
            return jr_fail_at(r, start, "node %zu: leaf count is 0", index);
        n->left = first;
        n->right = BVH_NONE;
        n->count = count;
    }
    n->parent = BVH_NONE;
    return 0;
}

/* Grows *arr (elements of size elt) so that index `need` fits; the new
 * capacity never exceeds `limit` elements (what the input can hold). */
static int grow(jr *r, void **arr, size_t *cap, size_t need, size_t elt, size_t limit)
{
    if (need < *cap)
        return 0;
    size_t ncap = *cap ? *cap * 2 : 256;
    if (ncap > limit)
        ncap = limit;
    if (ncap <= need)
        ncap = need + 1;
    if (ncap > SIZE_MAX / elt)
        return bvh_seterr(r->err, r->errlen, BVH_ENOMEM, "array too large");
    void *p = realloc(*arr, ncap * elt);
    if (!p)
        return bvh_seterr(r->err, r->errlen, BVH_ENOMEM, "out of memory reading %zu entries", ncap);
    *arr = p;
    *cap = ncap;
    return 0;
}

int bvh_io_read_json(const unsigned char *p, size_t len, bvh_t *out, double offset[3],
                     char *err, size_t errlen)
{
    enum {
        K_FORMAT = 1,
        K_VERSION = 2,
        K_OFFSET = 4,
        K_TRIANGLES = 8,
        K_ROOT = 16,
        K_NODE_COUNT = 32,
        K_NODES = 64,
        K_TRIS = 128,
        K_ALL = 255
    };
    static const char *const names[] = {"format",     "version", "offset", "triangles",
                                        "root",       "node_count", "nodes", "tris"};
    jr r = {p, len, 0, err, errlen};
    bvh_node *nodes = NULL;
    uint32_t *tris = NULL;
    size_t nnodes = 0, ncap = 0, ntris = 0, tcap = 0;
    uint32_t version = 0, triangles = 0, root = 0, node_count = 0;
    double off[3] = {0, 0, 0};
    unsigned have = 0;
    /* Upper bounds from the input size: a node needs more than 40 bytes of
     * text, a tris entry at least 2. */
    const size_t node_limit = len / 40 + 1, tri_limit = len / 2 + 1;

    memset(out, 0, sizeof *out);
    out->root = BVH_NONE;
    int rc = expect(&r, '{');
    if (rc) {
        bvh_seterr(err, errlen, BVH_EINVAL, "byte %zu: not a BVH (expected '{' or the binary magic)",
                   r.pos);
        return BVH_EINVAL;
    }
    ws(&r);
    if (r.pos < len && p[r.pos] == '}') {
        r.pos++;
    } else {
        for (;;) {
            char key[16];
            size_t at;
            rc = read_key(&r, key, sizeof key, &at);
            if (rc)
                goto fail;
            unsigned bit = 0;
            for (int k = 0; k < 8; k++)
                if (!strcmp(key, names[k]))
                    bit = 1u << k;
            if (!bit) {
                rc = jr_fail_at(&r, at, "unknown key \"%s\"", key);
                goto fail;
            }
            if (have & bit) {
                rc = jr_fail_at(&r, at, "duplicate key \"%s\"", key);
                goto fail;
            }
            have |= bit;
            size_t vat;
            ws(&r);
            vat = r.pos;
            switch (bit) {
            case K_FORMAT: {
                char s[32];
                rc = read_string(&r, s, sizeof s);
                if (!rc && strcmp(s, "bvhopt-bvh") != 0)
                    rc = jr_fail_at(&r, vat, "format is \"%s\", not \"bvhopt-bvh\"", s);
                break;
            }
            case K_VERSION:
                rc = read_u32(&r, &version);
                if (!rc && version != 1)
                    rc = jr_fail_at(&r, vat, "unsupported version %u", version);
                break;
            case K_OFFSET:
                rc = expect(&r, '[');
                for (int k = 0; k < 3 && !rc; k++) {
                    rc = read_double(&r, &off[k]);
                    if (!rc)
                        rc = expect(&r, k < 2 ? ',' : ']');
                }
                break;
            case K_TRIANGLES:
                rc = read_u32(&r, &triangles);
                break;
            case K_ROOT:
                rc = read_u32(&r, &root);
                break;
            case K_NODE_COUNT:
                rc = read_u32(&r, &node_count);
                break;
            case K_NODES:
                rc = expect(&r, '[');
                if (rc)
                    break;
                if (have & K_NODE_COUNT)
                    ncap = 0, rc = grow(&r, (void **)&nodes, &ncap,
                                        node_count < node_limit ? node_count : node_limit,
                                        sizeof *nodes, node_limit);
                ws(&r);
                if (!rc && r.pos < len && p[r.pos] == ']') {
                    r.pos++;
                    break;
                }
                while (!rc) {
                    if (nnodes >= UINT32_MAX) {
                        rc = jr_fail(&r, "more than %u nodes", UINT32_MAX - 1);
                        break;
                    }
                    rc = grow(&r, (void **)&nodes, &ncap, nnodes, sizeof *nodes, node_limit);
                    if (!rc)
                        rc = read_node(&r, &nodes[nnodes], nnodes);
                    if (rc)
                        break;
                    nnodes++;
                    int more = next_or_close(&r, ']', &rc);
                    if (more <= 0)
                        break;
                }
                break;
            case K_TRIS:
                rc = expect(&r, '[');
                if (rc)
                    break;
                if (have & K_TRIANGLES)
                    tcap = 0, rc = grow(&r, (void **)&tris, &tcap,
                                        triangles < tri_limit ? triangles : tri_limit,
                                        sizeof *tris, tri_limit);
                ws(&r);
                if (!rc && r.pos < len && p[r.pos] == ']') {
                    r.pos++;
                    break;
                }
                while (!rc) {
                    if (ntris >= UINT32_MAX) {
                        rc = jr_fail(&r, "more than %u tris entries", UINT32_MAX - 1);
                        break;
                    }
                    rc = grow(&r, (void **)&tris, &tcap, ntris, sizeof *tris, tri_limit);
                    if (!rc)
                        rc = read_u32(&r, &tris[ntris]);
                    if (rc)
                        break;
                    ntris++;
                    int more = next_or_close(&r, ']', &rc);
                    if (more <= 0)
                        break;
                }
                break;
            }
            if (rc)
                goto fail;
            int more = next_or_close(&r, '}', &rc);
            if (more < 0)
                goto fail;
            if (!more)
                break;
        }
    }
    ws(&r);
    if (r.pos < len) {
        rc = jr_fail(&r, "unexpected data after the end of the object");
        goto fail;
    }
    if (have != K_ALL) {
        for (int k = 0; k < 8; k++)
            if (!(have & (1u << k))) {
                rc = bvh_seterr(err, errlen, BVH_EINVAL, "missing key \"%s\"", names[k]);
                goto fail;
            }
    }
    if (node_count != nnodes) {
        rc = bvh_seterr(err, errlen, BVH_EINVAL, "node_count is %u but \"nodes\" has %zu entries",
                        node_count, nnodes);
        goto fail;
    }
    if (triangles != ntris) {
        rc = bvh_seterr(err, errlen, BVH_EINVAL, "triangles is %u but \"tris\" has %zu entries",
                        triangles, ntris);
        goto fail;
    }
    if (nnodes == 0) {
        rc = bvh_seterr(err, errlen, BVH_EINVAL, "tree has no nodes");
        goto fail;
    }
    /* Hand the arrays over, trimmed to size. */
    if (ncap > nnodes) {
        bvh_node *s = realloc(nodes, nnodes * sizeof *nodes);
        if (s)
            nodes = s;
    }
    if (tcap > ntris && ntris) {
        uint32_t *s = realloc(tris, ntris * sizeof *tris);
        if (s)
            tris = s;
    }
    if (!tris) {
        tris = malloc(sizeof *tris);
        if (!tris) {
            rc = bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory");
            goto fail;
        }
    }
    out->nodes = nodes;
    out->nnodes = out->cap = (uint32_t)nnodes;
    out->root = root;
    out->tris = tris;
    out->ntris = (uint32_t)ntris;
    nodes = NULL;
    tris = NULL;
    rc = bvh_io_check(out, err, errlen);
    if (rc) {
        bvh_free(out);
        return rc;
    }
    if (offset)
        memcpy(offset, off, sizeof off);
    return BVH_OK;
fail:
    free(nodes);
    free(tris);
    memset(out, 0, sizeof *out);
    out->root = BVH_NONE;
    return rc;
}
