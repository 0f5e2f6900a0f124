/* util.h - small helpers of the daemon: clocks, log lines, opaque ids. */
#ifndef BVHOPTD_UTIL_H
#define BVHOPTD_UTIL_H

#include <stddef.h>
#include <stdint.h>

/* Monotonic seconds (for durations). */
double util_mono(void);

/* Wall-clock milliseconds since the Unix epoch (stored in the database). */
int64_t util_now_ms(void);

/* Formats ms since the epoch as "2025-01-02T03:04:05.678Z" (buf >= 32). */
void util_iso8601(int64_t ms, char *buf, size_t len);

/* One log line on stderr: "<iso time> <message>\n", written with one call so
 * lines from different threads never interleave. */
void util_log(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;

/* Ids are opaque random strings: a one-letter kind, '_', 20 characters of
 * lowercase base32 (100 random bits), i.e. the regex ^[mj]_[a-z2-7]{20}$. */
#define ID_LEN 22
#define ID_BUF (ID_LEN + 1)

/* Writes a new id of the given kind ('m' mesh, 'j' job); 0 or -1 when the
 * kernel's random source failed. */
int util_new_id(char kind, char out[ID_BUF]);

/* 1 if s is a well-formed id of that kind (the strict check above), else 0.
 * Every id taken from a request passes this before any other use. */
int util_id_valid(char kind, const char *s);

/* Writes all of buf to fd (retrying short writes); 0 or -1 with errno. */
int util_write_all(int fd, const void *buf, size_t len);

/* fsync()s the directory at path; 0 or -1. */
int util_fsync_dir(const char *path);

/* Replaces, in place, every byte that is not part of a well-formed UTF-8
 * sequence (RFC 3629: no overlong forms, no surrogates, nothing above
 * U+10FFFF) with '?'. Text taken from a request (a file name, an unknown key
 * or value echoed in an error) passes through it before it goes into a JSON
 * answer, which must be valid UTF-8. Returns s. */
char *util_utf8_clean(char *s);

/* Constant-time comparison of two byte strings: 1 if equal. The time depends
 * only on the length of `expected` (never on where they differ). */
int util_ct_equal(const char *given, size_t given_len, const char *expected, size_t expected_len);

#endif
