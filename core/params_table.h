/* params_table.h - THE table of job parameters: one row per parameter, read
 * by params.c (defaults, checks, JSON writer), the CLI (options, --help), the
 * daemon (JSON parsing, effective parameters) and the schema test
 * (tests/server/test_params_schema.c against schema/job_request.schema.json).
 * Adding a parameter is one row here (plus its field in job_params and its
 * entry in the schema).
 *
 * P(ID, path, type, field, lo, hi, def, flags, sets, names, cli, meta, help)
 *   path   dotted JSON path; the sections (O rows) it sits in come first
 *   type   PT_UINT, PT_NUM, PT_BOOL, PT_ENUM (JSON string), PT_VEC3
 *   field  member of job_params (offsetof designator)
 *   lo, hi range, closed unless PF_LO_OPEN / PF_HI_OPEN; enums: 0 and the
 *          largest value; vec3: every coordinate
 *   def    default (enums: the value); vec3 rows have none
 *   sets   SET(flag): an int of job_params set to 1 when the row is given
 *          (unless that flag is itself a row given in the same request)
 *   names  enums: name of value i (params.c adapters), else NULL
 *   cli    CLI option, or NULL; rows sharing one (PF_SEP(c) on the first)
 *          take one value, the parts separated by c
 *   meta   the option's value in --help; help: one line of help
 * O(ID, path, sets): a JSON object holding rows; sets: its presence flag. */
#ifndef BVH_PARAMS_TABLE_H
#define BVH_PARAMS_TABLE_H

