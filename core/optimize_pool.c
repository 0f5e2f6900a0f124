/* optimize_pool.c - the optimizer's thread pool: started once per run
 * (opt_run), reused by every parallel phase of every batch, joined at the end.
 * The caller is thread 0 and works too; a phase returns when every thread has
 * finished it. Threads block on a condition variable between phases (no
 * spinning: the machines are shared). */
#include <pthread.h>
#include <stdlib.h>

#include "optimize_internal.h"

typedef struct pool_thread {
    struct opt_pool *pool;
    uint32_t tid;
} pool_thread;

struct opt_pool {
    pthread_mutex_t mu;
    pthread_cond_t go, done;
    uint32_t n;           /* threads, the caller included */
    pthread_t *th;
    pool_thread *arg;
    uint64_t gen;         /* phase counter: a new value starts a phase */
    uint32_t pending;     /* pool threads still in the current phase */
    int quit;
    void (*fn)(void *, uint32_t);
    void *fnarg;
};

static void *pool_main(void *a)
{
    pool_thread *pt = a;
    opt_pool *p = pt->pool;
    uint64_t seen = 0;
    pthread_mutex_lock(&p->mu);
    for (;;) {
        while (p->gen == seen && !p->quit)
            pthread_cond_wait(&p->go, &p->mu);
        if (p->quit)
            break;
        seen = p->gen;
        void (*fn)(void *, uint32_t) = p->fn;
        void *arg = p->fnarg;
        pthread_mutex_unlock(&p->mu);
        fn(arg, pt->tid);
        pthread_mutex_lock(&p->mu);
        if (--p->pending == 0)
            pthread_cond_signal(&p->done);
    }
    pthread_mutex_unlock(&p->mu);
    return NULL;
}

uint32_t opt_pool_start(opt_pool **out, uint32_t n)
{
    *out = NULL;
    if (n < 2)
        return 1;
    opt_pool *p = calloc(1, sizeof *p);
    if (!p)
        return 1;
    p->th = calloc(n, sizeof *p->th);
    p->arg = calloc(n, sizeof *p->arg);
    if (!p->th || !p->arg || pthread_mutex_init(&p->mu, NULL)) {
        free(p->th);
        free(p->arg);
        free(p);
        return 1;
    }
    pthread_cond_init(&p->go, NULL);
    pthread_cond_init(&p->done, NULL);
    p->n = 1;
    for (uint32_t i = 1; i < n; i++) {
        p->arg[i] = (pool_thread){p, i};
        if (pthread_create(&p->th[i], NULL, pool_main, &p->arg[i]))
            break; /* fewer threads: results do not depend on their number */
        p->n++;
    }
    if (p->n < 2) {
        opt_pool_stop(p);
        return 1;
    }
    *out = p;
    return p->n;
}

void opt_pool_run(opt_pool *p, void (*fn)(void *arg, uint32_t tid), void *arg)
{
    pthread_mutex_lock(&p->mu);
    p->fn = fn;
    p->fnarg = arg;
    p->pending = p->n - 1;
    p->gen++;
    pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);
    fn(arg, 0);
    pthread_mutex_lock(&p->mu);
    while (p->pending)
        pthread_cond_wait(&p->done, &p->mu);
    pthread_mutex_unlock(&p->mu);
}

void opt_pool_stop(opt_pool *p)
{
    if (!p)
        return;
    pthread_mutex_lock(&p->mu);
    p->quit = 1;
    pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);
    for (uint32_t i = 1; i < p->n; i++)
        pthread_join(p->th[i], NULL);
    pthread_cond_destroy(&p->go);
    pthread_cond_destroy(&p->done);
    pthread_mutex_destroy(&p->mu);
    free(p->th);
    free(p->arg);
    free(p);
}
