/* test_params_schema.c - the parameter table (core/params_table.h) against
 * schema/job_request.schema.json: every row has a property at its path with
 * the row's type, range, default and enum names, and every property has a
 * row; the job states (core/service_limits.h) against schema/schema.sql's
 * CHECK and schema/job.schema.json's status enum. Run from the repository
 * root (make test does). */
#include <cJSON.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "params.h"
#include "testlib.h"

static char *slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    membuf b = {0};
    char chunk[4096];
    size_t n;
    while ((n = fread(chunk, 1, sizeof chunk, f)) > 0)
        membuf_append(&b, chunk, n);
    fclose(f);
    if (b.failed) {
        membuf_free(&b);
        return NULL;
    }
    return b.data;
}

static cJSON *load_json(const char *path)
{
    char *t = slurp(path);
    cJSON *j = t ? cJSON_Parse(t) : NULL;
    free(t);
    return j;
}

/* The schema node of a dotted path (through "properties"), or NULL. */
static const cJSON *node_at(const cJSON *root, const char *path)
{
    char buf[128];
    snprintf(buf, sizeof buf, "%s", path);
    const cJSON *n = root;
    for (char *tok = strtok(buf, "."); tok && n; tok = strtok(NULL, ".")) {
        const cJSON *props = cJSON_GetObjectItemCaseSensitive(n, "properties");
        n = cJSON_GetObjectItemCaseSensitive(props, tok);
    }
    return n;
}

/* 1 when the node's "type" is {want} or {want, null}. */
static int type_is(const cJSON *n, const char *want)
{
    const cJSON *t = cJSON_GetObjectItemCaseSensitive(n, "type");
    if (cJSON_IsString(t))
        return !strcmp(t->valuestring, want);
    int seen = 0;
    const cJSON *it;
    cJSON_ArrayForEach(it, t)
    {
        if (!cJSON_IsString(it))
            return 0;
        if (!strcmp(it->valuestring, want))
            seen = 1;
        else if (strcmp(it->valuestring, "null"))
            return 0;
    }
    return seen;
}

static int num_is(const cJSON *n, const char *key, double want)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(n, key);
    return cJSON_IsNumber(v) && v->valuedouble == want;
}

/* Range keywords match the row's lo / hi and openness, and no other is given. */
static int range_ok(const cJSON *n, const param_def *d, char *why, size_t len)
{
    const char *lo = d->flags & PF_LO_OPEN ? "exclusiveMinimum" : "minimum";
    const char *hi = d->flags & PF_HI_OPEN ? "exclusiveMaximum" : "maximum";
    const char *lo_other = d->flags & PF_LO_OPEN ? "minimum" : "exclusiveMinimum";
    const char *hi_other = d->flags & PF_HI_OPEN ? "maximum" : "exclusiveMaximum";
    if (!num_is(n, lo, d->lo) || !num_is(n, hi, d->hi) ||
        cJSON_GetObjectItemCaseSensitive(n, lo_other) ||
        cJSON_GetObjectItemCaseSensitive(n, hi_other)) {
        snprintf(why, len, "range: table %s %g, %s %g", lo, d->lo, hi, d->hi);
        return 0;
    }
    return 1;
}

static int default_ok(const cJSON *n, const param_def *d, char *why, size_t len)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(n, "default");
    int ok;
    switch (d->type) {
    case PT_ENUM:
        ok = cJSON_IsString(v) && !strcmp(v->valuestring, d->names((int)d->def));
        break;
    case PT_BOOL:
        ok = cJSON_IsBool(v) && cJSON_IsTrue(v) == (d->def != 0);
        break;
    case PT_VEC3:
    case PT_OBJECT:
        ok = v == NULL; /* no default value: the row has none */
        break;
    default:
        ok = cJSON_IsNumber(v) && v->valuedouble == d->def;
    }
    if (!ok)
        snprintf(why, len, "default: table %g", d->def);
    return ok;
}

