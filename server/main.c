/* main.c - bvhoptd: options, data directory, start-up recovery, the HTTP
 * daemon and worker pool, and a clean shutdown on SIGINT / SIGTERM.
 *
 * Shutdown: stop accepting connections, cancel the running jobs (each stops
 * within a batch, records its history and becomes `interrupted`), join the
 * workers, close the remaining connections, close every database connection
 * (the last close checkpoints the WAL), exit 0. Queued jobs stay queued. */
#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <netinet/in.h>
#include <sys/stat.h>
#include <unistd.h>

#include "db.h"
#include "faultpt.h"
#include "http.h"
#include "lease.h"
#include "metrics.h"
#include "running.h"
#include "service_limits.h"
#include "srv.h"
#include "store.h"
#include "util.h"
#include "worker.h"

#define BVHOPTD_VERSION "1.0"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: bvhoptd [options]\n"
            "BVH optimization service (HTTP + JSON); see README.md and schema/openapi.yaml.\n"
            "  --listen HOST:PORT     address to listen on (default 127.0.0.1:8080, loopback only;\n"
            "                         :PORT keeps the loopback host; port 0 = any free port)\n"
            "  --data DIR             data directory: database, meshes, results (default ./var);\n"
            "                         with --db only uploads in progress (tmp/)\n"
            "  --db URI               keep everything in PostgreSQL (postgresql://USER@HOST/DB,\n"
            "                         a libpq URI; password from ~/.pgpass or PGPASSWORD):\n"
            "                         many daemons share it (README: Beyond one machine)\n"
            "  --lease-seconds S      a running job's lease, renewed every 0.4 s (default 10)\n"
            "  --max-attempts N       runs of a job whose daemon died before it becomes\n"
            "                         interrupted (default 2; recorded in each job)\n"
            "  --workers N            optimization worker threads (default: one per core)\n"
            "  --http-threads N       HTTP threads, each with an epoll loop (default 4)\n"
            "  --worker-nice N        nice value of the worker threads, 0..19 (default 5)\n"
            "  --token T              require 'Authorization: Bearer T' (also BVHOPT_TOKEN)\n"
            "  --port-file FILE       write the bound port to FILE once listening\n"
            "  --quiet                no log line per request (job lines stay)\n"
            "Limits (each reported in every job; sizes accept k, M, G suffixes):\n"
            "  --max-upload-bytes N   mesh upload body (default 256M)\n"
            "  --max-json-bytes N     JSON request body (default 1M)\n"
            "  --max-triangles N      triangles of an uploaded mesh (default 10M)\n"
            "  --max-time-limit S     optimization seconds per job, also the default (60)\n"
            "  --max-iterations N     optimizer iterations per job (default 1000000)\n"
            "  --max-image-side N     render width / height (default 4096)\n"
            "  --max-threads N        threads all running jobs use together (default: cores):\n"
            "                         a job's threads (optimizer and renders) are lowered to\n"
            "                         max(1, N / workers), listed in its `clamped`\n"
            "  --max-job-threads N    a lower cap on one job's threads (default: none)\n"
            "  --max-queue N          queued jobs before 429 (default 1000)\n"
            "  --max-batch-jobs N     meshes in one batch (POST /v1/batches; default 1000)\n"
            "  --max-connections N    open HTTP connections (default 512)\n"
            "  --conn-timeout S       HTTP timeout (default 30): idle connections, and the\n"
            "                         time a client may take to send a request's headers\n"
            "  --max-event-streams N  open event streams (/v1/jobs/{id}/events) before 503\n"
            "                         (default 256)\n"
            "  --events-idle-timeout S  end an event stream after S seconds without an\n"
            "                         event (default 300; the client resumes with Last-Event-ID)\n"
            "Tests only: BVHOPTD_CRASH_AT=POINT[:N] kills the daemon at a crash point\n"
            "(server/faultpt.h).\n");
}

static int parse_u64(const char *opt, const char *v, uint64_t lo, uint64_t hi, uint64_t *out)
{
    char *end;
    errno = 0;
    unsigned long long x = v ? strtoull(v, &end, 10) : 0;
    if (!v || end == v || errno || v[0] == '-')
        goto bad;
    uint64_t mul = 1;
    if (*end == 'k' || *end == 'K')
        mul = 1024, end++;
    else if (*end == 'M')
        mul = 1024 * 1024, end++;
    else if (*end == 'G')
        mul = 1024ull * 1024 * 1024, end++;
    if (*end || (x && mul > UINT64_MAX / x))
        goto bad;
    x *= mul;
    if (x < lo || x > hi)
        goto bad;
    *out = x;
    return 0;
bad:
    fprintf(stderr, "bvhoptd: %s: '%s' is not an integer in [%llu, %llu]\n", opt, v ? v : "",
            (unsigned long long)lo, (unsigned long long)hi);
    return -1;
}

