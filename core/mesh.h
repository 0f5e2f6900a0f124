/* mesh.h - triangle meshes and their loaders (OBJ, PLY, STL, OFF).
 *
 * A mesh keeps only what a scene needs: float positions and 32-bit triangle
 * indices. Coordinates are parsed in double and stored relative to the centre
 * of the mesh's bounding box ("the mesh frame"), so a mesh far from the origin
 * keeps its detail; `offset` is that centre: original = stored + offset. */
#ifndef BVH_MESH_H
#define BVH_MESH_H

#include <stddef.h>
#include <stdint.h>

typedef struct mesh {
    float *pos;          /* 3 * nverts floats, mesh frame */
    uint32_t *idx;       /* 3 * ntris vertex indices, each < nverts */
    uint32_t nverts;
    uint32_t ntris;
    uint32_t degenerate; /* triangles of zero area (as stored in float) */
    double offset[3];    /* add to stored positions to get the input's coordinates */
    double lo[3], hi[3]; /* bounds in the input's coordinates (from the doubles parsed) */
} mesh_t;

typedef enum mesh_format {
    MESH_FMT_AUTO = 0, /* detect from content */
    MESH_FMT_OBJ,
    MESH_FMT_PLY,
    MESH_FMT_STL,
    MESH_FMT_OFF
} mesh_format;

/* Limits applied while loading; 0 means the built-in hard limit
 * (2^31 - 1 vertices / triangles). */
typedef struct mesh_limits {
    uint64_t max_triangles;
    uint64_t max_vertices;
} mesh_limits;

/* Parses "obj", "ply", "stl", "off" or "auto" (case-insensitive); returns 0 on
 * success, -1 for an unknown name. */
int mesh_format_parse(const char *name, mesh_format *out);
const char *mesh_format_name(mesh_format f);

/* Guesses the format from the first bytes; MESH_FMT_AUTO when it cannot tell. */
mesh_format mesh_detect(const void *data, size_t len);

/* Loads a mesh from memory. On success fills *out (caller frees with
 * mesh_free) and returns 0. On failure returns a BVH_E* code, leaves *out
 * zeroed (nothing to free) and writes a message naming the problem and its
 * line (text formats) or byte offset (binary formats). lim may be NULL. */
int mesh_load_memory(const void *data, size_t len, mesh_format fmt, const mesh_limits *lim,
                     mesh_t *out, char *err, size_t errlen);

/* As mesh_load_memory, reading the file at path (memory-mapped when possible). */
int mesh_load_file(const char *path, mesh_format fmt, const mesh_limits *lim, mesh_t *out,
                   char *err, size_t errlen);

/* Builds a mesh from double coordinates (3*nverts) and indices (3*ntris):
 * validates (finite, |x| <= 1e18, indices in range, ntris > 0), moves into the
 * mesh frame, converts to float and counts degenerate triangles. Copies its
 * inputs. */
int mesh_from_doubles(const double *v, uint32_t nverts, const uint32_t *idx, uint32_t ntris,
                      mesh_t *out, char *err, size_t errlen);

void mesh_free(mesh_t *m);

/* Bounds of triangle t in the mesh frame. */
void mesh_tri_bounds(const mesh_t *m, uint32_t t, float lo[3], float hi[3]);

/* 1 if triangle t has zero area in float (repeated or collinear vertices). */
int mesh_tri_degenerate(const mesh_t *m, uint32_t t);

/* Bytes the mesh's arrays use. */
size_t mesh_bytes(const mesh_t *m);

/* Largest coordinate magnitude a loader accepts. */
#define MESH_MAX_COORD 1e18

#endif
