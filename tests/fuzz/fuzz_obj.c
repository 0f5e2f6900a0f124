/* fuzz_obj.c - libFuzzer harness: mesh_load_memory with MESH_FMT_OBJ (see fuzz_check.h). */
#include "fuzz_harness.h"

FZ_HARNESS("fuzz_obj", fz_mesh(data, size, MESH_FMT_OBJ, why, sizeof why))
