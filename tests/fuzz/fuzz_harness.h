/* fuzz_harness.h - the libFuzzer entry point around one fuzz_check.h check:
 * a failed check prints what was wrong and aborts, which libFuzzer reports
 * as a crash (and saves the input). */
#ifndef FUZZ_HARNESS_H
#define FUZZ_HARNESS_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "fuzz_check.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* Defines LLVMFuzzerTestOneInput running `check` (an fz_* call over data,
 * size, why, sizeof why). */
#define FZ_HARNESS(name, check)                                                                   \
    int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)                                  \
    {                                                                                             \
        char why[1024] = "";                                                                      \
        if (check) {                                                                              \
            fprintf(stderr, "%s: check failed: %s\n", name, why);                                 \
            abort();                                                                              \
        }                                                                                         \
        return 0;                                                                                 \
    }

#endif