static int parse_f(const char *opt, const char *v, double lo, double hi, double *out)
{
    char *end;
    double x = v ? strtod(v, &end) : 0;
    if (!v || end == v || *end || !(x >= lo && x <= hi)) {
        fprintf(stderr, "bvhoptd: %s: '%s' is not a number in [%g, %g]\n", opt, v ? v : "", lo,
                hi);
        return -1;
    }
    *out = x;
    return 0;
}

static int parse_listen(srv_t *s, const char *v)
{
    const char *colon = strrchr(v, ':');
    if (colon == v && colon[1]) { /* ":PORT": the default (loopback) host */
        snprintf(s->cfg.listen_port, sizeof s->cfg.listen_port, "%.15s", colon + 1);
        return 0;
    }
    if (!colon || colon == v || !colon[1]) {
        fprintf(stderr, "bvhoptd: --listen: '%s' is not HOST:PORT\n", v);
        return -1;
    }
    size_t hl = (size_t)(colon - v);
    if (v[0] == '[' && hl >= 2 && v[hl - 1] == ']')
        v++, hl -= 2; /* [::1]:8080 */
    if (hl >= sizeof s->cfg.listen_host || strlen(colon + 1) >= sizeof s->cfg.listen_port) {
        fprintf(stderr, "bvhoptd: --listen: '%s' is too long\n", v);
        return -1;
    }
    memcpy(s->cfg.listen_host, v, hl);
    s->cfg.listen_host[hl] = 0;
    snprintf(s->cfg.listen_port, sizeof s->cfg.listen_port, "%s", colon + 1);
    return 0;
}

