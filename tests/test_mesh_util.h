/* test_mesh_util.h - helpers of the mesh loader tests (tests/test_mesh*.c):
 * loading from an exactly sized copy (so ASan sees over-reads), failure
 * checks, a small byte writer for binary fixtures, the binary PLY and STL
 * fixture makers, and loading one text through a file and through memory. */
#ifndef TEST_MESH_UTIL_H
#define TEST_MESH_UTIL_H

#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "err.h"
#include "mesh.h"
#include "mesh_internal.h"
#include "parse_num.h"
#include "testlib.h"

/* ---- helpers ------------------------------------------------------------------ */

static char g_err[512];

/* Loads a copy of buf in an exactly sized heap block (no NUL after it), so
 * ASan catches any read past the end. */
static inline int load_lim(const void *buf, size_t len, mesh_format fmt, const mesh_limits *lim,
                    mesh_t *m)
{
    void *copy = malloc(len ? len : 1);
    if (len)
        memcpy(copy, buf, len);
    memset(m, 0x5a, sizeof *m); /* must be overwritten */
    g_err[0] = 0;
    int rc = mesh_load_memory(copy, len, fmt, lim, m, g_err, sizeof g_err);
    free(copy);
    return rc;
}

static inline int load(const void *buf, size_t len, mesh_format fmt, mesh_t *m)
{
    return load_lim(buf, len, fmt, NULL, m);
}

static inline int load_str(const char *s, mesh_format fmt, mesh_t *m) { return load(s, strlen(s), fmt, m); }

static inline int is_zeroed(const mesh_t *m)
{
    static const mesh_t z;
    return memcmp(m, &z, sizeof z) == 0;
}

/* Every index in range, counts sane. */
static inline int mesh_ok(const mesh_t *m)
{
    if (!m->pos || !m->idx || m->ntris == 0 || m->nverts == 0)
        return 0;
    for (size_t i = 0; i < 3 * (size_t)m->ntris; i++)
        if (m->idx[i] >= m->nverts)
            return 0;
    for (size_t i = 0; i < 3 * (size_t)m->nverts; i++)
        if (!isfinite(m->pos[i]))
            return 0;
    return m->degenerate <= m->ntris;
}

/* Original coordinate k of vertex v. */
static inline double orig(const mesh_t *m, uint32_t v, int k)
{
    return (double)m->pos[3 * (size_t)v + k] + m->offset[k];
}

/* Checks a failure: non-zero status, *out zeroed, message containing want. */
#define CHECK_FAILS(rc, m, want)                                                                   \
    do {                                                                                           \
        int rc_ = (rc);                                                                            \
        CHECKF(rc_ != 0, "expected failure (%s)", want);                                          \
        CHECKF(is_zeroed(&(m)), "output not zeroed on failure");                                  \
        CHECKF(strstr(g_err, want) != NULL, "message '%s' lacks '%s'", g_err, want);              \
    } while (0)

/* Little byte writer for binary fixtures. */
typedef struct bytes {
    unsigned char *b;
    size_t n, cap;
    int be;
} bytes;

static inline void put(bytes *w, const void *p, size_t n)
{
    if (w->n + n > w->cap) {
        w->cap = (w->n + n) * 2 + 64;
        w->b = realloc(w->b, w->cap);
    }
    memcpy(w->b + w->n, p, n);
    w->n += n;
}
static inline void put_str(bytes *w, const char *s) { put(w, s, strlen(s)); }
static inline void put_uint(bytes *w, uint64_t v, int size)
{
    unsigned char t[8];
    for (int i = 0; i < size; i++)
        t[w->be ? size - 1 - i : i] = (unsigned char)(v >> (8 * i));
    put(w, t, (size_t)size);
}
static inline void put_f32(bytes *w, float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    put_uint(w, u, 4);
}
static inline void put_f64(bytes *w, double d)
{
    uint64_t u;
    memcpy(&u, &d, 8);
    put_uint(w, u, 8);
}

