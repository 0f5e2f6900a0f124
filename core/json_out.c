/* json_out.c - the streaming JSON writer of json_out.h, with a fast shortest
 * round-trip printer for floats. */
#include "json_out.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void flush(json_out *j)
{
    if (j->used && !j->error && j->fn(j->ctx, j->buf, j->used) != 0)
        j->error = 1;
    j->used = 0;
}

static void put(json_out *j, const char *s, size_t n)
{
    if (j->error)
        return;
    if (n > sizeof j->buf - j->used) {
        flush(j);
        if (n > sizeof j->buf) {
            if (j->fn(j->ctx, s, n) != 0)
                j->error = 1;
            return;
        }
    }
    memcpy(j->buf + j->used, s, n);
    j->used += n;
}

static inline void putc1(json_out *j, char c)
{
    if (j->used == sizeof j->buf)
        flush(j);
    j->buf[j->used++] = c;
}

static void newline(json_out *j)
{
    if (!j->pretty)
        return;
    putc1(j, '\n');
    for (int i = 0; i < j->depth; i++)
        put(j, "  ", 2);
}

/* Emits the separator that goes before a value or a key at this level. */
static inline void before_value(json_out *j)
{
    if (j->after_key) {
        j->after_key = 0;
        return;
    }
    if (j->depth > 0) {
        if (!j->first[j->depth])
            putc1(j, ',');
        j->first[j->depth] = 0;
        newline(j);
    }
}

void json_init(json_out *j, bvh_write_fn fn, void *ctx, int pretty)
{
    memset(j, 0, sizeof *j);
    j->fn = fn;
    j->ctx = ctx;
    j->pretty = pretty;
}

static void nest_open(json_out *j, char c)
{
    before_value(j);
    putc1(j, c);
    if (j->depth + 1 < JSON_MAX_DEPTH) {
        j->depth++;
        j->first[j->depth] = 1;
    } else {
        j->error = 1; /* nesting deeper than any document this project writes */
    }
}

static void nest_close(json_out *j, char c)
{
    int empty = j->first[j->depth];
    if (j->depth > 0)
        j->depth--;
    if (!empty)
        newline(j);
    putc1(j, c);
}

void json_obj_begin(json_out *j) { nest_open(j, '{'); }
void json_obj_end(json_out *j) { nest_close(j, '}'); }
void json_arr_begin(json_out *j) { nest_open(j, '['); }
void json_arr_end(json_out *j) { nest_close(j, ']'); }

static void put_escaped(json_out *j, const char *s)
{
    size_t n = 0;
    while ((unsigned char)s[n] >= 0x20 && s[n] != '"' && s[n] != '\\')
        n++;
    if (s[n] == 0) { /* nothing to escape (the usual case): one copy */
        putc1(j, '"');
        put(j, s, n);
        putc1(j, '"');
        return;
    }
    putc1(j, '"');
    for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
        unsigned char c = *p;
        if (c == '"' || c == '\\') {
            putc1(j, '\\');
            putc1(j, (char)c);
        } else if (c < 0x20) {
            char tmp[8];
            switch (c) {
            case '\n': put(j, "\\n", 2); break;
            case '\t': put(j, "\\t", 2); break;
            case '\r': put(j, "\\r", 2); break;
            default:
                snprintf(tmp, sizeof tmp, "\\u%04x", c);
                put(j, tmp, 6);
            }
        } else {
            putc1(j, (char)c);
        }
    }
    putc1(j, '"');
}

void json_key(json_out *j, const char *key)
{
    before_value(j);
    put_escaped(j, key);
    putc1(j, ':');
    if (j->pretty)
        putc1(j, ' ');
    j->after_key = 1;
}

void json_str(json_out *j, const char *s)
{
    before_value(j);
    put_escaped(j, s ? s : "");
}

