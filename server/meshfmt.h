/* meshfmt.h - which mesh format a request means: `?format=`, the body's or
 * part's Content-Type, the part's file name extension, or the content itself. */
#ifndef BVHOPTD_MESHFMT_H
#define BVHOPTD_MESHFMT_H

#include <stddef.h>

#include "mesh.h"

/* Maps a Content-Type (parameters ignored, case-insensitive) to a format:
 * returns 1 and sets *out (MESH_FMT_AUTO for generic types such as
 * application/octet-stream, text/plain, application/x-www-form-urlencoded or
 * none at all), or 0 for a type that is not a mesh (-> 415). */
int meshfmt_from_ctype(const char *ctype, mesh_format *out);

/* From a file name's extension (.obj .ply .stl .off): 1 and *out, else 0. */
int meshfmt_from_filename(const char *name, mesh_format *out);

/* The media type of a Content-Type header value, lowercased, without
 * parameters, into buf ("" when ctype is NULL). */
void meshfmt_media_type(const char *ctype, char *buf, size_t len);

#endif
