/* app.js - the router (hash routes, so every view has a URL to share and the
 * server serves one page), the token form, and the "not found" view.
 *
 *   #/jobs[?status=&mesh_id=&after=]   jobs list
 *   #/submit                           upload a mesh, set parameters, submit
 *   #/jobs/<id>                        one job, live
 *   #/compare[?ids=a,b,...]            evaluation table of chosen jobs
 * Anything else shows the "not found" view. */
'use strict';
(function (BV) {
  var h = BV.h;
  var cleanup = null;
  var seq = 0;

  function parse() {
    var hash = location.hash.replace(/^#/, '') || '/jobs';
    var q = hash.indexOf('?');
    var path = q < 0 ? hash : hash.slice(0, q);
    var query = new URLSearchParams(q < 0 ? '' : hash.slice(q + 1));
    return { path: path, query: query };
  }

  BV.go = function (hash) {
    if (location.hash === hash) route();
    else location.hash = hash;
  };

  /* The current view's token: a view checks it after each await and stops
   * when the user has moved on. */
  BV.alive = function (token) { return token === seq; };

  BV.notFound = function (main, what) {
    BV.clear(main);
    document.title = 'Not found - bvhopt';
    main.appendChild(h('h1', { tabindex: '-1', text: 'Not found' }));
    main.appendChild(h('p.notfound', { 'data-view': 'not-found' }, what || 'There is no such page.'));
    main.appendChild(h('p', {}, h('a', { href: '#/jobs', text: 'Back to the jobs' })));
    focusHeading(main);
  };

  function focusHeading(main) {
    var h1 = main.querySelector('h1');
    if (h1) {
      h1.setAttribute('tabindex', '-1');
      h1.focus({ preventScroll: true });
    }
  }
  BV.focusHeading = focusHeading;

  function route() {
    if (cleanup) {
      try { cleanup(); } catch (e) { /* a view's clean-up must not block the next */ }
      cleanup = null;
    }
    seq++;
    var token = seq;
    var main = document.getElementById('view');
    BV.clear(main);
    var r = parse();
    var m;
    var name = null;
    var run = null;
    if (r.path === '/jobs' || r.path === '/') {
      name = 'jobs';
      run = function () { return BV.views.jobs(main, r.query, token); };
    } else if (r.path === '/submit') {
      name = 'submit';
      run = function () { return BV.views.submit(main, r.query, token); };
    } else if (r.path === '/compare') {
      name = 'compare';
      run = function () { return BV.views.compare(main, r.query, token); };
    } else if ((m = /^\/jobs\/([^/]+)$/.exec(r.path))) {
      name = 'jobs';
      run = function () { return BV.views.job(main, decodeURIComponent(m[1]), token); };
    }
    document.querySelectorAll('nav a').forEach(function (a) {
      if (a.getAttribute('data-nav') === name) a.setAttribute('aria-current', 'page');
      else a.removeAttribute('aria-current');
    });
    if (!run) {
      BV.notFound(main, 'There is no page at ' + location.hash + '.');
      return;
    }
    var c = run();
    if (c && typeof c.then === 'function') {
      c.then(function (fn) {
        if (BV.alive(token)) cleanup = fn || null;
        else if (fn) fn();
      }, function (e) {
        if (!BV.alive(token)) return;
        if (e instanceof BV.ApiError && e.status === 404) {
          BV.notFound(main, e.message);
          return;
        }
        main.appendChild(BV.errorBox(e));
      });
    } else {
      cleanup = c || null;
    }
  }

  /* The token form: shown on the first 401, resolves when submitted. */
  BV.askToken = function (message) {
    var panel = document.getElementById('token-panel');
    var form = document.getElementById('token-form');
    var input = document.getElementById('token-input');
    var msg = document.getElementById('token-msg');
    if (message) {
      msg.textContent = message + ' Enter the token bvhoptd was started with (--token).';
      msg.setAttribute('role', 'alert');
    }
    panel.hidden = false;
    input.value = '';
    input.focus();
    return new Promise(function (resolve) {
      form.onsubmit = function (ev) {
        ev.preventDefault();
        if (!input.value) return;
        BV.setToken(input.value);
        panel.hidden = true;
        document.getElementById('forget-token').hidden = false;
        resolve();
      };
    });
  };

  document.addEventListener('DOMContentLoaded', function () {
    var forget = document.getElementById('forget-token');
    forget.hidden = !BV.token();
    forget.addEventListener('click', function () {
      BV.clearToken();
      forget.hidden = true;
      route();
    });
    window.addEventListener('hashchange', route);
    route();
  });
})(window.BV);
