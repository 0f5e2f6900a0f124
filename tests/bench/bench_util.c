/* bench_util.c - clock, memory, records, ray/hit files and the brute-force
 * reference shared by the benchmark harnesses. See bench_util.h. */
#include "bench_util.h"

#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

static double clock_sec(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

double bench_now(void)
{
    return clock_sec(CLOCK_MONOTONIC);
}

double bench_cpu_now(void)
{
    return clock_sec(CLOCK_THREAD_CPUTIME_ID);
}

double bench_cpu_process(void)
{
    return clock_sec(CLOCK_PROCESS_CPUTIME_ID);
}

size_t bench_peak_rss(void)
{
    struct rusage ru;
    if (getrusage(RUSAGE_SELF, &ru) != 0)
        return 0;
    return (size_t)ru.ru_maxrss * 1024u; /* Linux reports kilobytes */
}

size_t bench_rss_now(void)
{
    FILE *f = fopen("/proc/self/statm", "r");
    unsigned long size = 0, res = 0;
    int n = f ? fscanf(f, "%lu %lu", &size, &res) : 0;
    if (f)
        fclose(f);
    long page = sysconf(_SC_PAGESIZE);
    return n == 2 && page > 0 ? (size_t)res * (size_t)page : bench_peak_rss();
}

size_t bench_file_size(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 ? (size_t)st.st_size : 0;
}

const char *bench_scene_name(const char *path, char *buf, size_t len)
{
    const char *b = strrchr(path, '/');
    b = b ? b + 1 : path;
    snprintf(buf, len, "%s", b);
    char *dot = strrchr(buf, '.');
    if (dot && dot != buf)
        *dot = 0;
    return buf;
}

int bench_repeat(void (*pass)(void *ctx, double *a, double *b), void *ctx, double min_sec,
                 double *a, double *b)
{
    double sa = 0, sb = 0;
    int k = 0;
    do {
        double x = 0, y = 0;
        pass(ctx, &x, &y);
        sa += x;
        sb += y;
        k++;
    } while (sa + sb < min_sec && k < 1000000);
    *a = sa / k;
    *b = sb / k;
    return k;
}

void bench_rec(const char *type, const char *fmt, ...)
{
    va_list ap;
    printf("%s ", type);
    va_start(ap, fmt);
    vprintf(fmt, ap);
    va_end(ap);
    printf("\n");
    fflush(stdout);
}

int bench_rays_write(const char *path, const bench_rays *rs)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return -1;
    uint64_t h[5] = {rs->n, rs->nprimary, rs->ndiffuse, rs->nviews, rs->ninside};
    int ok = fwrite("BRAYS002", 1, 8, f) == 8 && fwrite(h, sizeof h, 1, f) == 1 &&
             fwrite(rs->r, 7 * sizeof(float), rs->n, f) == rs->n;
    return (fclose(f) == 0 && ok) ? 0 : -1;
}

int bench_rays_read(const char *path, bench_rays *rs)
{
    memset(rs, 0, sizeof *rs);
    FILE *f = fopen(path, "rb");
    if (!f)
        return -1;
    char magic[8];
    uint64_t h[5];
    int ok = fread(magic, 1, 8, f) == 8 && !memcmp(magic, "BRAYS002", 8) &&
             fread(h, sizeof h, 1, f) == 1 && h[1] <= h[0] && h[2] <= h[1] &&
             h[0] < ((uint64_t)1 << 32) && h[4] <= h[3] && h[3] <= 64;
    if (ok) {
        rs->n = (size_t)h[0];
        rs->nprimary = (size_t)h[1];
        rs->ndiffuse = (size_t)h[2];
        rs->nviews = (uint32_t)h[3];
        rs->ninside = (uint32_t)h[4];
        rs->interior = rs->ninside > 0;
        rs->r = malloc((rs->n ? rs->n : 1) * 7 * sizeof(float));
        ok = rs->r && fread(rs->r, 7 * sizeof(float), rs->n, f) == rs->n;
    }
    fclose(f);
    if (!ok) {
        bench_rays_free(rs);
        return -1;
    }
    return 0;
}

