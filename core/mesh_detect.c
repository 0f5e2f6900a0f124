/* mesh_detect.c - guessing a mesh file's format from its content, and naming
 * what a file is when it is no mesh at all (for error messages). */
#include <string.h>

#include "mesh.h"
#include "mesh_internal.h"

static int det_prefix(const unsigned char *d, size_t len, const char *s)
{
    size_t n = strlen(s);
    return len >= n && memcmp(d, s, n) == 0;
}

static int det_space(unsigned char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

static uint32_t det_le32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

/* Binary STL: 80-byte header, u32 count, 50 bytes per triangle, nothing else. */
static int det_binary_stl(const unsigned char *d, size_t len)
{
    if (len < 84 + 50)
        return 0;
    uint64_t n = det_le32(d + 80);
    return (uint64_t)len - 84 == 50 * n;
}

/* An OFF keyword: [ST][C][N][4][n]OFF followed by whitespace or the end. */
static int det_off_word(const unsigned char *d, size_t len)
{
    size_t i = 0;
    if (i + 1 < len && d[i] == 'S' && d[i + 1] == 'T')
        i += 2;
    if (i < len && d[i] == 'C')
        i++;
    if (i < len && d[i] == 'N')
        i++;
    if (i < len && d[i] == '4')
        i++;
    if (i < len && d[i] == 'n')
        i++;
    if (len - i < 3 || memcmp(d + i, "OFF", 3) != 0)
        return 0;
    i += 3;
    return i == len || det_space(d[i]);
}

/* An OBJ statement keyword at d, followed by whitespace. */
static int det_obj_word(const unsigned char *d, size_t len)
{
    static const char *const kw[] = {"v", "vt", "vn", "vp", "f", "l", "p", "g", "o", "s",
                                     "usemtl", "mtllib", "usemap", "maplib", "cstype", "deg",
                                     "curv", "curv2", "surf", "mg", "bevel", "c_interp",
                                     "d_interp", "lod", "shadow_obj", "trace_obj", NULL};
    size_t n = 0;
    while (n < len && n < 16 && !det_space(d[n]))
        n++;
    if (n == len || !det_space(d[n]))
        return 0;
    for (int i = 0; kw[i]; i++)
        if (strlen(kw[i]) == n && memcmp(d, kw[i], n) == 0)
            return 1;
    return 0;
}

mesh_format mesh_detect(const void *data, size_t len)
{
    const unsigned char *d = data;
    if (!d || len == 0)
        return MESH_FMT_AUTO;
    if (det_prefix(d, len, "ply\n") || det_prefix(d, len, "ply\r\n"))
        return MESH_FMT_PLY;
    if (det_binary_stl(d, len))
        return MESH_FMT_STL;
    size_t i = 0;
    if (det_prefix(d, len, "\xEF\xBB\xBF"))
        i = 3; /* UTF-8 byte-order mark */
    /* Look at the first statements of the text: comments and blank lines are
     * skipped (within the first 64 KiB). */
    size_t limit = len < 65536 ? len : 65536;
    while (i < limit) {
        while (i < limit && det_space(d[i]))
            i++;
        if (i >= limit)
            break;
        if (d[i] == '#') {
            while (i < limit && d[i] != '\n')
                i++;
            continue;
        }
        const unsigned char *s = d + i;
        size_t rest = len - i;
        if (rest >= 6 && memcmp(s, "solid", 5) == 0 && det_space(s[5]))
            return MESH_FMT_STL;
        if (det_off_word(s, rest))
            return MESH_FMT_OFF;
        if (det_obj_word(s, rest))
            return MESH_FMT_OBJ;
        return MESH_FMT_AUTO;
    }
    return MESH_FMT_AUTO;
}

const char *mesh_detect_describe(const void *data, size_t len)
{
    const unsigned char *d = data;
    if (len == 0)
        return "empty file";
    if (det_prefix(d, len, "\x89PNG\r\n\x1a\n"))
        return "a PNG image";
    if (det_prefix(d, len, "\xFF\xD8\xFF"))
        return "a JPEG image";
    if (det_prefix(d, len, "PK\x03\x04"))
        return "a zip archive";
    if (det_prefix(d, len, "\x1f\x8b"))
        return "gzip-compressed data";
    if (det_prefix(d, len, "\xFE\xFF") || det_prefix(d, len, "\xFF\xFE"))
        return "UTF-16 text (convert it to UTF-8)";
    if (len >= 2 && ((d[0] == 0 && d[1] != 0) || (d[0] != 0 && d[1] == 0)))
        return "looks like UTF-16 text without a byte-order mark (convert it to UTF-8)";
    size_t n = len < 4096 ? len : 4096, bin = 0;
    for (size_t i = 0; i < n; i++)
        if (d[i] < 0x09 || (d[i] > 0x0d && d[i] < 0x20) || d[i] == 0x7f)
            bin++;
    if (bin)
        return "binary data of an unknown kind";
    return "text that is not OBJ, PLY, STL or OFF";
}
