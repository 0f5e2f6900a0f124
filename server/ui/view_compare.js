/* view_compare.js - the evaluation table of the slides for chosen jobs
 * (#/compare?ids=a,b): scene and triangles, cost before and after, build
 * time, optimization time and render-time gain; or for a whole batch
 * (#/compare?batch=b_...): the server's table of the batch (GET
 * /v1/batches/{id}/table: every column of it, render gain of both walks and
 * nodes per ray). Sortable columns, CSV export, and the iterations x cost and
 * iterations x time curves overlaid (of a batch: its first MAX_CURVES jobs).
 * Every cell keeps the API's exact number in data-value. */
'use strict';
(function (BV) {
  var h = BV.h;

  var COLS = [
    { key: 'job', title: 'Job', text: true },
    { key: 'scene', title: 'Scene', text: true },
    { key: 'triangles', title: 'Triangles', path: 'result.mesh.triangles' },
    { key: 'cost_before', title: 'Cost before', path: 'result.build.cost' },
    { key: 'cost_after', title: 'Cost after', path: 'result.final.cost' },
    { key: 'reduction_pct', title: 'Cost reduction %' },
    { key: 'build_s', title: 'Build (s)', path: 'result.build.seconds' },
    { key: 'optimize_s', title: 'Optimization (s)', path: 'result.optimize.seconds' },
    { key: 'iterations', title: 'Iterations', path: 'result.optimize.iterations' },
    { key: 'render_gain_pct', title: 'Render-time gain %', path: 'result.render.improvement_pct' }
  ];
  BV.compareColumns = COLS;

  /* The batch table's columns (the server's keys) beside the job column. */
  var BATCH_COLS = [
    { key: 'job', title: 'Job', text: true },
    { key: 'scene', title: 'Scene', text: true },
    { key: 'status', title: 'Status', text: true },
    { key: 'triangles', title: 'Triangles' },
    { key: 'cost_before', title: 'Cost before' },
    { key: 'cost_after', title: 'Cost after' },
    { key: 'change_pct', title: 'Cost change %' },
    { key: 'build_seconds', title: 'Build (s)' },
    { key: 'optimize_seconds', title: 'Optimization (s)' },
    { key: 'iterations', title: 'Iterations' },
    { key: 'stop_reason', title: 'Stop reason', text: true },
    { key: 'render_gain_fast_pct', title: 'Render gain, fast walk %' },
    { key: 'render_gain_binary_pct', title: 'Render gain, binary walk %' },
    { key: 'nodes_per_ray_fast_before', title: 'Nodes/ray fast, before' },
    { key: 'nodes_per_ray_fast_after', title: 'Nodes/ray fast, after' },
    { key: 'nodes_per_ray_binary_before', title: 'Nodes/ray binary, before' },
    { key: 'nodes_per_ray_binary_after', title: 'Nodes/ray binary, after' }
  ];
  BV.batchColumns = BATCH_COLS;
  var MAX_CURVES = 20;

  function rowOf(j, mesh) {
    var r = { job: j.id, scene: BV.meshLabel(mesh) || j.mesh_id, status: j.status };
    COLS.forEach(function (c) {
      if (c.path) {
        var v = BV.get(j, c.path);
        r[c.key] = typeof v === 'number' ? v : null;
      }
    });
    r.reduction_pct = r.cost_before && r.cost_after !== null
      ? 100 * (r.cost_before - r.cost_after) / r.cost_before : null;
    return r;
  }

  function csvCell(v) {
    if (v === null || v === undefined) return '';
    var s = String(v);
    return /[",\n]/.test(s) ? '"' + s.replace(/"/g, '""') + '"' : s;
  }

  async function picker(main, token) {
    main.appendChild(h('p', { text: 'Tick finished jobs to compare, then press Compare.' }));
    var page = await BV.api('/v1/jobs?status=done&limit=100');
    if (!BV.alive(token)) return null;
    var list = h('ul.picklist');
    page.jobs.forEach(function (j) {
      var id = 'pick-' + j.id;
      list.appendChild(h('li', {}, h('input', { type: 'checkbox', id: id, value: j.id }),
                         h('label', { for: id, text: j.id + ' (' + BV.fmt(BV.get(j, 'result.mesh.triangles')) + ' triangles)' })));
    });
    if (!page.jobs.length) list.appendChild(h('li', { text: 'No finished jobs yet.' }));
    var go = h('button#compare-go', { type: 'button', text: 'Compare' });
    go.addEventListener('click', function () {
      var ids = Array.prototype.map.call(list.querySelectorAll('input:checked'), function (c) { return c.value; });
      if (ids.length) BV.go('#/compare?ids=' + ids.join(','));
    });
    main.appendChild(list);
    main.appendChild(go);
    var batches = await BV.api('/v1/batches?limit=100');
    if (!BV.alive(token)) return null;
    main.appendChild(h('h2', { text: 'Or a whole batch' }));
    var bl = h('ul.picklist#batch-list');
    batches.batches.forEach(function (b) {
      bl.appendChild(h('li', {}, h('a', { href: '#/compare?batch=' + b.id, 'data-batch': b.id,
        text: b.id + ' (' + b.total + ' jobs, ' + b.status + ')' })));
    });
    if (!batches.batches.length) bl.appendChild(h('li', { text: 'No batches yet.' }));
    main.appendChild(bl);
    return null;
  }

  BV.views.compare = async function (main, query, token) {
    document.title = 'Compare - bvhopt';
    var batchId = query.get('batch');
    main.appendChild(h('h1', { text: batchId ? 'Compare batch ' + batchId : 'Compare jobs' }));
    BV.focusHeading(main);
    var ids = (query.get('ids') || '').split(',').filter(Boolean);
    if (!ids.length && !batchId) return picker(main, token);

    var cols = COLS, data, notDone, csvName = 'bvhopt-compare.csv';
    if (batchId) {
      var b = await BV.api('/v1/batches/' + encodeURIComponent(batchId));
      if (!BV.alive(token)) return null;
      var t = await BV.api('/v1/batches/' + encodeURIComponent(batchId) + '/table');
      if (!BV.alive(token)) return null;
      cols = BATCH_COLS;
      csvName = 'bvhopt-' + batchId + '.csv';
      ids = b.jobs;
      data = t.rows.map(function (r) { var o = Object.assign({}, r); o.job = r.job_id; return o; });
      main.appendChild(h('p#batch-summary', { role: 'status', 'data-status': b.status,
        text: 'Batch ' + b.status + ': ' + b.counts.done + ' of ' + b.total + ' done, ' +
              b.counts.running + ' running, ' + b.counts.queued + ' queued' +
              (b.eta_s ? ', ETA ' + Math.round(b.eta_s) + ' s' : '') + '.' }));
      notDone = data.filter(function (r) { return r.status !== 'done'; });
    } else {
      var jobs = await Promise.all(ids.map(function (id) {
        return BV.api('/v1/jobs/' + encodeURIComponent(id));
      }));
      if (!BV.alive(token)) return null;
      var meshes = await Promise.all(jobs.map(function (j) { return BV.mesh(j.mesh_id); }));
      if (!BV.alive(token)) return null;
      data = jobs.map(function (j, i) { return rowOf(j, meshes[i]); });
      notDone = data.filter(function (r) { return r.status !== 'done'; });
    }
    if (notDone.length)
      main.appendChild(h('p.warn', { role: 'note', text: 'Not finished (numbers missing): ' +
        notDone.map(function (r) { return r.job + ' (' + r.status + ')'; }).join(', ') }));

    var sortKey = null, sortDir = 1;
    var box = h('div.tablebox');
    var table = h('table#compare-table');
    box.appendChild(table);
    var exp = h('button#export-csv', { type: 'button', text: 'Export CSV' });
    main.appendChild(h('div.actions', {}, exp));
    main.appendChild(box);

    function draw() {
      var rows = data.slice();
      if (sortKey) {
        rows.sort(function (a, b) {
          var x = a[sortKey], y = b[sortKey];
          if (x === y) return 0;
          if (x === null) return 1;
          if (y === null) return -1;
          return (x < y ? -1 : 1) * sortDir;
        });
      }
      BV.clear(table);
      table.appendChild(h('caption', { text: 'Evaluation of ' + rows.length + ' jobs (cost model as each job\'s; press a column title to sort)' }));
      table.appendChild(h('thead', {}, h('tr', {}, cols.map(function (c) {
        var b = h('button.sort', { type: 'button', 'data-key': c.key }, c.title,
                  h('span', { 'aria-hidden': 'true', text: sortKey === c.key ? (sortDir > 0 ? ' ▲' : ' ▼') : '' }));
        b.addEventListener('click', function () {
          if (sortKey === c.key) sortDir = -sortDir;
          else { sortKey = c.key; sortDir = 1; }
          draw();
          var again = table.querySelector('button[data-key="' + c.key + '"]');
          if (again) again.focus();
        });
        return h('th', { scope: 'col', 'aria-sort': sortKey === c.key ? (sortDir > 0 ? 'ascending' : 'descending') : 'none' }, b);
      }))));
      table.appendChild(h('tbody', {}, rows.map(function (r) {
        return h('tr', { 'data-job': r.job }, cols.map(function (c) {
          if (c.key === 'job') return h('th', { scope: 'row' }, h('a', { href: '#/jobs/' + r.job, text: r.job }));
          if (c.text) return h('td', { 'data-key': c.key, text: r[c.key] });
          return h('td.num', { 'data-key': c.key, 'data-value': r[c.key] === null ? '' : String(r[c.key]),
                               text: BV.fmt(r[c.key]) });
        }));
      })));
    }
    draw();

    exp.addEventListener('click', function () {
      var lines = [cols.map(function (c) { return c.key; }).join(',')];
      data.forEach(function (r) {
        lines.push(cols.map(function (c) { return csvCell(r[c.key]); }).join(','));
      });
      BV.saveBlob(new Blob([lines.join('\n') + '\n'], { type: 'text/csv' }), csvName);
    });

    var plots = h('section.plots', { 'aria-label': 'Overlaid curves' });
    main.appendChild(plots);
    var pc = BV.plot(plots, { title: 'SAH cost over iterations, all chosen jobs', x: 'iteration', y: 'SAH cost' });
    var pt = BV.plot(plots, { title: 'Time over iterations, all chosen jobs', x: 'iteration', y: 'seconds' });
    pc.el.id = 'compare-cost';
    pt.el.id = 'compare-time';
    if (ids.length > MAX_CURVES) {
      plots.appendChild(h('p.note', { text: 'Curves of the first ' + MAX_CURVES + ' of ' + ids.length + ' jobs.' }));
      ids = ids.slice(0, MAX_CURVES);
    }
    var hist = await Promise.all(ids.map(function (id) {
      return BV.api('/v1/jobs/' + encodeURIComponent(id) + '/history');
    }));
    if (!BV.alive(token)) return null;
    pc.update(hist.map(function (hh, i) {
      return { name: data[i].job + ' (' + data[i].scene + ')', points: hh.history.map(function (r) { return [r.iteration, r.cost]; }) };
    }));
    pt.update(hist.map(function (hh, i) {
      return { name: data[i].job + ' (' + data[i].scene + ')', points: hh.history.map(function (r) { return [r.iteration, r.seconds]; }) };
    }));
    return null;
  };
})(window.BV);