/* A binary PLY with mixed types, an extra element and polygons, in either
 * byte order. */
static inline void make_ply_binary(bytes *w, int be)
{
    memset(w, 0, sizeof *w);
    w->be = be;
    put_str(w, be ? "ply\nformat binary_big_endian 1.0\n" : "ply\nformat binary_little_endian 1.0\n");
    put_str(w, "element vertex 4\nproperty double x\nproperty int16 nx\nproperty float y\n"
               "property list uchar float tex\nproperty int z\n"
               "element material 2\nproperty uchar r\nproperty list ushort uint8 stuff\n"
               "element face 2\nproperty list int uint16 vertex_indices\nproperty float q\n"
               "end_header\n");
    const double v[4][3] = {{1e7 + 0.25, -3, 0}, {1e7 + 1.25, -3, 1}, {1e7 + 1.25, -2, 2},
                            {1e7 + 0.25, -2, 3}};
    for (int i = 0; i < 4; i++) {
        put_f64(w, v[i][0]);
        put_uint(w, 7, 2);
        put_f32(w, (float)v[i][1]);
        put_uint(w, (uint64_t)i, 1); /* i texture values */
        for (int k = 0; k < i; k++)
            put_f32(w, 0.5f);
        put_uint(w, (uint64_t)(int64_t)v[i][2], 4);
    }
    for (int i = 0; i < 2; i++) {
        put_uint(w, 9, 1);
        put_uint(w, 3, 2);
        put_str(w, "abc");
    }
    put_uint(w, 4, 4); /* quad */
    for (int i = 0; i < 4; i++)
        put_uint(w, (uint64_t)i, 2);
    put_f32(w, 1);
    put_uint(w, 3, 4);
    put_uint(w, 3, 2);
    put_uint(w, 1, 2);
    put_uint(w, 0, 2);
    put_f32(w, 1);
}

static inline void make_stl_binary(bytes *w, uint32_t n, const char *header)
{
    memset(w, 0, sizeof *w);
    char h[80] = {0};
    memcpy(h, header, strlen(header));
    put(w, h, 80);
    put_uint(w, n, 4);
    for (uint32_t i = 0; i < n; i++) {
        for (int k = 0; k < 3; k++)
            put_f32(w, 0);
        for (int v = 0; v < 3; v++)
            for (int k = 0; k < 3; k++)
                put_f32(w, (float)(1e6 + i + (v == k ? 0.5 : 0)));
        put_uint(w, 0, 2);
    }
}

/* Writes len bytes of s to a new file from the mkstemp template path (the
 * caller unlinks it), then loads it from the file into *a and from memory into
 * *b. Returns 0, or -1 with a message in err (nothing to free then). */
static inline int load_file_and_memory(const char *s, size_t len, char *path, mesh_t *a, mesh_t *b,
                                char *err, size_t errlen)
{
    int fd = mkstemp(path);
    if (fd < 0)
        return snprintf(err, errlen, "mkstemp failed"), -1;
    ssize_t w = write(fd, s, len);
    close(fd);
    if (w != (ssize_t)len)
        return snprintf(err, errlen, "short write"), -1;
    if (mesh_load_file(path, MESH_FMT_AUTO, NULL, a, err, errlen))
        return -1;
    if (mesh_load_memory(s, len, MESH_FMT_AUTO, NULL, b, err, errlen)) {
        mesh_free(a);
        return -1;
    }
    return 0;
}

/* Files larger than the loaders' 8 MiB blocks, through mesh_load_file (file
 * mapping, pages dropped behind the parser) and mesh_load_memory: identical. */
static inline int same_mesh(const mesh_t *a, const mesh_t *b)
{
    return a->nverts == b->nverts && a->ntris == b->ntris && a->degenerate == b->degenerate &&
           !memcmp(a->offset, b->offset, sizeof a->offset) &&
           !memcmp(a->pos, b->pos, 12 * (size_t)a->nverts) &&
           !memcmp(a->idx, b->idx, 12 * (size_t)a->ntris);
}

#endif
