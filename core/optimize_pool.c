/* optimize_pool.c - the optimizer's thread pool: started once per run
 * (opt_run), reused by every parallel phase of every batch, joined at the end.
 * The caller is thread 0 and works too. A phase's work is handed out through
 * counters, so whichever threads take part do all of it: a phase returns once
 * the caller has run out of work and every thread that joined has finished,
 * without waiting for one that has not woken up yet (a descheduled thread on
 * a busy machine). Between phases a thread first polls for up to POOL_SPIN_S
 * (phases follow each other within microseconds inside a batch, and a
 * blocked thread takes tens of microseconds to wake; less while its polls
 * keep running out, as on a busy machine, and again twice as long as a wait
 * that ended within POOL_SPIN_S after it blocked), then blocks on a
 * condition variable (the machines are shared: no long spinning).
 *
 * CPU accounting: each phase's thread CPU times give the phase's work (their
 * sum) and its span (their maximum); the caller's CPU outside phases plus the
 * spans is the run's critical path, what its wall time would be with a core
 * per thread and free synchronization (opt_result.span_seconds). */
#include <pthread.h>
#include <stdlib.h>
#include <time.h>

#include "optimize_internal.h"

#define POOL_SPIN_S 100e-6 /* seconds a thread polls at most before it blocks */
#define POOL_SPIN_MIN 2e-6 /* ... and at least */

typedef struct pool_thread {
    struct opt_pool *pool;
    uint32_t tid;
    uint64_t phase_gen;   /* the last phase it took part in */
    double phase_cpu;     /* its CPU seconds in that phase */
    double life_cpu;      /* CPU seconds over its life (set when it ends) */
    double spin;          /* seconds it polls for the next phase (see spin) */
} pool_thread;

struct opt_pool {
    pthread_mutex_t mu;
    pthread_cond_t go, done;
    uint32_t n;           /* threads, the caller included */
    pthread_t *th;
    pool_thread *arg;
    atomic_uint_fast64_t gen; /* phase counter: a new value starts a phase */
    /* the current phase: (gen << 32) | (closed << 31) | threads in it; a pool
     * thread joins only while the phase is open, so the caller never waits
     * for one that has not started (phases hand out work through counters,
     * so any subset of the threads does all of it) */
    atomic_uint_fast64_t state;
    int quit;
    void (*fn)(void *, uint32_t);
    void *fnarg;
    double span, caller_in; /* sum of phase maxima; the caller's CPU inside phases */
    double work;          /* sum of all threads' CPU inside phases */
    double spin;          /* seconds the caller polls for a phase's last thread */
};

#define ST_CLOSED (1ull << 31)
#define ST_COUNT 0x7FFFFFFFull

static inline void cpu_relax(void)
{
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
}

