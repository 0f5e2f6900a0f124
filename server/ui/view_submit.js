/* view_submit.js - upload a mesh (file picker or drag and drop, with an
 * upload progress bar) or pick a stored one, set the job parameters, submit,
 * and go to the job. The parameter form is built from the server's own JSON
 * Schema (GET /v1/schema/job_request.schema.json): fields, defaults, ranges
 * and choices cannot drift from what the server validates. Only the fields
 * the user set are sent; the server applies its defaults to the rest. */
'use strict';
(function (BV) {
  var h = BV.h;

  function label(key) { return key.replace(/_/g, ' '); }

  function types(p) {
    var t = p.type === undefined ? [] : Array.isArray(p.type) ? p.type : [p.type];
    return t.filter(function (x) { return x !== 'null'; });
  }

  function resolve(schema, p) {
    if (p && p.$ref && p.$ref.indexOf('#/$defs/') === 0)
      return schema.$defs[p.$ref.slice(8)] || p;
    return p;
  }

  /* Builds the controls of an object's properties into parent; fields gets
   * {path, kind, el} for each leaf; groups gets the nullable objects that
   * are sent only when enabled. */
  function build(schema, props, prefix, parent, fields, groups) {
    Object.keys(props).forEach(function (key) {
      if (!prefix && key === 'mesh_id') return;
      var p = resolve(schema, props[key]);
      var path = prefix ? prefix + '.' + key : key;
      var id = 'p-' + path.replace(/\./g, '-');
      var t = types(p);
      var desc = p.description ? h('small.hint', { id: id + '-hint', text: p.description }) : null;
      if (t.indexOf('object') >= 0 && p.properties) {
        var fs = h('fieldset', { 'data-group': path }, h('legend', { text: label(key) }));
        if (desc) fs.appendChild(desc);
        var inner = h('div.grid');
        /* "present: ... ; absent: ..." objects (render): an explicit switch */
        if (/^present/.test(p.description || '')) {
          var sw = h('input', { type: 'checkbox', id: id + '-on', checked: true });
          fs.appendChild(h('div.field.check', {}, sw,
                           h('label', { for: id + '-on', text: 'send ' + label(key) })));
          groups.push({ path: path, el: sw });
          sw.addEventListener('change', function () { inner.hidden = !sw.checked; });
        }
        fs.appendChild(inner);
        build(schema, p.properties, path, inner, fields, groups);
        parent.appendChild(fs);
        return;
      }
      var el;
      var kind;
      var def = p.default;
      var defText = def === undefined ? 'server default' : 'default: ' + JSON.stringify(def);
      if (p.enum) {
        kind = 'enum';
        el = h('select', { id: id }, h('option', { value: '', text: '(' + defText + ')' }),
               p.enum.filter(function (v) { return v !== null; }).map(function (v) {
                 return h('option', { value: JSON.stringify(v), text: String(v) });
               }));
      } else if (t.indexOf('boolean') >= 0) {
        kind = 'enum';
        el = h('select', { id: id }, h('option', { value: '', text: '(' + defText + ')' }),
               h('option', { value: 'true', text: 'yes' }), h('option', { value: 'false', text: 'no' }));
      } else if (t.indexOf('integer') >= 0 || t.indexOf('number') >= 0) {
        kind = t.indexOf('integer') >= 0 ? 'integer' : 'number';
        el = h('input', { id: id, type: 'number', inputmode: 'decimal',
                          step: kind === 'integer' ? '1' : 'any',
                          min: p.minimum !== undefined ? p.minimum : null,
                          max: p.maximum !== undefined ? p.maximum : null,
                          placeholder: def !== undefined ? String(def) : 'server default' });
      } else if (t.indexOf('array') >= 0) {
        kind = 'array';
        var n = p.minItems || 3;
        el = h('input', { id: id, type: 'text', placeholder: n + ' numbers: x, y, z',
                          'data-items': n });
      } else {
        kind = 'string';
        el = h('input', { id: id, type: 'text', placeholder: defText });
      }
      if (desc) el.setAttribute('aria-describedby', id + '-hint');
      var range = '';
      if (p.minimum !== undefined || p.maximum !== undefined || p.exclusiveMaximum !== undefined)
        range = ' [' + (p.minimum !== undefined ? p.minimum : '') + ', ' +
          (p.maximum !== undefined ? p.maximum : p.exclusiveMaximum !== undefined ? p.exclusiveMaximum + ')' : '') +
          (p.exclusiveMaximum !== undefined ? '' : ']');
      parent.appendChild(h('div.field', {}, h('label', { for: id }, label(key),
                                                   range ? h('span.range', { text: range }) : null),
                           el, desc));
      fields.push({ path: path, kind: kind, el: el });
    });
  }

  function setPath(o, path, v) {
    var parts = path.split('.');
    for (var i = 0; i < parts.length - 1; i++) {
      if (!o[parts[i]] || typeof o[parts[i]] !== 'object') o[parts[i]] = {};
      o = o[parts[i]];
    }
    o[parts[parts.length - 1]] = v;
  }

  /* The request body from the form; throws a message naming a bad field. */
  function collect(fields, groups, meshId) {
    var body = { mesh_id: meshId };
    groups.forEach(function (g) { if (g.el.checked) setPath(body, g.path, {}); });
    fields.forEach(function (f) {
      var v = f.el.value.trim();
      if (v === '') return;
      var off = groups.some(function (g) {
        return !g.el.checked && f.path.indexOf(g.path + '.') === 0;
      });
      if (off) return;
      var val;
      if (f.kind === 'enum') val = JSON.parse(v);
      else if (f.kind === 'integer' || f.kind === 'number') {
        val = Number(v);
        if (!isFinite(val)) throw new Error(f.path + ': not a number');
      } else if (f.kind === 'array') {
        val = v.split(/[\s,]+/).filter(Boolean).map(Number);
        if (val.some(function (x) { return !isFinite(x); }))
          throw new Error(f.path + ': give numbers separated by commas');
      } else val = v;
      setPath(body, f.path, val);
    });
    return body;
  }

  BV.views.submit = async function (main, query, token) {
    document.title = 'Submit a job - bvhopt';
    main.appendChild(h('h1', { text: 'Submit a job' }));
    BV.focusHeading(main);

    /* 1. the mesh */
    var meshSec = h('section.panel', { 'aria-labelledby': 'mesh-h' }, h('h2#mesh-h', { text: '1. Mesh' }));
    var file = h('input#mesh-file', { type: 'file', accept: '.obj,.ply,.stl,.off' });
    var drop = h('div#drop-zone.drop', {},
                 h('label', { for: 'mesh-file' }, 'Choose a mesh file (OBJ, PLY, STL, OFF) or drop it here'),
                 file);
    var prog = h('progress#upload-progress', { max: 100, value: 0, 'aria-labelledby': 'upload-label' });
    var progText = h('span#upload-label', { text: 'Upload: nothing yet' });
    var upMsg = h('div#upload-msg', { 'aria-live': 'polite', 'data-uploads': '0' });
    var uploads = 0;
    function uploadEnded() { upMsg.setAttribute('data-uploads', String(++uploads)); }
    var sel = h('select#mesh-select', {}, h('option', { value: '', text: '(choose a mesh)' }));
    meshSec.appendChild(drop);
    meshSec.appendChild(h('div.progressline', {}, progText, prog));
    meshSec.appendChild(upMsg);
    meshSec.appendChild(h('div.field', {}, h('label', { for: 'mesh-select', text: 'Mesh to use' }), sel));
    main.appendChild(meshSec);

    /* 2. the parameters */
    var parSec = h('section.panel', { 'aria-labelledby': 'par-h' }, h('h2#par-h', { text: '2. Parameters' }),
                   h('p.muted', { text: 'Empty fields take the server\'s defaults (shown in each field).' }));
    var form = h('form#job-form', { novalidate: true });
    parSec.appendChild(form);
    main.appendChild(parSec);
    var submitBtn = h('button#submit-job', { type: 'submit', text: 'Submit job' });
    var subMsg = h('div#submit-msg');
    var fields = [];
    var groups = [];

    var results = await Promise.all([BV.api('/v1/schema/job_request.schema.json'),
                                     BV.api('/v1/meshes?limit=100')]);
    if (!BV.alive(token)) return null;
    var schema = results[0];
    results[1].meshes.forEach(function (m) {
      sel.appendChild(h('option', { value: m.id, text: BV.meshLabel(m) + ' (' + m.triangles + ' triangles, ' + m.id + ')' }));
    });
    var grid = h('div.grid');
    build(schema, schema.properties, '', grid, fields, groups);
    form.appendChild(grid);
    form.appendChild(h('div.actions', {}, submitBtn));
    form.appendChild(subMsg);

    function upload(f) {
      if (!f) return;
      prog.value = 0;
      progText.textContent = 'Upload of ' + f.name + ': 0 %';
      BV.clear(upMsg);
      var part = new File([f], f.name, { type: 'application/octet-stream' });
      BV.upload('/v1/meshes', part, function (x) {
        prog.value = Math.round(100 * x);
        progText.textContent = 'Upload of ' + f.name + ': ' + Math.round(100 * x) + ' %';
      }).then(function (m) {
        if (!BV.alive(token)) return;
        var opt = h('option', { value: m.id, text: BV.meshLabel(m) + ' (' + m.triangles + ' triangles, ' + m.id + ')' });
        sel.appendChild(opt);
        sel.value = m.id;
        progText.textContent = 'Uploaded ' + f.name;
        upMsg.appendChild(h('p.ok', { 'data-mesh': m.id },
                            'Stored mesh ' + m.id + ': ' + m.triangles + ' triangles' +
                            (m.degenerate ? ', ' + m.degenerate + ' degenerate' : '') +
                            (m.deduplicated ? ' (already stored)' : '') + '.'));
        BV.announce('Mesh uploaded');
        uploadEnded();
      }, function (e) {
        if (!BV.alive(token)) return;
        progText.textContent = 'Upload of ' + f.name + ' failed';
        upMsg.appendChild(BV.errorBox(e));
        uploadEnded();
      });
    }
    file.addEventListener('change', function () { upload(file.files[0]); });
    drop.addEventListener('dragover', function (ev) {
      ev.preventDefault();
      drop.classList.add('over');
    });
    drop.addEventListener('dragleave', function () { drop.classList.remove('over'); });
    drop.addEventListener('drop', function (ev) {
      ev.preventDefault();
      drop.classList.remove('over');
      if (ev.dataTransfer && ev.dataTransfer.files.length) upload(ev.dataTransfer.files[0]);
    });

    form.addEventListener('submit', function (ev) {
      ev.preventDefault();
      BV.clear(subMsg);
      if (!sel.value) {
        subMsg.appendChild(BV.errorBox('choose or upload a mesh first'));
        sel.focus();
        return;
      }
      var body;
      try {
        body = collect(fields, groups, sel.value);
      } catch (e) {
        subMsg.appendChild(BV.errorBox(e));
        return;
      }
      submitBtn.disabled = true;
      BV.api('/v1/jobs', { method: 'POST', json: body }).then(function (j) {
        if (BV.alive(token)) BV.go('#/jobs/' + j.id);
      }, function (e) {
        submitBtn.disabled = false;
        if (!BV.alive(token)) return;
        subMsg.appendChild(BV.errorBox(e));
        if (e.field) {
          var f = document.getElementById('p-' + e.field.replace(/\./g, '-'));
          if (f) f.focus();
        }
      });
    });
    return null;
  };
})(window.BV);
