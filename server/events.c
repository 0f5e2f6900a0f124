/* events.c - the registry of open event streams and its ticker (events.h). */
#include "events.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <time.h>

struct ev_stream {
    ev_stream *next;
    events_hub *hub;
    struct MHD_Connection *conn;
    int parked;      /* under hub->mu */
    atomic_int dead; /* set by events_close; the ticker frees the node */
};

struct events_hub {
    pthread_mutex_t mu;
    pthread_cond_t cv;
    pthread_t ticker;
    int started;
    int stopping; /* under mu */
    int quit;     /* under mu: the ticker exits */
    double tick_s;
    unsigned max;
    atomic_uint open;
    ev_stream *head;
};

/* Unlinks and frees dead nodes; resumes parked ones. Under h->mu. */
static void sweep_locked(events_hub *h, int resume)
{
    ev_stream **pp = &h->head;
    while (*pp) {
        ev_stream *st = *pp;
        if (atomic_load(&st->dead)) {
            *pp = st->next;
            free(st);
            continue;
        }
        if (resume && st->parked) {
            st->parked = 0;
            MHD_resume_connection(st->conn);
        }
        pp = &st->next;
    }
}

static void *ticker_main(void *arg)
{
    events_hub *h = arg;
    pthread_mutex_lock(&h->mu);
    while (!h->quit) {
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        long ns = ts.tv_nsec + (long)(h->tick_s * 1e9);
        ts.tv_sec += ns / 1000000000L;
        ts.tv_nsec = ns % 1000000000L;
        pthread_cond_timedwait(&h->cv, &h->mu, &ts);
        if (!h->quit)
            sweep_locked(h, 1);
    }
    pthread_mutex_unlock(&h->mu);
    return NULL;
}

events_hub *events_start(unsigned max_streams, double tick_s)
{
    events_hub *h = calloc(1, sizeof *h);
    if (!h)
        return NULL;
    pthread_mutex_init(&h->mu, NULL);
    pthread_cond_init(&h->cv, NULL);
    h->tick_s = tick_s;
    h->max = max_streams;
    atomic_init(&h->open, 0);
    if (pthread_create(&h->ticker, NULL, ticker_main, h)) {
        pthread_mutex_destroy(&h->mu);
        pthread_cond_destroy(&h->cv);
        free(h);
        return NULL;
    }
    h->started = 1;
    return h;
}

void events_stop(events_hub *h)
{
    if (!h)
        return;
    pthread_mutex_lock(&h->mu);
    h->stopping = 1;
    sweep_locked(h, 1);
    pthread_mutex_unlock(&h->mu);
    for (int i = 0; i < 200 && atomic_load(&h->open); i++) {
        struct timespec ts = {0, 10 * 1000 * 1000};
        nanosleep(&ts, NULL);
    }
    pthread_mutex_lock(&h->mu);
    h->quit = 1;
    pthread_cond_signal(&h->cv);
    pthread_mutex_unlock(&h->mu);
    if (h->started)
        pthread_join(h->ticker, NULL);
    h->started = 0;
}

void events_free(events_hub *h)
{
    if (!h)
        return;
    while (h->head) {
        ev_stream *st = h->head;
        h->head = st->next;
        free(st);
    }
    pthread_mutex_destroy(&h->mu);
    pthread_cond_destroy(&h->cv);
    free(h);
}

ev_stream *events_open(events_hub *h, struct MHD_Connection *c, int *full)
{
    *full = 0;
    pthread_mutex_lock(&h->mu);
    if (h->stopping || atomic_load(&h->open) >= h->max) {
        *full = !h->stopping;
        pthread_mutex_unlock(&h->mu);
        return NULL;
    }
    ev_stream *st = calloc(1, sizeof *st);
    if (st) {
        st->hub = h;
        st->conn = c;
        atomic_init(&st->dead, 0);
        st->next = h->head;
        h->head = st;
        atomic_fetch_add(&h->open, 1);
    }
    pthread_mutex_unlock(&h->mu);
    return st;
}

void events_close(ev_stream *st)
{
    events_hub *h = st->hub;
    atomic_store(&st->dead, 1);
    atomic_fetch_sub(&h->open, 1);
}

int events_park(ev_stream *st)
{
    events_hub *h = st->hub;
    pthread_mutex_lock(&h->mu);
    int stop = h->stopping;
    if (!stop) {
        st->parked = 1;
        MHD_suspend_connection(st->conn);
    }
    pthread_mutex_unlock(&h->mu);
    return stop ? -1 : 0;
}

int events_stopping(const ev_stream *st)
{
    events_hub *h = st->hub;
    pthread_mutex_lock(&h->mu);
    int stop = h->stopping;
    pthread_mutex_unlock(&h->mu);
    return stop;
}

unsigned events_count(events_hub *h)
{
    return h ? atomic_load(&h->open) : 0;
}
