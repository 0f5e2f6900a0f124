/* remote_json.c - cJSON trees written as text with core/json_out.h, whose
 * numbers are the shortest form that reads back exactly (cJSON's printer
 * may drop the last bit of a double): job requests and --json output. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"
#include "json_out.h"
#include "remote.h"

static void walk(json_out *j, const cJSON *v)
{
    if (cJSON_IsObject(v)) {
        json_obj_begin(j);
        for (const cJSON *it = v->child; it; it = it->next) {
            json_key(j, it->string ? it->string : "");
            walk(j, it);
        }
        json_obj_end(j);
    } else if (cJSON_IsArray(v)) {
        json_arr_begin(j);
        for (const cJSON *it = v->child; it; it = it->next)
            walk(j, it);
        json_arr_end(j);
    } else if (cJSON_IsString(v)) {
        json_str(j, v->valuestring);
    } else if (cJSON_IsNumber(v)) {
        json_num(j, v->valuedouble);
    } else if (cJSON_IsBool(v)) {
        json_bool(j, cJSON_IsTrue(v));
    } else {
        json_null(j);
    }
}

/* Deeper trees than json_out supports are written by cJSON instead. */
static int depth_of(const cJSON *v)
{
    int d = 0;
    for (const cJSON *it = v ? v->child : NULL; it; it = it->next) {
        int c = depth_of(it);
        d = c > d ? c : d;
    }
    return (cJSON_IsObject(v) || cJSON_IsArray(v)) ? d + 1 : d;
}

static int file_fn(void *ctx, const void *data, size_t len)
{
    return fwrite(data, 1, len, (FILE *)ctx) == len ? 0 : -1;
}

char *remote_json_text(const cJSON *v, int pretty)
{
    if (depth_of(v) >= JSON_MAX_DEPTH)
        return pretty ? cJSON_Print(v) : cJSON_PrintUnformatted(v);
    membuf m = {0};
    json_out j;
    json_init(&j, membuf_write_fn, &m, pretty);
    walk(&j, v);
    if (json_finish(&j) || !m.data) {
        membuf_free(&m);
        return NULL;
    }
    return m.data; /* the caller frees it */
}

int remote_print_json(const cJSON *v)
{
    int bad;
    if (depth_of(v) >= JSON_MAX_DEPTH) {
        char *text = cJSON_Print(v);
        bad = !text || fputs(text, stdout) < 0 || fputc('\n', stdout) == EOF;
        free(text);
    } else {
        json_out j;
        json_init(&j, file_fn, stdout, 1);
        walk(&j, v);
        bad = json_finish(&j) != 0;
    }
    if (fflush(stdout) != 0)
        bad = 1;
    if (bad) {
        fprintf(stderr, "bvhopt: writing to stdout: %s\n", strerror(errno));
        return EXIT_SERVER;
    }
    return 0;
}