static int enum_ok(const cJSON *n, const param_def *d, char *why, size_t len)
{
    const cJSON *e = cJSON_GetObjectItemCaseSensitive(n, "enum"), *it;
    int nstr = 0, nul = 0;
    cJSON_ArrayForEach(it, e)
    {
        if (cJSON_IsNull(it)) {
            nul++;
            continue;
        }
        if (!cJSON_IsString(it) || param_enum_parse(d, it->valuestring, 0) < 0) {
            snprintf(why, len, "enum: '%s' is not a table name",
                     cJSON_IsString(it) ? it->valuestring : "?");
            return 0;
        }
        nstr++;
    }
    if (nstr != (int)d->hi + 1 || nul != 1) {
        snprintf(why, len, "enum: %d names (+%d null), the table has %d", nstr, nul,
                 (int)d->hi + 1);
        return 0;
    }
    return 1;
}

static int row_ok(const cJSON *root, const param_def *d, char *why, size_t len)
{
    const cJSON *n = node_at(root, d->path);
    if (!n) {
        snprintf(why, len, "no such property");
        return 0;
    }
    switch (d->type) {
    case PT_OBJECT: {
        const cJSON *ap = cJSON_GetObjectItemCaseSensitive(n, "additionalProperties");
        if (!type_is(n, "object") || !cJSON_IsFalse(ap)) {
            snprintf(why, len, "not a closed object (or null)");
            return 0;
        }
        return default_ok(n, d, why, len);
    }
    case PT_UINT:
    case PT_NUM:
        if (!type_is(n, d->type == PT_UINT ? "integer" : "number")) {
            snprintf(why, len, "type is not %s", d->type == PT_UINT ? "integer" : "number");
            return 0;
        }
        return range_ok(n, d, why, len) && default_ok(n, d, why, len);
    case PT_BOOL:
        if (!type_is(n, "boolean")) {
            snprintf(why, len, "type is not boolean");
            return 0;
        }
        return default_ok(n, d, why, len);
    case PT_ENUM:
        return enum_ok(n, d, why, len) && default_ok(n, d, why, len);
    case PT_VEC3: {
        const cJSON *one = cJSON_GetObjectItemCaseSensitive(n, "oneOf");
        const cJSON *ref = cJSON_GetObjectItemCaseSensitive(cJSON_GetArrayItem(one, 0), "$ref");
        const cJSON *defs = cJSON_GetObjectItemCaseSensitive(root, "$defs");
        const cJSON *vec = cJSON_GetObjectItemCaseSensitive(defs, "vec3");
        const cJSON *items = cJSON_GetObjectItemCaseSensitive(vec, "items");
        if (!cJSON_IsString(ref) || strcmp(ref->valuestring, "#/$defs/vec3") ||
            !num_is(vec, "minItems", 3) || !num_is(vec, "maxItems", 3) ||
            !type_is(items, "number")) {
            snprintf(why, len, "not a vec3 (or null)");
            return 0;
        }
        return range_ok(items, d, why, len) && default_ok(n, d, why, len);
    }
    }
    return 0;
}

static void t_table_matches_schema(void)
{
    cJSON *root = load_json("schema/job_request.schema.json");
    CHECKF(root, "cannot read schema/job_request.schema.json (run from the repository root)");
    char why[160];
    for (int i = PARAM_NONE + 1; i < PARAM_COUNT; i++) {
        const param_def *d = param_get((param_id)i);
        int ok = row_ok(root, d, why, sizeof why);
        if (!ok)
            cJSON_Delete(root);
        CHECKF(ok, "%s: %s", d->path, why);
    }
    cJSON_Delete(root);
}

/* Every schema property (but mesh_id) is a row: walks the properties. */
static int properties_are_rows(const cJSON *n, const char *prefix, char *bad, size_t len)
{
    const cJSON *it;
    cJSON_ArrayForEach(it, cJSON_GetObjectItemCaseSensitive(n, "properties"))
    {
        char path[128];
        snprintf(path, sizeof path, "%s%s%s", prefix, prefix[0] ? "." : "", it->string);
        if (!strcmp(path, "mesh_id"))
            continue;
        param_id id = param_find(path);
        if (id == PARAM_NONE) {
            snprintf(bad, len, "%s", path);
            return 0;
        }
        if (param_get(id)->type == PT_OBJECT && !properties_are_rows(it, path, bad, len))
            return 0;
    }
    return 1;
}