static int parse_args(srv_t *s, int argc, char **argv)
{
    long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    uint32_t cores = ncpu > 0 && ncpu < 1024 ? (uint32_t)ncpu : 1;
    snprintf(s->cfg.listen_host, sizeof s->cfg.listen_host, "127.0.0.1");
    snprintf(s->cfg.listen_port, sizeof s->cfg.listen_port, "8080");
    snprintf(s->cfg.data_dir, sizeof s->cfg.data_dir, "./var");
    s->cfg.workers = cores;
    s->cfg.http_threads = 4;
    s->cfg.worker_nice = 5;
    s->cfg.lease_s = 10;
    s->cfg.max_attempts = 2;
    const char *env = getenv("BVHOPT_TOKEN");
    if (env)
        snprintf(s->cfg.token, sizeof s->cfg.token, "%s", env);
    srv_limits *L = &s->lim;
    L->max_upload_bytes = 256ull << 20;
    L->max_json_bytes = 1u << 20;
    L->max_triangles = 10000000;
    L->max_time_limit_s = 60;
    L->max_iterations = 1000000;
    L->max_image_side = 4096;
    L->max_threads = 256; /* until the budget below is applied */
    s->cfg.thread_budget = cores;
    L->max_queue = 1000;
    L->max_batch_jobs = 1000;
    L->max_connections = 512;
    L->conn_timeout_s = 30;
    s->cfg.max_event_streams = 256;
    s->cfg.events_idle_s = 300;

    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        uint64_t u;
        int used = 1;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            exit(0);
        } else if (!strcmp(a, "--version")) {
            printf("bvhoptd %s (schema %d)\n", BVHOPTD_VERSION, db_schema_version);
            exit(0);
        } else if (!strcmp(a, "--quiet")) {
            s->cfg.quiet = 1;
            used = 0;
        } else if (!v) {
            fprintf(stderr, "bvhoptd: %s: missing value or unknown option (see --help)\n", a);
            return -1;
        } else if (!strcmp(a, "--listen")) {
            if (parse_listen(s, v))
                return -1;
        } else if (!strcmp(a, "--data")) {
            if (strlen(v) >= sizeof s->cfg.data_dir) {
                fprintf(stderr, "bvhoptd: --data: path too long\n");
                return -1;
            }
            snprintf(s->cfg.data_dir, sizeof s->cfg.data_dir, "%s", v);
        } else if (!strcmp(a, "--db")) {
            if (strlen(v) >= sizeof s->cfg.db_uri) {
                fprintf(stderr, "bvhoptd: --db: longer than %zu bytes\n",
                        sizeof s->cfg.db_uri - 1);
                return -1;
            }
            snprintf(s->cfg.db_uri, sizeof s->cfg.db_uri, "%s", v);
        } else if (!strcmp(a, "--lease-seconds")) {
            if (parse_f(a, v, 1, 3600, &s->cfg.lease_s))
                return -1;
        } else if (!strcmp(a, "--max-attempts")) {
            if (parse_u64(a, v, 1, 100, &u))
                return -1;
            s->cfg.max_attempts = (int)u;
        } else if (!strcmp(a, "--port-file")) {
            snprintf(s->cfg.port_file, sizeof s->cfg.port_file, "%s", v);
        } else if (!strcmp(a, "--token")) {
            if (strlen(v) >= sizeof s->cfg.token) {
                fprintf(stderr, "bvhoptd: --token: longer than %zu bytes\n",
                        sizeof s->cfg.token - 1);
                return -1;
            }
            snprintf(s->cfg.token, sizeof s->cfg.token, "%s", v);
        } else if (!strcmp(a, "--workers")) {
            if (parse_u64(a, v, 1, 256, &u))
                return -1;
            s->cfg.workers = (uint32_t)u;
        } else if (!strcmp(a, "--http-threads")) {
            if (parse_u64(a, v, 1, 64, &u))
                return -1;
            s->cfg.http_threads = (uint32_t)u;
        } else if (!strcmp(a, "--worker-nice")) {
            if (parse_u64(a, v, 0, 19, &u))
                return -1;
            s->cfg.worker_nice = (int)u;
        } else if (!strcmp(a, "--max-upload-bytes")) {
            if (parse_u64(a, v, 1, 1ull << 40, &L->max_upload_bytes))
                return -1;
        } else if (!strcmp(a, "--max-json-bytes")) {
            if (parse_u64(a, v, 64, 64ull << 20, &L->max_json_bytes))
                return -1;
        } else if (!strcmp(a, "--max-triangles")) {
            if (parse_u64(a, v, 1, 2147483647ull, &L->max_triangles))
                return -1;
        } else if (!strcmp(a, "--max-time-limit")) {
            if (parse_f(a, v, 0.001, 1e7, &L->max_time_limit_s))
                return -1;
        } else if (!strcmp(a, "--max-iterations")) {
            if (parse_u64(a, v, 1, 1000000000ull, &L->max_iterations))
                return -1;
        } else if (!strcmp(a, "--max-image-side")) {
            if (parse_u64(a, v, 1, RENDER_MAX_SIDE, &u))
                return -1;
            L->max_image_side = (uint32_t)u;
        } else if (!strcmp(a, "--max-threads")) {
            if (parse_u64(a, v, 1, 65536, &u))
                return -1;
            s->cfg.thread_budget = (uint32_t)u;
        } else if (!strcmp(a, "--max-job-threads")) {
            if (parse_u64(a, v, 1, 256, &u))
                return -1;
            L->max_threads = (uint32_t)u;
        } else if (!strcmp(a, "--max-queue")) {
            if (parse_u64(a, v, 0, 10000000, &u))
                return -1;
            L->max_queue = (uint32_t)u;
        } else if (!strcmp(a, "--max-batch-jobs")) {
            if (parse_u64(a, v, 1, 100000, &u))
                return -1;
            L->max_batch_jobs = (uint32_t)u;
        } else if (!strcmp(a, "--max-connections")) {
            if (parse_u64(a, v, 1, 100000, &u))
                return -1;
            L->max_connections = (uint32_t)u;
        } else if (!strcmp(a, "--conn-timeout")) {
            if (parse_u64(a, v, 1, 3600, &u))
                return -1;
            L->conn_timeout_s = (uint32_t)u;
        } else if (!strcmp(a, "--max-event-streams")) {
            if (parse_u64(a, v, 1, 100000, &u))
                return -1;
            s->cfg.max_event_streams = (uint32_t)u;
        } else if (!strcmp(a, "--events-idle-timeout")) {
            if (parse_u64(a, v, 1, 86400, &u))
                return -1;
            s->cfg.events_idle_s = (uint32_t)u;
        } else {
            fprintf(stderr, "bvhoptd: unknown option '%s' (see --help)\n", a);
            return -1;
        }
        i += used;
    }
    /* the thread budget: workers x a job's threads stays within --max-threads */
    uint32_t share = s->cfg.workers ? s->cfg.thread_budget / s->cfg.workers : 1;
    if (share < 1)
        share = 1;
    if (L->max_threads > share)
        L->max_threads = share;
    return 0;
}

