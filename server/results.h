/* results.h - a finished job's files: the optimized BVH (binary form,
 * bvh_io.h) and the PNG images, under results/ named <job id>.bvh, .png,
 * .heat.png. Each is written to tmp/, fsynced, renamed into place; the
 * caller fsyncs the directory (results_sync) before committing the row
 * that says the file exists. So a committed `done` job always has its files,
 * whatever moment a kill -9 hits. */
#ifndef BVHOPTD_RESULTS_H
#define BVHOPTD_RESULTS_H

#include <stddef.h>

#include "bvh.h"
#include "db.h"
#include "image.h"
#include "srv.h"

enum { RES_BVH = 0, RES_PNG, RES_HEAT };

/* Path of a result file of job id (a valid id). 0 or -1. */
int results_path(const srv_t *s, const char *id, int kind, char *buf, size_t len);

int results_write_bvh(srv_t *s, const char *id, const bvh_t *t, const double offset[3],
                      char *err, size_t errlen);
int results_write_png(srv_t *s, const char *id, int kind, const image_rgb *img, char *err,
                      size_t errlen);
/* fsync of results/; 0 or -1. */
int results_sync(srv_t *s);
void results_unlink(srv_t *s, const char *id);

/* Removes result files whose row does not claim them (crash leftovers). */
void results_gc(srv_t *s, db_conn *c);

#endif
