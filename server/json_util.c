/* json_util.c - strict JSON parsing on top of cJSON (see json_util.h). */
#include "json_util.h"

#include <pthread.h>
#include <stdio.h>
#include <string.h>

static pthread_mutex_t parse_mu = PTHREAD_MUTEX_INITIALIZER;

cJSON *json_parse(const char *text, size_t len, size_t *pos, int *line, int *col)
{
    const char *end = NULL;
    pthread_mutex_lock(&parse_mu);
    cJSON *root = cJSON_ParseWithLengthOpts(text, len, &end, 0);
    pthread_mutex_unlock(&parse_mu);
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

cJSON *json_parse_trusted(const char *text)
{
    pthread_mutex_lock(&parse_mu);
    cJSON *root = cJSON_Parse(text);
    pthread_mutex_unlock(&parse_mu);
    return root;
}
