openapi: 3.1.0
info:
  title: bvhoptd - BVH optimization service
  version: "1.0"
  description: |
    Upload a triangle mesh, submit an optimization job (build a BVH, optimize it with
    insertion-based reinsertion or tree rotations, optionally collapse leaves and ray-trace
    the tree before and after), follow its progress, and fetch the cost history, the
    optimized BVH, render statistics and images.

    Conventions:
    - Bodies are JSON unless said otherwise; errors are `{"error": {"code", "message",
      "field"?}}` (error.schema.json) with the status listed per operation.
    - Ids are opaque random strings (`m_` + 20 base32 characters for meshes, `j_` for jobs,
      `b_` for batches);
      a malformed id is simply not found (404).
    - With `--token T` (or BVHOPT_TOKEN) every route but /healthz and the dashboard's static
      files (`/`, `/ui/{id}`: operations with `security: [{}]`) needs
      `Authorization: Bearer T` (401 otherwise; compared in constant time).
    - Every answer carries `Content-Security-Policy` (only the daemon's own scripts, styles,
      images and connections; no inline script, no eval, no framing),
      `X-Content-Type-Options: nosniff` and `Referrer-Policy: no-referrer`.
    - Unknown query parameters are rejected (400 unknown_parameter), and so is a parameter
      given twice (400 duplicate_parameter) or a known one without a value (`?limit`: 400
      invalid_parameter). Enum values are case-sensitive (`MEDIAN` is 422 invalid_value).
    - Request framing is strict (400 bad_request naming the header or `path`, with
      `Connection: close`): one Host (HTTP/1.1), at most one Content-Length, Transfer-Encoding
      only a single `chunked` and never with Content-Length, no whitespace before a colon, no
      NUL or control byte in the head. The path is routed as sent: `%2F` never separates
      segments. The HTTP layer's own refusals (413 Content-Length beyond 2^64, 414, 431, 505)
      carry the same JSON error (server/README.md says when it cannot).
    - JSON bodies need `Content-Type: application/json` (`charset=utf-8` at most), else 415.
    - JSON bodies are strict: besides the checks of each field, NUL (`\u0000`), raw control
      characters and control bytes between tokens are malformed JSON (400 invalid_json).
    - Lists are oldest first and paginated with `limit` and the cursor `after` (the `next`
      member of the previous page).
    - Server caps are daemon flags (`bvhoptd --help`) and are reported in every job and
      batch (`limits`).
    - Jobs that were running when the daemon stopped (SIGTERM) are marked `interrupted`;
      a job whose daemon died (its lease expired) is re-queued while `attempts <
      max_attempts`, else `interrupted` (schema/README.md, "Leases and attempts"); queued
      jobs stay queued across restarts.
    - Storage: SQLite + files under `--data` (the default) or PostgreSQL (`--db`), shared
      by any number of daemons; every daemon answers every route for every job.
    - Requests over the body caps are refused with 413 before the body is read when the
      client sends `Expect: 100-continue` or announces a Content-Length over 16 MiB; smaller
      bodies are read and dropped, then answered (closing a connection while a body still
      arrives makes the kernel reset it, which can destroy the answer); a chunked body is
      read and dropped until its end (or the connection is closed 16 MiB past the cap).
    - Storage failures are 5xx: 507 insufficient_storage when the disk holding the data
      directory is full, 500 storage (read-only, I/O error) otherwise; 503 database_busy
      with Retry-After when the database stays locked, 503 database_unavailable with
      Retry-After while the PostgreSQL server cannot be reached (the daemon reconnects
      with backoff).
    - Connections (`--conn-timeout S`, default 30): a request's headers must arrive within S
      seconds of the connection's start or of its previous request; a body must keep
      arriving at 1 KiB/s or more per S-second window; idle connections close after S
      seconds; near `--max-connections` the connection idle longest is closed. Headers over
      the per-connection memory (128 KiB) get 431.
