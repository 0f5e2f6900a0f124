/* json_util.c - strict JSON parsing on top of cJSON (see json_util.h). */
#include "json_util.h"

#include <pthread.h>
#include <stdio.h>
#include <string.h>

#include "job_params.h"

static pthread_mutex_t parse_mu = PTHREAD_MUTEX_INITIALIZER;

/* What cJSON lets through but JSON (RFC 8259) does not, or the daemon must
 * not see: control characters outside strings other than the four
 * whitespace ones (cJSON skips every byte <= 32 as whitespace, so a NUL
 * between tokens was ignored), raw control characters inside strings, and
 * the escape \u0000 (cJSON would decode it into a NUL that ends the C
 * string, so "seed\u0000x" would be taken for the key "seed" and
 * "m_...\u0000junk" for a valid id). Returns the offset of the first such
 * byte, or -1. A single NUL terminating the buffer is allowed. */
static long strict_scan(const char *t, size_t len)
{
    int in_str = 0;
    if (len && t[len - 1] == 0)
        len--;
    for (size_t i = 0; i < len; i++) {
        unsigned char c = (unsigned char)t[i];
        if (!in_str) {
            if (c == '"')
                in_str = 1;
            else if (c < 0x20 && c != ' ' && c != '\t' && c != '\n' && c != '\r')
                return (long)i;
            continue;
        }
        if (c < 0x20)
            return (long)i;
        if (c == '"') {
            in_str = 0;
        } else if (c == '\\' && i + 1 < len) {
            if (t[i + 1] == 'u' && i + 5 < len && !memcmp(t + i + 2, "0000", 4))
                return (long)i;
            i++; /* the escaped character (the rest of \uXXXX is plain hex) */
        }
    }
    return -1;
}

cJSON *json_parse(const char *text, size_t len, size_t *pos, int *line, int *col)
{
    const char *end = NULL;
    long bad = strict_scan(text, len);
    cJSON *root = NULL;
    if (bad >= 0) {
        end = text + bad;
    } else {
        pthread_mutex_lock(&parse_mu);
        root = cJSON_ParseWithLengthOpts(text, len, &end, 0);
        pthread_mutex_unlock(&parse_mu);
    }
    if (root) {
        /* cJSON stops after the value; anything but whitespace after it is an error. */
        size_t off = (size_t)(end - text);
        while (off < len && (text[off] == ' ' || text[off] == '\t' || text[off] == '\n' ||
                             text[off] == '\r'))
            off++;
        if (off < len && !(text[off] == 0 && off + 1 == len)) {
            cJSON_Delete(root);
            root = NULL;
            end = text + off;
        } else {
            return root;
        }
    }
    size_t p = end && end >= text ? (size_t)(end - text) : 0;
    if (p > len)
        p = len;
    int ln = 1, c = 1;
    for (size_t i = 0; i < p; i++) {
        if (text[i] == '\n')
            ln++, c = 1;
        else
            c++;
    }
    *pos = p;
    *line = ln;
    *col = c;
    return NULL;
}

cJSON *json_parse_body(const char *text, size_t len, jp_error *e)
{
    size_t pos;
    int line, col;
    cJSON *root = json_parse(text, len, &pos, &line, &col);
    if (!root) {
        e->status = 400;
        snprintf(e->code, sizeof e->code, "invalid_json");
        e->position = (long)pos;
        e->line = line;
        e->col = col;
        snprintf(e->msg, sizeof e->msg, "malformed JSON at byte %zu (line %d, column %d)", pos,
                 line, col);
    }
    return root;
}

cJSON *json_parse_trusted(const char *text)
{
    pthread_mutex_lock(&parse_mu);
    cJSON *root = cJSON_Parse(text);
    pthread_mutex_unlock(&parse_mu);
    return root;
}
