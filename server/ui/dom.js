/* dom.js - small DOM helpers shared by the views: element building (text is
 * always set as text, never parsed as HTML), number formatting, saving a
 * blob as a download, the polite live region and error boxes. */
'use strict';
(function (BV) {
  /* h('tag.class#id', {attr: value, onclick: fn}, child, ...) */
  BV.h = function (spec, attrs) {
    var m = /^([a-z0-9]+)((?:[.#][\w-]+)*)$/i.exec(spec);
    var el = document.createElement(m ? m[1] : spec);
    if (m && m[2]) {
      m[2].replace(/([.#])([\w-]+)/g, function (_, k, v) {
        if (k === '.') el.classList.add(v);
        else el.id = v;
      });
    }
    var a = attrs || {};
    Object.keys(a).forEach(function (k) {
      var v = a[k];
      if (v === null || v === undefined || v === false) return;
      if (k.slice(0, 2) === 'on' && typeof v === 'function') el.addEventListener(k.slice(2), v);
      else if (k === 'text') el.textContent = v;
      else if (k in el && k !== 'list' && typeof v !== 'string') el[k] = v;
      else el.setAttribute(k, v === true ? '' : String(v));
    });
    for (var i = 2; i < arguments.length; i++) BV.append(el, arguments[i]);
    return el;
  };

  BV.append = function (el, c) {
    if (c === null || c === undefined || c === false) return;
    if (Array.isArray(c)) c.forEach(function (x) { BV.append(el, x); });
    else if (c instanceof Node) el.appendChild(c);
    else el.appendChild(document.createTextNode(String(c)));
  };

  BV.clear = function (el) {
    while (el.firstChild) el.removeChild(el.firstChild);
    return el;
  };

  /* A number for people: 6 significant digits, no exponent for ordinary
   * magnitudes; '—' for missing values. */
  BV.fmt = function (v, digits) {
    if (v === null || v === undefined || v === '') return '—';
    if (typeof v !== 'number') return String(v);
    if (!isFinite(v)) return String(v);
    var x = Number(v.toPrecision(digits || 6));
    var a = Math.abs(x);
    if (a !== 0 && (a < 1e-4 || a >= 1e12)) return x.toExponential((digits || 6) - 1);
    return String(x);
  };

  BV.get = function (o, path) {
    var parts = path.split('.');
    for (var i = 0; i < parts.length; i++) {
      if (o === null || o === undefined) return undefined;
      o = o[parts[i]];
    }
    return o;
  };

  BV.announce = function (msg) {
    var live = document.getElementById('live');
    if (live) live.textContent = msg;
  };

  /* An error box (role=alert) showing an API error as the server said it. */
  BV.errorBox = function (err) {
    var text = err instanceof BV.ApiError ? err.toString() : String(err && err.message || err);
    return BV.h('div.error', { role: 'alert' }, BV.h('strong', { text: 'Error: ' }), text);
  };

  /* Saves a blob under a file name (a temporary link with `download`). */
  BV.saveBlob = function (blob, name) {
    var url = URL.createObjectURL(blob);
    var a = BV.h('a', { href: url, download: name, hidden: true });
    document.body.appendChild(a);
    a.click();
    setTimeout(function () {
      URL.revokeObjectURL(url);
      a.remove();
    }, 60000);
  };

  /* A status as text and a badge whose shape and colour both differ. */
  BV.statusBadge = function (status) {
    var sym = { queued: '…', running: '▶', done: '✓', failed: '✗', cancelled: '■',
                interrupted: '!' }[status] || '?';
    return BV.h('span.badge.status-' + status, { 'data-status': status },
                BV.h('span', { 'aria-hidden': 'true', text: sym + ' ' }), status);
  };

  BV.isFinal = function (status) {
    return ['done', 'failed', 'cancelled', 'interrupted'].indexOf(status) >= 0;
  };

  /* Mesh names and triangle counts, fetched once per mesh id. */
  var meshCache = {};
  BV.mesh = function (id) {
    if (!meshCache[id]) {
      meshCache[id] = BV.api('/v1/meshes/' + encodeURIComponent(id)).catch(function () {
        return { id: id, name: null };
      });
    }
    return meshCache[id];
  };
  BV.meshLabel = function (m) {
    return (m && m.name) || (m && m.id) || '';
  };
})(window.BV);
