/* bench_load.c - our OBJ loader (mesh_load_file) on one file.
 *
 *   bench_load FILE
 * One load per process:
 *   load loader=ours scene=S bytes=B tris=T sec=X wall=W rss=R rss0=R0 mesh_bytes=M
 * sec is process CPU seconds (user + system) of the load, wall its wall time;
 * mesh_bytes what the stored mesh uses.
 * Memory: rss is the peak RSS after the load (getrusage ru_maxrss), rss0 the
 * RESIDENT set (/proc/self/statm) right before it, after a warm-up load of a
 * one-triangle OBJ from memory (freed again). The warm-up pays the costs that
 * do not grow with the file: the loader's and libm's code pages faulted in,
 * malloc's arena set up. So rss - rss0 is the peak growth caused by this load
 * itself: its heap (the mesh, the parser's temporaries and its read buffer;
 * a loader that maps the file also the file pages it touched). (Before the load the peak and the
 * resident set agree to within the warm-up's few pages, so the peak after the
 * load is this load's.) Where /proc is missing, rss0 falls back to the peak
 * before the load. */
#include <stdio.h>
#include <string.h>
#include <unistd.h>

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
    static const char tiny[] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    mesh_t m;
    if (mesh_load_memory(tiny, strlen(tiny), MESH_FMT_AUTO, NULL, &m, err, sizeof err)) {
        fprintf(stderr, "bench_load: warm-up load: %s\n", err);
        return 1;
    }
    mesh_free(&m);
    size_t rss0 = bench_rss_now();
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
