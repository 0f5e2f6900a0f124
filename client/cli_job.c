/* cli_job.c - parsing of the job options shared by several commands. */
#include "cli_job.h"

#include <string.h>

#include "cli_args.h"

void cli_job_usage(FILE *f)
{
    fprintf(f,
            "Build:\n"
            "  --builder B        median | sah_binned | sah_sweep (default sah_binned)\n"
            "  --leaf-size N      largest leaf of the built tree (default 1; must be 1 for insertion)\n"
            "  --ct X, --ci Y     SAH cost constants C_T, C_I (default 1, 1)\n"
            "Optimize:\n"
            "  --optimizer O      insertion | rotation | annealing | none (default insertion)\n"
            "  --selection S      comb | area | sum | min | random (insertion; default comb)\n"
            "  --batch F          fraction of inner nodes moved per iteration (default 0.01)\n"
            "  --max-iters N      stop after N iterations (batches / sweeps)\n"
            "  --time-limit S     stop after S seconds\n"
            "  --target-cost C    stop when the SAH cost reaches C\n"
            "  --converge W,EPS   stop when the relative improvement over W iterations is below EPS\n"
            "  --seed N           random seed; results are reproducible for a seed (default 1)\n"
            "  --threads T        threads for rendering (default 1); the optimizer runs on one\n"
            "                     (a 2-thread batch was measured slower here: core/optimize.h)\n"
            "  --collapse         merge leaves afterwards where SAH says a leaf is cheaper\n"
            "  --collapse-leaf N  largest leaf collapse may make (default 8)\n"
            "Render (before and after optimization):\n"
            "  --render WxH       render at this size and report render statistics\n"
            "  --shadows on|off   shadow rays towards the light (default on)\n"
            "  --tracer T         fast | binary: walk for the timed renders (default fast: 8-wide\n"
            "                     with AVX2, else 4-wide; binary: the portable robust one)\n"
            "  --repeats N        renders per tree; the median time is reported (default 3)\n"
            "  --eye X,Y,Z --target X,Y,Z --up X,Y,Z --fov DEG   camera (default: fits the geometry, see\n"
            "                     core/camera.h)\n"
            "  --light X,Y,Z      point light (default: above and in front of the scene)\n");
}

static int parse_named(const char *opt, const char *v, int r, const char *what)
{
    if (r != 0)
        fprintf(stderr, "bvhopt: %s: unknown %s '%s'\n", opt, what, v);
    return r != 0 ? -1 : 1;
}

