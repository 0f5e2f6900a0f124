/* test_opt_util.h - what the optimizer tests (tests/test_optimize*.c) share:
 * the thread count of the current case's runs and BOTH(fn), which makes a
 * case run once per thread count. */
#ifndef TEST_OPT_UTIL_H
#define TEST_OPT_UTIL_H

#include <stdint.h>

/* threads of the runs of the current case (each file's quiet() reads it) */
static uint32_t g_threads = 1;

/* Defines fn_t1 and fn_t2: fn run with g_threads 1, and with 2 (then back to 1). */
#define BOTH(fn)                                                                                   \
    static void fn##_t1(void)                                                                      \
    {                                                                                              \
        g_threads = 1;                                                                             \
        fn();                                                                                      \
    }                                                                                              \
    static void fn##_t2(void)                                                                      \
    {                                                                                              \
        g_threads = 2;                                                                             \
        fn();                                                                                      \
        g_threads = 1;                                                                             \
    }

#endif