void bench_rays_free(bench_rays *rs)
{
    free(rs->r);
    memset(rs, 0, sizeof *rs);
}

int bench_hits_write(const char *path, size_t n, const int32_t *tri, const float *t)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return -1;
    uint64_t h = n;
    int ok = fwrite("BHITS001", 1, 8, f) == 8 && fwrite(&h, sizeof h, 1, f) == 1 &&
             fwrite(tri, sizeof *tri, n, f) == n && fwrite(t, sizeof *t, n, f) == n;
    return (fclose(f) == 0 && ok) ? 0 : -1;
}

int bench_hits_read(const char *path, size_t *n, int32_t **tri, float **t)
{
    *tri = NULL;
    *t = NULL;
    *n = 0;
    FILE *f = fopen(path, "rb");
    if (!f)
        return -1;
    char magic[8];
    uint64_t h;
    int ok = fread(magic, 1, 8, f) == 8 && !memcmp(magic, "BHITS001", 8) &&
             fread(&h, sizeof h, 1, f) == 1 && h < ((uint64_t)1 << 32);
    if (ok) {
        *n = (size_t)h;
        *tri = malloc((*n ? *n : 1) * sizeof **tri);
        *t = malloc((*n ? *n : 1) * sizeof **t);
        ok = *tri && *t && fread(*tri, sizeof **tri, *n, f) == *n &&
             fread(*t, sizeof **t, *n, f) == *n;
    }
    fclose(f);
    if (!ok) {
        free(*tri);
        free(*t);
        *tri = NULL;
        *t = NULL;
        return -1;
    }
    return 0;
}

int32_t bench_brute_ray(const float *pos, const uint32_t *idx, uint32_t ntris, const float ray[7],
                        int any_hit, double *tout)
{
    double o[3] = {ray[0], ray[1], ray[2]}, d[3] = {ray[3], ray[4], ray[5]};
    double tmax = ray[6], best = INFINITY;
    int32_t hit = -1;
    for (uint32_t i = 0; i < ntris; i++) {
        const float *a = pos + 3 * (size_t)idx[3 * (size_t)i];
        const float *b = pos + 3 * (size_t)idx[3 * (size_t)i + 1];
        const float *c = pos + 3 * (size_t)idx[3 * (size_t)i + 2];
        double e1[3], e2[3], s[3];
        for (int k = 0; k < 3; k++) {
            e1[k] = (double)b[k] - a[k];
            e2[k] = (double)c[k] - a[k];
            s[k] = o[k] - a[k];
        }
        /* zero-area triangles (double cross product exactly 0) never hit */
        if (e1[1] * e2[2] - e1[2] * e2[1] == 0 && e1[2] * e2[0] - e1[0] * e2[2] == 0 &&
            e1[0] * e2[1] - e1[1] * e2[0] == 0)
            continue;
        double p[3] = {d[1] * e2[2] - d[2] * e2[1], d[2] * e2[0] - d[0] * e2[2],
                       d[0] * e2[1] - d[1] * e2[0]};
        double det = e1[0] * p[0] + e1[1] * p[1] + e1[2] * p[2];
        if (det == 0)
            continue; /* ray parallel to the plane */
        double inv = 1.0 / det;
        double u = (s[0] * p[0] + s[1] * p[1] + s[2] * p[2]) * inv;
        if (u < 0 || u > 1)
            continue;
        double q[3] = {s[1] * e1[2] - s[2] * e1[1], s[2] * e1[0] - s[0] * e1[2],
                       s[0] * e1[1] - s[1] * e1[0]};
        double v = (d[0] * q[0] + d[1] * q[1] + d[2] * q[2]) * inv;
        if (v < 0 || u + v > 1)
            continue;
        double t = (e2[0] * q[0] + e2[1] * q[1] + e2[2] * q[2]) * inv;
        if (t > 0 && t <= tmax && t < best) {
            best = t;
            hit = (int32_t)i;
            if (any_hit)
                break;
        }
    }
    *tout = best;
    return hit;
}
