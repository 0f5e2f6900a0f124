/* mesh_load.c - loader entry points: format dispatch, memory-mapped files,
 * the line reader the text loaders share and the streamed reader of OBJ
 * files. */
#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "err.h"
#include "mesh.h"
#include "mesh_internal.h"

/* ---- text lines ------------------------------------------------------------ */

#define MESH_TEXT_DROP ((size_t)8 << 20)

int mesh_text_init(mesh_text *t, const char *data, size_t len, int mapped)
{
    memset(t, 0, sizeof *t);
    t->mapped = mapped;
    t->base = t->dropped = data;
    t->next_drop = MESH_TEXT_DROP;
    /* The main region ends at the last '\n' that has MESH_TEXT_PAD bytes
     * after it; the rest is copied. */
    size_t body = len > MESH_TEXT_PAD ? len - MESH_TEXT_PAD : 0;
    while (body > 0 && data[body - 1] != '\n')
        body--;
    t->p = data;
    t->end = data + body;
    size_t rest = len - body;
    if (rest > 0) {
        int nl = data[len - 1] == '\n';
        t->tail_copy = malloc(rest + 1 + MESH_TEXT_PAD);
        if (!t->tail_copy)
            return BVH_ENOMEM;
        memcpy(t->tail_copy, data + body, rest);
        if (!nl)
            t->tail_copy[rest++] = '\n';
        memset(t->tail_copy + rest, 0, MESH_TEXT_PAD);
        t->tail_len = rest;
    }
    return 0;
}

const char *mesh_text_next(mesh_text *t)
{
    if (t->p == t->end) {
        if (!t->tail_copy || t->in_tail)
            return NULL;
        t->in_tail = 1;
        t->p = t->tail_copy;
        t->end = t->tail_copy + t->tail_len;
    }
    const char *s = t->p;
    if (t->mapped && !t->in_tail && (size_t)(s - t->base) >= t->next_drop) {
        size_t left = (size_t)(t->end - s);
        mesh_map_drop(&t->dropped, s);
        mesh_map_prefault(s, s + (left < MESH_TEXT_DROP ? left : MESH_TEXT_DROP));
        t->next_drop = (size_t)(s - t->base) + MESH_TEXT_DROP;
    }
    const char *nl = memchr(s, '\n', (size_t)(t->end - s));
    t->p = nl + 1; /* a '\n' always exists: end[-1] == '\n' */
    t->line++;
    return s;
}

void mesh_text_free(mesh_text *t)
{
    free(t->tail_copy);
    memset(t, 0, sizeof *t);
}

/* ---- streamed text ------------------------------------------------------- */

int mesh_stream_init(mesh_stream *s, int fd, uint64_t file_len, size_t block)
{
    memset(s, 0, sizeof *s);
    s->fd = fd;
    if (!block) {
        uint64_t q = file_len / 4;
        block = q < MESH_STREAM_MIN ? MESH_STREAM_MIN : q > MESH_STREAM_MAX ? MESH_STREAM_MAX
                                                                           : (size_t)q;
    }
    s->cap = block;
#if defined(POSIX_FADV_SEQUENTIAL)
    (void)posix_fadvise(fd, 0, 0, POSIX_FADV_SEQUENTIAL); /* a larger read-ahead */
#endif
    s->buf = malloc(s->cap + 1 + MESH_TEXT_PAD);
    return s->buf ? 0 : BVH_ENOMEM;
}

/* Reads until the buffer is full or the file ends; 0 or BVH_EIO. */
static int mesh_stream_fill(mesh_stream *s)
{
    while (!s->eof && s->have < s->cap) {
        ssize_t r = read(s->fd, s->buf + s->have, s->cap - s->have);
        if (r < 0 && errno == EINTR)
            continue;
        if (r < 0) {
            s->rerr = errno;
            return BVH_EIO;
        }
        if (r == 0)
            s->eof = 1;
        s->have += (size_t)r;
    }
    return 0;
}

