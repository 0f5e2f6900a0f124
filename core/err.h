/* err.h - the error convention shared by every module.
 *
 * Functions that can fail return 0 on success and a non-zero BVH_E* code on
 * failure, after writing a one-line, human-readable message into the caller's
 * buffer (err, errlen). The buffer may be NULL. Messages name what went wrong
 * and where ("line 812: vertex coordinate is NaN", "byte 84: truncated"). */
#ifndef BVH_ERR_H
#define BVH_ERR_H

#include <stddef.h>

enum {
    BVH_OK = 0,
    BVH_EINVAL = 1,   /* bad argument or malformed input */
    BVH_ENOMEM = 2,   /* allocation failed */
    BVH_EIO = 3,      /* read/write failure */
    BVH_ELIMIT = 4,   /* input exceeds a configured or hard limit */
    BVH_ECANCEL = 5   /* cancelled by the caller */
};

/* Writes a printf-style message into err (if non-NULL) and returns code. */
int bvh_seterr(char *err, size_t errlen, int code, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

#endif
