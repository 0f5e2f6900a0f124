/* params.h - the job parameters as data: the rows of params_table.h with
 * their JSON path, CLI option, type, field, range, default, enum names and
 * help, and the operations every front end derives from them (defaults and
 * checks are job_params_default / job_params_check in job.h).
 *
 * Enum names: JSON (the API) takes them exactly as listed, the CLI in any
 * case (param_enum_parse's any_case). Numbers: UINT rows are integers in
 * [lo, hi]; NUM rows finite doubles in the range, open where the flags say. */
#ifndef BVH_PARAMS_H
#define BVH_PARAMS_H

#include <stddef.h>
#include <stdint.h>

#include "job.h"
#include "json_out.h"
#include "params_table.h"
#include "service_limits.h"

typedef enum param_type { PT_OBJECT, PT_UINT, PT_NUM, PT_BOOL, PT_ENUM, PT_VEC3 } param_type;

enum {
    PF_LO_OPEN = 1,   /* lo itself is out of range */
    PF_HI_OPEN = 2,   /* hi itself is out of range */
    PF_OMIT_ZERO = 4, /* 0 means "none": a request leaves it out (the daemon applies its cap) */
    PF_SWITCH = 8     /* bool CLI option without a value (given = true); else on|off */
};
#define PF_SEP(c) ((unsigned)(unsigned char)(c) << 8) /* CLI parts separator, see the table */
#define PF_SEP_OF(flags) ((char)(((flags) >> 8) & 0xff))

typedef enum param_id {
    PARAM_NONE = 0,
#define PARAM_ID_P_(id, ...) PARAM_##id,
#define PARAM_ID_O_(id, ...) PARAM_##id,
    JOB_PARAM_TABLE(PARAM_ID_P_, PARAM_ID_O_)
#undef PARAM_ID_P_
#undef PARAM_ID_O_
    PARAM_COUNT
} param_id;

typedef struct param_def {
    param_id id;
    const char *path;             /* dotted JSON path */
    param_type type;
    size_t offset, size;          /* the field in job_params (PT_OBJECT: none, size 0) */
    double lo, hi, def;
    unsigned flags;
    long sets;                    /* offset of the int set to 1 when given, or -1 */
    const char *(*names)(int v);  /* enums: name of value v in [0, hi] */
    const char *cli, *meta, *help;
} param_def;

/* The row of id, or NULL for PARAM_NONE and ids out of range. */
const param_def *param_get(param_id id);
/* The last component of d's path ("window" for termination.converge.window). */
const char *param_name(const param_def *d);
/* The enclosing object's id (PARAM_NONE at the top level). */
param_id param_parent(const param_def *d);
/* The row with this path, or PARAM_NONE. */
param_id param_find(const char *path);

/* 1 when x is in d's range (finite, openness respected; UINT: also integral). */
int param_in_range(const param_def *d, double x);
/* d's range as text: "[1, 255]", "[0, 1)". */
void param_range_text(const param_def *d, char *buf, size_t len);
/* The enum value named s, or -1. any_case: compare case-insensitively. */
int param_enum_parse(const param_def *d, const char *s, int any_case);
/* d's names joined by sep ("median, sah_binned, sah_sweep"). */
void param_enum_list(const param_def *d, const char *sep, char *buf, size_t len);

/* Field access by row (the types must match d->type). */
uint64_t param_get_uint(const job_params *p, const param_def *d);
double param_get_num(const job_params *p, const param_def *d); /* UINT, NUM, BOOL, ENUM */
int param_get_int(const job_params *p, const param_def *d);    /* BOOL, ENUM */
const double *param_get_vec3(const job_params *p, const param_def *d);
void param_set_uint(job_params *p, const param_def *d, uint64_t v);
void param_set_num(job_params *p, const param_def *d, double v);
void param_set_int(job_params *p, const param_def *d, int v);
void param_set_vec3(job_params *p, const param_def *d, const double v[3]);

/* Applies the rows' `sets` flags for the rows in `given` (bit id; an object's
 * bit: it was present): each sets its flag to 1 unless the flag is a row
 * that is itself in `given` (collapse: false with collapse_leaf stays false). */
void param_apply_given(job_params *p, uint64_t given);
#define PARAM_BIT(id) (1ull << (id))

/* Writes p's parameters as members of the JSON object open in j, nested as
 * the paths say, in table order. Vec3 rows appear only when their flag is
 * set; an object whose presence flag is off is written as null. request:
 * leave out PF_OMIT_ZERO rows that are 0. */
void job_params_write_members(json_out *j, const job_params *p, int request);

#endif