static int make_dir(const char *p)
{
    if (mkdir(p, 0755) == 0 || errno == EEXIST)
        return 0;
    fprintf(stderr, "bvhoptd: cannot create %s: %s\n", p, strerror(errno));
    return -1;
}

static int setup_dirs(srv_t *s)
{
    const char *d = s->cfg.data_dir;
    snprintf(s->db_path, sizeof s->db_path, "%s/bvhopt.db", d);
    snprintf(s->mesh_dir, sizeof s->mesh_dir, "%s/meshes", d);
    snprintf(s->result_dir, sizeof s->result_dir, "%s/results", d);
    snprintf(s->tmp_dir, sizeof s->tmp_dir, "%s/tmp", d);
    /* PostgreSQL (--db) holds the meshes and results: only uploads in flight
     * and a job's mesh while it loads are files, under tmp/ */
    int files = !s->cfg.db_uri[0];
    return make_dir(d) || (files && (make_dir(s->mesh_dir) || make_dir(s->result_dir))) ||
                   make_dir(s->tmp_dir)
               ? -1
               : 0;
}

/* One daemon per data directory: an exclusive lock held for the process life. */
static int lock_data_dir(srv_t *s)
{
    char p[SRV_PATH_MAX];
    snprintf(p, sizeof p, "%s/lock", s->cfg.data_dir);
    int fd = open(p, O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0 || flock(fd, LOCK_EX | LOCK_NB)) {
        fprintf(stderr, "bvhoptd: %s: %s\n", p,
                fd < 0 ? strerror(errno) : "another bvhoptd uses this data directory");
        if (fd >= 0)
            close(fd);
        return -1;
    }
    return fd; /* kept open (and locked) until exit */
}

/* 1 if the socket address is a loopback address (127/8, ::1, ::ffff:127/104). */
static int is_loopback(const struct sockaddr_storage *ss)
{
    if (ss->ss_family == AF_INET) {
        const struct sockaddr_in *a = (const struct sockaddr_in *)ss;
        return (ntohl(a->sin_addr.s_addr) >> 24) == 127;
    }
    if (ss->ss_family == AF_INET6) {
        const struct in6_addr *a = &((const struct sockaddr_in6 *)ss)->sin6_addr;
        if (IN6_IS_ADDR_LOOPBACK(a))
            return 1;
        return IN6_IS_ADDR_V4MAPPED(a) && a->s6_addr[12] == 127;
    }
    return 0;
}

static int open_listener(srv_t *s)
{
    struct addrinfo hints, *res = NULL;
    memset(&hints, 0, sizeof hints);
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
    int rc = getaddrinfo(s->cfg.listen_host, s->cfg.listen_port, &hints, &res);
    if (rc) {
        fprintf(stderr, "bvhoptd: --listen %s:%s: %s\n", s->cfg.listen_host, s->cfg.listen_port,
                gai_strerror(rc));
        return -1;
    }
    int fd = -1;
    for (struct addrinfo *ai = res; ai && fd < 0; ai = ai->ai_next) {
        fd = socket(ai->ai_family, ai->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK,
                    ai->ai_protocol);
        if (fd < 0)
            continue;
        int one = 1;
        setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
        if (bind(fd, ai->ai_addr, ai->ai_addrlen) || listen(fd, 512)) {
            fprintf(stderr, "bvhoptd: cannot listen on %s:%s: %s\n", s->cfg.listen_host,
                    s->cfg.listen_port, strerror(errno));
            close(fd);
            fd = -1;
        }
    }
    freeaddrinfo(res);
    if (fd < 0)
        return -1;
    struct sockaddr_storage ss;
    socklen_t sl = sizeof ss;
    if (getsockname(fd, (struct sockaddr *)&ss, &sl) == 0) {
        char host[64], serv[16];
        if (getnameinfo((struct sockaddr *)&ss, sl, host, sizeof host, serv, sizeof serv,
                        NI_NUMERICHOST | NI_NUMERICSERV) == 0) {
            s->bound_port = (unsigned)atoi(serv);
            snprintf(s->bound_host, sizeof s->bound_host, "%s", host);
        }
        s->loopback = is_loopback(&ss);
    }
    return fd;
}

