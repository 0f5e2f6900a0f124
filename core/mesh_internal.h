/* mesh_internal.h - what the mesh loaders share (not a public API).
 *
 * mesh_acc collects double vertices and triangles while a loader parses, in
 * two arrays that grow by realloc (large blocks are moved by the kernel, not
 * copied, and capacity that is never written costs no memory).
 * mesh_acc_finish converts the doubles IN PLACE to floats in the mesh frame
 * (float i goes to bytes [12i, 12i+12), double i was at [24i, 24i+24); each
 * vertex is read before it is overwritten) and shrinks both arrays, so the
 * index array is never copied and the peak is about 24 bytes/vertex +
 * 12 bytes/triangle over the input. When the input is our own file mapping
 * (mesh_load_file), the loaders also drop the pages they have parsed, so only
 * a window of the file stays resident. (OBJ files are not mapped: they are
 * read through mesh_stream, and the OBJ loader sizes its arrays itself, see
 * mesh_obj.c.)
 *
 * mesh_text hands out the lines of a text buffer such that every line ends
 * with '\n' and is followed by at least MESH_TEXT_PAD readable bytes: the
 * last lines (within MESH_TEXT_PAD bytes of the end) are copied into a padded
 * buffer, with a '\n' appended if missing. Parsers stop at '\n', may load 8
 * bytes at a time (parse_num.h) and need no end pointer. */
#ifndef BVH_MESH_INTERNAL_H
#define BVH_MESH_INTERNAL_H

#include <stddef.h>
#include <stdint.h>

#include "mesh.h"

#define MESH_HARD_LIMIT 2147483647ull

#if defined(__GNUC__)
#define MESH_INLINE static inline __attribute__((always_inline))
#else
#define MESH_INLINE static inline
#endif

typedef struct mesh_acc {
    double *v;             /* 3 * vcap doubles */
    uint32_t *t;           /* 3 * tcap indices */
    size_t nv, vcap;       /* vertices stored / room */
    size_t nt, tcap;       /* triangles stored / room */
    uint64_t max_v, max_t; /* effective limits */
    uint64_t hint_v, hint_t; /* first capacities */
    double lo[3], hi[3];
} mesh_acc;

/* Starts an empty accumulator with the limits in lim (NULL: hard limits) and
 * room for about hint_v vertices and hint_t triangles (0: a small default).
 * Hints are clamped to the limits; they reserve address space, not memory. */
void mesh_acc_init(mesh_acc *a, const mesh_limits *lim, uint64_t hint_v, uint64_t hint_t);
void mesh_acc_free(mesh_acc *a);

/* Slow paths of the push helpers: make room for at least one more vertex /
 * triangle. BVH_ELIMIT when the limit is reached, BVH_ENOMEM when allocation
 * fails (the accumulator stays valid either way). */
int mesh_acc_vgrow(mesh_acc *a);
int mesh_acc_tgrow(mesh_acc *a);

/* Adds a vertex that the caller has already validated (mesh_coord_ok). */
MESH_INLINE int mesh_acc_vertex(mesh_acc *a, double x, double y, double z)
{
    if (a->nv == a->vcap) {
        int rc = mesh_acc_vgrow(a);
        if (rc)
            return rc;
    }
    double *d = a->v + 3 * a->nv++;
    d[0] = x;
    d[1] = y;
    d[2] = z;
    a->lo[0] = x < a->lo[0] ? x : a->lo[0];
    a->lo[1] = y < a->lo[1] ? y : a->lo[1];
    a->lo[2] = z < a->lo[2] ? z : a->lo[2];
    a->hi[0] = x > a->hi[0] ? x : a->hi[0];
    a->hi[1] = y > a->hi[1] ? y : a->hi[1];
    a->hi[2] = z > a->hi[2] ? z : a->hi[2];
    return 0;
}

/* Adds a triangle whose indices the caller has checked (or will check). */
MESH_INLINE int mesh_acc_tri(mesh_acc *a, uint32_t i0, uint32_t i1, uint32_t i2)
{
    if (a->nt == a->tcap) {
        int rc = mesh_acc_tgrow(a);
        if (rc)
            return rc;
    }
    uint32_t *t = a->t + 3 * a->nt++;
    t[0] = i0;
    t[1] = i1;
    t[2] = i2;
    return 0;
}

