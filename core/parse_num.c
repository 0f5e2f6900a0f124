/* parse_num.c - the slow path of the number parser (see parse_num.h): tokens
 * the fast path cannot round exactly are normalised into a short
 * NUL-terminated copy and converted by strtod. */
#include "parse_num.h"

#include <math.h>
#include <stdlib.h>

/* Matches word (lower case) at p, case-insensitively; returns its length or 0. */
static int pn_word(const char *p, const char *word)
{
    int i = 0;
    for (; word[i]; i++)
        if ((p[i] | 0x20) != word[i])
            return 0;
    return i;
}

/* More significant digits than any double needs to be rounded correctly
 * (an exact halfway point between two doubles has at most 767). */
#define PN_MAX_SIG 780

const char *pn_double_slow(const char *p, double *out)
{
    int neg = 0;
    if (*p == '-') {
        neg = 1;
        p++;
    } else if (*p == '+') {
        p++;
    }
    if ((*p | 0x20) == 'n' || (*p | 0x20) == 'i') {
        int n;
        if ((n = pn_word(p, "nan")) != 0) {
            *out = neg ? -NAN : NAN;
            return p + n;
        }
        if ((n = pn_word(p, "infinity")) != 0 || (n = pn_word(p, "inf")) != 0) {
            *out = neg ? -INFINITY : INFINITY;
            return p + n;
        }
        return 0;
    }
    /* value = sig (as an integer) * 10^dexp */
    char buf[PN_MAX_SIG + 32];
    int nsig = 0, sticky = 0, ndig = 0;
    long long dexp = 0;
    while (pn_isdigit(*p)) {
        ndig++;
        if (nsig == 0 && *p == '0') {
            /* leading zero: no effect */
        } else if (nsig < PN_MAX_SIG) {
            buf[1 + nsig++] = *p;
        } else {
            dexp++;
            sticky |= *p != '0';
        }
        p++;
    }
    if (*p == '.') {
        p++;
        while (pn_isdigit(*p)) {
            ndig++;
            if (nsig == 0 && *p == '0') {
                dexp--;
            } else if (nsig < PN_MAX_SIG) {
                buf[1 + nsig++] = *p;
                dexp--;
            } else {
                sticky |= *p != '0';
            }
            p++;
        }
    }
    if (ndig == 0)
        return 0;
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
            return 0;
        long long x = 0;
        while (pn_isdigit(*q)) {
            if (x < 1000000)
                x = x * 10 + (*q - '0');
            q++;
        }
        dexp += eneg ? -x : x;
        p = q;
    }
    if (nsig == 0) {
        *out = neg ? -0.0 : 0.0;
        return p;
    }
    if (sticky) { /* keeps the rounding direction of the dropped tail */
        buf[1 + nsig++] = '1';
        dexp--;
    }
    if (dexp > 9999999)
        dexp = 9999999;
    if (dexp < -9999999)
        dexp = -9999999;
    buf[0] = neg ? '-' : '+';
    int k = 1 + nsig;
    buf[k++] = 'e';
    if (dexp < 0) {
        buf[k++] = '-';
        dexp = -dexp;
    }
    char tmp[16];
    int nt = 0;
    do {
        tmp[nt++] = (char)('0' + dexp % 10);
        dexp /= 10;
    } while (dexp);
    while (nt)
        buf[k++] = tmp[--nt];
    buf[k] = 0;
    char *end;
    double v = strtod(buf, &end);
    if (end != buf + k)
        return 0; /* cannot happen in the "C" locale */
    *out = v;
    return p;
}