int mesh_stream_next(mesh_stream *s, const char **p, const char **end)
{
    if (s->next) { /* keep the partial line the last region left */
        s->consumed += s->next;
        s->have -= s->next;
        memmove(s->buf, s->buf + s->next, s->have);
        s->next = 0;
    }
    for (;;) {
        int rc = mesh_stream_fill(s);
        if (rc)
            return rc;
        size_t n = s->have; /* the region ends after the last '\n' */
        while (n > 0 && s->buf[n - 1] != '\n')
            n--;
        if (n > 0) {
            s->next = n;
        } else if (s->eof) {
            if (s->have == 0)
                return 0;
            s->buf[s->have++] = '\n'; /* room: the buffer has cap + 1 bytes */
            s->added_nl = 1;
            s->next = s->have;
        } else { /* no '\n' in a full buffer: one line longer than it */
            size_t ncap = s->cap * 2;
            char *nb = ncap > s->cap ? realloc(s->buf, ncap + 1 + MESH_TEXT_PAD) : NULL;
            if (!nb)
                return BVH_ENOMEM;
            s->buf = nb;
            s->cap = ncap;
            continue;
        }
        /* What follows the region is readable: the partial next line, then
         * zeros (never uninitialized bytes). */
        memset(s->buf + s->have, 0, MESH_TEXT_PAD); /* have <= cap + 1 */
        *p = s->buf;
        *end = s->buf + s->next;
        return 1;
    }
}

void mesh_stream_free(mesh_stream *s)
{
    free(s->buf);
    memset(s, 0, sizeof *s);
}

const char *mesh_token_excerpt(const char *p, char *buf, size_t n)
{
    size_t k = 0;
    while (k + 1 < n && !mesh_isdelim(p[k])) {
        unsigned char c = (unsigned char)p[k];
        buf[k] = c >= 0x20 && c < 0x7f ? (char)c : '?';
        k++;
    }
    buf[k] = 0;
    return buf;
}

/* ---- file mappings ------------------------------------------------------------- */

static uintptr_t mesh_page_size(void)
{
    long ps = sysconf(_SC_PAGESIZE);
    return ps > 0 ? (uintptr_t)ps : 4096;
}

void mesh_map_prefault(const char *p, const char *e)
{
#if defined(MADV_POPULATE_READ)
    uintptr_t pg = mesh_page_size(), a = (uintptr_t)p & ~(pg - 1);
    if ((uintptr_t)e > a)
        (void)madvise((void *)a, (size_t)((uintptr_t)e - a), MADV_POPULATE_READ);
#else
    (void)p;
    (void)e;
#endif
}

void mesh_map_drop(const char **done, const char *upto)
{
#if defined(MADV_DONTNEED)
    uintptr_t pg = mesh_page_size();
    uintptr_t a = ((uintptr_t)*done + pg - 1) & ~(pg - 1), e = (uintptr_t)upto & ~(pg - 1);
    if (e > a) {
        (void)madvise((void *)a, (size_t)(e - a), MADV_DONTNEED);
        *done = (const char *)e;
    }
#else
    (void)done;
    (void)upto;
#endif
}

/* ---- dispatch -------------------------------------------------------------- */

static int mesh_load_buf(const void *data, size_t len, mesh_format fmt, const mesh_limits *lim,
                         int mapped, mesh_t *out, char *err, size_t errlen)
{
    if (!out)
        return bvh_seterr(err, errlen, BVH_EINVAL, "mesh_load_memory: no output");
    memset(out, 0, sizeof *out);
    if (!data && len)
        return bvh_seterr(err, errlen, BVH_EINVAL, "mesh_load_memory: no data");
    if (len == 0)
        return bvh_seterr(err, errlen, BVH_EINVAL, "byte 0: empty file (no mesh)");
    if (fmt == MESH_FMT_AUTO) {
        fmt = mesh_detect(data, len);
        if (fmt == MESH_FMT_AUTO)
            return bvh_seterr(err, errlen, BVH_EINVAL,
                              "byte 0: not a mesh in a known format (OBJ, PLY, STL, OFF): %s",
                              mesh_detect_describe(data, len));
    }
    int rc;
    switch (fmt) {
    case MESH_FMT_OBJ: rc = mesh_load_obj(data, len, lim, mapped, out, err, errlen); break;
    case MESH_FMT_PLY: rc = mesh_load_ply(data, len, lim, mapped, out, err, errlen); break;
    case MESH_FMT_STL: rc = mesh_load_stl(data, len, lim, mapped, out, err, errlen); break;
    case MESH_FMT_OFF: rc = mesh_load_off(data, len, lim, mapped, out, err, errlen); break;
    default: return bvh_seterr(err, errlen, BVH_EINVAL, "unknown mesh format %d", (int)fmt);
    }
    if (rc)
        memset(out, 0, sizeof *out);
    return rc;
}