/* Moves the accumulated mesh into *out (mesh frame, float, degenerate count)
 * and empties a. The caller has checked that there is at least one vertex and
 * one triangle, all indices < nv. Returns 0 or BVH_ENOMEM (then a is freed
 * and *out zeroed). */
int mesh_acc_finish(mesh_acc *a, mesh_t *out);

/* Asks the kernel to back a large buffer with huge pages (page faults are the
 * main cost of filling fresh memory); a no-op where unsupported. */
void mesh_advise_huge(void *p, size_t bytes);

/* For a loader reading our own file mapping: 1 when the parsed pages must be
 * dropped now for the load to stay within file size + 1.5x the stored mesh,
 * i.e. when `resident` bytes of the file, plus what a holds beyond 1.5x the
 * mesh it would make now (6 bytes for each vertex more than there are
 * triangles; the unused rest of a huge page), plus MESH_DROP_SLACK (fixed
 * costs: code pages, buffers, pages mapped ahead of the parser) exceed
 * file_len. Dropping costs a TLB flush (a hypercall on some VMs), so loaders
 * ask this every MESH_DROP_CHECK bytes rather than dropping that often. */
#define MESH_DROP_SLACK ((size_t)128 << 10)
#define MESH_DROP_CHECK ((size_t)64 << 10)
int mesh_acc_drop_due(const mesh_acc *a, size_t resident, size_t file_len);

/* 1 if |x| <= MESH_MAX_COORD (false for NaN and infinities). */
static inline int mesh_coord_ok(double x) { return x >= -MESH_MAX_COORD && x <= MESH_MAX_COORD; }

/* What is wrong with a coordinate that failed mesh_coord_ok, e.g. "is NaN". */
const char *mesh_coord_problem(double x);

/* Allocates out->pos / out->idx for nv vertices and nt triangles (other
 * fields zeroed). Returns 0 or BVH_ENOMEM. */
int mesh_alloc(mesh_t *out, uint32_t nv, uint32_t nt);

/* Sets out->lo/hi to the given input-frame bounds and out->offset to their
 * centre. */
void mesh_set_frame(mesh_t *out, const double lo[3], const double hi[3]);

/* Counts the degenerate triangles of m into m->degenerate. */
void mesh_count_degenerate(mesh_t *m);

/* The effective limits (0 or NULL -> MESH_HARD_LIMIT, never above it). */
void mesh_limits_get(const mesh_limits *lim, uint64_t *max_v, uint64_t *max_t);

#define MESH_TEXT_PAD 64

typedef struct mesh_text {
    const char *p, *end;  /* current region; end[-1] == '\n' */
    char *tail_copy;      /* the last lines, '\n'-terminated and padded */
    size_t tail_len;      /* bytes of tail_copy up to its final '\n' */
    uint64_t line;        /* number of the line last returned (1-based) */
    int in_tail;          /* reading tail_copy */
    int mapped;           /* data is our file mapping: drop pages behind */
    const char *base, *dropped; /* the mapping; pages before dropped are gone */
    size_t next_drop;     /* offset from base of the next drop */
} mesh_text;

/* Returns 0 or BVH_ENOMEM (copying the last lines). With mapped, the pages
 * before the line being read are dropped every few MiB (mesh_map_drop). */
int mesh_text_init(mesh_text *t, const char *data, size_t len, int mapped);
/* Next line (ends at the first '\n' at or after it), or NULL after the last. */
const char *mesh_text_next(mesh_text *t);
void mesh_text_free(mesh_text *t);

/* Text helpers: whitespace within a line is ' ', '\t', '\r', '\v', '\f'
 * (tested with one shift of a bit mask, as these sit in hot loops). */
MESH_INLINE int mesh_isspace(char c)
{
    unsigned u = (unsigned char)c;
    return u <= 32u && ((0x100003A00ull >> u) & 1u);
}
MESH_INLINE const char *mesh_skip_space(const char *p)
{
    while (mesh_isspace(*p))
        p++;
    return p;
}
/* A byte that may end a number or word: whitespace or '\n'. */
MESH_INLINE int mesh_isdelim(char c)
{
    unsigned u = (unsigned char)c;
    return u <= 32u && ((0x100003E00ull >> u) & 1u);
}