servers:
  - url: http://127.0.0.1:8080
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: only when the daemon runs with --token
  parameters:
    id:
      name: id
      in: path
      required: true
      schema: {type: string}
    limit:
      name: limit
      in: query
      schema: {type: integer, minimum: 1}
    after:
      name: after
      in: query
      description: cursor - the `next` value of the previous page
      schema: {type: string}
    idempotency_key:
      name: Idempotency-Key
      in: header
      description: |
        A retry with the same key and the same request (the same effective parameters and
        meshes) creates nothing and answers the first resource (202, header
        `Idempotent-Replayed: true`); the same key with another request is 422
        idempotency_key_reused. Keys are per route (jobs, batches) and kept with the database.
        1 to 255 visible ASCII characters (else 400 invalid_header).
      schema: {type: string, minLength: 1, maxLength: 255, pattern: "^[!-~]+$"}
  responses:
    Error:
      description: error (see the code)
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    NotFound:
      description: no such resource
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    Unauthorized:
      description: missing or wrong bearer token (with WWW-Authenticate)
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    MethodNotAllowed:
      description: wrong method; the Allow header lists the right ones
      headers:
        Allow: {schema: {type: string}}
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    BadRequest:
      description: |
        malformed request (bad_request, closing the connection): no or several Host fields
        or an invalid one (HTTP/1.1), several or a malformed Content-Length, Transfer-Encoding
        other than a single "chunked" or with Content-Length, whitespace before a header's
        colon, NUL or control bytes in a header or the target; or a query parameter unknown
        (unknown_parameter), given twice (duplicate_parameter), without a value or with a bad
        one (invalid_parameter, field names it)
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    Conflict:
      description: the resource is not in a state that allows it (the code says which)
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    PayloadTooLarge:
      description: a Content-Length beyond 2^64 (payload_too_large, field Content-Length)
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    UriTooLong:
      description: the request target does not fit the connection's memory (uri_too_long)
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    UnsupportedMediaType:
      description: the body's Content-Type is not accepted here
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    Unprocessable:
      description: the body is well-formed but invalid (field names the member)
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    TooManyRequests:
      description: over a limit; retry after Retry-After seconds
      headers:
        Retry-After: {schema: {type: integer}}
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    HeadersTooLarge:
      description: the header fields exceed the connection's memory, 128 KiB (headers_too_large)
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    Internal:
      description: an internal error (internal, out of memory) or a storage failure (storage, database)
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    Unavailable:
      description: |
        shutting down (shutting_down), database busy (database_busy) or unreachable
        (database_unavailable); retry after Retry-After seconds
      headers:
        Retry-After: {schema: {type: integer}}
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    VersionNotSupported:
      description: an HTTP version other than 1.0 and 1.1 (http_version_not_supported)
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
    InsufficientStorage:
      description: the disk holding the data directory is full (insufficient_storage); nothing was stored
      content:
        application/json:
          schema: {$ref: "./error.schema.json"}
security:
  - {}
  - bearer: []
