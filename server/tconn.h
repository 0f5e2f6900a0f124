/* tconn.h - one connection per thread, for db.c (SQLite) and pg.c (libpq).
 *
 * A connection struct starts with a tconn. tconn_adopt makes it the calling
 * thread's (thread-local, closed by the set's close function when the thread
 * exits) and lists it in the set, so that tconn_close_all can close those of
 * threads still alive at shutdown. */
#ifndef BVHOPTD_TCONN_H
#define BVHOPTD_TCONN_H

#include <pthread.h>
#include <stdatomic.h>

typedef struct tconn tconn;
typedef struct tconn_set tconn_set;

struct tconn {
    tconn_set *set;
    tconn *prev, *next;
};

struct tconn_set {
    void (*close)(tconn *c); /* closes and frees one connection */
    pthread_mutex_t mu;
    tconn *head;
    pthread_key_t key;
    atomic_int key_made;
};

/* A set's static initializer: static tconn_set set = TCONN_SET(close_fn); */
#define TCONN_SET(close_fn) {(close_fn), PTHREAD_MUTEX_INITIALIZER, NULL, 0, 0}

/* The calling thread's connection, NULL when it has none. */
tconn *tconn_mine(tconn_set *s);

/* Makes c (its tconn) the calling thread's connection and lists it. 0, or -1
 * when no thread-local key can be made (c is then not taken). */
int tconn_adopt(tconn_set *s, tconn *c);

/* Closes every listed connection (after all other threads stopped). */
void tconn_close_all(tconn_set *s);

#endif
