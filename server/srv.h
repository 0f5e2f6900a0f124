/* srv.h - the daemon's shared state: configuration, limits, directories and
 * the handles every module needs. One srv_t lives in main(); modules get a
 * pointer to it (no other global state except the per-thread database
 * connections of db.c, the metrics counters of metrics.c and the crash point
 * of faultpt.c, read once from the environment before any thread starts). */
#ifndef BVHOPTD_SRV_H
#define BVHOPTD_SRV_H

#include <pthread.h>
#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>

#define SRV_PATH_MAX 4096

/* Server caps: each is a command-line flag and each is reported in every job. */
typedef struct srv_limits {
    uint64_t max_upload_bytes; /* --max-upload-bytes: request body of a mesh upload */
    uint64_t max_json_bytes;   /* --max-json-bytes: JSON request bodies (job parameters) */
    uint64_t max_triangles;    /* --max-triangles: triangles of an uploaded mesh */
    double max_time_limit_s;   /* --max-time-limit: a job's optimization time (also the default) */
    uint64_t max_iterations;   /* --max-iterations: a job's iterations (also the default cap) */
    uint32_t max_image_side;   /* --max-image-side: render width and height */
    uint32_t max_threads;      /* threads one job may use: --max-threads / --workers
                                  (at least 1), lowered to --max-job-threads if given */
    uint32_t max_queue;        /* --max-queue: queued jobs before 429 */
    uint32_t max_connections;  /* --max-connections: open HTTP connections */
    uint32_t conn_timeout_s;   /* --conn-timeout: idle timeout, header deadline, body rate window */
    uint32_t max_batch_jobs;   /* --max-batch-jobs: meshes in one POST /v1/batches */
} srv_limits;

typedef struct srv_config {
    char listen_host[256];
    char listen_port[16];
    char data_dir[SRV_PATH_MAX - 256]; /* leaves room for the file names below it */
    char port_file[SRV_PATH_MAX]; /* --port-file: write the bound port there (tests) */
    char token[256];              /* --token or BVHOPT_TOKEN; empty = no auth */
    uint32_t workers;             /* --workers: optimization threads */
    uint32_t thread_budget;       /* --max-threads: threads of all running jobs together */
    uint32_t http_threads;        /* --http-threads: libmicrohttpd pool size */
    int quiet;                    /* --quiet: no per-request log lines */
    int worker_nice;              /* --worker-nice: nice value of worker threads (0..19) */
    char db_uri[1024];            /* --db postgresql://...; empty = SQLite under data_dir */
    double lease_s;               /* --lease-seconds: a claimed job's lease */
    int max_attempts;             /* --max-attempts: runs of a job before `interrupted` */
    uint32_t max_event_streams;   /* --max-event-streams: open /events streams before 503 */
    uint32_t events_idle_s;       /* --events-idle-timeout: a stream without events ends */
} srv_config;

struct running_set; /* worker.c */
struct MHD_Daemon;
struct connguard; /* connguard.c */
struct store_ops; /* store.h */
struct events_hub; /* events.c */

typedef struct srv {
    srv_config cfg;
    srv_limits lim;
    char db_path[SRV_PATH_MAX];
    char mesh_dir[SRV_PATH_MAX];
    char result_dir[SRV_PATH_MAX];
    char tmp_dir[SRV_PATH_MAX];
    unsigned bound_port;
    char bound_host[64];   /* numeric address actually bound */
    int loopback;          /* 1 when bound to a loopback address */
    struct MHD_Daemon *mhd;
    struct connguard *guard; /* header deadline, body rate, idle eviction */
    const struct store_ops *st; /* the storage back end (store.h) */
    char owner[96];        /* this daemon's name in leases: host:pid:port */
    struct events_hub *events; /* open event streams (GET /v1/jobs/{id}/events) */

    /* Job queue signalling (the queue itself is the jobs table). */
    pthread_mutex_t qmu;
    pthread_cond_t qcond;  /* signalled on submit and on shutdown */
    pthread_cond_t jdone;  /* broadcast when a running job reaches a final state */
    atomic_int stopping;   /* set once at shutdown: workers interrupt and exit */
    uint64_t qgen;         /* bumped (under qmu) on every submit */
    pthread_t *worker_tids;
    uint32_t nworkers_started;
    struct running_set *running;
    pthread_t lease_tid;   /* lease.c */
    int lease_running;
} srv_t;

#endif
