/* fuzz_mesh_auto.c - libFuzzer harness: mesh_load_memory with MESH_FMT_AUTO, i.e.
 * format detection followed by whichever loader it picks (see fuzz_check.h). */
#include "fuzz_harness.h"

FZ_HARNESS("fuzz_mesh_auto", fz_mesh(data, size, MESH_FMT_AUTO, why, sizeof why))
