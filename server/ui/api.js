/* api.js - how the page talks to bvhoptd: the bearer token (kept in
 * sessionStorage, asked for once when the server answers 401), JSON calls,
 * downloads as blobs, uploads with progress, and the job event stream.
 *
 * The event stream is read with fetch() and parsed here rather than with
 * EventSource: EventSource cannot send an Authorization header, and the
 * alternative (a short-lived ticket in the URL) puts a credential in URLs
 * and logs and needs state on the server. fetch() sends the same header as
 * every other call, sends Last-Event-ID itself on reconnect, and shows the
 * server's JSON error (400, 404, 503) instead of a bare "error" event. */
'use strict';
window.BV = window.BV || {};
(function (BV) {
  var KEY = 'bvhopt.token';

  BV.token = function () {
    try { return sessionStorage.getItem(KEY) || ''; } catch (e) { return ''; }
  };
  BV.setToken = function (t) { sessionStorage.setItem(KEY, t); };
  BV.clearToken = function () { sessionStorage.removeItem(KEY); };

  /* An error answer of the API: status, code, message, field. */
  function ApiError(status, code, message, field) {
    this.status = status;
    this.code = code;
    this.message = message;
    this.field = field || null;
  }
  ApiError.prototype.toString = function () {
    return this.status + ' ' + this.code + (this.field ? ' (' + this.field + ')' : '') + ': ' +
      this.message;
  };
  BV.ApiError = ApiError;

  function headers(extra) {
    var h = {};
    var k;
    for (k in (extra || {})) h[k] = extra[k];
    var t = BV.token();
    if (t) h.Authorization = 'Bearer ' + t;
    return h;
  }

  function errorFromBody(status, text, statusText) {
    var body = null;
    try { body = JSON.parse(text); } catch (e) { body = null; }
    var e = (body && body.error) || {};
    return new ApiError(status, e.code || 'http_' + status, e.message || statusText || 'error',
                        e.field);
  }

  async function errorFrom(resp) {
    var text = '';
    try { text = await resp.text(); } catch (e) { text = ''; }
    return errorFromBody(resp.status, text, resp.statusText);
  }

  /* BV.askToken(message) is set by app.js: shows the token form and resolves
   * when the user gave one. Calls that got 401 wait for it and retry. */
  var asking = null;
  async function gate(err) {
    if (!(err instanceof ApiError) || err.status !== 401 || !BV.askToken) return false;
    if (!asking) {
      asking = BV.askToken(BV.token() ? 'The server rejected that token.' : '').then(function () {
        asking = null;
      });
    }
    await asking;
    return true;
  }

  async function withAuth(fn) {
    for (;;) {
      try {
        return await fn();
      } catch (e) {
        if (!(await gate(e))) throw e;
      }
    }
  }

  async function raw(path, opts) {
    opts = opts || {};
    var init = { method: opts.method || 'GET', headers: headers(opts.headers), cache: 'no-store' };
    if (opts.json !== undefined) {
      init.body = JSON.stringify(opts.json);
      init.headers['Content-Type'] = 'application/json';
    }
    var r = await fetch(path, init);
    if (!r.ok) throw await errorFrom(r);
    return r;
  }

  /* JSON (or text) of a call; throws ApiError. */
  BV.api = function (path, opts) {
    return withAuth(async function () {
      var r = await raw(path, opts);
      var ct = r.headers.get('Content-Type') || '';
      if (r.status === 204) return null;
      return ct.indexOf('json') >= 0 ? r.json() : r.text();
    });
  };

  /* The body as a Blob (images, downloads). */
  BV.blob = function (path) {
    return withAuth(async function () {
      var r = await raw(path);
      return r.blob();
    });
  };

  /* Multipart upload of file as part `mesh` with upload progress
   * (onProgress(fraction)); resolves to the JSON answer. */
  BV.upload = function (path, file, onProgress) {
    return withAuth(function () {
      return new Promise(function (resolve, reject) {
        var x = new XMLHttpRequest();
        x.open('POST', path);
        var t = BV.token();
        if (t) x.setRequestHeader('Authorization', 'Bearer ' + t);
        x.upload.onprogress = function (ev) {
          if (ev.lengthComputable && onProgress) onProgress(ev.loaded / ev.total);
        };
        x.onload = function () {
          if (x.status >= 200 && x.status < 300) {
            if (onProgress) onProgress(1);
            try { resolve(JSON.parse(x.responseText)); } catch (e) { reject(e); }
          } else {
            reject(errorFromBody(x.status, x.responseText, x.statusText));
          }
        };
        x.onerror = function () {
          reject(new ApiError(0, 'network', 'the upload was cut off (connection closed)'));
        };
        var fd = new FormData();
        fd.append('mesh', file, file.name);
        x.send(fd);
      });
    });
  };

  /* Follows a Server-Sent Events stream. on(event, data, id) gets each event
   * (data parsed as JSON); onError(err) gets API errors and lost
   * connections. Reconnects with Last-Event-ID until a `done` or `error`
   * event, a 4xx answer, or close(). Returns {close}. */
  BV.stream = function (path, on, onError) {
    var ctl = null;
    var closed = false;
    var lastId = null;
    var finished = false;

    function dispatch(block) {
      var ev = 'message';
      var data = [];
      var id = null;
      block.split('\n').forEach(function (line) {
        if (!line || line[0] === ':') return;
        var i = line.indexOf(':');
        var f = i < 0 ? line : line.slice(0, i);
        var v = i < 0 ? '' : line.slice(i + 1).replace(/^ /, '');
        if (f === 'event') ev = v;
        else if (f === 'data') data.push(v);
        else if (f === 'id') id = v;
      });
      if (id !== null) lastId = id;
      if (!data.length) return;
      var parsed;
      try { parsed = JSON.parse(data.join('\n')); } catch (e) { parsed = data.join('\n'); }
      if (ev === 'done' || ev === 'error') finished = true;
      on(ev, parsed, lastId);
    }

    async function once() {
      ctl = new AbortController();
      var h = { Accept: 'text/event-stream' };
      if (lastId !== null) h['Last-Event-ID'] = lastId;
      var r = await fetch(path, { headers: headers(h), cache: 'no-store', signal: ctl.signal });
      if (!r.ok) throw await errorFrom(r);
      var reader = r.body.getReader();
      var dec = new TextDecoder();
      var buf = '';
      for (;;) {
        var part = await reader.read();
        if (part.done) break;
        buf += dec.decode(part.value, { stream: true }).replace(/\r\n?/g, '\n');
        var k;
        while ((k = buf.indexOf('\n\n')) >= 0) {
          dispatch(buf.slice(0, k));
          buf = buf.slice(k + 2);
        }
      }
    }

    (async function loop() {
      var pause = 500;
      while (!closed && !finished) {
        try {
          await once();
          pause = 500;
        } catch (e) {
          if (closed) return;
          if (e instanceof ApiError && e.status === 401 && (await gate(e))) continue;
          if (onError) onError(e);
          if (e instanceof ApiError && e.status >= 400 && e.status < 500) return;
          pause = Math.min(pause * 2, 8000);
        }
        if (!closed && !finished) await new Promise(function (res) { setTimeout(res, pause); });
      }
    })();

    return {
      close: function () {
        closed = true;
        if (ctl) ctl.abort();
      }
    };
  };
})(window.BV);