#define JOB_PARAM_TABLE(P, O)                                                                   \
    P(BUILDER, "builder", PT_ENUM, build.builder, 0, BVH_BUILD_SAH_SWEEP,                      \
      BVH_BUILD_SAH_BINNED, 0, NOSET, en_builder, "--builder", "B",                             \
      "how the tree is built")                                                                  \
    P(LEAF_SIZE, "leaf_size", PT_UINT, build.max_leaf, 1, 255, 1, 0, NOSET, NULL,               \
      "--leaf-size", "N", "largest leaf of the built tree (1 for insertion)")                   \
    O(OPTIMIZER, "optimizer", NOSET)                                                             \
    P(METHOD, "optimizer.method", PT_ENUM, opt.method, 0, OPT_ANNEALING, OPT_INSERTION, 0,      \
      NOSET, en_method, "--optimizer", "O", "the optimizer")                                    \
    P(SELECTION, "optimizer.selection", PT_ENUM, opt.selection, 0, OPT_SEL_RANDOM,              \
      OPT_SEL_COMB, 0, NOSET, en_selection, "--selection", "S",                                 \
      "which inner nodes a batch moves (insertion)")                                            \
    P(BATCH, "optimizer.batch", PT_NUM, opt.batch, 1e-6, 1, 0.01, 0, NOSET, NULL, "--batch",    \
      "F", "fraction of inner nodes moved per iteration (insertion)")                          \
    O(TERMINATION, "termination", NOSET)                                                         \
    P(MAX_ITERATIONS, "termination.max_iterations", PT_UINT, opt.max_iterations, 0, 1e9, 5000, \
      0, NOSET, NULL, "--max-iters", "N", "stop after N iterations (batches / sweeps); 0 = none") \
    P(TIME_LIMIT_S, "termination.time_limit_s", PT_NUM, opt.time_limit_s, 0, 1e7, 0,           \
      PF_OMIT_ZERO, NOSET, NULL, "--time-limit", "S", "stop after S seconds; 0 = none")         \
    P(TARGET_COST, "termination.target_cost", PT_NUM, opt.target_cost, 0, 1e30, 0, 0, NOSET,   \
      NULL, "--target-cost", "C", "stop once the SAH cost is at most C; 0 = off")               \
    O(CONVERGE, "termination.converge", NOSET)                                                   \
    P(WINDOW, "termination.converge.window", PT_UINT, opt.window, 1, 1e6, 1000, PF_SEP(','),   \
      NOSET, NULL, "--converge", "W,EPS",                                                       \
      "stop when the best cost gains less than EPS (relative) over W iterations; EPS 0 = off")  \
    P(EPSILON, "termination.converge.epsilon", PT_NUM, opt.epsilon, 0, 1, 1e-4, PF_HI_OPEN,    \
      NOSET, NULL, "--converge", NULL, "relative gain under which the run has converged")      \
    O(COST_MODEL, "cost_model", NOSET)                                                           \
    P(CT, "cost_model.ct", PT_NUM, build.cost.ct, 1e-6, 1e6, 1, 0, NOSET, NULL, "--ct", "X",    \
      "SAH cost constant C_T (inner node)")                                                     \
    P(CI, "cost_model.ci", PT_NUM, build.cost.ci, 1e-6, 1e6, 1, 0, NOSET, NULL, "--ci", "Y",    \
      "SAH cost constant C_I (triangle)")                                                       \
    P(COLLAPSE, "collapse", PT_BOOL, collapse, 0, 1, 0, PF_SWITCH, NOSET, NULL, "--collapse",   \
      NULL, "merge leaves afterwards where SAH says a leaf is cheaper")                         \
    P(COLLAPSE_LEAF, "collapse_leaf", PT_UINT, collapse_leaf, 1, 255, 8, 0, SET(collapse),      \
      NULL, "--collapse-leaf", "N", "largest leaf collapse may make (implies --collapse)")      \
    O(RENDER, "render", SET(render))                                                             \
    P(WIDTH, "render.width", PT_UINT, rp.width, 1, RENDER_MAX_SIDE, 640, PF_SEP('x'),           \
      SET(render), NULL, "--render", "WxH",                                                     \
      "render before and after optimization at this size and report render statistics")         \
    P(HEIGHT, "render.height", PT_UINT, rp.height, 1, RENDER_MAX_SIDE, 480, 0, SET(render),     \
      NULL, "--render", NULL, "render height in pixels")                                        \
    P(SHADOWS, "render.shadows", PT_BOOL, rp.shadows, 0, 1, 1, 0, NOSET, NULL, "--shadows",     \
      "on|off", "shadow rays towards the light")                                                \
    P(TRACER, "render.tracer", PT_ENUM, rp.tracer, 0, RENDER_TRACER_BINARY,                     \
      RENDER_TRACER_WIDE, 0, NOSET, en_tracer, "--tracer", "T",                                 \
      "walk for the timed renders (fast: 8-wide with AVX2, else 4-wide; binary: portable)")     \
    P(REPEATS, "render.repeats", PT_UINT, rp.repeats, 1, 100, 3, 0, NOSET, NULL, "--repeats",   \
      "N", "timed renders per tree; the median time is reported")                               \
    P(VIEWS, "render.views", PT_UINT, rp.views, 1, RENDER_MAX_VIEWS, RENDER_DEFAULT_VIEWS, 0,  \
      NOSET, NULL, "--views", "N",                                                              \
      "automatic views, each WxH: inside an enclosure, else around the object")                 \
    P(BOUNCES, "render.bounces", PT_UINT, rp.bounces, 0, RENDER_MAX_BOUNCES, 1, 0, NOSET, NULL, \
      "--bounces", "N", "diffuse bounce depth per primary hit (0: none)")                       \
    P(FOV, "render.fov", PT_NUM, rp.fov_deg, 1, 179, 45, 0, NOSET, NULL, "--fov", "DEG",        \
      "vertical field of view in degrees")                                                      \
    P(EYE, "render.eye", PT_VEC3, rp.eye, -1e18, 1e18, 0, 0, SET(rp.has_camera), NULL, "--eye", \
      "X,Y,Z", "camera position (default camera: fits the geometry, see core/camera.h)")        \
    P(TARGET, "render.target", PT_VEC3, rp.target, -1e18, 1e18, 0, 0, SET(rp.has_camera), NULL, \
      "--target", "X,Y,Z", "point the camera looks at")                                         \
    P(UP, "render.up", PT_VEC3, rp.up, -1e18, 1e18, 0, 0, SET(rp.has_camera), NULL, "--up",     \
      "X,Y,Z", "camera up direction (default +y)")                                              \
    P(LIGHT, "render.light", PT_VEC3, rp.light, -1e18, 1e18, 0, 0, SET(rp.has_light), NULL,     \
      "--light", "X,Y,Z", "point light (default: above and in front of the scene)")             \
    P(IMAGE, "render.image", PT_BOOL, want_image, 0, 1, 1, 0, NOSET, NULL, NULL, NULL,          \
      "keep the shaded image of the final render")                                              \
    P(HEATMAP, "render.heatmap", PT_BOOL, want_heatmap, 0, 1, 0, 0, NOSET, NULL, NULL, NULL,    \
      "keep the nodes-visited heat map of the final render")                                    \
    P(SEED, "seed", PT_UINT, opt.seed, 0, JSON_MAX_INT, 1, 0, NOSET, NULL, "--seed", "N",       \
      "random seed; results are reproducible for a seed")                                       \
    P(THREADS, "threads", PT_UINT, opt.threads, 1, 256, 1, 0, NOSET, NULL, "--threads", "T",    \
      "threads for the optimizer and the renders; the same seed and threads give the same result")

#endif
