/* fuzz_ply.c - libFuzzer harness: mesh_load_memory with MESH_FMT_PLY (see fuzz_check.h). */
#include "fuzz_harness.h"

FZ_HARNESS("fuzz_ply", fz_mesh(data, size, MESH_FMT_PLY, why, sizeof why))
