/* fuzz_stl.c - libFuzzer harness: mesh_load_memory with MESH_FMT_STL (see fuzz_check.h). */
#include "fuzz_harness.h"

FZ_HARNESS("fuzz_stl", fz_mesh(data, size, MESH_FMT_STL, why, sizeof why))
