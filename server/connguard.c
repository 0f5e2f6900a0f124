/* connguard.c - header deadline, body rate and idle eviction for HTTP
 * connections (see connguard.h). */
#include "connguard.h"

#include <pthread.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <time.h>

#include "util.h"

enum { PH_WAIT = 0, PH_BODY, PH_ANSWERED };

typedef struct conn_rec {
    struct conn_rec *prev, *next;
    int fd;
    int phase;        /* PH_* */
    int shut;         /* shutdown() already called */
    double since;     /* start of the phase (util_mono) */
    double win_start; /* body: start of the current rate window */
    uint64_t win_bytes;
} conn_rec;

struct connguard {
    pthread_mutex_t mu;
    pthread_cond_t cv;
    pthread_t reaper;
    int stop;
    double timeout;
    unsigned max_conns, evict_at;
    conn_rec *head, *tail;
    unsigned open;
    uint64_t n_header, n_body, n_evicted;
    unsigned evicted_unlogged; /* evictions since the last log line */
};

static void shut_locked(conn_rec *r)
{
    if (r->shut || r->fd < 0)
        return;
    r->shut = 1;
    shutdown(r->fd, SHUT_RDWR);
}

/* The connection that has waited for a request the longest, not yet shut. */
static conn_rec *oldest_waiting(connguard *g, const conn_rec *except)
{
    conn_rec *best = NULL;
    for (conn_rec *r = g->head; r; r = r->next)
        if (r != except && r->phase == PH_WAIT && !r->shut && (!best || r->since < best->since))
            best = r;
    return best;
}

static void *reaper_main(void *arg)
{
    connguard *g = arg;
    pthread_mutex_lock(&g->mu);
    while (!g->stop) {
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        long ns = ts.tv_nsec + (long)(GUARD_TICK_S * 1e9);
        ts.tv_sec += ns / 1000000000L;
        ts.tv_nsec = ns % 1000000000L;
        pthread_cond_timedwait(&g->cv, &g->mu, &ts);
        if (g->stop)
            break;
        double now = util_mono();
        unsigned nh = 0, nb = 0;
        for (conn_rec *r = g->head; r; r = r->next) {
            if (r->shut)
                continue;
            if (r->phase == PH_WAIT && now - r->since > g->timeout) {
                shut_locked(r);
                g->n_header++;
                nh++;
            } else if (r->phase == PH_BODY && now - r->win_start > g->timeout) {
                if ((double)r->win_bytes < GUARD_MIN_BODY_RATE * (now - r->win_start)) {
                    shut_locked(r);
                    g->n_body++;
                    nb++;
                } else {
                    r->win_start = now;
                    r->win_bytes = 0;
                }
            }
        }
        unsigned ne = g->evicted_unlogged, open = g->open;
        g->evicted_unlogged = 0;
        if (nh || nb || ne) {
            pthread_mutex_unlock(&g->mu);
            if (ne)
                util_log("http: near the connection limit (%u open, limit %u): closed %u "
                         "connection(s) that waited longest for a request",
                         open, g->max_conns, ne);
            if (nh)
                util_log("http: closed %u connection(s) that sent no complete request "
                         "headers within %.0f s",
                         nh, g->timeout);
            if (nb)
                util_log("http: closed %u connection(s) sending a request body slower than "
                         "%.0f bytes/s",
                         nb, GUARD_MIN_BODY_RATE);
            pthread_mutex_lock(&g->mu);
        }
    }
    pthread_mutex_unlock(&g->mu);
    return NULL;
}

connguard *connguard_start(unsigned timeout_s, unsigned max_conns)
{
    connguard *g = calloc(1, sizeof *g);
    if (!g)
        return NULL;
    g->timeout = timeout_s;
    g->max_conns = max_conns;
    unsigned reserve = max_conns / 8 ? max_conns / 8 : 1;
    g->evict_at = max_conns > reserve ? max_conns - reserve : 1;
    pthread_mutex_init(&g->mu, NULL);
    pthread_cond_init(&g->cv, NULL);
    if (pthread_create(&g->reaper, NULL, reaper_main, g)) {
        pthread_cond_destroy(&g->cv);
        pthread_mutex_destroy(&g->mu);
        free(g);
        return NULL;
    }
    return g;
}