void json_num(json_out *j, double v)
{
    char tmp[40];
    before_value(j);
    if (!isfinite(v)) {
        put(j, "null", 4);
        return;
    }
    if (v == floor(v) && fabs(v) < 1e15) {
        int n = snprintf(tmp, sizeof tmp, "%.0f", v);
        put(j, tmp, (size_t)n);
        return;
    }
    int n = 0;
    if (fabs(v) < DBL_MIN) {
        /* Subnormals carry fewer than 53 bits, so far fewer than 15 digits
         * may suffice (5e-324): search for the shortest. */
        for (int p = 1; p <= 17; p++) {
            n = snprintf(tmp, sizeof tmp, "%.*g", p, v);
            if (strtod(tmp, NULL) == v)
                break;
        }
        put(j, tmp, (size_t)n);
        return;
    }
    n = snprintf(tmp, sizeof tmp, "%.15g", v);
    if (strtod(tmp, NULL) != v)
        n = snprintf(tmp, sizeof tmp, "%.16g", v);
    if (strtod(tmp, NULL) != v)
        n = snprintf(tmp, sizeof tmp, "%.17g", v);
    put(j, tmp, (size_t)n);
}

static const double pow10_tab[] = {
    1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14,
    1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22, 1e23, 1e24, 1e25, 1e26, 1e27, 1e28, 1e29,
    1e30, 1e31, 1e32, 1e33, 1e34, 1e35, 1e36, 1e37, 1e38, 1e39, 1e40, 1e41, 1e42, 1e43, 1e44,
    1e45, 1e46, 1e47, 1e48, 1e49, 1e50, 1e51, 1e52, 1e53, 1e54, 1e55, 1e56, 1e57, 1e58, 1e59};

/* Shortest digits of an integer float in [2^24, 1e19), decided exactly, ties
 * included (round-half-even gives a tie to f when its mantissa is even).
 * h2lo/h2hi are the doubled half gaps below/above (integers here). */
static uint64_t float_digits_int(uint64_t F, uint64_t h2lo, uint64_t h2hi, int even)
{
    uint64_t best = F;
    for (uint64_t pw = 10; pw <= F; pw *= 10) {
        uint64_t c_lo = F / pw * pw, c_hi = c_lo + pw;
        uint64_t dl2 = 2 * (F - c_lo), dh2 = 2 * (c_hi - F);
        int okl = c_lo > 0 && (dl2 < h2lo || (dl2 == h2lo && even));
        int okh = dh2 < h2hi || (dh2 == h2hi && even);
        if (!okl && !okh)
            break;
        best = (okl && (!okh || dl2 <= dh2)) ? c_lo : c_hi;
    }
    return best;
}

/* The 8 decimal digits of v < 1e8 as ASCII bytes, the most significant in
 * the lowest byte (so storing it little-endian writes them in order). SIMD
 * within a register: split into two 4-digit lanes of 32 bits, each into two
 * 2-digit lanes of 16 bits, each into two 1-digit bytes; the constants are
 * exact quotients in those ranges: (x * 5243) >> 19 == x / 100 for
 * x < 10000, (x * 103) >> 10 == x / 10 for x < 100 (checked exhaustively). */
static inline uint64_t digits8(uint32_t v)
{
    uint64_t x = (uint64_t)(v / 10000) | (uint64_t)(v % 10000) << 32;
    uint64_t hund = ((x * 5243) >> 19) & (0x7Full | 0x7Full << 32);
    uint64_t y = hund | (x - 100 * hund) << 16;
    uint64_t tens = ((y * 103) >> 10) & 0x000F000F000F000Full;
    return (tens | (y - 10 * tens) << 8) + 0x3030303030303030ull;
}

/* Stores v's bytes at p, least significant first (gcc and clang merge the
 * byte stores into one). */
static inline void store_le64(char *p, uint64_t v)
{
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
    memcpy(p, &v, 8);
#else
    for (int i = 0; i < 8; i++)
        p[i] = (char)(unsigned char)(v >> (8 * i));
#endif
}

/* Shortest decimal that reads back (strtof, round to nearest) as the same
 * float. Hand-written because snprintf dominates the time of serializing a
 * large tree. `out` must have room for 32 bytes (at most 18 are used).
 *
 * The float's rounding interval (half the gap to each neighbour; a quarter
 * below a power of two) is exact in double. The value and the interval are
 * scaled by 10^(8-e10) so the value has nine digits before the point, then
 * taken to 64-bit fixed point (32 fraction bits); scaling and rounding err by
 * less than 4e-7 in these units (a few roundings of 2^-53 at < 1e9), below
 * the margin of 1e-6 taken off the interval, whose half-widths are >= 1.49.
 * Dropping k digits leaves q = floor(value / 10^k) and a remainder dl; the
 * candidates q and q + 1 (times 10^k) are tested against the shrunken
 * interval, and the largest k that fits wins (the closer candidate when both
 * do). Nine digits (k = 0) always fit: the decimal spacing, 1e-8 relative, is
 * below half a float gap, 2^-25. A candidate exactly on the interval's edge
 * is refused even where round-half-even would accept it (the output is then
 * a digit longer than necessary, never wrong); integers in [2^24, 1e19),
 * where such ties are common, take an exact path that handles them. */