static int write_port_file(const srv_t *s)
{
    if (!s->cfg.port_file[0])
        return 0;
    char tmp[SRV_PATH_MAX + 8];
    snprintf(tmp, sizeof tmp, "%s.tmp", s->cfg.port_file);
    FILE *f = fopen(tmp, "w");
    if (!f || fprintf(f, "%u\n", s->bound_port) < 0 || fclose(f) || rename(tmp, s->cfg.port_file)) {
        fprintf(stderr, "bvhoptd: --port-file %s: %s\n", s->cfg.port_file, strerror(errno));
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    static srv_t srv;
    srv_t *s = &srv;
    if (parse_args(s, argc, argv))
        return 2;

    /* Signals: SIGPIPE ignored (closed sockets are errors, not deaths);
     * SIGINT / SIGTERM blocked in every thread and taken by sigwait below. */
    signal(SIGPIPE, SIG_IGN);
    sigset_t sigs;
    sigemptyset(&sigs);
    sigaddset(&sigs, SIGINT);
    sigaddset(&sigs, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &sigs, NULL);

    if (faultpt_init() || setup_dirs(s) || lock_data_dir(s) < 0)
        return 1;
    s->st = store_select(s);
    /* this process's name in leases: unique across hosts, restarts and pid reuse */
    char host[64] = "";
    gethostname(host, sizeof host - 1);
    snprintf(s->owner, sizeof s->owner, "%.63s pid %ld start %lld", host, (long)getpid(),
             (long long)util_now_ms());
    char err[1024];
    int orc = s->st->open(s, err, sizeof err);
    if (orc) {
        fprintf(stderr, "bvhoptd: %s\n", err);
        return orc == -2 ? 2 : 1;
    }
    int n = s->st->recover(s);
    if (n < 0) /* e.g. a full disk: the lease keeper expires the leases once it can */
        util_log("WARNING: cannot recover the job queue now; jobs left running by the last "
                 "daemon follow the lease rule once their leases expire");
    if (n > 0)
        util_log("recovered: %d job(s) that were running: re-queued or interrupted (attempts "
                 "used up)",
                 n);

    static running_set rs;
    if (running_init(&rs, s->cfg.workers)) {
        fprintf(stderr, "bvhoptd: out of memory\n");
        return 1;
    }
    s->running = &rs;
    pthread_mutex_init(&s->qmu, NULL);
    pthread_cond_init(&s->qcond, NULL);
    pthread_cond_init(&s->jdone, NULL);
    metrics_start();

    int lfd = open_listener(s);
    if (lfd < 0)
        return 1;

    /* the port file before the workers: a test's daemon on a full disk must
     * still be able to say where it listens before a claim takes the space */
    if (http_start(s, lfd)) {
        fprintf(stderr, "bvhoptd: cannot start the HTTP daemon\n");
        return 1;
    }
    util_log("bvhoptd %s listening on %s:%u (%s), storage %s, data %s, %u workers, %u HTTP "
             "threads%s",
             BVHOPTD_VERSION, s->bound_host[0] ? s->bound_host : s->cfg.listen_host,
             s->bound_port,
             s->loopback ? "loopback only, not reachable from other hosts"
                         : "NOT loopback: reachable from the network",
             s->st->name, s->cfg.data_dir, s->cfg.workers, s->cfg.http_threads,
             s->cfg.token[0] ? ", bearer token required" : ", no token");
    if (!s->loopback && !s->cfg.token[0])
        util_log("WARNING: listening beyond loopback without --token: anyone who can reach "
                 "%s:%u can submit jobs and read results",
                 s->cfg.listen_host, s->bound_port);

    if (write_port_file(s)) {
        http_stop(s);
        return 1;
    }
    if (worker_start(s) || lease_start(s)) {
        fprintf(stderr, "bvhoptd: cannot start the workers\n");
        worker_stop(s);
        http_stop(s);
        return 1;
    }
    int sig = 0;
    while (sigwait(&sigs, &sig) != 0) {
    }
    util_log("received %s: shutting down", sig == SIGINT ? "SIGINT" : "SIGTERM");
    s->stopping = 1; /* new submissions get 503 */
    http_quiesce(s);
    worker_stop(s);
    lease_stop(s);
    http_stop(s);
    s->st->close(s);
    running_free(&rs);
    util_log("bvhoptd stopped");
    return 0;
}
