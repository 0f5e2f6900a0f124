/* view_jobs.js - the jobs list: status, scene, triangles, cost before and
 * after, time; filters by status and mesh and the API's cursor paging, all in
 * the URL; refreshed every 2 s while shown. Jobs ticked here go to Compare. */
'use strict';
window.BV.views = window.BV.views || {};
(function (BV) {
  var h = BV.h;
  var STATUSES = ['queued', 'running', 'done', 'failed', 'cancelled', 'interrupted'];
  var picked = {}; /* job id -> true, kept while the tab lives */

  /* The numbers a job row shows (also used by Compare). */
  BV.jobNumbers = function (j) {
    var r = j.result || {};
    var p = j.progress || {};
    return {
      triangles: BV.get(r, 'mesh.triangles'),
      cost_before: BV.get(r, 'build.cost'),
      cost_after: BV.get(r, 'final.cost') !== undefined ? BV.get(r, 'final.cost') : p.cost,
      seconds: BV.get(r, 'optimize.seconds') !== undefined ? BV.get(r, 'optimize.seconds') : p.seconds,
      iteration: BV.get(r, 'optimize.iterations') !== undefined ? BV.get(r, 'optimize.iterations')
        : p.iteration
    };
  };

  function hashFor(q) {
    var s = q.toString();
    return '#/jobs' + (s ? '?' + s : '');
  }

  BV.views.jobs = async function (main, query, token) {
    document.title = 'Jobs - bvhopt';
    var status = query.get('status') || '';
    var mesh = query.get('mesh_id') || '';
    var after = query.get('after') || '';
    main.appendChild(h('h1', { text: 'Jobs' }));
    BV.focusHeading(main);

    var form = h('form.filters', { 'aria-label': 'Filter jobs' });
    var sSel = h('select#f-status', { name: 'status' }, h('option', { value: '', text: 'any status' }),
                 STATUSES.map(function (s) { return h('option', { value: s, text: s }); }));
    sSel.value = status;
    var mSel = h('select#f-mesh', { name: 'mesh_id' }, h('option', { value: '', text: 'any mesh' }));
    form.appendChild(h('div.field', {}, h('label', { for: 'f-status', text: 'Status' }), sSel));
    form.appendChild(h('div.field', {}, h('label', { for: 'f-mesh', text: 'Mesh' }), mSel));
    function apply() {
      var q = new URLSearchParams();
      if (sSel.value) q.set('status', sSel.value);
      if (mSel.value) q.set('mesh_id', mSel.value);
      BV.go(hashFor(q));
    }
    sSel.addEventListener('change', apply);
    mSel.addEventListener('change', apply);
    main.appendChild(form);

    var actions = h('div.actions');
    var cmp = h('button#compare-picked', { type: 'button', text: 'Compare ticked jobs' });
    cmp.addEventListener('click', function () {
      var ids = Object.keys(picked);
      BV.go('#/compare' + (ids.length ? '?ids=' + ids.join(',') : ''));
    });
    actions.appendChild(cmp);
    main.appendChild(actions);

    var box = h('div.tablebox');
    var table = h('table#jobs-table', {},
      h('caption', { text: 'Jobs' + (status ? ' with status ' + status : '') +
                     (mesh ? ' on mesh ' + mesh : '') + ', oldest first' }),
      h('thead', {}, h('tr', {}, ['Compare', 'Job', 'Status', 'Scene', 'Triangles', 'Cost before',
                                  'Cost after', 'Time (s)', 'Created'].map(function (c) {
        return h('th', { scope: 'col', text: c });
      }))));
    var tbody = h('tbody');
    table.appendChild(tbody);
    box.appendChild(table);
    main.appendChild(box);
    var pager = h('nav.pager', { 'aria-label': 'Pages' });
    main.appendChild(pager);
    var msg = h('div');
    main.appendChild(msg);

    var meshes = await BV.api('/v1/meshes?limit=100');
    if (!BV.alive(token)) return null;
    meshes.meshes.forEach(function (m) {
      mSel.appendChild(h('option', { value: m.id, text: BV.meshLabel(m) + ' (' + m.triangles + ' triangles)' }));
    });
    if (mesh && !meshes.meshes.some(function (m) { return m.id === mesh; }))
      mSel.appendChild(h('option', { value: mesh, text: mesh }));
    mSel.value = mesh;

    async function load() {
      var q = new URLSearchParams();
      q.set('limit', '25');
      if (status) q.set('status', status);
      if (mesh) q.set('mesh_id', mesh);
      if (after) q.set('after', after);
      var page = await BV.api('/v1/jobs?' + q.toString());
      if (!BV.alive(token)) return;
      var names = {};
      await Promise.all(page.jobs.map(function (j) {
        return BV.mesh(j.mesh_id).then(function (m) { names[j.mesh_id] = m; });
      }));
      if (!BV.alive(token)) return;
      BV.clear(tbody);
      if (!page.jobs.length)
        tbody.appendChild(h('tr', {}, h('td', { colspan: 9, text: 'No jobs' + (after ? ' on this page.' : ' yet.') })));
      page.jobs.forEach(function (j) {
        var n = BV.jobNumbers(j);
        var m = names[j.mesh_id] || {};
        var cb = h('input', { type: 'checkbox', 'aria-label': 'compare ' + j.id, checked: !!picked[j.id] });
        cb.addEventListener('change', function () {
          if (cb.checked) picked[j.id] = true;
          else delete picked[j.id];
        });
        tbody.appendChild(h('tr', { 'data-job': j.id },
          h('td', {}, cb),
          h('td', {}, h('a', { href: '#/jobs/' + j.id, text: j.id })),
          h('td', {}, BV.statusBadge(j.status)),
          h('td', { text: BV.meshLabel(m) || j.mesh_id }),
          h('td.num', { text: BV.fmt(n.triangles !== undefined ? n.triangles : m.triangles) }),
          h('td.num', { text: BV.fmt(n.cost_before) }),
          h('td.num', { text: BV.fmt(n.cost_after) }),
          h('td.num', { text: BV.fmt(n.seconds, 4) }),
          h('td', { text: j.created ? j.created.replace('T', ' ').replace(/\.\d+Z$/, 'Z') : '' })));
      });
      BV.clear(pager);
      if (after) {
        var q0 = new URLSearchParams();
        if (status) q0.set('status', status);
        if (mesh) q0.set('mesh_id', mesh);
        pager.appendChild(h('a', { href: hashFor(q0), text: 'First page' }));
      }
      if (page.next) {
        var q1 = new URLSearchParams();
        if (status) q1.set('status', status);
        if (mesh) q1.set('mesh_id', mesh);
        q1.set('after', page.next);
        pager.appendChild(h('a#next-page', { href: hashFor(q1), text: 'Next page' }));
      }
    }

    await load();
    var stop = false;
    var timer = setInterval(function () {
      if (stop || document.hidden) return;
      load().catch(function (e) {
        BV.clear(msg).appendChild(BV.errorBox(e));
      });
    }, 2000);
    return function () {
      stop = true;
      clearInterval(timer);
    };
  };
})(window.BV);