static size_t format_float(float f, char *out)
{
    char *p = out;
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    if (u >> 31)
        *p++ = '-';
    u &= 0x7fffffffu;
    if (u == 0) {
        *p++ = '0';
        return (size_t)(p - out);
    }
    double d = (double)fabsf(f);

    /* Half gaps below (hlo) and above (hhi), exact as doubles. */
    uint32_t bexp = u >> 23, mant = u & 0x7fffffu;
    int ue = bexp ? (int)bexp - 150 : -149; /* the float's gap is 2^ue */
    uint64_t hbits = (uint64_t)(ue - 1 + 1023) << 52;
    double hhi;
    memcpy(&hhi, &hbits, sizeof hhi);
    double hlo = (mant == 0 && bexp > 1) ? hhi * 0.5 : hhi;

    uint64_t best;
    int exp_last; /* the value printed is best * 10^exp_last */
    if (d >= 16777216.0 && d < 1e19) {
        best = float_digits_int((uint64_t)d, (uint64_t)(2 * hlo), (uint64_t)(2 * hhi),
                                (mant & 1) == 0);
        exp_last = 0;
    } else {
        /* e10 = floor(log10 d), estimated from the binary exponent (the
         * estimate is the true value or one less). */
        int t = ((int)bexp - 127) * 78913; /* 78913 / 2^18 ~ log10(2) */
        if (bexp == 0)
            t = -127 * 78913 - 1; /* subnormal: refined below */
        int e10 = t >= 0 ? t >> 18 : -((-t + 262143) >> 18);
        double scaled = 0, slo = 0, shi = 0;
        for (int pass = 0; pass < 20; pass++) {
            int s = 8 - e10;
            double m = pow10_tab[s >= 0 ? s : -s];
            if (s >= 0) {
                scaled = d * m;
                slo = hlo * m;
                shi = hhi * m;
            } else {
                scaled = d / m;
                slo = hlo / m;
                shi = hhi / m;
            }
            if (scaled >= 1e9)
                e10++;
            else if (scaled < 1e8 && bexp == 0)
                e10--; /* subnormals start from a high guess and walk down */
            else
                break;
        }
        const double fx = 4294967296.0; /* 2^32 */
        uint32_t ip = (uint32_t)(int32_t)scaled;
        int64_t frac = (int64_t)((scaled - ip) * fx);
        int64_t lo_w = (int64_t)((slo - 1e-6) * fx), hi_w = (int64_t)((shi - 1e-6) * fx);
        uint32_t cand = ip + (frac >= (int64_t)1 << 31);
        int kbest = 0;
/* One trial of dropping k digits (pw = 10^k is a constant, so / and % become
 * multiplications); branch-free, since which way it goes is unpredictable.
 * `brk` decides what a miss does. */
#define FLOAT_TRY(k, pw, brk)                                                                      \
    do {                                                                                           \
        uint32_t q_ = ip / (pw), r_ = ip % (pw);                                                   \
        int64_t dl_ = ((int64_t)r_ << 32) + frac, dh_ = ((int64_t)(pw) << 32) - dl_;               \
        int okl_ = (q_ > 0) & (dl_ < lo_w), okh_ = dh_ < hi_w;                                     \
        uint32_t c_ = q_ + (uint32_t)!(okl_ & (!okh_ | (dl_ <= dh_)));                             \
        int ok_ = okl_ | okh_;                                                                     \
        brk;                                                                                       \
        uint32_t m_ = 0u - (uint32_t)ok_; /* all ones when it fits */                              \
        cand = (c_ & m_) | (cand & ~m_);                                                           \
        kbest = ok_ ? (k) : kbest;                                                                 \
    } while (0)
        FLOAT_TRY(1, 10u, (void)0);
        FLOAT_TRY(2, 100u, (void)0);
        FLOAT_TRY(3, 1000u, (void)0);
        if (kbest == 3) { /* rare: a short number; go on until a miss */
            FLOAT_TRY(4, 10000u, if (!ok_) goto tried);
            FLOAT_TRY(5, 100000u, if (!ok_) goto tried);
            FLOAT_TRY(6, 1000000u, if (!ok_) goto tried);
            FLOAT_TRY(7, 10000000u, if (!ok_) goto tried);
            FLOAT_TRY(8, 100000000u, if (!ok_) goto tried);
        }
    tried:
#undef FLOAT_TRY
        best = cand;
        exp_last = e10 - 8 + kbest;
    }

    /* best * 10^exp_last: strip trailing zeros (then best < 1e9: a float
     * never needs more than nine digits), then lay out the digits. The
     * digit string is built in two registers (lo: digits 1-8, hi: digit 9)
     * and only stored, never reloaded, to spare store-to-load stalls. */
    while (best % 10 == 0) {
        best /= 10;
        exp_last++;
    }
    uint32_t v = (uint32_t)best;
    int nd = 1 + (v >= 10) + (v >= 100) + (v >= 1000) + (v >= 10000) + (v >= 100000) +
             (v >= 1000000) + (v >= 10000000) + (v >= 100000000);
    uint64_t lo, hi, w = digits8(nd == 9 ? v % 100000000 : v);
    if (nd == 9) {
        lo = (uint64_t)('0' + v / 100000000) | w << 8;
        hi = w >> 56;
    } else {
        lo = w >> (8 * (8 - nd)); /* drop the leading zeros */
        hi = 0;
    }
    int e = exp_last + nd - 1; /* exponent of the first digit */
    if (e >= 0 && e < 9 && e + 1 - nd <= 2) {
        if (nd <= e + 1) { /* an integer: digits, then up to two zeros */
            store_le64(p, lo);
            store_le64(p + 8, hi);
            p[nd] = '0';
            p[nd + 1] = '0';
            p += e + 1;
        } else { /* the point after k = e + 1 digits, 1 <= k <= 8 */
            int k = e + 1;
            if (k == 8) {
                store_le64(p, lo);
                store_le64(p + 8, '.' | hi << 8);
            } else {
                uint64_t mask = (1ull << (8 * k)) - 1;
                store_le64(p, (lo & mask) | (uint64_t)'.' << (8 * k) | (lo & ~mask) << 8);
                store_le64(p + 8, lo >> 56 | hi << 8);
            }
            p += nd + 1;
        }
    } else if (e < 0 && e >= -5) { /* 0.000ddd */
        store_le64(p, 0x303030303030ull << 16 | (uint64_t)'.' << 8 | '0'); /* "0.000000" */
        p += 1 - e;
        store_le64(p, lo);
        store_le64(p + 8, hi);
        p += nd;
    } else { /* d.ddde-x */
        store_le64(p, (lo & 0xff) | (uint64_t)'.' << 8 | (lo >> 8) << 16);
        store_le64(p + 8, lo >> 56 | hi << 8);
        p += nd > 1 ? nd + 1 : 1;
        *p++ = 'e';
        if (e < 0) {
            *p++ = '-';
            e = -e;
        }
        if (e >= 10)
            *p++ = (char)('0' + e / 10);
        *p++ = (char)('0' + e % 10);
    }
    return (size_t)(p - out);
}

void json_float(json_out *j, float v)
{
    before_value(j);
    if (!isfinite(v)) {
        put(j, "null", 4);
        return;
    }
    if (j->error)
        return;
    if (sizeof j->buf - j->used < 32) /* the longest form is 17 bytes */
        flush(j);
    j->used += format_float(v, j->buf + j->used);
}

void json_int(json_out *j, int64_t v)
{
    char tmp[24];
    before_value(j);
    int n = snprintf(tmp, sizeof tmp, "%lld", (long long)v);
    put(j, tmp, (size_t)n);
}

void json_uint(json_out *j, uint64_t v)
{
    char tmp[24], *p = tmp + sizeof tmp;
    before_value(j);
    do {
        *--p = (char)('0' + v % 10);
        v /= 10;
    } while (v);
    put(j, p, (size_t)(tmp + sizeof tmp - p));
}

void json_bool(json_out *j, int v)
{
    before_value(j);
    if (v)
        put(j, "true", 4);
    else
        put(j, "false", 5);
}

void json_null(json_out *j)
{
    before_value(j);
    put(j, "null", 4);
}

int json_finish(json_out *j)
{
    if (j->pretty && j->depth == 0)
        putc1(j, '\n');
    flush(j);
    return j->error;
}