/* Writes a short printable excerpt of the token at p (up to its end) into buf,
 * for messages ("'3.1+e2'"). */
const char *mesh_token_excerpt(const char *p, char *buf, size_t n);

/* mesh_stream reads a file descriptor in blocks and hands out regions of
 * whole lines with the guarantees of mesh_text (each region ends with '\n',
 * a missing final '\n' is added, MESH_TEXT_PAD readable bytes follow), so
 * a text parser sees a file the way it sees memory, while only one block of
 * the file is ever in memory: reading into a small reused buffer is also
 * cheaper than mapping the file (no page-table work per 4 KiB page) and
 * leaves the text in the cache for the parser. A line longer than the block
 * grows the buffer (it holds at most about twice the longest line). */
typedef struct mesh_stream {
    int fd;
    char *buf;         /* cap + 1 + MESH_TEXT_PAD bytes */
    size_t cap;        /* bytes of file data the buffer holds */
    size_t have;       /* bytes in buf */
    size_t next;       /* start in buf of what the last region left (a partial line) */
    uint64_t consumed; /* file bytes before the current region */
    int eof;
    int added_nl;      /* the last region ends with a '\n' the file lacks */
    int rerr;          /* errno of a failed read, 0 if none */
} mesh_stream;

/* Default block size (mesh_stream_init with block 0): a quarter of the file,
 * clamped to [MESH_STREAM_MIN, MESH_STREAM_MAX]. */
#define MESH_STREAM_MIN ((size_t)16 << 10)
#define MESH_STREAM_MAX ((size_t)128 << 10)

/* Starts reading fd (at its current offset) in blocks of `block` bytes (0:
 * the default for a file of file_len bytes). Returns 0 or BVH_ENOMEM. */
int mesh_stream_init(mesh_stream *s, int fd, uint64_t file_len, size_t block);
/* The next region [*p, *end) of whole lines: 1, or 0 at the end of the file,
 * or BVH_EIO (s->rerr says why) / BVH_ENOMEM (a line too long to buffer). */
int mesh_stream_next(mesh_stream *s, const char **p, const char **end);
void mesh_stream_free(mesh_stream *s);

/* The loaders (data need not be NUL-terminated; *out is zeroed on entry).
 * mapped: data is a private read-only file mapping of our own, whose parsed
 * part the loader may drop from memory as it goes (MADV_DONTNEED); the OBJ
 * loader ignores it (files reach it through mesh_load_obj_fd). */
int mesh_load_obj(const char *data, size_t len, const mesh_limits *lim, int mapped, mesh_t *out,
                  char *err, size_t errlen);
/* The OBJ loader on an open file of about file_len bytes (a size hint: the
 * file is read to its end), streamed in blocks of `block` bytes (0: the
 * default). Gives exactly the mesh and the messages of mesh_load_obj on the
 * file's bytes. */
int mesh_load_obj_fd(int fd, uint64_t file_len, size_t block, const mesh_limits *lim,
                     mesh_t *out, char *err, size_t errlen);
int mesh_load_ply(const char *data, size_t len, const mesh_limits *lim, int mapped, mesh_t *out,
                  char *err, size_t errlen);

/* For a private read-only file mapping (mapped != 0 above): maps the pages of
 * [p, e) in one call (fewer page faults), and drops the whole pages of
 * [*done, upto) from memory, advancing *done. Clean file pages are simply
 * reread by the kernel if touched again; failures are harmless. */
void mesh_map_prefault(const char *p, const char *e);
void mesh_map_drop(const char **done, const char *upto);
int mesh_load_stl(const char *data, size_t len, const mesh_limits *lim, int mapped, mesh_t *out,
                  char *err, size_t errlen);
int mesh_load_off(const char *data, size_t len, const mesh_limits *lim, int mapped, mesh_t *out,
                  char *err, size_t errlen);

/* Names what data is when no loader claims it ("a PNG image", "UTF-16 text"). */
const char *mesh_detect_describe(const void *data, size_t len);

#endif
