/* remote_submit.h - uploading a mesh file and submitting a job for it: the
 * steps `submit` and `batch` share. */
#ifndef BVHOPT_REMOTE_SUBMIT_H
#define BVHOPT_REMOTE_SUBMIT_H

#include <cJSON.h>
#include <stddef.h>

#include "remote.h"

/* POST /v1/meshes (multipart, streamed from file; format NULL = from the
 * file name or content). On success *mesh is the server's mesh object
 * (caller deletes) and 0 is returned; else the exit status after a message
 * (a mesh the server rejects is EXIT_USAGE, an unreadable file too); the
 * message also goes to why (when not NULL). */
int remote_upload(remote *r, const char *file, const char *format, cJSON **mesh, char *why,
                  size_t whylen);

/* POST /v1/jobs with request (a remote_job_request without mesh_id) for
 * mesh_id. Notes on stderr which values the server lowered to its caps
 * (unless quiet). *job is the new job object (caller deletes); returns 0 or
 * the exit status after a message. */
int remote_submit(remote *r, const cJSON *request, const char *mesh_id, const char *label,
                  int quiet, cJSON **job);

#endif
