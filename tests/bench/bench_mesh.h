/* bench_mesh.h - how the harnesses that work on a loaded scene open it. */
#ifndef BENCH_MESH_H
#define BENCH_MESH_H

#include <stddef.h>

#include "bench_util.h"
#include "mesh.h"

/* Loads path (any format mesh_load_file detects) into m and puts the scene
 * name (bench_scene_name) into name. On failure prints "PROG: PATH: reason"
 * to stderr and returns 1 (m is then not allocated); 0 on success. */
int bench_load_mesh(const char *prog, const char *path, mesh_t *m, char *name, size_t namelen);

/* bench_load_mesh, then the bench's rays of the scene from rays_path
 * (bench_rays_read). On failure prints why to stderr and returns 1 with
 * neither allocated; 0 on success. */
int bench_load_scene(const char *prog, const char *path, const char *rays_path, mesh_t *m,
                     bench_rays *rs, char *name, size_t namelen);

#endif
