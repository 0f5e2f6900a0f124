/* plot.js - line plots drawn as SVG: axes with round ticks, one line per
 * series told apart by colour AND dash pattern AND marker shape (colour is
 * never the only carrier), a legend, and a text summary for screen readers.
 *
 *   var p = BV.plot(container, {title, x, y});   // axis labels
 *   p.update([{name, points: [[x, y], ...]}, ...]);
 *
 * The SVG carries data-points (points drawn in all series) and data-updates
 * (redraws with new data) for tests. Long series are thinned to about two
 * points per pixel column, keeping each column's lowest and highest value. */
'use strict';
(function (BV) {
  var NS = 'http://www.w3.org/2000/svg';
  var STYLES = [
    { color: '#1f4e79', dash: '', marker: 'circle' },
    { color: '#b35900', dash: '6 3', marker: 'square' },
    { color: '#2e7d32', dash: '2 2', marker: 'triangle' },
    { color: '#7b1fa2', dash: '8 3 2 3', marker: 'diamond' },
    { color: '#c62828', dash: '1 3', marker: 'cross' },
    { color: '#00695c', dash: '10 4', marker: 'circle' }
  ];
  BV.plotStyles = STYLES;

  function s(tag, attrs, text) {
    var el = document.createElementNS(NS, tag);
    Object.keys(attrs || {}).forEach(function (k) { el.setAttribute(k, attrs[k]); });
    if (text !== undefined) el.textContent = text;
    return el;
  }

  /* Round tick values covering [lo, hi]. */
  function ticks(lo, hi, n) {
    if (!(hi > lo)) {
      var d = Math.abs(lo) * 0.05 || 1;
      lo -= d;
      hi += d;
    }
    var step = Math.pow(10, Math.floor(Math.log10((hi - lo) / n)));
    var err = (hi - lo) / n / step;
    if (err >= 7.5) step *= 10;
    else if (err >= 3.5) step *= 5;
    else if (err >= 1.5) step *= 2;
    var out = [];
    for (var v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step)
      out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
    return { lo: lo, hi: hi, ticks: out };
  }

  function marker(kind, x, y, color) {
    var r = 4;
    if (kind === 'square')
      return s('rect', { x: x - r, y: y - r, width: 2 * r, height: 2 * r, fill: color });
    if (kind === 'triangle')
      return s('path', { d: 'M' + x + ' ' + (y - r) + 'l' + r + ' ' + 2 * r + 'h' + -2 * r + 'z',
                         fill: color });
    if (kind === 'diamond')
      return s('path', { d: 'M' + x + ' ' + (y - r) + 'l' + r + ' ' + r + 'l' + -r + ' ' + r +
                         'l' + -r + ' ' + -r + 'z', fill: color });
    if (kind === 'cross')
      return s('path', { d: 'M' + (x - r) + ' ' + (y - r) + 'l' + 2 * r + ' ' + 2 * r + 'm0 ' +
                         -2 * r + 'l' + -2 * r + ' ' + 2 * r, stroke: color, 'stroke-width': 2 });
    return s('circle', { cx: x, cy: y, r: r, fill: color });
  }

  function thin(points, px, x0, x1) {
    if (points.length <= 2 * px) return points;
    var cols = {};
    var out = [];
    points.forEach(function (p) {
      var c = Math.floor((p[0] - x0) / ((x1 - x0) || 1) * px);
      var e = cols[c];
      if (!e) {
        e = cols[c] = { lo: p, hi: p, first: p };
        out.push(e);
      } else {
        if (p[1] < e.lo[1]) e.lo = p;
        if (p[1] > e.hi[1]) e.hi = p;
      }
    });
    var res = [];
    out.forEach(function (e) {
      var a = e.lo[0] <= e.hi[0] ? [e.lo, e.hi] : [e.hi, e.lo];
      res.push(a[0]);
      if (a[1] !== a[0]) res.push(a[1]);
    });
    return res;
  }

  BV.plot = function (container, opt) {
    var W = 640, H = 320, L = 70, R = 16, T = 28, B = 44;
    var fig = BV.h('figure.plot');
    var svg = s('svg', { viewBox: '0 0 ' + W + ' ' + H, role: 'img', 'data-points': '0',
                         'data-updates': '0', class: 'plot-svg' });
    var title = s('title', {}, opt.title);
    svg.appendChild(title);
    var cap = BV.h('figcaption', { text: opt.title });
    var legend = BV.h('ul.legend');
    fig.appendChild(cap);
    fig.appendChild(svg);
    fig.appendChild(legend);
    container.appendChild(fig);
    var updates = 0;

    function draw(series) {
      while (svg.lastChild !== title) svg.removeChild(svg.lastChild);
      BV.clear(legend);
      var xlo = Infinity, xhi = -Infinity, ylo = Infinity, yhi = -Infinity, n = 0;
      series.forEach(function (sr) {
        sr.points.forEach(function (p) {
          if (!isFinite(p[0]) || !isFinite(p[1])) return;
          n++;
          if (p[0] < xlo) xlo = p[0];
          if (p[0] > xhi) xhi = p[0];
          if (p[1] < ylo) ylo = p[1];
          if (p[1] > yhi) yhi = p[1];
        });
      });
      svg.setAttribute('data-points', String(n));
      var summary = opt.title + ': ' + series.map(function (sr) {
        var last = sr.points[sr.points.length - 1];
        return sr.name + ' ' + sr.points.length + ' points' +
          (last ? ', last ' + opt.x + ' ' + BV.fmt(last[0]) + ', ' + opt.y + ' ' + BV.fmt(last[1]) : '');
      }).join('; ');
      svg.setAttribute('aria-label', summary);
      if (!n) {
        svg.appendChild(s('text', { x: W / 2, y: H / 2, 'text-anchor': 'middle', class: 'muted' },
                          'no data yet'));
        return;
      }
      var tx = ticks(xlo, xhi, 6), ty = ticks(ylo, yhi, 5);
      var sx = function (v) { return L + (v - tx.lo) / (tx.hi - tx.lo) * (W - L - R); };
      var sy = function (v) { return H - B - (v - ty.lo) / (ty.hi - ty.lo) * (H - T - B); };
      var axes = s('g', { class: 'axes' });
      tx.ticks.forEach(function (v) {
        axes.appendChild(s('line', { x1: sx(v), x2: sx(v), y1: T, y2: H - B, class: 'grid' }));
        axes.appendChild(s('text', { x: sx(v), y: H - B + 16, 'text-anchor': 'middle' }, BV.fmt(v, 4)));
      });
      ty.ticks.forEach(function (v) {
        axes.appendChild(s('line', { x1: L, x2: W - R, y1: sy(v), y2: sy(v), class: 'grid' }));
        axes.appendChild(s('text', { x: L - 6, y: sy(v) + 4, 'text-anchor': 'end' }, BV.fmt(v, 5)));
      });
      axes.appendChild(s('rect', { x: L, y: T, width: W - L - R, height: H - T - B, class: 'frame' }));
      axes.appendChild(s('text', { x: (L + W - R) / 2, y: H - 6, 'text-anchor': 'middle',
                                   class: 'label' }, opt.x));
      axes.appendChild(s('text', { x: 14, y: (T + H - B) / 2, 'text-anchor': 'middle', class: 'label',
                                   transform: 'rotate(-90 14 ' + (T + H - B) / 2 + ')' }, opt.y));
      svg.appendChild(axes);
      series.forEach(function (sr, i) {
        var st = STYLES[i % STYLES.length];
        var pts = thin(sr.points.filter(function (p) { return isFinite(p[0]) && isFinite(p[1]); }),
                       W - L - R, tx.lo, tx.hi);
        if (!pts.length) return;
        var d = pts.map(function (p, k) {
          return (k ? 'L' : 'M') + sx(p[0]).toFixed(1) + ' ' + sy(p[1]).toFixed(1);
        }).join('');
        var path = s('path', { d: d, fill: 'none', stroke: st.color, 'stroke-width': 2,
                               class: 'series', 'data-series': sr.name });
        if (st.dash) path.setAttribute('stroke-dasharray', st.dash);
        svg.appendChild(path);
        var lp = pts[pts.length - 1], fp = pts[0];
        svg.appendChild(marker(st.marker, sx(fp[0]), sy(fp[1]), st.color));
        svg.appendChild(marker(st.marker, sx(lp[0]), sy(lp[1]), st.color));
        var key = s('svg', { width: 34, height: 12, 'aria-hidden': 'true' });
        var kl = s('line', { x1: 0, x2: 26, y1: 6, y2: 6, stroke: st.color, 'stroke-width': 2 });
        if (st.dash) kl.setAttribute('stroke-dasharray', st.dash);
        key.appendChild(kl);
        key.appendChild(marker(st.marker, 29, 6, st.color));
        legend.appendChild(BV.h('li', {}, key, ' ' + sr.name));
      });
    }

    return {
      el: fig,
      update: function (series) {
        updates++;
        svg.setAttribute('data-updates', String(updates));
        draw(series);
      }
    };
  };
})(window.BV);
