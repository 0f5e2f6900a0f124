/* parse_num.h - fast decimal number parsing for the text mesh loaders.
 *
 * Why hand-written: calling strtod once per number is the bottleneck of a text
 * mesh loader (it is locale-aware, NUL-terminated and several times slower
 * than the rest of the OBJ parser together). The fast path here gathers the
 * digits into a 64-bit integer mantissa m and a decimal exponent e; when
 * m <= 2^53 and |e| <= 22 both m and 10^|e| are exact doubles, so one IEEE
 * multiplication or division gives the correctly rounded result (Clinger's
 * fast path). Everything else (long mantissas, large exponents, nan/inf) goes
 * to pn_double_slow, which hands a small NUL-terminated copy of the token to
 * strtod.
 *
 * Digit runs are converted 8 bytes at a time (SWAR: one unaligned load, a
 * mask for the leading digits, three multiply-and-mask steps), which avoids
 * the per-digit loop and its mispredicted exit.
 *
 * Termination contract: the text at p must be followed, inside the buffer, by
 * a byte that cannot continue a number and then by at least PN_PAD more
 * readable bytes - the loaders guarantee a '\n' at the end of every line and
 * padding after the last one (mesh_text) - so no function here needs an end
 * pointer. Bytes after the terminator may be loaded but never decide the
 * result. */
#ifndef BVH_PARSE_NUM_H
#define BVH_PARSE_NUM_H

#include <stdint.h>
#include <string.h>

#define PN_PAD 8

/* Accepted syntax: [+-] (digits [. [digits]] | . digits) [(e|E) [+-] digits],
 * and [+-] nan | inf | infinity (any case). Returns the first byte after the
 * number, or NULL if no number starts at p. The caller checks that the byte
 * returned is a separator (so "3.1+e2" is rejected there). */
const char *pn_double_slow(const char *p, double *out);

static inline int pn_isdigit(char c) { return (unsigned)(c - '0') < 10u; }

/* The 8 bytes at p as a little-endian integer (byte 0 lowest). */
static inline uint64_t pn_load8(const char *p)
{
    uint64_t x;
    memcpy(&x, p, 8);
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
    x = __builtin_bswap64(x);
#endif
    return x;
}

/* How many of the 8 bytes in x (from byte 0) are decimal digits before the
 * first non-digit; 8 if all are. */
static inline int pn_ndigits8(uint64_t x)
{
    uint64_t a = x ^ 0x3030303030303030ull; /* digits -> 0..9 */
    uint64_t f = (((a & 0x7f7f7f7f7f7f7f7full) + 0x7676767676767676ull) | a) &
                 0x8080808080808080ull; /* high bit set where a >= 10 */
    if (!f)
        return 8;
#if defined(__GNUC__)
    return __builtin_ctzll(f) >> 3;
#else
    int n = 0;
    while (!(f & 0x80))
        f >>= 8, n++;
    return n;
#endif
}

/* The value of the first n (1..8) digit bytes of x. */
static inline uint64_t pn_digits8(uint64_t x, int n)
{
    x <<= 8 * (8 - n); /* drop the bytes after the digits; zeros lead */
    x &= 0x0f0f0f0f0f0f0f0full;
    x = (x * 10 + (x >> 8)) & 0x00ff00ff00ff00ffull;
    x = (x * 100 + (x >> 16)) & 0x0000ffff0000ffffull;
    x = (x * 10000 + (x >> 32)) & 0xffffffffull;
    return x;
}

/* Reads the digit run at *pp into *m (m = m * 10^k + digits; wraps if more
 * than 19 digits in all, which the caller detects by the count). Returns the
 * number of digits k. */
static inline long pn_digit_run(const char **pp, uint64_t *m)
{
    static const uint64_t p10u[9] = {1, 10, 100, 1000, 10000, 100000, 1000000, 10000000,
                                     100000000};
    const char *p = *pp;
    uint64_t x = pn_load8(p);
    int n = pn_ndigits8(x);
    if (n == 0)
        return 0;
    if (n < 8) {
        *m = *m * p10u[n] + pn_digits8(x, n);
        *pp = p + n;
        return n;
    }
    uint64_t v = *m * p10u[8] + pn_digits8(x, 8);
    const char *q = p + 8;
    while (pn_isdigit(*q))
        v = v * 10u + (uint64_t)(*q++ - '0');
    *m = v;
    *pp = q;
    return (long)(q - p);
}

#if defined(__GNUC__)
__attribute__((always_inline))
#endif
static inline const char *pn_double(const char *p, double *out)
{
    static const double p10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                   1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                   1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
    const char *s = p;
    int neg = 0;
    if (*p == '-') {
        neg = 1;
        p++;
    } else if (*p == '+') {
        p++;
    }
    uint64_t m = 0;
    long nd = pn_digit_run(&p, &m), nfrac = 0;
    if (*p == '.') {
        p++;
        nfrac = pn_digit_run(&p, &m);
        nd += nfrac;
    }
    if (nd == 0 || nd > 19)
        return pn_double_slow(s, out); /* nan/inf, junk, or too many digits */
    long e = -nfrac;
    if ((*p | 0x20) == 'e') {
        const char *q = p + 1;
        int eneg = 0;
        if (*q == '-') {
            eneg = 1;
            q++;
        } else if (*q == '+') {
            q++;
        }
        if (!pn_isdigit(*q))
            return 0; /* "1e", "1e+": malformed */
        long x = 0;
        while (pn_isdigit(*q)) {
            if (x < 100000)
                x = x * 10 + (*q - '0');
            q++;
        }
        e += eneg ? -x : x;
        p = q;
    }
    if (m <= (1ull << 53) && e >= -22 && e <= 22) {
        double v = (double)m;
        v = e < 0 ? v / p10[-e] : v * p10[e];
        *out = neg ? -v : v;
        return p;
    }
    if (m == 0) {
        *out = neg ? -0.0 : 0.0;
        return p;
    }
    return pn_double_slow(s, out);
}

/* Optional sign and decimal digits into *out, saturating at +-2^62 (so an
 * absurd index is still reported as out of range). NULL if no digit. */
static inline const char *pn_int(const char *p, int64_t *out)
{
    int neg = 0;
    if (*p == '-') {
        neg = 1;
        p++;
    } else if (*p == '+') {
        p++;
    }
    if (!pn_isdigit(*p))
        return 0;
    int64_t v = 0;
    while (pn_isdigit(*p)) {
        if (v < ((int64_t)1 << 58))
            v = v * 10 + (*p - '0');
        else
            v = (int64_t)1 << 62;
        p++;
    }
    *out = neg ? -v : v;
    return p;
}

#endif