int cli_job_option(int argc, char **argv, int *i, job_params *p)
{
    const char *a = argv[*i], *v;
    uint64_t u;
    double d;
    if (!strcmp(a, "--builder")) {
        if (!(v = cli_value(argc, argv, i)))
            return -1;
        return parse_named(a, v, bvh_builder_parse(v, &p->build.builder), "builder");
    }
    if (!strcmp(a, "--optimizer")) {
        if (!(v = cli_value(argc, argv, i)))
            return -1;
        return parse_named(a, v, opt_method_parse(v, &p->opt.method), "optimizer");
    }
    if (!strcmp(a, "--selection")) {
        if (!(v = cli_value(argc, argv, i)))
            return -1;
        return parse_named(a, v, opt_selection_parse(v, &p->opt.selection), "selection");
    }
    if (!strcmp(a, "--leaf-size")) {
        if (cli_u64(argc, argv, i, 1, 255, &u))
            return -1;
        p->build.max_leaf = (uint32_t)u;
        return 1;
    }
    if (!strcmp(a, "--ct") || !strcmp(a, "--ci")) {
        if (cli_double(argc, argv, i, 1e-6, 1e6, &d))
            return -1;
        if (a[3] == 't')
            p->build.cost.ct = d;
        else
            p->build.cost.ci = d;
        p->opt.cost = p->build.cost;
        return 1;
    }
    if (!strcmp(a, "--batch")) {
        if (cli_double(argc, argv, i, 1e-6, 1.0, &p->opt.batch))
            return -1;
        return 1;
    }
    if (!strcmp(a, "--max-iters")) {
        if (cli_u64(argc, argv, i, 0, 1000000000ull, &p->opt.max_iterations))
            return -1;
        return 1;
    }
    if (!strcmp(a, "--time-limit")) {
        if (cli_double(argc, argv, i, 0, 1e7, &p->opt.time_limit_s))
            return -1;
        return 1;
    }
    if (!strcmp(a, "--target-cost")) {
        if (cli_double(argc, argv, i, 0, 1e30, &p->opt.target_cost))
            return -1;
        return 1;
    }
    if (!strcmp(a, "--converge")) {
        if (!(v = cli_value(argc, argv, i)))
            return -1;
        unsigned w;
        double eps;
        char tail;
        if (sscanf(v, "%u,%lf%c", &w, &eps, &tail) != 2 || w < 1 || w > 1000000 || !(eps >= 0) ||
            eps > 1) {
            fprintf(stderr, "bvhopt: --converge: '%s' is not W,EPS (W in [1, 1e6], EPS in [0, 1])\n",
                    v);
            return -1;
        }
        p->opt.window = w;
        p->opt.epsilon = eps;
        return 1;
    }
    if (!strcmp(a, "--seed")) {
        if (cli_u64(argc, argv, i, 0, UINT64_MAX, &p->opt.seed))
            return -1;
        return 1;
    }
    if (!strcmp(a, "--threads")) {
        if (cli_u64(argc, argv, i, 1, 256, &u))
            return -1;
        p->opt.threads = (uint32_t)u;
        p->rp.threads = (uint32_t)u;
        return 1;
    }
    if (!strcmp(a, "--collapse")) {
        p->collapse = 1;
        return 1;
    }
    if (!strcmp(a, "--collapse-leaf")) {
        if (cli_u64(argc, argv, i, 1, 255, &u))
            return -1;
        p->collapse = 1;
        p->collapse_leaf = (uint32_t)u;
        return 1;
    }
    if (!strcmp(a, "--render")) {
        if (cli_size(argc, argv, i, 16384, &p->rp.width, &p->rp.height))
            return -1;
        p->render = 1;
        return 1;
    }
    if (!strcmp(a, "--shadows")) {
        if (!(v = cli_value(argc, argv, i)))
            return -1;
        if (strcmp(v, "on") && strcmp(v, "off")) {
            fprintf(stderr, "bvhopt: --shadows: '%s' is not on or off\n", v);
            return -1;
        }
        p->rp.shadows = !strcmp(v, "on");
        return 1;
    }
    if (!strcmp(a, "--tracer")) {
        if (!(v = cli_value(argc, argv, i)))
            return -1;
        if (render_tracer_parse(v, &p->rp.tracer)) {
            fprintf(stderr, "bvhopt: --tracer: '%s' is not fast or binary\n", v);
            return -1;
        }
        return 1;
    }
    if (!strcmp(a, "--repeats")) {
        if (cli_u64(argc, argv, i, 1, 100, &u))
            return -1;
        p->rp.repeats = (uint32_t)u;
        return 1;
    }
    if (!strcmp(a, "--eye") || !strcmp(a, "--target") || !strcmp(a, "--up")) {
        double *dst = a[2] == 'e' ? p->rp.eye : a[2] == 't' ? p->rp.target : p->rp.up;
        if (cli_vec3(argc, argv, i, dst))
            return -1;
        p->rp.has_camera = 1;
        return 1;
    }
    if (!strcmp(a, "--fov")) {
        if (cli_double(argc, argv, i, 1, 179, &p->rp.fov_deg))
            return -1;
        return 1;
    }
    if (!strcmp(a, "--light")) {
        if (cli_vec3(argc, argv, i, p->rp.light))
            return -1;
        p->rp.has_light = 1;
        return 1;
    }
    return 0;
}
