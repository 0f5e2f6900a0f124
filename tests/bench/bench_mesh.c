/* bench_mesh.c - opening a scene for a harness. See bench_mesh.h. */
#include "bench_mesh.h"

#include <stdio.h>

#include "bench_util.h"

int bench_load_mesh(const char *prog, const char *path, mesh_t *m, char *name, size_t namelen)
{
    char err[512];
    bench_scene_name(path, name, namelen);
    if (mesh_load_file(path, MESH_FMT_AUTO, NULL, m, err, sizeof err)) {
        fprintf(stderr, "%s: %s: %s\n", prog, path, err);
        return 1;
    }
    return 0;
}

int bench_load_scene(const char *prog, const char *path, const char *rays_path, mesh_t *m,
                     bench_rays *rs, char *name, size_t namelen)
{
    if (bench_load_mesh(prog, path, m, name, namelen))
        return 1;
    if (bench_rays_read(rays_path, rs)) {
        fprintf(stderr, "%s: cannot read rays %s\n", prog, rays_path);
        mesh_free(m);
        return 1;
    }
    return 0;
}