int mesh_load_memory(const void *data, size_t len, mesh_format fmt, const mesh_limits *lim,
                     mesh_t *out, char *err, size_t errlen)
{
    return mesh_load_buf(data, len, fmt, lim, 0, out, err, errlen);
}

int mesh_load_file(const char *path, mesh_format fmt, const mesh_limits *lim, mesh_t *out,
                   char *err, size_t errlen)
{
    if (!out)
        return bvh_seterr(err, errlen, BVH_EINVAL, "mesh_load_file: no output");
    memset(out, 0, sizeof *out);
    if (!path)
        return bvh_seterr(err, errlen, BVH_EINVAL, "mesh_load_file: no path");
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0)
        return bvh_seterr(err, errlen, BVH_EIO, "%s: %s", path, strerror(errno));
    struct stat st;
    if (fstat(fd, &st) != 0) {
        int e = errno;
        close(fd);
        return bvh_seterr(err, errlen, BVH_EIO, "%s: %s", path, strerror(e));
    }
    if (S_ISDIR(st.st_mode)) {
        close(fd);
        return bvh_seterr(err, errlen, BVH_EIO, "%s: is a directory", path);
    }
    if (S_ISREG(st.st_mode)) {
        if (st.st_size == 0) {
            close(fd);
            return bvh_seterr(err, errlen, BVH_EINVAL, "%s: byte 0: empty file (no mesh)", path);
        }
        if ((uint64_t)st.st_size > (uint64_t)SIZE_MAX) {
            close(fd);
            return bvh_seterr(err, errlen, BVH_ELIMIT, "%s: file too large", path);
        }
        size_t len = (size_t)st.st_size;
        if (fmt == MESH_FMT_OBJ) {
            int rc = mesh_load_obj_fd(fd, len, 0, lim, out, err, errlen);
            close(fd);
            return rc;
        }
        void *map = mmap(NULL, len, PROT_READ, MAP_PRIVATE, fd, 0);
        if (map != MAP_FAILED && fmt == MESH_FMT_AUTO && mesh_detect(map, len) == MESH_FMT_OBJ) {
            /* OBJ is streamed (mesh_stream); the mapping only served detection */
            munmap(map, len);
            int rc = mesh_load_obj_fd(fd, len, 0, lim, out, err, errlen);
            close(fd);
            return rc;
        }
        if (map != MAP_FAILED) {
            close(fd);
            (void)madvise(map, len, MADV_SEQUENTIAL);
            (void)madvise(map, len, MADV_WILLNEED);
            int rc = mesh_load_buf(map, len, fmt, lim, 1, out, err, errlen);
            munmap(map, len);
            return rc;
        }
        /* fall back to reading */
    }
    /* Pipes, character devices, or mmap failure: read it all. */
    size_t cap = S_ISREG(st.st_mode) ? (size_t)st.st_size + 1 : 1 << 16, len = 0;
    char *buf = malloc(cap);
    if (!buf) {
        close(fd);
        return bvh_seterr(err, errlen, BVH_ENOMEM, "%s: out of memory", path);
    }
    for (;;) {
        if (len == cap) {
            size_t ncap = cap + cap / 2;
            char *nb = ncap > cap ? realloc(buf, ncap) : NULL;
            if (!nb) {
                free(buf);
                close(fd);
                return bvh_seterr(err, errlen, BVH_ENOMEM, "%s: out of memory", path);
            }
            buf = nb;
            cap = ncap;
        }
        ssize_t r = read(fd, buf + len, cap - len);
        if (r < 0 && errno == EINTR)
            continue;
        if (r < 0) {
            int e = errno;
            free(buf);
            close(fd);
            return bvh_seterr(err, errlen, BVH_EIO, "%s: %s", path, strerror(e));
        }
        if (r == 0)
            break;
        len += (size_t)r;
    }
    close(fd);
    int rc = mesh_load_buf(buf, len, fmt, lim, 0, out, err, errlen);
    free(buf);
    return rc;
}