void connguard_stop(connguard *g)
{
    if (!g)
        return;
    pthread_mutex_lock(&g->mu);
    g->stop = 1;
    pthread_cond_signal(&g->cv);
    pthread_mutex_unlock(&g->mu);
    pthread_join(g->reaper, NULL);
    while (g->head) { /* only if libmicrohttpd did not notify every close */
        conn_rec *r = g->head;
        g->head = r->next;
        free(r);
    }
    pthread_cond_destroy(&g->cv);
    pthread_mutex_destroy(&g->mu);
    free(g);
}

void connguard_notify(void *cls, struct MHD_Connection *c, void **socket_context,
                      enum MHD_ConnectionNotificationCode code)
{
    connguard *g = cls;
    if (code == MHD_CONNECTION_NOTIFY_STARTED) {
        conn_rec *r = calloc(1, sizeof *r);
        if (!r)
            return; /* untracked: only libmicrohttpd's own limits apply to it */
        const union MHD_ConnectionInfo *ci =
            MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD);
        r->fd = ci ? ci->connect_fd : -1;
        r->phase = PH_WAIT;
        r->since = util_mono();
        pthread_mutex_lock(&g->mu);
        r->prev = g->tail;
        if (g->tail)
            g->tail->next = r;
        else
            g->head = r;
        g->tail = r;
        g->open++;
        if (g->open > g->evict_at) {
            conn_rec *old = oldest_waiting(g, r);
            if (old) {
                shut_locked(old);
                g->n_evicted++;
                g->evicted_unlogged++; /* logged by the reaper, once per tick */
            }
        }
        pthread_mutex_unlock(&g->mu);
        *socket_context = r;
        return;
    }
    conn_rec *r = *socket_context;
    if (code != MHD_CONNECTION_NOTIFY_CLOSED || !r)
        return;
    *socket_context = NULL;
    pthread_mutex_lock(&g->mu);
    if (r->prev)
        r->prev->next = r->next;
    else
        g->head = r->next;
    if (r->next)
        r->next->prev = r->prev;
    else
        g->tail = r->prev;
    g->open--;
    pthread_mutex_unlock(&g->mu);
    free(r);
}

static conn_rec *rec_of(struct MHD_Connection *c)
{
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(c, MHD_CONNECTION_INFO_SOCKET_CONTEXT);
    return ci ? ci->socket_context : NULL;
}

static void set_phase(connguard *g, struct MHD_Connection *c, int phase)
{
    conn_rec *r = g ? rec_of(c) : NULL;
    if (!r)
        return;
    pthread_mutex_lock(&g->mu);
    r->phase = phase;
    r->since = r->win_start = util_mono();
    r->win_bytes = 0;
    pthread_mutex_unlock(&g->mu);
}

void connguard_request_begin(connguard *g, struct MHD_Connection *c)
{
    set_phase(g, c, PH_BODY);
}

void connguard_body(connguard *g, struct MHD_Connection *c, size_t n)
{
    conn_rec *r = g ? rec_of(c) : NULL;
    if (!r)
        return;
    pthread_mutex_lock(&g->mu);
    r->win_bytes += n;
    pthread_mutex_unlock(&g->mu);
}

void connguard_answered(connguard *g, struct MHD_Connection *c)
{
    set_phase(g, c, PH_ANSWERED);
}

void connguard_request_end(connguard *g, struct MHD_Connection *c)
{
    set_phase(g, c, PH_WAIT);
}

void connguard_get_stats(connguard *g, connguard_stats *st)
{
    pthread_mutex_lock(&g->mu);
    st->header_deadline = g->n_header;
    st->slow_body = g->n_body;
    st->evicted = g->n_evicted;
    st->open = g->open;
    pthread_mutex_unlock(&g->mu);
}