double opt_thread_cpu(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Polls *v until (value & mask) == want is false (want_eq 0) or true
 * (want_eq 1), or *budget seconds have passed; returns the last value read.
 * The budget adapts: halved when the poll ran out (the other thread is not
 * running: a busy machine, where polling only burns its time slice),
 * doubled when it succeeded, within POOL_SPIN_MIN .. POOL_SPIN_S; and after
 * a poll that ran out, spin_waited sets it from how long the wait lasted. */
static uint64_t spin(atomic_uint_fast64_t *v, uint64_t mask, uint64_t want, int want_eq,
                     double *budget)
{
    uint64_t x = atomic_load(v);
    double t0 = 0;
    for (unsigned i = 0; ((x & mask) == want) != want_eq; i++) {
        cpu_relax();
        if ((i & 63) == 63) { /* the clock now and then (a few ns a read) */
            double t = opt_now();
            if (t0 == 0) {
                t0 = t;
            } else if (t - t0 > *budget) {
                *budget = *budget / 2 > POOL_SPIN_MIN ? *budget / 2 : POOL_SPIN_MIN;
                return x;
            }
        }
        x = atomic_load(v);
    }
    *budget = *budget * 2 < POOL_SPIN_S ? *budget * 2 : POOL_SPIN_S;
    return x;
}

/* After a poll that ran out and a block: a wait that a poll of at most
 * POOL_SPIN_S would have seen end sets the budget to twice its length (on a
 * machine with a free core the waits between phases are short and regular,
 * and a blocked thread takes tens of microseconds to wake: without this, one
 * long wait, e.g. the caller's serial work between batches, leaves the
 * budget below the short waits, and every later one blocks); a longer wait
 * leaves it halved. */
static void spin_waited(double *budget, double waited)
{
    if (waited <= POOL_SPIN_S) {
        double b = 2 * waited;
        *budget = b < POOL_SPIN_MIN ? POOL_SPIN_MIN : b > POOL_SPIN_S ? POOL_SPIN_S : b;
    }
}

static void *pool_main(void *a)
{
    pool_thread *pt = a;
    opt_pool *p = pt->pool;
    uint64_t seen = 0;
    for (;;) {
        double ts = opt_now();
        spin(&p->gen, ~0ull, seen, 0, &pt->spin); /* until a new phase starts */
        pthread_mutex_lock(&p->mu);
        int blocked = atomic_load(&p->gen) == seen && !p->quit;
        while (atomic_load(&p->gen) == seen && !p->quit)
            pthread_cond_wait(&p->go, &p->mu);
        if (blocked)
            spin_waited(&pt->spin, opt_now() - ts);
        if (p->quit) {
            pthread_mutex_unlock(&p->mu);
            break;
        }
        seen = atomic_load(&p->gen);
        void (*fn)(void *, uint32_t) = p->fn;
        void *arg = p->fnarg;
        pthread_mutex_unlock(&p->mu);
        /* join the phase unless the caller closed it meanwhile */
        uint64_t st = atomic_load(&p->state);
        int joined = 0;
        while ((st >> 32) == (seen & 0xFFFFFFFFull) && !(st & ST_CLOSED))
            if (atomic_compare_exchange_weak(&p->state, &st, st + 1)) {
                joined = 1;
                break;
            }
        if (!joined)
            continue;
        double c0 = opt_thread_cpu();
        fn(arg, pt->tid);
        pt->phase_cpu = opt_thread_cpu() - c0;
        pt->phase_gen = seen;
        st = atomic_fetch_sub(&p->state, 1) - 1;
        if ((st & ST_CLOSED) && !(st & ST_COUNT)) { /* the last one the caller waits for */
            pthread_mutex_lock(&p->mu);
            pthread_cond_signal(&p->done);
            pthread_mutex_unlock(&p->mu);
        }
    }
    pt->life_cpu = opt_thread_cpu();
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
    atomic_init(&p->gen, 0);
    atomic_init(&p->state, 0);
    p->n = 1;
    p->spin = POOL_SPIN_S;
    for (uint32_t i = 1; i < n; i++) {
        p->arg[i] = (pool_thread){p, i, 0, 0, 0, POOL_SPIN_S};
        if (pthread_create(&p->th[i], NULL, pool_main, &p->arg[i]))
            break; /* fewer threads: the run reports how many it had */
        p->n++;
    }
    if (p->n < 2) {
        opt_pool_stop(p, NULL);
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
    uint64_t g = atomic_load(&p->gen) + 1;
    atomic_store(&p->state, (g & 0xFFFFFFFFull) << 32);
    atomic_store(&p->gen, g);
    pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);
    double c0 = opt_thread_cpu();
    fn(arg, 0);
    double mine = opt_thread_cpu() - c0;
    /* all work is handed out: close the phase, wait for those in it */
    double w0 = opt_now();
    uint64_t st = atomic_fetch_or(&p->state, ST_CLOSED) | ST_CLOSED;
    if (st & ST_COUNT)
        st = spin(&p->state, ST_COUNT, 0, 1, &p->spin); /* until the last one left */
    if (st & ST_COUNT) {
        pthread_mutex_lock(&p->mu);
        while (atomic_load(&p->state) & ST_COUNT)
            pthread_cond_wait(&p->done, &p->mu);
        pthread_mutex_unlock(&p->mu);
        spin_waited(&p->spin, opt_now() - w0);
    }
    double mx = mine, sum = mine;
    for (uint32_t i = 1; i < p->n; i++)
        if (p->arg[i].phase_gen == g) {
            sum += p->arg[i].phase_cpu;
            if (p->arg[i].phase_cpu > mx)
                mx = p->arg[i].phase_cpu;
        }
    p->span += mx;
    p->work += sum;
    p->caller_in += mine;
}

void opt_pool_stop(opt_pool *p, opt_pool_cpu *cpu)
{
    if (!p)
        return;
    pthread_mutex_lock(&p->mu);
    p->quit = 1;
    pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);
    double workers = 0;
    for (uint32_t i = 1; i < p->n; i++) {
        pthread_join(p->th[i], NULL);
        workers += p->arg[i].life_cpu;
    }
    if (cpu) {
        cpu->workers = workers;
        cpu->span = p->span;
        cpu->caller_in = p->caller_in;
        cpu->work = p->work;
    }
    pthread_cond_destroy(&p->go);
    pthread_cond_destroy(&p->done);
    pthread_mutex_destroy(&p->mu);
    free(p->th);
    free(p->arg);
    free(p);
}
