/* meshfmt.c - mesh format from Content-Type / file name (see meshfmt.h). */
#include "meshfmt.h"

#include <ctype.h>
#include <string.h>
#include <strings.h>

void meshfmt_media_type(const char *ctype, char *buf, size_t len)
{
    size_t n = 0;
    if (ctype) {
        while (*ctype == ' ' || *ctype == '\t')
            ctype++;
        for (; ctype[n] && ctype[n] != ';' && ctype[n] != ' ' && ctype[n] != '\t' && n + 1 < len;
             n++)
            buf[n] = (char)tolower((unsigned char)ctype[n]);
    }
    buf[n] = 0;
}

static const struct {
    const char *type;
    mesh_format fmt;
} TYPES[] = {
    {"", MESH_FMT_AUTO},
    {"application/octet-stream", MESH_FMT_AUTO},
    {"application/x-www-form-urlencoded", MESH_FMT_AUTO}, /* curl --data-binary's default */
    {"text/plain", MESH_FMT_AUTO},
    {"model/obj", MESH_FMT_OBJ},
    {"text/x-obj", MESH_FMT_OBJ},
    {"application/x-tgif", MESH_FMT_OBJ},
    {"model/stl", MESH_FMT_STL},
    {"model/x.stl-ascii", MESH_FMT_STL},
    {"model/x.stl-binary", MESH_FMT_STL},
    {"application/sla", MESH_FMT_STL},
    {"application/vnd.ms-pki.stl", MESH_FMT_STL},
    {"application/ply", MESH_FMT_PLY},
    {"model/ply", MESH_FMT_PLY},
    {"text/x-ply", MESH_FMT_PLY},
    {"model/off", MESH_FMT_OFF},
    {"application/off", MESH_FMT_OFF},
    {"text/x-off", MESH_FMT_OFF},
};

int meshfmt_from_ctype(const char *ctype, mesh_format *out)
{
    char mt[128];
    meshfmt_media_type(ctype, mt, sizeof mt);
    for (size_t i = 0; i < sizeof TYPES / sizeof TYPES[0]; i++)
        if (!strcmp(mt, TYPES[i].type)) {
            *out = TYPES[i].fmt;
            return 1;
        }
    return 0;
}

int meshfmt_from_filename(const char *name, mesh_format *out)
{
    const char *dot = name ? strrchr(name, '.') : NULL;
    if (!dot)
        return 0;
    static const struct {
        const char *ext;
        mesh_format fmt;
    } EXT[] = {{".obj", MESH_FMT_OBJ}, {".ply", MESH_FMT_PLY}, {".stl", MESH_FMT_STL},
               {".off", MESH_FMT_OFF}};
    for (size_t i = 0; i < sizeof EXT / sizeof EXT[0]; i++)
        if (!strcasecmp(dot, EXT[i].ext)) {
            *out = EXT[i].fmt;
            return 1;
        }
    return 0;
}
