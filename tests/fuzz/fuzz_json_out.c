/* fuzz_json_out.c - libFuzzer harness: the streaming JSON writer (numbers
 * read back exactly and shortest, strings decode back, structure) - see
 * fuzz_check.h. */
#include "fuzz_harness.h"

FZ_HARNESS("fuzz_json_out", fz_json_out(data, size, why, sizeof why))
