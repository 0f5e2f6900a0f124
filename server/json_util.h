/* json_util.h - strict JSON parsing on top of cJSON.
 *
 * Stricter than cJSON alone: control characters outside strings other than
 * space, tab, LF, CR, raw control characters inside strings and the escape
 * \u0000 are refused (a NUL would cut a key or id short in C).
 *
 * cJSON reports the error position through a global, so parsing is
 * serialized by a mutex here (bodies are small and capped, the lock is held
 * for microseconds). The parse fails on trailing garbage; NaN and Infinity
 * are not JSON and fail to parse; numbers that overflow to infinity (1e999)
 * are caught by the parameter checks (they must be finite). Duplicate object
 * keys are caught by the parameter parser (job_params.c), which sees every key. */
#ifndef BVHOPTD_JSON_UTIL_H
#define BVHOPTD_JSON_UTIL_H

#include <cJSON.h>
#include <stddef.h>

/* Parses len bytes. On failure returns NULL and sets *pos to the byte offset
 * of the error, *line / *col to its 1-based line and column. */
cJSON *json_parse(const char *text, size_t len, size_t *pos, int *line, int *col);

struct jp_error;
/* As json_parse for a request body: on failure returns NULL with *e (see
 * job_params.h) the 400 invalid_json error naming the byte, line and column. */
cJSON *json_parse_body(const char *text, size_t len, struct jp_error *e);

/* Parses stored JSON (the daemon's own output); NULL on failure. */
cJSON *json_parse_trusted(const char *text);

#endif
