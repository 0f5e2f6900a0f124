/* fuzz_bvh_read.c - libFuzzer harness: bvh_read on either form (JSON or
 * binary, chosen by the first byte); accepted trees must validate and
 * round-trip (see fuzz_check.h). */
#include "fuzz_harness.h"

FZ_HARNESS("fuzz_bvh_read", fz_bvh(data, size, why, sizeof why))