static void t_schema_has_no_extra_fields(void)
{
    cJSON *root = load_json("schema/job_request.schema.json");
    CHECK(root);
    char bad[128] = "";
    int ok = properties_are_rows(root, "", bad, sizeof bad);
    cJSON_Delete(root);
    CHECKF(ok, "schema property %s has no table row", bad);
}

/* The table test must fail when the schema drifts: a schema with one default,
 * one range and one enum name changed is rejected row by row. */
static void t_drift_is_caught(void)
{
    cJSON *root = load_json("schema/job_request.schema.json");
    CHECK(root);
    char why[160];
    cJSON *batch = (cJSON *)node_at(root, "optimizer.batch");
    cJSON_SetNumberValue(cJSON_GetObjectItemCaseSensitive(batch, "default"), 0.02);
    int caught_default = !row_ok(root, param_get(PARAM_BATCH), why, sizeof why);
    cJSON *leaf = (cJSON *)node_at(root, "leaf_size");
    cJSON_SetNumberValue(cJSON_GetObjectItemCaseSensitive(leaf, "maximum"), 254);
    int caught_range = !row_ok(root, param_get(PARAM_LEAF_SIZE), why, sizeof why);
    cJSON *sel = cJSON_GetObjectItemCaseSensitive((cJSON *)node_at(root, "optimizer.selection"),
                                                  "enum");
    cJSON_ReplaceItemInArray(sel, 0, cJSON_CreateString("COMB"));
    int caught_enum = !row_ok(root, param_get(PARAM_SELECTION), why, sizeof why);
    cJSON_Delete(root);
    CHECK(caught_default && caught_range && caught_enum);
}

/* The states of schema.sql's CHECK (status IN (...)), in order. */
static int sql_states(const char *sql, char names[][24], int max)
{
    const char *p = strstr(sql, "status IN (");
    int n = 0;
    if (!p)
        return -1;
    for (p += 11; *p && *p != ')' && n < max;) {
        const char *q = strchr(p, '\'');
        if (!q)
            break;
        const char *e = strchr(q + 1, '\'');
        if (!e || strchr(p, ')') < q)
            break;
        snprintf(names[n++], 24, "%.*s", (int)(e - q - 1), q + 1);
        p = e + 1;
    }
    return n;
}

static void t_job_states_match_schemas(void)
{
    char *sql = slurp("schema/schema.sql");
    CHECKF(sql, "cannot read schema/schema.sql");
    char names[16][24];
    int n = sql_states(sql, names, 16);
    free(sql);
    CHECKF(n == JOB_STATE_COUNT, "schema.sql lists %d states, service_limits.h %d", n,
           JOB_STATE_COUNT);
    for (int i = 0; i < n; i++)
        CHECKF(!strcmp(names[i], job_state_name(i)), "state %d: sql '%s', header '%s'", i,
               names[i], job_state_name(i));
    cJSON *job = load_json("schema/job.schema.json");
    CHECK(job);
    const cJSON *e = cJSON_GetObjectItemCaseSensitive(node_at(job, "status"), "enum"), *it;
    int k = 0, ok = 1;
    cJSON_ArrayForEach(it, e) ok = ok && cJSON_IsString(it) && job_state_name(k) &&
                                   !strcmp(it->valuestring, job_state_name(k++));
    cJSON_Delete(job);
    CHECKF(ok && k == JOB_STATE_COUNT, "job.schema.json status enum differs");
}

static const test_case TESTS[] = {
    {"params_schema_rows", t_table_matches_schema},
    {"params_schema_no_extra_fields", t_schema_has_no_extra_fields},
    {"params_schema_drift_caught", t_drift_is_caught},
    {"params_schema_job_states", t_job_states_match_schemas},
    {NULL, NULL},
};

TEST_MAIN(TESTS)
