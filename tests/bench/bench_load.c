/* bench_load.c - our OBJ loader (mesh_load_file) on one file.
 *
 *   bench_load FILE
 * One load per process, so the peak RSS (getrusage ru_maxrss) is this load's:
 *   load loader=ours scene=S bytes=B tris=T sec=X wall=W rss=R rss0=R0 mesh_bytes=M
 * sec is process CPU seconds (user + system) of the load, wall its wall time;
 * rss0 is the peak before loading; mesh_bytes what the stored mesh uses. */
#include <stdio.h>

#include "bench_util.h"
#include "mesh.h"

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: bench_load FILE\n");
        return 2;
    }
    const char *path = argv[1];
    char name[256], err[512];
    bench_scene_name(path, name, sizeof name);
    size_t rss0 = bench_peak_rss();
    mesh_t m;
    double t0 = bench_cpu_process(), w0 = bench_now();
    int rc = mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err);
    double sec = bench_cpu_process() - t0, wall = bench_now() - w0;
    if (rc) {
        fprintf(stderr, "bench_load: %s: %s\n", path, err);
        return 1;
    }
    bench_rec("load",
              "loader=ours scene=%s bytes=%zu tris=%u sec=%.9g wall=%.9g rss=%zu "
              "rss0=%zu mesh_bytes=%zu",
              name, bench_file_size(path), m.ntris, sec, wall, bench_peak_rss(), rss0,
              mesh_bytes(&m));
    mesh_free(&m);
    return 0;
}
