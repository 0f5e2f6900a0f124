/* tconn.c - one connection per thread (see tconn.h). */
#include "tconn.h"

#include <stddef.h>

static void unlist_and_close(tconn *c)
{
    tconn_set *s = c->set;
    pthread_mutex_lock(&s->mu);
    if (c->prev)
        c->prev->next = c->next;
    else
        s->head = c->next;
    if (c->next)
        c->next->prev = c->prev;
    pthread_mutex_unlock(&s->mu);
    s->close(c);
}

/* the thread-local key's destructor: the thread exits */
static void thread_gone(void *p)
{
    if (p)
        unlist_and_close(p);
}

/* 0 once the set's key exists, -1 when it cannot be made. */
static int make_key(tconn_set *s)
{
    if (atomic_load_explicit(&s->key_made, memory_order_acquire))
        return 0;
    pthread_mutex_lock(&s->mu);
    int ok = atomic_load_explicit(&s->key_made, memory_order_relaxed) ||
             pthread_key_create(&s->key, thread_gone) == 0;
    if (ok)
        atomic_store_explicit(&s->key_made, 1, memory_order_release);
    pthread_mutex_unlock(&s->mu);
    return ok ? 0 : -1;
}

tconn *tconn_mine(tconn_set *s) { return make_key(s) ? NULL : pthread_getspecific(s->key); }

int tconn_adopt(tconn_set *s, tconn *c)
{
    if (make_key(s))
        return -1;
    c->set = s;
    c->prev = NULL;
    pthread_mutex_lock(&s->mu);
    c->next = s->head;
    if (s->head)
        s->head->prev = c;
    s->head = c;
    pthread_mutex_unlock(&s->mu);
    pthread_setspecific(s->key, c);
    return 0;
}

void tconn_close_all(tconn_set *s)
{
    if (tconn_mine(s))
        pthread_setspecific(s->key, NULL);
    for (;;) {
        pthread_mutex_lock(&s->mu);
        tconn *c = s->head;
        pthread_mutex_unlock(&s->mu);
        if (!c)
            break;
        unlist_and_close(c);
    }
}
