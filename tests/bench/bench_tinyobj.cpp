/* bench_tinyobj.cpp - tinyobjloader (Debian libtinyobjloader-dev, linked as
 * Debian ships it) loading the same OBJ file our loader is timed on.
 *
 *   bench_tinyobj FILE
 * One load per process, so the peak RSS (getrusage ru_maxrss) is this load's:
 *   load loader=tinyobj scene=S bytes=B tris=T sec=X wall=W rss=R rss0=R0
 * sec is process CPU seconds (user + system) of the load, wall its wall time;
 * rss0 is the resident set right before the load, after a warm-up load of a
 * one-triangle OBJ from memory, as bench_load.c measures ours. */
#include <tiny_obj_loader.h>

#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "bench_util.h"

int main(int argc, char **argv)
{
    if (argc != 2) {
        std::fprintf(stderr, "usage: bench_tinyobj FILE\n");
        return 2;
    }
    const char *path = argv[1];
    char name[256];
    bench_scene_name(path, name, sizeof name);
    tinyobj::attrib_t attrib;
    std::vector<tinyobj::shape_t> shapes;
    std::vector<tinyobj::material_t> materials;
    std::string warn, err;
    {
        std::istringstream tiny("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
        tinyobj::attrib_t a;
        std::vector<tinyobj::shape_t> s;
        std::vector<tinyobj::material_t> mt;
        if (!tinyobj::LoadObj(&a, &s, &mt, &warn, &err, &tiny, NULL, true)) {
            std::fprintf(stderr, "bench_tinyobj: warm-up load: %s\n", err.c_str());
            return 1;
        }
    }
    size_t rss0 = bench_rss_now();
    double t0 = bench_cpu_process(), w0 = bench_now();
    bool ok = tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &err, path, NULL, true);
    double sec = bench_cpu_process() - t0, wall = bench_now() - w0;
    if (!ok) {
        std::fprintf(stderr, "bench_tinyobj: %s: %s\n", path, err.c_str());
        return 1;
    }
    size_t tris = 0;
    for (size_t i = 0; i < shapes.size(); i++)
        tris += shapes[i].mesh.num_face_vertices.size();
    bench_rec("load", "loader=tinyobj scene=%s bytes=%zu tris=%zu sec=%.9g wall=%.9g rss=%zu "
              "rss0=%zu", name, bench_file_size(path), tris, sec, wall, bench_peak_rss(), rss0);
    return 0;
}
