/* fuzz_off.c - libFuzzer harness: mesh_load_memory with MESH_FMT_OFF (see fuzz_check.h). */
#include "fuzz_harness.h"

FZ_HARNESS("fuzz_off", fz_mesh(data, size, MESH_FMT_OFF, why, sizeof why))
