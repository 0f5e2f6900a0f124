/* view_job.js - one job: status, progress and cancel; the cost curves over
 * iterations and over seconds, updated live from the job's event stream
 * (GET /v1/jobs/{id}/events) as the worker writes its history; then the stop
 * reason, the result summary, the images, the render statistics (every field
 * the render JSON has, paired before / after wherever it has both, so new
 * fields appear without changes here) and the downloads. */
'use strict';
(function (BV) {
  var h = BV.h;

  /* Flattens nested objects and arrays to {"a.b[0].c": value}. */
  function flatten(o, prefix, out) {
    out = out || {};
    if (o !== null && typeof o === 'object') {
      var keys = Object.keys(o);
      keys.forEach(function (k) {
        var p = Array.isArray(o) ? prefix + '[' + k + ']' : prefix ? prefix + '.' + k : k;
        flatten(o[k], p, out);
      });
      if (!keys.length && prefix) out[prefix] = Array.isArray(o) ? '[]' : '{}';
    } else {
      out[prefix] = o;
    }
    return out;
  }

  /* Render statistics: rows "name | before | after | change" for every path
   * with a `before` segment and its `after` twin, key/value rows for the rest. */
  function renderTables(render) {
    var flat = flatten(render, '', {});
    var paired = [], single = [], used = {};
    Object.keys(flat).forEach(function (p) {
      if (used[p]) return;
      var m = /(^|\.)before(\.|\[|$)/.exec(p);
      if (m) {
        var q = p.replace(/(^|\.)before(\.|\[|$)/, '$1after$2');
        used[p] = used[q] = true;
        var name = p.replace(/(^|\.)before(\.|\[|$)/, '$1').replace(/^\./, '').replace(/\.$/, '') || p;
        paired.push({ name: name, before: flat[p], after: flat[q] });
        return;
      }
      if (/(^|\.)after(\.|\[|$)/.test(p)) {
        var b = p.replace(/(^|\.)after(\.|\[|$)/, '$1before$2');
        if (b in flat) return;
      }
      used[p] = true;
      single.push({ name: p, value: flat[p] });
    });
    var t1 = h('table#render-table', {},
      h('caption', { text: 'Render statistics, before and after optimization' }),
      h('thead', {}, h('tr', {}, ['Statistic', 'Before', 'After', 'Change'].map(function (c) {
        return h('th', { scope: 'col', text: c });
      }))),
      h('tbody', {}, paired.map(function (r) {
        var ch = typeof r.before === 'number' && typeof r.after === 'number' && r.before !== 0
          ? BV.fmt(100 * (r.after - r.before) / Math.abs(r.before), 3) + ' %' : '';
        return h('tr', {}, h('th', { scope: 'row', text: r.name }),
                 h('td.num', { text: BV.fmt(r.before) }), h('td.num', { text: BV.fmt(r.after) }),
                 h('td.num', { text: ch }));
      })));
    var t2 = h('table#render-settings', {},
      h('caption', { text: 'Render settings and gains' }),
      h('tbody', {}, single.map(function (r) {
        return h('tr', {}, h('th', { scope: 'row', text: r.name }), h('td', { text: BV.fmt(r.value) }));
      })));
    return [h('div.tablebox', {}, t1), h('div.tablebox', {}, t2)];
  }

  function summary(j) {
    var r = j.result;
    var rows = [];
    function add(name, v, unit) { rows.push([name, BV.fmt(v) + (unit && v !== undefined && v !== null ? ' ' + unit : '')]); }
    add('Triangles', BV.get(r, 'mesh.triangles'));
    add('Builder', BV.get(r, 'build.builder'));
    add('Build time', BV.get(r, 'build.seconds'), 's');
    add('Cost before (built tree)', BV.get(r, 'build.cost'));
    add('Cost after optimization', BV.get(r, 'optimize.cost'));
    add('Cost of the final tree', BV.get(r, 'final.cost'));
    add('Cost reduction', BV.get(r, 'optimize.reduction_pct'), '%');
    add('Optimizer', BV.get(r, 'optimize.method'));
    add('Iterations', BV.get(r, 'optimize.iterations'));
    add('Optimization time', BV.get(r, 'optimize.seconds'), 's');
    add('Render-time gain', BV.get(r, 'render.improvement_pct'), '%');
    add('Cost model C_T, C_I', BV.get(r, 'cost_model.ct') + ', ' + BV.get(r, 'cost_model.ci'));
    return h('dl#result-summary.kv', {}, rows.map(function (x) {
      return [h('dt', { text: x[0] }), h('dd', { text: x[1] })];
    }));
  }

  BV.views.job = async function (main, id, token) {
    document.title = 'Job ' + id + ' - bvhopt';
    var j;
    try {
      j = await BV.api('/v1/jobs/' + encodeURIComponent(id));
    } catch (e) {
      if (e instanceof BV.ApiError && e.status === 404) {
        if (BV.alive(token)) BV.notFound(main, 'There is no job ' + id + ' (the server said: ' + e.message + ').');
        return null;
      }
      throw e;
    }
    if (!BV.alive(token)) return null;
    var mesh = await BV.mesh(j.mesh_id);
    if (!BV.alive(token)) return null;

    main.appendChild(h('h1', { text: 'Job ' + j.id }));
    BV.focusHeading(main);
    var statusEl = h('span#job-status');
    var head = h('p.jobhead', {}, 'Status: ', statusEl, ' · mesh ',
                 h('a', { href: '#/jobs?mesh_id=' + j.mesh_id, text: BV.meshLabel(mesh) }),
                 ' · created ' + (j.created || ''));
    if (j.batch_id)
      head.appendChild(h('span', {}, ' · batch ',
                         h('a#job-batch', { href: '#/compare?batch=' + j.batch_id, text: j.batch_id })));
    main.appendChild(head);

    var prog = h('progress#job-progress', { max: 1, value: 0, 'aria-labelledby': 'job-progress-label' });
    var progLabel = h('span#job-progress-label');
    var cancel = h('button#cancel-job', { type: 'button', text: 'Cancel job' });
    var actMsg = h('div#job-msg');
    main.appendChild(h('section.panel', { 'aria-label': 'Progress' },
                       h('div.progressline', {}, progLabel, prog), h('div.actions', {}, cancel), actMsg));

    var plots = h('section.plots', { 'aria-label': 'Cost curves' });
    main.appendChild(plots);
    var pIt = BV.plot(plots, { title: 'SAH cost over iterations', x: 'iteration', y: 'SAH cost' });
    var pSec = BV.plot(plots, { title: 'SAH cost over time', x: 'seconds', y: 'SAH cost' });
    pIt.el.id = 'plot-iterations';
    pSec.el.id = 'plot-seconds';

    var stopEl = h('p#stop-reason');
    main.appendChild(stopEl);
    var results = h('section#results');
    main.appendChild(results);

    var rows = {}; /* iteration -> [iteration, cost, seconds] */
    var pending = false;
    function redraw() {
      if (pending) return;
      pending = true;
      requestAnimationFrame(function () {
        pending = false;
        var its = Object.keys(rows).map(Number).sort(function (a, b) { return a - b; });
        pIt.update([{ name: 'cost', points: its.map(function (i) { return [i, rows[i][1]]; }) }]);
        pSec.update([{ name: 'cost', points: its.map(function (i) { return [rows[i][2], rows[i][1]]; }) }]);
      });
    }

    var limit = BV.get(j, 'params.termination.time_limit_s') || BV.get(j, 'limits.max_time_limit_s') || 0;
    function showState(status, p) {
      BV.clear(statusEl).appendChild(BV.statusBadge(status));
      statusEl.setAttribute('data-status', status);
      var text = status;
      if (p) {
        text = 'iteration ' + p.iteration + ', cost ' + BV.fmt(p.cost) + ', ' + BV.fmt(p.seconds, 3) + ' s' +
          (limit ? ' of ' + limit + ' s' : '');
        prog.max = limit || 1;
        prog.value = Math.min(p.seconds, limit || p.seconds);
      }
      if (BV.isFinal(status)) prog.value = prog.max;
      progLabel.textContent = 'Progress: ' + text;
      cancel.disabled = BV.isFinal(status);
    }

    async function showResult(job) {
      showState(job.status, job.progress);
      var stop = BV.get(job, 'result.optimize.stop_reason');
      BV.clear(stopEl);
      stopEl.appendChild(h('strong', { text: 'Stop reason: ' }));
      stopEl.appendChild(document.createTextNode(stop || (job.error ? job.error.code : job.status)));
      if (job.error) stopEl.appendChild(document.createTextNode(' — ' + job.error.message));
      BV.clear(results);
      if (!job.result) return;
      results.appendChild(h('h2', { text: 'Result' }));
      results.appendChild(summary(job));
      var links = job.links || {};
      var imgs = h('div.images');
      results.appendChild(h('h2', { text: 'Images' }));
      results.appendChild(h('p.muted', { text: 'The shaded render is the same for every tree (the rays hit the same triangles); ' +
        'the heat maps show the inner nodes visited per pixel before and after optimization, on one colour scale.' }));
      results.appendChild(imgs);
      var kinds = [['image', 'Shaded render', 'image.png'],
                   ['heatmap_before', 'Heat map before optimization (built tree)', 'heatmap_before.png'],
                   ['heatmap', 'Heat map after optimization', 'heatmap.png']];
      kinds.forEach(function (k) {
        if (!links[k[0]]) return;
        var img = h('img', { alt: k[1] + ' of job ' + job.id, id: 'img-' + k[0] });
        imgs.appendChild(h('figure', {}, img, h('figcaption', { text: k[1] })));
        BV.blob(links[k[0]]).then(function (b) {
          img.src = URL.createObjectURL(b);
        }, function (e) { imgs.appendChild(BV.errorBox(e)); });
      });
      if (!imgs.childNodes.length)
        imgs.appendChild(h('p.muted', { text: 'This job has no images (render.image / render.heatmap were off, or no render).' }));
      var render = BV.get(job, 'result.render');
      if (render) {
        results.appendChild(h('h2', { text: 'Render statistics' }));
        renderTables(render).forEach(function (t) { results.appendChild(t); });
      }
      var dl = h('ul#downloads.downloads');
      function item(text, path, name) {
        var b = h('button', { type: 'button', text: text, 'data-download': name });
        b.addEventListener('click', function () {
          BV.blob(path).then(function (blob) { BV.saveBlob(blob, name); },
                             function (e) { dl.appendChild(BV.errorBox(e)); });
        });
        dl.appendChild(h('li', {}, b));
      }
      if (links.bvh) {
        item('BVH (JSON)', links.bvh, job.id + '.bvh.json');
        item('BVH (binary)', links.bvh + '?format=binary', job.id + '.bvh');
      }
      item('Cost history (CSV)', '/v1/jobs/' + job.id + '/history?format=csv', job.id + '.history.csv');
      if (links.image) item('Image (PNG)', links.image, job.id + '.png');
      if (links.heatmap_before) item('Heat map before (PNG)', links.heatmap_before, job.id + '.heat0.png');
      if (links.heatmap) item('Heat map after (PNG)', links.heatmap, job.id + '.heat.png');
      results.appendChild(h('h2', { text: 'Downloads' }));
      results.appendChild(dl);
    }

    cancel.addEventListener('click', function () {
      cancel.disabled = true;
      BV.api('/v1/jobs/' + encodeURIComponent(j.id), { method: 'DELETE' }).then(function () {
        BV.clear(actMsg).appendChild(h('p', { role: 'status', text: 'Cancellation requested.' }));
      }, function (e) {
        cancel.disabled = false;
        BV.clear(actMsg).appendChild(BV.errorBox(e));
      });
    });

    showState(j.status, j.progress);
    var events = 0;
    var stream = BV.stream('/v1/jobs/' + encodeURIComponent(j.id) + '/events', function (ev, data) {
      if (!BV.alive(token)) return;
      events++;
      main.setAttribute('data-events', String(events));
      if (ev === 'history') {
        data.rows.forEach(function (r) { rows[r.iteration] = [r.iteration, r.cost, r.seconds]; });
        redraw();
      } else if (ev === 'progress') {
        showState(data.status, data.progress);
      } else if (ev === 'done') {
        showResult(data);
        BV.announce('Job ' + data.id + ' ' + data.status);
      } else if (ev === 'error') {
        BV.clear(actMsg).appendChild(BV.errorBox(new BV.ApiError(0, data.error.code, data.error.message)));
      }
    }, function (e) {
      if (BV.alive(token)) BV.clear(actMsg).appendChild(BV.errorBox(e));
    });
    redraw();
    return function () { stream.close(); };
  };
})(window.BV);
