/* fuzz_parse_num.c - libFuzzer harness: the loaders' number parser pn_double
 * against strtod (see fuzz_check.h). */
#include "fuzz_harness.h"

FZ_HARNESS("fuzz_parse_num", fz_parse_num(data, size, why, sizeof why))
