/* gen.c - generated scenes (gen.h): the dispatcher, the helpers every
 * generator shares (splitmix64, exact-size allocation, appending vertices and
 * triangles), the regular kinds (sphere, cube, grid, soup), OBJ output and
 * conversion to a mesh. The hard cases of DESIGN.md section 5 are in
 * gen_hard.c; the two files share the helpers of gen_internal.h. */
#include "gen.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "err.h"

#include "gen_internal.h"

/* Largest triangle count a generator accepts (keeps every vertex count and
 * allocation far inside 32-bit indices). */
#define GEN_MAX_TRIS (1u << 26)

uint64_t gen_rand(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

double gen_randf(uint64_t *s) { return (double)(gen_rand(s) >> 11) * (1.0 / 9007199254740992.0); }

/* Allocates exactly nverts vertices and ntris triangles; counts start at 0
 * and gen_vert / gen_tri fill them (callers size exactly). */
int gen_alloc(gen_mesh *g, uint64_t nverts, uint64_t ntris, char *err, size_t errlen)
{
    memset(g, 0, sizeof *g);
    if (nverts >= UINT32_MAX || ntris >= UINT32_MAX)
        return bvh_seterr(err, errlen, BVH_ELIMIT, "scene too large (%llu vertices)",
                          (unsigned long long)nverts);
    g->v = malloc((size_t)(nverts ? nverts : 1) * 3 * sizeof *g->v);
    g->idx = malloc((size_t)(ntris ? ntris : 1) * 3 * sizeof *g->idx);
    if (!g->v || !g->idx) {
        gen_free(g);
        return bvh_seterr(err, errlen, BVH_ENOMEM, "out of memory for a scene of %llu triangles",
                          (unsigned long long)ntris);
    }
    return 0;
}

uint32_t gen_vert(gen_mesh *g, double x, double y, double z)
{
    double *v = g->v + 3 * (size_t)g->nverts;
    v[0] = x;
    v[1] = y;
    v[2] = z;
    return g->nverts++;
}

void gen_tri(gen_mesh *g, uint32_t a, uint32_t b, uint32_t c)
{
    uint32_t *t = g->idx + 3 * (size_t)g->ntris++;
    t[0] = a;
    t[1] = b;
    t[2] = c;
}

/* ---- closed subdivided cube / cube-sphere ---- */

/* A closed box surface subdivided n x n per face has 12 n^2 triangles; the n
 * nearest to the requested count. */
uint32_t gen_closed_grid_size(uint64_t tris)
{
    double n = floor(sqrt((double)tris / 12.0) + 0.5);
    return n < 1 ? 1 : (uint32_t)n;
}

uint64_t gen_closed_verts(uint32_t n) { return 6ull * n * n + 2; }

/* Index of lattice point (i, j, k) on the surface of the cube [0, n]^3:
 * layer k = 0 (a full (n+1)^2 grid), layers 0 < k < n (rings of 4n points),
 * layer k = n (full grid). Points are shared by every face that touches
 * them, so the surface is closed without welding. */
static uint32_t lattice_index(uint32_t n, uint32_t i, uint32_t j, uint32_t k)
{
    uint32_t full = (n + 1) * (n + 1);
    if (k == 0)
        return i * (n + 1) + j;
    if (k == n)
        return full + (n - 1) * 4 * n + i * (n + 1) + j;
    uint32_t ring;
    if (j == 0 && i < n)
        ring = i;
    else if (i == n && j < n)
        ring = n + j;
    else if (j == n && i > 0)
        ring = 2 * n + (n - i);
    else
        ring = 3 * n + (n - j); /* i == 0, j > 0 */
    return full + (k - 1) * 4 * n + ring;
}

/* Appends a closed, consistently wound (outward) surface: the cube of edge
 * `size` centred at `centre` subdivided n x n per face, or (sphere) its
 * projection onto the sphere of diameter `size` using the equal-angle map
 * (tan) so cells are nearly uniform. Each quad is split along a diagonal
 * chosen by rng, so the triangulation depends on the seed. Appends exactly
 * gen_closed_verts(n) vertices and 12 n^2 triangles. */
void gen_closed_box(gen_mesh *g, uint32_t n, int sphere, const double centre[3], double size,
                    uint64_t *rng)
{
    uint32_t base = g->nverts;
    /* Vertices in lattice_index order. */
    for (uint32_t k = 0; k <= n; k++) {
        for (uint32_t a = 0; a < (k == 0 || k == n ? (n + 1) * (n + 1) : 4 * n); a++) {
            uint32_t i, j;
            if (k == 0 || k == n) {
                i = a / (n + 1);
                j = a % (n + 1);
            } else if (a < n) {
                i = a, j = 0;
            } else if (a < 2 * n) {
                i = n, j = a - n;
            } else if (a < 3 * n) {
                i = n - (a - 2 * n), j = n;
            } else {
                i = 0, j = n - (a - 3 * n);
            }
            uint32_t l[3] = {i, j, k};
            double p[3];
            for (int c = 0; c < 3; c++) {
                double t = 2.0 * l[c] / n - 1.0; /* [-1, 1] */
                p[c] = sphere ? tan(t * 0.78539816339744831) : t;
            }
            double s = 0.5 * size;
            if (sphere)
                s /= sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
            gen_vert(g, centre[0] + s * p[0], centre[1] + s * p[1], centre[2] + s * p[2]);
        }
    }
    /* Faces: axis `ax` fixed at 0 or n; (u, v) the other axes with
     * e_u x e_v = +e_ax, so counter-clockwise in (u, v) faces +ax. */
    static const int uax[3] = {1, 2, 0}, vax[3] = {2, 0, 1};
    for (int ax = 0; ax < 3; ax++)
        for (int side = 0; side < 2; side++)
            for (uint32_t a = 0; a < n; a++)
                for (uint32_t b = 0; b < n; b++) {
                    uint32_t q[4];
                    static const uint32_t du[4] = {0, 1, 1, 0}, dv[4] = {0, 0, 1, 1};
                    for (int c = 0; c < 4; c++) {
                        uint32_t l[3];
                        l[ax] = side ? n : 0;
                        l[uax[ax]] = a + du[c];
                        l[vax[ax]] = b + dv[c];
                        q[c] = base + lattice_index(n, l[0], l[1], l[2]);
                    }
                    if (!side) { /* facing -ax: reverse the winding */
                        uint32_t x = q[1];
                        q[1] = q[3];
                        q[3] = x;
                    }
                    if (gen_rand(rng) & 1) {
                        gen_tri(g, q[0], q[1], q[2]);
                        gen_tri(g, q[0], q[2], q[3]);
                    } else {
                        gen_tri(g, q[0], q[1], q[3]);
                        gen_tri(g, q[1], q[2], q[3]);
                    }
                }
}

static int gen_closed(uint32_t tris, uint64_t seed, int sphere, gen_mesh *g, char *err,
                      size_t errlen)
{
    uint32_t n = gen_closed_grid_size(tris);
    int rc = gen_alloc(g, gen_closed_verts(n), 12ull * n * n, err, errlen);
    if (rc)
        return rc;
    static const double origin[3] = {0, 0, 0};
    gen_closed_box(g, n, sphere, origin, 2.0, &seed);
    return 0;
}

/* ---- grid and soup ---- */

/* An nx x ny cell heightfield over [0,100]^2 with gentle relief (a few
 * seeded sine waves, amplitude ~3); shared vertices, 2 nx ny triangles. */
static int gen_grid(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen)
{
    double half = tris / 2.0;
    uint32_t nx = (uint32_t)floor(sqrt(half) + 0.5);
    if (nx < 1)
        nx = 1;
    uint32_t ny = (uint32_t)floor(half / nx + 0.5);
    if (ny < 1)
        ny = 1;
    int rc = gen_alloc(g, (uint64_t)(nx + 1) * (ny + 1), 2ull * nx * ny, err, errlen);
    if (rc)
        return rc;
    double fx[3], fy[3], ph[3], amp[3];
    for (int w = 0; w < 3; w++) {
        fx[w] = (0.5 + 2.5 * gen_randf(&seed)) * (w + 1) * 0.0628318530717958648;
        fy[w] = (0.5 + 2.5 * gen_randf(&seed)) * (w + 1) * 0.0628318530717958648;
        ph[w] = 6.283185307179586 * gen_randf(&seed);
        amp[w] = 2.0 / (w + 1);
    }
    for (uint32_t j = 0; j <= ny; j++)
        for (uint32_t i = 0; i <= nx; i++) {
            double x = 100.0 * i / nx, y = 100.0 * j / ny, z = 0;
            for (int w = 0; w < 3; w++)
                z += amp[w] * sin(fx[w] * x + ph[w]) * cos(fy[w] * y - ph[w]);
            gen_vert(g, x, y, z);
        }
    for (uint32_t j = 0; j < ny; j++)
        for (uint32_t i = 0; i < nx; i++) {
            uint32_t a = j * (nx + 1) + i, b = a + 1, c = a + nx + 2, d = a + nx + 1;
            gen_tri(g, a, b, c);
            gen_tri(g, a, c, d);
        }
    return 0;
}

/* Exactly `tris` independent random triangles in [0,100]^3, each with its
 * own vertices; edge lengths around the mean spacing of the centres. */
static int gen_soup(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen)
{
    int rc = gen_alloc(g, 3ull * tris, tris, err, errlen);
    if (rc)
        return rc;
    double spacing = 100.0 / cbrt((double)tris);
    for (uint32_t t = 0; t < tris; t++) {
        double c[3], r = spacing * (0.25 + 1.25 * gen_randf(&seed));
        for (int k = 0; k < 3; k++)
            c[k] = 100.0 * gen_randf(&seed);
        uint32_t v[3];
        for (int i = 0; i < 3; i++)
            v[i] = gen_vert(g, c[0] + r * (2 * gen_randf(&seed) - 1),
                            c[1] + r * (2 * gen_randf(&seed) - 1),
                            c[2] + r * (2 * gen_randf(&seed) - 1));
        gen_tri(g, v[0], v[1], v[2]);
    }
    return 0;
}

int gen_soup_box(uint32_t tris, uint64_t seed, double lo, double width, double size, int flat,
                 gen_mesh *out, char *err, size_t errlen)
{
    memset(out, 0, sizeof *out);
    if (tris < 1 || tris > GEN_MAX_TRIS)
        return bvh_seterr(err, errlen, BVH_EINVAL, "soup: %u triangles is not in [1, %u]", tris,
                          GEN_MAX_TRIS);
    int rc = gen_alloc(out, 3ull * tris, tris, err, errlen);
    if (rc)
        return rc;
    for (uint32_t t = 0; t < tris; t++) {
        double c[3], p[3][3];
        for (int k = 0; k < 3; k++)
            c[k] = lo + width * gen_randf(&seed);
        for (int j = 0; j < 3; j++) /* a flat soup draws nothing for z */
            for (int k = 0; k < 3; k++)
                p[j][k] = (flat && k == 2) ? 0.0 : c[k] + size * (gen_randf(&seed) - 0.5);
        uint32_t v[3];
        for (int j = 0; j < 3; j++)
            v[j] = gen_vert(out, p[j][0], p[j][1], p[j][2]);
        gen_tri(out, v[0], v[1], v[2]);
    }
    return 0;
}

/* ---- room: an enclosure, as a game map in its sky box ---- */

/* A closed box of side 100 wound inwards (its faces look into the room,
 * few and large: 2 x 2 quads a side) holding closed objects wound outwards:
 * spheres and cubes of seeded sizes on a 3 x 2 x 3 lattice, resting on the
 * floor or floating, with the rest of the triangles shared among them. */
static int gen_room(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen)
{
    enum { NOBJ = 18 };
    uint32_t hull = 2, per = tris > 48 + NOBJ * 12 ? (tris - 48) / NOBJ : 12;
    uint32_t n = gen_closed_grid_size(per);
    int rc = gen_alloc(g, gen_closed_verts(hull) + NOBJ * gen_closed_verts(n),
                       12ull * hull * hull + NOBJ * 12ull * n * n, err, errlen);
    if (rc)
        return rc;
    static const double mid[3] = {50, 50, 50};
    uint32_t t0 = g->ntris;
    gen_closed_box(g, hull, 0, mid, 100.0, &seed);
    for (uint32_t t = t0; t < g->ntris; t++) { /* wound inwards */
        uint32_t x = g->idx[3 * (size_t)t + 1];
        g->idx[3 * (size_t)t + 1] = g->idx[3 * (size_t)t + 2];
        g->idx[3 * (size_t)t + 2] = x;
    }
    for (int o = 0; o < NOBJ; o++) {
        double size = 6.0 + 8.0 * gen_randf(&seed), c[3];
        c[0] = 15.0 + 35.0 * (o % 3) + 6.0 * (gen_randf(&seed) - 0.5);
        c[2] = 15.0 + 35.0 * ((o / 3) % 3) + 6.0 * (gen_randf(&seed) - 0.5);
        c[1] = o < 9 ? 0.5 * size + 0.01 : 40.0 + 40.0 * gen_randf(&seed);
        gen_closed_box(g, n, (int)(gen_rand(&seed) & 1), c, size, &seed);
    }
    return 0;
}

/* ---- dispatch ---- */

typedef int (*gen_fn)(uint32_t, uint64_t, gen_mesh *, char *, size_t);

static int gen_sphere(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen)
{
    return gen_closed(tris, seed, 1, g, err, errlen);
}

static int gen_cube(uint32_t tris, uint64_t seed, gen_mesh *g, char *err, size_t errlen)
{
    return gen_closed(tris, seed, 0, g, err, errlen);
}

static const struct {
    const char *name;
    gen_fn fn;
} gen_table[] = {
    {"sphere", gen_sphere},       {"cube", gen_cube},
    {"grid", gen_grid},           {"soup", gen_soup},
    {"far_offset", gen_far_offset}, {"degenerate_mix", gen_degenerate_mix},
    {"slivers", gen_slivers},     {"coplanar", gen_coplanar},
    {"duplicates", gen_duplicates}, {"multiscale", gen_multiscale},
    {"room", gen_room},
};

const char *gen_kinds(void)
{
    return "sphere cube grid soup far_offset degenerate_mix slivers coplanar duplicates "
           "multiscale room";
}

int gen_scene(const char *kind, uint32_t tris, uint64_t seed, gen_mesh *out, char *err,
              size_t errlen)
{
    if (!out)
        return bvh_seterr(err, errlen, BVH_EINVAL, "gen_scene: no output");
    memset(out, 0, sizeof *out);
    if (!kind)
        return bvh_seterr(err, errlen, BVH_EINVAL, "no scene kind given (kinds: %s)", gen_kinds());
    if (tris == 0)
        return bvh_seterr(err, errlen, BVH_EINVAL, "triangle count must be at least 1");
    if (tris > GEN_MAX_TRIS)
        return bvh_seterr(err, errlen, BVH_EINVAL, "triangle count %u above the generator limit %u",
                          tris, GEN_MAX_TRIS);
    for (size_t i = 0; i < sizeof gen_table / sizeof gen_table[0]; i++) {
        if (strcmp(kind, gen_table[i].name) != 0)
            continue;
        int rc = gen_table[i].fn(tris, seed, out, err, errlen);
        if (rc)
            gen_free(out);
        return rc;
    }
    return bvh_seterr(err, errlen, BVH_EINVAL, "unknown scene kind '%s' (kinds: %s)", kind,
                      gen_kinds());
}

/* ---- output ---- */

/* Shortest of %.15g / %.16g / %.17g that reads back exactly. */
static int fmt_double(char *buf, size_t cap, double x)
{
    int n = 0;
    for (int prec = 15; prec <= 17; prec++) {
        n = snprintf(buf, cap, "%.*g", prec, x);
        if (strtod(buf, NULL) == x)
            break;
    }
    return n;
}

int gen_write_obj(const gen_mesh *g, FILE *f, char *err, size_t errlen)
{
    if (!g || !f)
        return bvh_seterr(err, errlen, BVH_EINVAL, "gen_write_obj: no mesh or no file");
    if (fprintf(f, "# bvhopt generated scene: %u vertices, %u triangles\n", g->nverts, g->ntris) <
        0)
        return bvh_seterr(err, errlen, BVH_EIO, "writing OBJ failed");
    char a[32], b[32], c[32];
    for (uint32_t i = 0; i < g->nverts; i++) {
        const double *v = g->v + 3 * (size_t)i;
        fmt_double(a, sizeof a, v[0]);
        fmt_double(b, sizeof b, v[1]);
        fmt_double(c, sizeof c, v[2]);
        if (fprintf(f, "v %s %s %s\n", a, b, c) < 0)
            return bvh_seterr(err, errlen, BVH_EIO, "writing OBJ failed at vertex %u", i);
    }
    for (uint32_t t = 0; t < g->ntris; t++) {
        const uint32_t *x = g->idx + 3 * (size_t)t;
        if (fprintf(f, "f %u %u %u\n", x[0] + 1, x[1] + 1, x[2] + 1) < 0)
            return bvh_seterr(err, errlen, BVH_EIO, "writing OBJ failed at triangle %u", t);
    }
    if (fflush(f) != 0 || ferror(f))
        return bvh_seterr(err, errlen, BVH_EIO, "writing OBJ failed");
    return 0;
}

int gen_to_mesh(const gen_mesh *g, mesh_t *out, char *err, size_t errlen)
{
    if (!g)
        return bvh_seterr(err, errlen, BVH_EINVAL, "gen_to_mesh: no scene");
    return mesh_from_doubles(g->v, g->nverts, g->idx, g->ntris, out, err, errlen);
}

void gen_free(gen_mesh *g)
{
    if (!g)
        return;
    free(g->v);
    free(g->idx);
    memset(g, 0, sizeof *g);
}