paths:
  /healthz:
    get:
      summary: liveness (no token, no database access)
      security: [{}]
      responses:
        "200":
          description: alive
          content:
            application/json:
              schema: {$ref: "./health.schema.json"}
        "400": {$ref: "#/components/responses/BadRequest"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
  /metrics:
    get:
      summary: Prometheus text metrics
      description: |
        bvhoptd_http_requests_total{method,route,code}, bvhoptd_http_request_seconds_total,
        bvhoptd_jobs{state}, bvhoptd_queue_length, bvhoptd_jobs_finished_total{state},
        bvhoptd_workers, bvhoptd_workers_busy, bvhoptd_worker_busy_seconds_total,
        bvhoptd_optimization_iterations_total, bvhoptd_upload_bytes_total,
        bvhoptd_http_layer_refusals_total{answer}, bvhoptd_uptime_seconds.
      responses:
        "200":
          description: text/plain; version=0.0.4
          content:
            text/plain: {schema: {type: string}}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
  /v1/meshes:
    post:
      summary: upload a mesh (stored once per content)
      description: |
        Raw body (`curl --data-binary @m.obj`) with the format from Content-Type (model/obj,
        model/stl, application/ply, model/off; application/octet-stream, text/plain,
        application/x-www-form-urlencoded or none = detect from the content) or `?format=`;
        or multipart/form-data with a `mesh` part (`curl -F mesh=@m.obj`; then the part's
        Content-Type or file name extension). The body streams to a temporary file, is
        parsed, fsynced and renamed into place before its row is committed.
      parameters:
        - name: format
          in: query
          schema: {enum: [obj, ply, stl, off, auto]}
      requestBody:
        required: true
        content:
          model/obj: {schema: {type: string, format: binary}}
          model/stl: {schema: {type: string, format: binary}}
          application/ply: {schema: {type: string, format: binary}}
          model/off: {schema: {type: string, format: binary}}
          application/octet-stream: {schema: {type: string, format: binary}}
          multipart/form-data:
            schema:
              type: object
              required: [mesh]
              properties:
                mesh: {type: string, format: binary}
      responses:
        "200":
          description: the same bytes were stored before (deduplicated true)
          content:
            application/json:
              schema: {$ref: "./mesh.schema.json"}
        "201":
          description: stored (Location /v1/meshes/{id})
          headers:
            Location: {schema: {type: string}}
          content:
            application/json:
              schema: {$ref: "./mesh.schema.json"}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413":
          description: body over --max-upload-bytes (payload_too_large) or mesh over --max-triangles (mesh_too_large)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "415":
          description: not a mesh format, unknown ?format, or undetectable content (unsupported_format)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "422":
          description: invalid mesh, with the loader's message naming line or byte (invalid_mesh); bad multipart part
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500":
          description: the upload cannot be stored (storage, with the reason) or a database error
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507":
          description: the disk holding the data directory is full (insufficient_storage); nothing was stored
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
    get:
      summary: list meshes
      parameters:
        - {$ref: "#/components/parameters/limit"}
        - {$ref: "#/components/parameters/after"}
      responses:
        "200":
          description: one page (limit default 100, at most 1000)
          content:
            application/json:
              schema: {$ref: "./mesh_list.schema.json"}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/meshes/{id}:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      summary: show a mesh
      responses:
        "200":
          description: the mesh
          content:
            application/json:
              schema: {$ref: "./mesh.schema.json"}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
    delete:
      summary: delete a mesh (finished jobs keep their results)
      responses:
        "204": {description: deleted}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "409":
          description: queued or running jobs use it (mesh_in_use)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/jobs:
    post:
      summary: submit a job
      description: |
        JSON parameters (job_request.schema.json, mesh_id required), or multipart/form-data with
        a `mesh` part (stored as by POST /v1/meshes) and an optional `params` part (the same JSON
        without mesh_id) - one call from a file to a job:
        `curl -F mesh=@m.obj -F 'params={"termination":{"time_limit_s":5}}' .../v1/jobs`.
        `?format=` applies to the mesh part.
      parameters:
        - name: format
          in: query
          schema: {enum: [obj, ply, stl, off, auto]}
        - {$ref: "#/components/parameters/idempotency_key"}
      requestBody:
        required: true
        content:
          application/json:
            schema:
              allOf:
                - {$ref: "./job_request.schema.json"}
                - {required: [mesh_id]}
          multipart/form-data:
            schema:
              type: object
              required: [mesh]
              properties:
                mesh: {type: string, format: binary}
                params: {$ref: "./job_request.schema.json"}
      responses:
        "202":
          description: queued (Location /v1/jobs/{id}); or the first job of a replayed Idempotency-Key
          headers:
            Location: {schema: {type: string}}
            Idempotent-Replayed: {schema: {const: "true"}}
          content:
            application/json:
              schema: {$ref: "./job.schema.json"}
        "400":
          description: malformed JSON, with position, line and column (invalid_json); malformed Idempotency-Key (invalid_header)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404":
          description: unknown mesh_id (mesh_not_found, field mesh_id)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413":
          description: body over --max-json-bytes / --max-upload-bytes, or mesh part over --max-triangles
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "415":
          description: neither JSON nor multipart, or an unsupported mesh part
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "422":
          description: unknown field, duplicate key, wrong type or out-of-range value (field names it); invalid mesh part; Idempotency-Key used for another request (idempotency_key_reused)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "429":
          description: --max-queue jobs are queued (queue_full); retry after Retry-After seconds
          headers:
            Retry-After: {schema: {type: integer}}
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503":
          description: shutting down, database busy or unreachable (Retry-After)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507":
          description: the disk holding the data directory is full (insufficient_storage); nothing was stored
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
    get:
      summary: list jobs
      parameters:
        - name: status
          in: query
          schema: {enum: [queued, running, done, failed, cancelled, interrupted]}
        - name: mesh_id
          in: query
          schema: {type: string}
        - {$ref: "#/components/parameters/limit"}
        - {$ref: "#/components/parameters/after"}
      responses:
        "200":
          description: one page (limit default 50, at most 500)
          content:
            application/json:
              schema: {$ref: "./job_list.schema.json"}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/jobs/{id}:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      summary: job status, live progress, result summary
      responses:
        "200":
          description: the job
          content:
            application/json:
              schema: {$ref: "./job.schema.json"}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
    delete:
      summary: cancel
      description: |
        A queued job is cancelled at once. A running job is asked to stop (the optimizer checks
        the flag inside each batch); the answer waits up to 2 s for it: 200 when it reached a
        final state, else 202 (poll). The job keeps its history (and, when it got that far, its
        result and BVH).
      responses:
        "200":
          description: cancelled (or it finished meanwhile)
          content:
            application/json:
              schema: {$ref: "./job.schema.json"}
        "202":
          description: still stopping
          content:
            application/json:
              schema: {$ref: "./job.schema.json"}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "409":
          description: already final (job_finished)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/jobs/{id}/history:
    parameters:
      - {$ref: "#/components/parameters/id"}
      - name: since
        in: query
        description: first iteration to return (rows with iteration >= since); poll with next_since
        schema: {type: integer, minimum: 0}
      - name: limit
        in: query
        schema: {type: integer, minimum: 1}
      - name: format
        in: query
        schema: {enum: [json, csv]}
    get:
      summary: cost history (streamed, chunked)
      responses:
        "200":
          description: JSON (history.schema.json) or text/csv `iteration,cost,seconds,moved`
          content:
            application/json:
              schema: {$ref: "./history.schema.json"}
            text/csv:
              schema: {type: string}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/jobs/{id}/bvh:
    parameters:
      - {$ref: "#/components/parameters/id"}
      - name: format
        in: query
        schema: {enum: [json, binary]}
    get:
      summary: the optimized BVH (streamed without Content-Length)
      description: JSON generated node by node (never built as a tree in memory), or the binary form of core/bvh_io.h.
      responses:
        "200":
          description: the BVH
          content:
            application/json:
              schema: {$ref: "./bvh.schema.json"}
            application/octet-stream:
              schema: {type: string, format: binary}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404":
          description: no such job, or it ended without a result (no_result)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "409":
          description: queued or running (not_ready)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/jobs/{id}/render:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      summary: render statistics before and after optimization
      responses:
        "200":
          description: the render section of the result
          content:
            application/json:
              schema: {$ref: "./render.schema.json"}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404":
          description: no such job, no result, or submitted without render (no_render)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "409":
          description: queued or running (not_ready)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/jobs/{id}/image.png:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      summary: shaded image of the final render (render.image, default true)
      responses:
        "200":
          description: PNG
          content:
            image/png: {schema: {type: string, format: binary}}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "409": {$ref: "#/components/responses/Error"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/jobs/{id}/heatmap.png:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      summary: inner nodes visited per pixel of the final render (render.heatmap true)
      responses:
        "200":
          description: PNG
          content:
            image/png: {schema: {type: string, format: binary}}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "409": {$ref: "#/components/responses/Error"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/jobs/{id}/heatmap_before.png:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      summary: the same for the render of the built tree, before optimization, on one colour scale with the final map (the built tree's largest count tops both)
      responses:
        "200":
          description: PNG
          content:
            image/png: {schema: {type: string, format: binary}}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "409": {$ref: "#/components/responses/Error"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/jobs/{id}/events:
    parameters:
      - {$ref: "#/components/parameters/id"}
      - name: Last-Event-ID
        in: header
        description: resume after this event id (an iteration); decimal digits only
        schema: {type: string, pattern: "^[0-9]{1,19}$"}
    get:
      summary: live progress and cost history as Server-Sent Events
      description: |
        `text/event-stream` (chunked, `curl -N` works), read from the store, so any daemon
        sharing it serves any job's stream. Events (each `data` is one line of JSON):
        - `progress`: `{"status", "progress": {"iteration", "cost", "seconds"} | null}` when
          the stored status or progress changes (the first one at once);
        - `history` with `id: N` (the last iteration in it): `{"rows": [{"iteration", "cost",
          "seconds", "moved"}, ...]}`, the rows as the worker writes them (every 0.25 s or
          512 rows), at most 256 per event. Iteration 0 (the built tree) is stored with the
          final state, so it arrives last, in a history event carrying the previous id;
        - `done`: the job object of GET /v1/jobs/{id} in its final state; the stream ends;
        - `timeout`: `{"idle_timeout_s"}`: no event for `--events-idle-timeout` seconds
          (default 300); the stream ends, reconnect with Last-Event-ID;
        - `error`: `{"error": {...}}` if the job disappears; the stream ends.
        Comment lines (`: keep-alive`) keep quiet streams open. A reconnect with
        `Last-Event-ID: N` gets the rows after iteration N, then the current progress. At
        most `--max-event-streams` streams (default 256) are open at once. Streams never
        block an HTTP thread or touch a worker: a stream with nothing to send is parked and
        looks at the store again every 0.25 s; a slow reader is simply asked for less
        (libmicrohttpd writes only what the socket takes).
      responses:
        "200":
          description: the event stream
          content:
            text/event-stream: {schema: {type: string}}
        "400":
          description: malformed Last-Event-ID (invalid_header, field Last-Event-ID)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503":
          description: too many open streams (too_many_streams, with Retry-After) or shutting down
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/batches:
    post:
      summary: submit a batch - one job per mesh, one parameter set
      description: |
        `{"mesh_ids": [...], "params": {...}, "overrides": {"m_...": {...}}, "skip_done": false}`
        (batch_request.schema.json): params is a job request without mesh_id, checked exactly as
        POST /v1/jobs checks it (errors name `params.<field>`); overrides[m] is merged into it
        for mesh m (objects member by member; errors name `overrides.<m>.<field>`). Each mesh
        at most once (duplicate_mesh names `mesh_ids[i]`), 1 to `limits.max_batch_jobs`
        (`--max-batch-jobs`, default 1000) meshes. One transaction: every job of the batch is
        queued, or none. The queue serves batches and single jobs round-robin (fair share,
        server/README.md). The meshes are uploaded first with POST /v1/meshes, or come in the
        same request as multipart/form-data: one `mesh` part per mesh (stored as by POST
        /v1/meshes, deduplicated, even when the batch is then refused; their ids become
        mesh_ids in part order, so `mesh_ids[i]` in an error is the i-th part; `?format=`
        applies to every part) and an optional `batch` part holding the rest of the body
        (`{"params", "overrides", "skip_done"}`, overrides keyed by mesh id or by the part's
        file name): `curl -F mesh=@a.obj -F mesh=@b.ply -F 'batch={"params":{...}}' .../v1/batches`.
      parameters:
        - {$ref: "#/components/parameters/idempotency_key"}
        - name: format
          in: query
          description: multipart only - the format of every mesh part
          schema: {enum: [obj, ply, stl, off, auto]}
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: "./batch_request.schema.json"}
          multipart/form-data:
            schema:
              type: object
              required: [mesh]
              properties:
                mesh: {type: array, items: {type: string, format: binary}}
                batch:
                  allOf:
                    - {$ref: "./batch_request.schema.json"}
                    - {not: {required: [mesh_ids]}}
      responses:
        "202":
          description: queued (Location /v1/batches/{id}), with the member job ids in `jobs`; or the first batch of a replayed Idempotency-Key
          headers:
            Location: {schema: {type: string}}
            Idempotent-Replayed: {schema: {const: "true"}}
          content:
            application/json:
              schema: {$ref: "./batch.schema.json"}
        "400":
          description: malformed JSON (invalid_json, with position), malformed Idempotency-Key (invalid_header), unknown query parameter
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413":
          description: body over --max-json-bytes (multipart - --max-upload-bytes), or a mesh part over --max-triangles
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "415":
          description: neither JSON nor multipart, or a mesh part of an unknown format (unsupported_format)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "422":
          description: |
            empty mesh_ids (invalid_value), over the cap (too_many_meshes), a duplicate
            (duplicate_mesh, `mesh_ids[i]`), an unknown mesh (mesh_not_found, `mesh_ids[i]`,
            the message names the id), an override for a mesh not in mesh_ids (unknown_mesh),
            bad parameters (the job checks: `params.*`, `overrides.<m>.*`), an Idempotency-Key
            used for another request (idempotency_key_reused); multipart: no mesh part
            (missing_part), an invalid mesh part (invalid_mesh, field `mesh[i]`), mesh_ids in
            the batch part (unknown_field)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "429":
          description: the batch's new jobs do not fit under --max-queue (queue_full; nothing queued); retry after Retry-After seconds
          headers:
            Retry-After: {schema: {type: integer}}
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "500":
          description: database or storage failure
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "503":
          description: shutting down, database busy or unreachable (Retry-After)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507":
          description: the database's disk is full (insufficient_storage); nothing was stored
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
    get:
      summary: list batches (without their job ids)
      parameters:
        - {$ref: "#/components/parameters/limit"}
        - {$ref: "#/components/parameters/after"}
      responses:
        "200":
          description: one page (limit default 50, at most 500)
          content:
            application/json:
              schema: {$ref: "./batch_list.schema.json"}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/batches/{id}:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      summary: batch status - counts per state, progress, ETA, member job ids
      responses:
        "200":
          description: the batch
          content:
            application/json:
              schema: {$ref: "./batch.schema.json"}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
    delete:
      summary: cancel what has not finished
      description: |
        Queued members are cancelled at once, running ones are asked to stop (as DELETE
        /v1/jobs/{id}; any daemon's), done ones are kept. The answer waits up to 2 s for the
        running ones: 200 when every member is final, else 202 (poll).
      responses:
        "200":
          description: cancelled
          content:
            application/json:
              schema: {$ref: "./batch.schema.json"}
        "202":
          description: running members still stopping
          content:
            application/json:
              schema: {$ref: "./batch.schema.json"}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "409":
          description: every member is already final (batch_finished)
          content:
            application/json:
              schema: {$ref: "./error.schema.json"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/batches/{id}/table:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      summary: the evaluation table - one row per scene, the jobs' own figures
      parameters:
        - name: format
          in: query
          schema: {enum: [json, csv]}
      responses:
        "200":
          description: the table (batch_table.schema.json); `?format=csv` the same columns as CSV
          content:
            application/json:
              schema: {$ref: "./batch_table.schema.json"}
            text/csv:
              schema: {type: string}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
        "507": {$ref: "#/components/responses/InsufficientStorage"}
  /v1/schema/{id}:
    parameters:
      - name: id
        in: path
        required: true
        description: a file name of schema/, e.g. job_request.schema.json
        schema: {type: string}
    get:
      summary: the JSON Schemas of this API, compiled into the daemon
      description: |
        The same files as schema/*.schema.json. The dashboard builds its job form from
        job_request.schema.json, so the form's fields, defaults and ranges are the ones the
        server validates.
      responses:
        "200":
          description: the schema
          content:
            application/schema+json: {schema: {type: object}}
        "400": {$ref: "#/components/responses/BadRequest"}
        "401": {$ref: "#/components/responses/Unauthorized"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
  /:
    get:
      summary: the dashboard (HTML; public, holds no job data)
      description: |
        Jobs, Submit, Job (live) and Compare views under hash routes (`#/jobs`, `#/submit`,
        `#/jobs/{id}`, `#/compare?ids=a,b`). Its files are compiled into the daemon. With
        --token the page asks for the token once, keeps it in sessionStorage and sends it
        as `Authorization: Bearer` on every call, including the event stream (read with
        fetch(), since EventSource cannot send headers).
      security: [{}]
      responses:
        "200":
          description: text/html
          content:
            text/html: {schema: {type: string}}
        "400": {$ref: "#/components/responses/BadRequest"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
  /ui/{id}:
    parameters:
      - name: id
        in: path
        required: true
        description: a file name, e.g. app.js
        schema: {type: string}
    get:
      summary: the dashboard's scripts, style sheet and icon (public, compiled in)
      security: [{}]
      responses:
        "200":
          description: text/javascript, text/css or image/svg+xml
          content:
            text/javascript: {schema: {type: string}}
        "400": {$ref: "#/components/responses/BadRequest"}
        "404": {$ref: "#/components/responses/NotFound"}
        "405": {$ref: "#/components/responses/MethodNotAllowed"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "414": {$ref: "#/components/responses/UriTooLong"}
        "431": {$ref: "#/components/responses/HeadersTooLarge"}
        "500": {$ref: "#/components/responses/Internal"}
        "505": {$ref: "#/components/responses/VersionNotSupported"}
