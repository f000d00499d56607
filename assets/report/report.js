// gearsweep report: the page of one results directory (issue 28). The data is inline
// (src/report/mod.rs writes it); uPlot (assets/report/uplot/) draws every chart: axes,
// scales, drag-zoom, the cursor. This file chooses what to draw from the data, colours
// the points and cells, finds the job under the cursor and fills the panels.
// window.gsReport exposes what the page drew, for the browser test
// (tests/browser/report_test.py) and for anyone who opens the console.
(function () {
  'use strict';
  const meta = JSON.parse(document.getElementById('gs-meta').textContent);
  const R = (window.gsReport = { ready: false, meta: meta, errors: [], main: null, panel: null, hover: null });
  const $ = (id) => document.getElementById(id);
  const el = (tag, attrs, ...kids) => {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (k === 'text') e.textContent = v;
      else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
      else e.setAttribute(k, v);
    }
    for (const k of kids) if (k != null) e.append(k);
    return e;
  };
  const rgb = (c, a) => (a == null ? `rgb(${c[0]},${c[1]},${c[2]})` : `rgba(${c[0]},${c[1]},${c[2]},${a})`);
  const finite = (x) => x != null && Number.isFinite(x);
  function fmt(x) {
    if (!finite(x)) return '–';
    if (Number.isInteger(x) && Math.abs(x) < 1e15) return String(x);
    const a = Math.abs(x);
    if (a !== 0 && (a < 1e-4 || a >= 1e6)) return x.toExponential(5);
    return String(Number(x.toPrecision(7)));
  }
  const label = (c) => (meta.labels[c] ? meta.labels[c].label : c);
  const sym = (c) => (meta.labels[c] ? meta.labels[c].symbol : c);

  // ---- data -------------------------------------------------------------------------
  async function inflate() {
    const text = document.getElementById('gs-data').textContent.trim();
    const bin = atob(text);
    const u8 = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) u8[i] = bin.charCodeAt(i);
    const stream = new Blob([u8]).stream().pipeThrough(new DecompressionStream('gzip'));
    const buf = await new Response(stream).arrayBuffer();
    return new Float64Array(buf);
  }
  const T = { runs: {}, poincare: {}, spectrum: {}, cells: {}, branches: {}, curves: {} };
  const text = meta.text || {};
  let rowOf = new Map(); // job id -> runs row
  let pRows = new Map(); // job id -> poincare rows
  let sRows = new Map(); // job id -> spectrum rows

  function index(all) {
    for (const c of meta.columns) T[c.table][c.name] = all.subarray(c.offset, c.offset + c.len);
    const ids = T.runs.job_id;
    for (let r = 0; r < ids.length; r++) rowOf.set(ids[r], r);
    const group = (col, map) => {
      if (!col) return;
      for (let r = 0; r < col.length; r++) {
        let a = map.get(col[r]);
        if (!a) map.set(col[r], (a = []));
        a.push(r);
      }
    };
    group(T.poincare.job_id, pRows);
    group(T.spectrum.job_id, sRows);
  }
  const run = (col, row) => (T.runs[col] ? T.runs[col][row] : NaN);
  const txt = (col, row) => (text[col] ? text[col][row] : null);

  // ---- the study --------------------------------------------------------------------
  function header() {
    const s = meta.study;
    const h = $('study');
    h.append(el('h1', { text: s.name }));
    if (s.description) h.append(el('p', { class: 'desc', text: s.description }));
    const dl = el('dl');
    const add = (k, v) => {
      if (v == null || v === '') return;
      dl.append(el('dt', { text: k }), el('dd', { text: String(v) }));
    };
    add('system', s.system);
    add('profile', meta.profile || 'none (built-in defaults and the spec)');
    add('jobs', s.jobs + (s.shard ? ` (shard ${s.shard})` : ''));
    if (s.status_counts) add('status', Object.entries(s.status_counts).map(([k, v]) => `${k} ${v}`).join(', '));
    if (text.motion) {
      const m = {};
      for (const v of text.motion) m[v || 'none'] = (m[v || 'none'] || 0) + 1;
      add('motion', Object.entries(m).map(([k, v]) => `${k} ${v}`).join(', '));
    }
    if (s.wall_time_s != null) add('wall time', `${fmt(s.wall_time_s)} s` + (s.threads ? ` on ${s.threads} threads` : ''));
    add('spec hash', s.spec_hash);
    add('engine', s.engine_version ? `gearsweep ${s.engine_version} (commit ${s.git_commit}), ${s.model_version}` : null);
    add('command', s.command);
    h.append(dl);
    const d = el('details', {}, el('summary', { text: 'spec.toml' }), el('pre', { text: s.spec_toml || '' }));
    h.append(d);
    $('footer').textContent = `${meta.generator}; charts by uPlot ${meta.uplot} (MIT). Drag to zoom (a box), double-click to reset, wheel to zoom, shift-drag to pan; hover a point or cell for its job, click it for its panel.`;
  }

  // ---- controls ---------------------------------------------------------------------
  const varying = meta.axes.filter((a) => a.varies);
  const uniq = (col, rows) => {
    const s = new Set();
    for (const r of rows) s.add(run(col, r));
    return [...s].sort((a, b) => a - b);
  };
  const allRows = () => Array.from({ length: meta.rows.runs }, (_, i) => i);
  const state = { view: meta.view, x: null, y: null, color: null, sel: {}, dir: null };

  function select(name, options, value, onchange, title) {
    const s = el('select', { id: 'sel-' + name, 'aria-label': title || name });
    for (const [v, l] of options) {
      const o = el('option', { value: String(v), text: l });
      if (String(v) === String(value)) o.selected = true;
      s.append(o);
    }
    s.addEventListener('change', () => onchange(s.value));
    return el('label', {}, (title || name) + ' ', s);
  }

  function views() {
    const v = [];
    if (meta.rows.poincare > 0 && varying.length > 0) v.push(['bifurcation', 'bifurcation diagram']);
    if (meta.map_axes) v.push(['map', meta.view === 'map' && varying.some((a) => a.column.startsWith('x0_')) ? 'basin map' : 'state map']);
    if (varying.length > 0) v.push(['lines', 'a runs column over an axis']);
    if (meta.rows.poincare > 0) v.push(['poincare', 'Poincaré sections']);
    if (meta.rows.branches > 0) v.push(['branches', 'continuation branches']);
    if (meta.rows.curves > 0) v.push(['curves', 'two-parameter curves']);
    v.push(['table', 'runs table']);
    return v;
  }

  function controls() {
    const nav = $('controls');
    nav.textContent = '';
    nav.append(select('view', views(), state.view, (v) => { state.view = v; state.x = state.y = state.color = null; draw(); }, 'view'));
    const v = state.view;
    const numericRuns = Object.keys(T.runs).filter((c) => c !== 'job_id' && !c.startsWith('cell'));
    if (v === 'bifurcation' || v === 'lines') {
      state.x = state.x || varying[0].column;
      if (varying.length > 1)
        nav.append(select('x', varying.map((a) => [a.column, a.label]), state.x, (c) => { state.x = c; draw(); }, 'x'));
    }
    if (v === 'bifurcation' || v === 'poincare') {
      state.y = state.y || 'xh';
      nav.append(select('y', meta.state.map((c) => [c, c]), state.y, (c) => { state.y = c; draw(); }, 'y'));
    }
    if (v === 'poincare') {
      state.x = state.x && meta.state.includes(state.x) ? state.x : 'dxh';
      nav.append(select('x', meta.state.map((c) => [c, c]), state.x, (c) => { state.x = c; draw(); }, 'x'));
    }
    if (v === 'lines') {
      const dflt = meta.study.system === 'I' ? 'mean_force_N' : 'rms_xh';
      const varyingCols = numericRuns.filter((c) => { const u = uniq(c, allRows()); return u.length > 1 || c === dflt; });
      state.y = state.y || (varyingCols.includes(dflt) ? dflt : varyingCols[0]);
      nav.append(select('y', varyingCols.map((c) => [c, c]), state.y, (c) => { state.y = c; draw(); }, 'y'));
    }
    if (v === 'branches') {
      state.y = state.y === 'mu_max' ? 'mu_max' : 'response';
      nav.append(select('y', [['response', 'response (RMS of Xh)'], ['mu_max', 'log10 |μ1|']], state.y, (c) => { state.y = c; draw(); }, 'y'));
    }
    if (v === 'bifurcation') {
      const opts = [['motion', 'motion']];
      if (meta.hysteresis) opts.push(['direction', 'sweep direction']);
      if (meta.refined) opts.push(['level', 'refinement level']);
      state.color = state.color || (meta.hysteresis ? 'direction' : 'motion');
      nav.append(select('color', opts, state.color, (c) => { state.color = c; draw(); }, 'colour'));
    }
    if (v === 'map') {
      [state.x, state.y] = meta.map_axes;
      const att = T.runs.attractor && T.runs.attractor.some(finite);
      const opts = [['motion', 'motion']];
      if (att) opts.push(['attractor', 'attractor']);
      for (const c of numericRuns) if (c !== 'attractor' && uniq(c, allRows()).length > 1) opts.push([c, c]);
      state.color = state.color || (att && state.x.startsWith('x0_') ? 'attractor' : 'motion');
      nav.append(select('color', opts, state.color, (c) => { state.color = c; draw(); }, 'colour'));
    }
    // the other axes: one value each (what --select does on the command line)
    const fixed = v === 'table' || v === 'branches' || v === 'curves' ? [] : varying.filter((a) => v === 'poincare' || (a.column !== state.x && !(v === 'map' && a.column === state.y)));
    for (const a of fixed) {
      const vals = uniq(a.column, allRows());
      if (!(a.column in state.sel) || !vals.includes(state.sel[a.column])) state.sel[a.column] = vals[0];
      nav.append(select('axis-' + a.column, vals.map((x) => [x, fmt(x)]), state.sel[a.column], (x) => { state.sel[a.column] = Number(x); draw(); }, a.label));
    }
    for (const k of Object.keys(state.sel)) if (!fixed.some((a) => a.column === k)) delete state.sel[k];
    if (meta.hysteresis && v === 'map') {
      state.dir = state.dir || 'up';
      nav.append(select('direction', [['up', 'up'], ['down', 'down']], state.dir, (d) => { state.dir = d; draw(); }, 'direction'));
    } else state.dir = null;
    nav.append(el('button', { type: 'button', id: 'png', text: 'PNG', title: 'download the figure as PNG', onclick: downloadPng }));
    nav.append(el('span', { class: 'hint', text: 'SVG: gearsweep plot DIR --kind KIND --out FIG.svg' }));
  }

  /// runs rows of the current selection
  function selected() {
    const out = [];
    for (let r = 0; r < meta.rows.runs; r++) {
      let ok = true;
      for (const [c, x] of Object.entries(state.sel)) if (run(c, r) !== x) { ok = false; break; }
      if (ok && state.dir && txt('direction', r) !== state.dir) ok = false;
      if (ok) out.push(r);
    }
    return out;
  }

  // ---- colours ----------------------------------------------------------------------
  // the vocabulary is gearsweep's (src/plot/style.rs), the same as its figures'
  const motionCategory = (r) => meta.motion_category[r];
  const GREY = meta.none_colours;
  /// [categories [label, colour]], category of a runs row
  function categories(kind, rows) {
    if (kind === 'motion') return [meta.motion_categories, motionCategory];
    if (kind === 'direction') return [[['up sweep', meta.palette[0]], ['down sweep', meta.palette[1]], ['no direction', GREY.no_direction]], (r) => ({ up: 0, down: 1 })[txt('direction', r)] ?? 2];
    if (kind === 'level') {
      const levels = uniq('level', rows).filter(finite);
      return [levels.map((l, i) => [`level ${l}`, meta.palette[i % meta.palette.length]]), (r) => levels.indexOf(run('level', r))];
    }
    if (kind === 'attractor') {
      const a = T.runs.attractor;
      let count = 0;
      for (const r of rows) if (finite(a[r])) count = Math.max(count, a[r] + 1);
      const shown = count > meta.palette.length ? meta.palette.length - 1 : count;
      const cats = [];
      for (let i = 0; i < shown; i++) {
        const first = rows.find((r) => a[r] === i);
        const m = first == null ? '' : txt('motion', first) === 'periodic' ? `: periodic ${run('motion_n', first)}T` : `: ${(txt('motion', first) || '').replace('_', '-')}`;
        cats.push([`attractor ${i}${m}`, meta.palette[i]]);
      }
      if (shown < count) cats.push([`attractors ${shown} to ${count - 1}`, GREY.rest]);
      const none = cats.length;
      cats.push(['no record (not ok)', GREY.none]);
      return [cats, (r) => (finite(a[r]) ? Math.min(a[r], shown) : none)];
    }
    return null;
  }
  // viridis, 9 stops; a diverging blue-white-red for exponents
  const VIRIDIS = [[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141], [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37]];
  const DIVERGING = [[33, 102, 172], [103, 169, 207], [209, 229, 240], [247, 247, 247], [253, 219, 199], [239, 138, 98], [178, 24, 43]];
  function ramp(stops, t) {
    t = Math.min(1, Math.max(0, t)) * (stops.length - 1);
    const i = Math.min(stops.length - 2, Math.floor(t)), f = t - i;
    return stops[i].map((c, k) => Math.round(c + f * (stops[i + 1][k] - c)));
  }

  // ---- charts -----------------------------------------------------------------------
  let charts = [];
  function destroy() {
    for (const c of charts) c.destroy();
    charts = [];
    $('chart-main').textContent = '';
    $('chart-lyap').textContent = '';
    $('legend').textContent = '';
    $('transitions').textContent = '';
    hideTip();
  }
  const width = () => Math.max(360, $('figure').clientWidth - 10);

  // wheel zoom and shift-drag pan on both scales of a chart (uPlot has drag-zoom and
  // double-click reset built in)
  function wheelPan(u, keys) {
    u.over.addEventListener('wheel', (e) => {
      e.preventDefault();
      const f = e.deltaY < 0 ? 0.8 : 1.25;
      const b = u.over.getBoundingClientRect();
      u.batch(() => {
        for (const k of keys) {
          const s = u.scales[k];
          const at = u.posToVal(k === 'x' ? e.clientX - b.left : e.clientY - b.top, k);
          u.setScale(k, { min: at - (at - s.min) * f, max: at + (s.max - at) * f });
        }
      });
    }, { passive: false });
    u.over.addEventListener('mousedown', (e) => {
      if (!e.shiftKey) return;
      e.stopPropagation();
      e.preventDefault();
      const start = { x: e.clientX, y: e.clientY, sx: { ...u.scales.x }, sy: { ...u.scales.y } };
      const move = (m) => {
        const dx = ((m.clientX - start.x) / u.over.clientWidth) * (start.sx.max - start.sx.min);
        const dy = ((m.clientY - start.y) / u.over.clientHeight) * (start.sy.max - start.sy.min);
        u.batch(() => {
          u.setScale('x', { min: start.sx.min - dx, max: start.sx.max - dx });
          if (keys.includes('y')) u.setScale('y', { min: start.sy.min + dy, max: start.sy.max + dy });
        });
      };
      const up = () => { document.removeEventListener('mousemove', move); document.removeEventListener('mouseup', up); };
      document.addEventListener('mousemove', move);
      document.addEventListener('mouseup', up);
    }, true);
  }

  // a click that is not the end of a drag
  function onClick(u, f) {
    let down = null;
    u.over.addEventListener('mousedown', (e) => { down = [e.clientX, e.clientY]; });
    u.over.addEventListener('click', (e) => {
      if (down && Math.hypot(e.clientX - down[0], e.clientY - down[1]) > 3) return;
      f(e);
    });
  }

  function legend(cats, counts) {
    const lg = $('legend');
    lg.textContent = '';
    cats.forEach(([l, c], i) => {
      if (counts && !counts[i]) return;
      lg.append(el('span', { 'data-cat': String(i) }, el('span', { class: 'sw', style: `background:${rgb(c)}` }), `${l}${counts ? ` (${counts[i]})` : ''}`));
    });
  }

  /// A scatter of points (x sorted), one uPlot series per category; returns the chart and
  /// a finder of the point nearest the cursor.
  function scatter(target, opts) {
    const { xs, ys, cat, cats, xLabel, yLabel, height, size, lines } = opts;
    const n = xs.length;
    const series = [{}];
    const data = [xs];
    const counts = cats.map(() => 0);
    for (let k = 0; k < cats.length; k++) {
      const col = new Array(n).fill(null);
      for (let i = 0; i < n; i++) if (cat[i] === k && finite(ys[i])) { col[i] = ys[i]; counts[k]++; }
      data.push(col);
      series.push({
        label: cats[k][0],
        stroke: rgb(cats[k][1]),
        fill: undefined,
        width: lines ? 1.5 : 0,
        paths: lines ? undefined : () => null,
        spanGaps: true,
        // the points are drawn below (draw hook), all of them, and counted there
        points: { show: false },
        show: counts[k] > 0,
      });
    }
    const stat = { drawn: 0 };
    const yRange = (u, dmin, dmax) => {
      const x0 = finite(u.scales.x.min) ? u.scales.x.min : -Infinity, x1 = finite(u.scales.x.max) ? u.scales.x.max : Infinity;
      let lo = Infinity, hi = -Infinity;
      for (let i = 0; i < n; i++) {
        const y = ys[i];
        if (!finite(y) || xs[i] < x0 || xs[i] > x1) continue;
        if (y < lo) lo = y;
        if (y > hi) hi = y;
      }
      if (!(lo <= hi)) { lo = dmin; hi = dmax; }
      if (!finite(lo) || !finite(hi)) return [0, 1];
      const pad = hi > lo ? 0.05 * (hi - lo) : Math.abs(hi) * 0.1 || 1;
      return [lo - pad, hi + pad];
    };
    const u = new uPlot({
      width: opts.width || width(),
      height: height || 480,
      legend: { show: false },
      cursor: { drag: { x: true, y: true, uni: 30 }, points: { show: false }, focus: { prox: -1 } },
      // y from every finite point inside the x range: uPlot's own range would take the
      // data of its x window, whose ends stop at the first of equal x values (a
      // bifurcation diagram has a column of points per x)
      scales: { x: { time: false }, y: { range: (u, dmin, dmax) => yRange(u, dmin, dmax) } },
      axes: [{ label: xLabel, stroke: '#333', grid: { stroke: '#eee' } }, { label: yLabel, stroke: '#333', grid: { stroke: '#eee' }, size: 70 }],
      series: series,
      hooks: {
        draw: [(u) => {
          // every finite point of a shown series inside both scales, as a square of
          // `size` CSS pixels; `stat.drawn` counts what was drawn
          let d = 0;
          const t0 = performance.now();
          const [x0, x1, y0, y1] = [u.scales.x.min, u.scales.x.max, u.scales.y.min, u.scales.y.max];
          const c = u.ctx, px = (size == null ? 3 : size) * devicePixelRatio, h = px / 2;
          c.save();
          c.beginPath();
          c.rect(u.bbox.left, u.bbox.top, u.bbox.width, u.bbox.height);
          c.clip();
          for (let s = 1; s < u.series.length; s++) {
            if (!u.series[s].show) continue;
            c.fillStyle = rgb(cats[s - 1][1]);
            const col = u.data[s];
            for (let i = 0; i < n; i++) {
              const y = col[i];
              if (y == null || y < y0 || y > y1 || xs[i] < x0 || xs[i] > x1) continue;
              d++;
              if (px > 0) c.fillRect(u.valToPos(xs[i], 'x', true) - h, u.valToPos(y, 'y', true) - h, px, px);
            }
          }
          c.restore();
          stat.drawn = d;
          stat.ms = performance.now() - t0;
          if (opts.afterDraw) opts.afterDraw(u);
        }],
        setScale: [(u, key) => { if (opts.onScale) opts.onScale(u, key); }],
      },
    }, data, target);
    // the point nearest the cursor, within 8 px
    const nearest = (left, top) => {
      if (left < 0 || n === 0) return -1;
      const lo = u.posToVal(left - 8, 'x'), hi = u.posToVal(left + 8, 'x');
      let a = 0, b = n;
      while (a < b) { const m = (a + b) >> 1; if (xs[m] < lo) a = m + 1; else b = m; }
      let best = -1, bd = 64;
      for (let i = a; i < n && xs[i] <= hi; i++) {
        if (!finite(ys[i]) || !u.series[cat[i] + 1].show) continue;
        const dx = u.valToPos(xs[i], 'x') - left, dy = u.valToPos(ys[i], 'y') - top;
        const d = dx * dx + dy * dy;
        if (d <= bd) { bd = d; best = i; }
      }
      return best;
    };
    return { u, stat, nearest, counts };
  }

  function tipFor(r, left, top, u) {
    const tip = $('tip');
    const job = run('job_id', r);
    const rows = [['job', String(job)]];
    const values = { job_id: job };
    for (const a of meta.axes) for (const c of a.columns) {
      rows.push([sym(c), fmt(run(c, r))]);
      values[c] = run(c, r);
    }
    const m = txt('motion', r);
    rows.push(['motion', m == null ? '–' : m + (m === 'periodic' ? ` ${run('motion_n', r)}T` : '')]);
    values.motion = m;
    for (const [c, l] of [['motion_n', 'motion_n'], ['top_lyapunov', 'λ1'], ['test01_K', 'K'], ['poincare_spread', 'spread']]) {
      if (!(c in T.runs)) continue;
      rows.push([l, fmt(run(c, r))]);
      values[c] = finite(run(c, r)) ? run(c, r) : null;
    }
    const st = txt('status', r);
    if (st && st !== 'ok') rows.push(['status', st]);
    const d = txt('direction', r);
    if (d) rows.push(['direction', d]);
    if (meta.refined) rows.push(['level', fmt(run('level', r))]);
    tip.textContent = '';
    tip.append(el('table', {}, ...rows.map(([k, v]) => el('tr', {}, el('td', { text: k }), el('td', { text: v })))));
    tip.dataset.job = String(job);
    tip.hidden = false;
    const box = u.over.getBoundingClientRect(), fig = $('figure').getBoundingClientRect();
    let x = box.left - fig.left + left + 14, y = box.top - fig.top + top + 14;
    if (x + tip.offsetWidth > fig.width) x -= tip.offsetWidth + 28;
    tip.style.left = x + 'px';
    tip.style.top = y + 'px';
    R.hover = { job, row: r, values };
  }
  function hideTip() {
    $('tip').hidden = true;
    R.hover = null;
  }

  /// hover and click on a chart whose finder gives a runs row
  function interact(u, rowAt) {
    u.over.addEventListener('mousemove', () => {
      const r = rowAt(u.cursor.left, u.cursor.top);
      if (r == null || r < 0) hideTip();
      else tipFor(r, u.cursor.left, u.cursor.top, u);
    });
    u.over.addEventListener('mouseleave', hideTip);
    onClick(u, () => {
      const r = rowAt(u.cursor.left, u.cursor.top);
      if (r != null && r >= 0) openPanel(r);
    });
  }

  // ---- views ------------------------------------------------------------------------
  function bifurcation() {
    const rows = selected();
    const byX = rows.slice().sort((a, b) => run(state.x, a) - run(state.x, b) || a - b);
    const [cats, catOf] = categories(state.color, rows);
    const pts = []; // [x, y, cat, runs row, poincare row]
    for (const r of byX) {
      const pr = pRows.get(run('job_id', r)) || [];
      const c = catOf(r), x = run(state.x, r);
      for (const p of pr) pts.push([x, T.poincare[state.y][p], c, r, p]);
    }
    pts.sort((a, b) => a[0] - b[0]);
    const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]), cat = pts.map((p) => p[2]);
    let lyap = null;
    const lines = transitionsFor(rows);
    const sc = scatter($('chart-main'), {
      xs, ys, cat, cats, xLabel: label(state.x), yLabel: `Poincaré ${label(state.y)}`, height: 440,
      size: pts.length > 20000 ? 2 : 3,
      afterDraw: (u) => marks(u, lines),
      onScale: (u, key) => { if (key === 'x' && lyap) follow(u, lyap.u); },
    });
    charts.push(sc.u);
    wheelPan(sc.u, ['x', 'y']);
    interact(sc.u, (l, t) => { const i = sc.nearest(l, t); return i < 0 ? -1 : pts[i][3]; });
    legend(cats, sc.counts);
    R.main = { view: 'bifurcation', selection: { ...state.sel }, get drawn() { return sc.stat.drawn; }, get drawMs() { return sc.stat.ms; }, points: pts.length, u: sc.u,
      pointPx: (job, k) => { const i = pts.findIndex((p) => run('job_id', p[3]) === job && (k == null || T.poincare.k[p[4]] === k)); return i < 0 ? null : pagePx(sc.u, xs[i], ys[i]); } };
    // λ1 beneath, over the same x
    if (T.runs.top_lyapunov && rows.some((r) => finite(run('top_lyapunov', r)))) {
      const lx = byX.map((r) => run(state.x, r));
      const ly = byX.map((r) => run('top_lyapunov', r));
      const lc = byX.map((r) => (meta.hysteresis && state.color === 'direction' ? catOf(r) : 0));
      const lcats = meta.hysteresis && state.color === 'direction' ? cats : [['λ1', [60, 60, 60]]];
      lyap = scatter($('chart-lyap'), { xs: lx, ys: ly, cat: lc, cats: lcats, xLabel: label(state.x), yLabel: 'λ1 (1/τ)', height: 200, size: 4, lines: true,
        afterDraw: (u) => { zero(u); marks(u, lines, true); },
        onScale: (u, key) => { if (key === 'x') follow(u, sc.u); } });
      charts.push(lyap.u);
      interact(lyap.u, (l, t) => { const i = lyap.nearest(l, t); return i < 0 ? -1 : byX[i]; });
    }
    transitionsTable(lines);
  }

  /// the x range of chart `b` follows chart `a`'s (a no-op once they agree, so the two
  /// charts' hooks do not call each other forever)
  function follow(a, b) {
    const [x0, x1] = [a.scales.x.min, a.scales.x.max];
    if (!finite(x0) || !finite(x1)) return;
    if (b.scales.x.min !== x0 || b.scales.x.max !== x1) b.setScale('x', { min: x0, max: x1 });
  }

  function zero(u) {
    const y = u.valToPos(0, 'y', true);
    if (!(y >= u.bbox.top && y <= u.bbox.top + u.bbox.height)) return;
    const c = u.ctx;
    c.save();
    c.strokeStyle = '#999';
    c.setLineDash([4, 4]);
    c.beginPath();
    c.moveTo(u.bbox.left, y);
    c.lineTo(u.bbox.left + u.bbox.width, y);
    c.stroke();
    c.restore();
  }

  const KIND_COLOURS = meta.kind_colours;
  /// the located transitions on the line the view shows
  function transitionsFor(rows) {
    const on = new Set(rows.map((r) => run('job_id', r)));
    return (meta.bifurcations || []).filter((b) => b.axis === state.x && on.has(b.job_a) && on.has(b.job_b));
  }
  /// the located transitions: a tick at the top of the diagram (full lines with `full`)
  function marks(u, lines, full) {
    if (!lines.length) return;
    const c = u.ctx;
    c.save();
    c.beginPath();
    c.rect(u.bbox.left, u.bbox.top, u.bbox.width, u.bbox.height);
    c.clip();
    c.setLineDash(full ? [3, 4] : []);
    c.lineWidth = full ? 1 : 2 * devicePixelRatio;
    for (const b of lines) {
      const x = u.valToPos(b.located, 'x', true);
      c.strokeStyle = rgb(KIND_COLOURS[b.kind] || KIND_COLOURS.other, full ? 0.45 : 0.9);
      c.beginPath();
      c.moveTo(x, u.bbox.top);
      c.lineTo(x, full ? u.bbox.top + u.bbox.height : u.bbox.top + 14 * devicePixelRatio);
      c.stroke();
    }
    c.restore();
  }
  function transitionsTable(lines) {
    const t = $('transitions');
    t.textContent = '';
    if (!meta.bifurcations || !meta.bifurcations.length) return;
    t.append(el('h2', { text: `Located transitions on this line (${lines.length} of ${meta.bifurcations.length} in bifurcations.parquet)` }));
    if (!lines.length) return;
    const cols = ['kind', 'located', 'width', 'side_a', 'side_b', 'direction', 'multiplier_re', 'multiplier_im', 'reason'];
    const tb = el('table', {}, el('tr', {}, ...cols.map((c) => el('th', { text: c }))));
    for (const b of lines) {
      const tr = el('tr', { class: 'hit', title: `zoom to the bracket [${fmt(b.a)}, ${fmt(b.b)}]` }, ...cols.map((c) => {
        const v = b[c];
        const td = el('td', { text: typeof v === 'number' ? fmt(v) : v == null ? '–' : String(v) });
        if (c === 'kind') td.style.color = rgb(KIND_COLOURS[b.kind] || KIND_COLOURS.other);
        return td;
      }));
      tr.addEventListener('click', () => { const w = Math.max(b.b - b.a, 1e-12); charts[0].setScale('x', { min: b.a - 2 * w, max: b.b + 2 * w }); });
      tb.append(tr);
    }
    t.append(tb);
  }

  function pagePx(u, x, y) {
    const b = u.over.getBoundingClientRect();
    return { x: b.left + u.valToPos(x, 'x'), y: b.top + u.valToPos(y, 'y') };
  }

  function map() {
    const rows = selected();
    // coarse cells first: the finer levels of a refined grid draw over them
    rows.sort((a, b) => (run('level', a) || 0) - (run('level', b) || 0) || a - b);
    const C = T.cells;
    let cats = null, catOf = null, value = null, lo = 0, hi = 1;
    const cc = categories(state.color, rows);
    if (cc) [cats, catOf] = cc;
    else {
      value = (r) => run(state.color, r);
      const v = rows.map(value).filter(finite);
      lo = Math.min(...v); hi = Math.max(...v);
      if (/lyapunov/.test(state.color)) { const m = Math.max(Math.abs(lo), Math.abs(hi)) || 1; lo = -m; hi = m; }
    }
    const colour = (r) => {
      if (cats) return cats[catOf(r)] ? cats[catOf(r)][1] : [200, 200, 200];
      const v = value(r);
      if (!finite(v)) return [200, 200, 200];
      const t = hi > lo ? (v - lo) / (hi - lo) : 0.5;
      return ramp(/lyapunov/.test(state.color) ? DIVERGING : VIRIDIS, t);
    };
    const fill = rows.map((r) => rgb(colour(r)));
    let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
    for (const r of rows) { x0 = Math.min(x0, C.x_lo[r]); x1 = Math.max(x1, C.x_hi[r]); y0 = Math.min(y0, C.y_lo[r]); y1 = Math.max(y1, C.y_hi[r]); }
    const stat = { drawn: 0 };
    const u = new uPlot({
      width: width(), height: 520, legend: { show: false },
      cursor: { drag: { x: true, y: true, uni: 30 }, points: { show: false } },
      scales: { x: { time: false, range: (u, a, b) => [a, b] }, y: { range: (u, a, b) => [a, b] } },
      axes: [{ label: label(state.x), stroke: '#333', grid: { show: false } }, { label: label(state.y), stroke: '#333', grid: { show: false }, size: 70 }],
      series: [{}, { paths: () => null, points: { show: false } }],
      hooks: {
        draw: [(u) => {
          const c = u.ctx;
          c.save();
          c.beginPath();
          c.rect(u.bbox.left, u.bbox.top, u.bbox.width, u.bbox.height);
          c.clip();
          let d = 0;
          const [sx0, sx1, sy0, sy1] = [u.scales.x.min, u.scales.x.max, u.scales.y.min, u.scales.y.max];
          rows.forEach((r, i) => {
            if (C.x_hi[r] < sx0 || C.x_lo[r] > sx1 || C.y_hi[r] < sy0 || C.y_lo[r] > sy1) return;
            const a = u.valToPos(C.x_lo[r], 'x', true), b = u.valToPos(C.x_hi[r], 'x', true);
            const p = u.valToPos(C.y_hi[r], 'y', true), q = u.valToPos(C.y_lo[r], 'y', true);
            c.fillStyle = fill[i];
            c.fillRect(a, p, Math.max(b - a, 0.5), Math.max(q - p, 0.5));
            d++;
          });
          c.restore();
          stat.drawn = d;
        }],
      },
    }, [[x0, x1], [y0, y1]], $('chart-main'));
    charts.push(u);
    wheelPan(u, ['x', 'y']);
    const rowAt = (left, top) => {
      if (left < 0) return -1;
      const x = u.posToVal(left, 'x'), y = u.posToVal(top, 'y');
      for (let i = rows.length - 1; i >= 0; i--) {
        const r = rows[i];
        if (x >= C.x_lo[r] && x <= C.x_hi[r] && y >= C.y_lo[r] && y <= C.y_hi[r]) return r;
      }
      return -1;
    };
    interact(u, rowAt);
    if (cats) {
      const counts = cats.map(() => 0);
      for (const r of rows) counts[catOf(r)]++;
      legend(cats, counts);
    } else {
      $('legend').append(`${state.color}: `, el('span', { class: 'sw', style: `background:${rgb(colour(rows.find((r) => value(r) === lo) ?? rows[0]))}` }), `${fmt(lo)} … `, el('span', { class: 'sw', style: `background:${rgb(colour(rows.find((r) => value(r) === hi) ?? rows[0]))}` }), fmt(hi));
    }
    R.main = { view: 'map', selection: { ...state.sel }, direction: state.dir, get drawn() { return stat.drawn; }, points: rows.length, u,
      pointPx: (job) => { const r = rowOf.get(job); return pagePx(u, 0.5 * (C.x_lo[r] + C.x_hi[r]), 0.5 * (C.y_lo[r] + C.y_hi[r])); } };
  }

  function lines() {
    const rows = selected().sort((a, b) => run(state.x, a) - run(state.x, b) || a - b);
    const hyst = meta.hysteresis;
    const [cats, catOf] = hyst ? categories('direction', rows) : [[[state.y, meta.palette[0]]], () => 0];
    // one series per category, each sorted by x: uPlot's x must be shared, so a series is
    // null where another's point is
    const xs = rows.map((r) => run(state.x, r)), ys = rows.map((r) => run(state.y, r)), cat = rows.map(catOf);
    const sc = scatter($('chart-main'), { xs, ys, cat, cats, xLabel: label(state.x), yLabel: label(state.y), height: 440, size: 5, lines: true });
    charts.push(sc.u);
    wheelPan(sc.u, ['x', 'y']);
    interact(sc.u, (l, t) => { const i = sc.nearest(l, t); return i < 0 ? -1 : rows[i]; });
    legend(cats, sc.counts);
    R.main = { view: 'lines', selection: { ...state.sel }, get drawn() { return sc.stat.drawn; }, points: rows.length, u: sc.u,
      pointPx: (job) => { const i = rows.findIndex((r) => run('job_id', r) === job); return i < 0 ? null : pagePx(sc.u, xs[i], ys[i]); } };
  }

  function sections() {
    const rows = selected();
    const cats = rows.slice(0, 10).map((r, i) => [`job ${run('job_id', r)}`, meta.palette[i]]);
    if (rows.length > 10) cats.push([`${rows.length - 10} more jobs`, [170, 170, 170]]);
    const pts = [];
    rows.forEach((r, i) => { for (const p of pRows.get(run('job_id', r)) || []) pts.push([T.poincare[state.x][p], T.poincare[state.y][p], Math.min(i, 10), r, p]); });
    pts.sort((a, b) => a[0] - b[0]);
    const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]), cat = pts.map((p) => p[2]);
    const sc = scatter($('chart-main'), { xs, ys, cat, cats, xLabel: label(state.x), yLabel: label(state.y), height: 480, size: 3 });
    charts.push(sc.u);
    wheelPan(sc.u, ['x', 'y']);
    interact(sc.u, (l, t) => { const i = sc.nearest(l, t); return i < 0 ? -1 : pts[i][3]; });
    legend(cats, sc.counts);
    R.main = { view: 'poincare', selection: { ...state.sel }, get drawn() { return sc.stat.drawn; }, points: pts.length, u: sc.u,
      pointPx: (job, k) => { const i = pts.findIndex((p) => run('job_id', p[3]) === job && (k == null || T.poincare.k[p[4]] === k)); return i < 0 ? null : pagePx(sc.u, xs[i], ys[i]); } };
  }

  function table() {
    const rows = selected();
    const cols = ['job_id', ...meta.axes.flatMap((a) => a.columns), 'status', 'motion', 'motion_n', 'top_lyapunov', 'rms_xh', 'mean_force_N'].filter((c) => c in T.runs || c in text);
    const tb = el('table', {}, el('tr', {}, ...cols.map((c) => el('th', { text: sym(c) }))));
    for (const r of rows.slice(0, 2000)) {
      const tr = el('tr', { class: 'hit' }, ...cols.map((c) => el('td', { text: c in text ? txt(c, r) ?? '–' : fmt(run(c, r)) })));
      tr.addEventListener('click', () => openPanel(r));
      tb.append(tr);
    }
    $('chart-main').append(tb);
    R.main = { view: 'table', drawn: Math.min(rows.length, 2000), points: rows.length };
  }

  /// `[continue]`'s branches over their parameter: stable and unstable points, the
  /// located special points in their kinds' colours (as `plot --kind branches`)
  function branches() {
    const B = T.branches, C = meta.continuation;
    const kinds = Object.keys(C.colours);
    const cats = [['stable', meta.palette[0]], ['unstable', [200, 60, 60]], ...kinds.map((k) => [k, C.colours[k]])];
    const yOf = (i) => (state.y === 'mu_max' ? Math.log10(B.mu_max[i]) : B.response[i]);
    const idx = [...Array(meta.rows.branches).keys()].filter((i) => finite(B.p[i]) && finite(yOf(i))).sort((a, b) => B.p[a] - B.p[b] || a - b);
    const cat = idx.map((i) => { const k = C.special[i] ? kinds.indexOf(C.special[i]) : -1; return k >= 0 ? 2 + k : B.unstable[i] > 0 ? 1 : 0; });
    const xs = idx.map((i) => B.p[i]), ys = idx.map(yOf);
    const yLabel = state.y === 'mu_max' ? 'log10 of the leading |μ| (over the orbit\'s period)' : 'RMS of Xh over the orbit';
    const sc = scatter($('chart-main'), { xs, ys, cat, cats, xLabel: label(C.parameter), yLabel, height: 460, size: 5 });
    charts.push(sc.u);
    wheelPan(sc.u, ['x', 'y']);
    interact(sc.u, (l, t) => { const i = sc.nearest(l, t); return i < 0 ? -1 : rowOf.get(B.job_id[idx[i]]) ?? -1; });
    legend(cats, sc.counts);
    R.main = { view: 'branches', selection: {}, get drawn() { return sc.stat.drawn; }, points: idx.length, u: sc.u,
      pointPx: (job, b, p) => { const i = idx.findIndex((r) => B.job_id[r] === job && B.branch[r] === b && B.point[r] === p); return i < 0 ? null : pagePx(sc.u, xs[i], ys[i]); } };
  }

  /// `[continue.curve]`'s curves: the branch's parameter across, the second up
  function curves() {
    const K = T.curves, C = meta.continuation;
    const kinds = Object.keys(C.colours);
    const cats = kinds.map((k) => [k, C.colours[k]]);
    const idx = [...Array(meta.rows.curves).keys()].filter((i) => finite(K.p[i]) && finite(K.p2[i])).sort((a, b) => K.p[a] - K.p[b] || a - b);
    const cat = idx.map((i) => Math.max(0, kinds.indexOf(C.kind[i])));
    const xs = idx.map((i) => K.p[i]), ys = idx.map((i) => K.p2[i]);
    const sc = scatter($('chart-main'), { xs, ys, cat, cats, xLabel: label(C.parameter), yLabel: label(C.second || 'p2'), height: 460, size: 6 });
    charts.push(sc.u);
    wheelPan(sc.u, ['x', 'y']);
    interact(sc.u, (l, t) => { const i = sc.nearest(l, t); return i < 0 ? -1 : rowOf.get(K.job_id[idx[i]]) ?? -1; });
    legend(cats, sc.counts);
    R.main = { view: 'curves', selection: {}, get drawn() { return sc.stat.drawn; }, points: idx.length, u: sc.u };
  }

  // ---- the panel of one job -----------------------------------------------------------
  function rerun(r) {
    const rr = meta.rerun;
    const parts = ['gearsweep single', `--system ${rr.system}`, ...rr.base, ...rr.vary.map((c) => `--set ${c}=${run(c, r)}`), ...rr.flags, `--job-id ${run('job_id', r)}`];
    return parts.join(' ');
  }
  const panelState = { x: 'xh', y: 'dxh' };
  function openPanel(r) {
    const p = $('panel');
    for (const c of p.querySelectorAll('.uplot')) c.remove();
    if (R.panel && R.panel.charts) for (const c of R.panel.charts) c.destroy();
    p.textContent = '';
    const job = run('job_id', r);
    p.append(el('button', { type: 'button', class: 'close', text: '×', title: 'close', onclick: emptyPanel }));
    p.append(el('h2', { text: `job ${job}` }));
    p.dataset.job = String(job);
    const info = [];
    for (const a of meta.axes) for (const c of a.columns) info.push([sym(c), fmt(run(c, r))]);
    for (const c of ['status', 'motion', 'direction', 'settled', 'system_i_at']) if (txt(c, r) != null) info.push([c, txt(c, r)]);
    for (const c of ['motion_n', 'motion_groups', 'top_lyapunov', 'top_lyapunov_err', 'test01_K', 'poincare_spread', 'floquet_max', 'floquet_window', 'floquet_err', 'forcing_period', 'extra_records', 'attractor', 'level', 'rms_xh', 'mean_force_N', 'wear_initial_max_um', 'flash_max_K', 'wear_dynamic_max_um', 'periods_done'])
      if (c in T.runs && finite(run(c, r))) info.push([c, fmt(run(c, r))]);
    p.append(el('table', {}, ...info.map(([k, v]) => el('tr', {}, el('td', { text: k }), el('td', { text: v })))));
    if (txt('message', r)) p.append(el('p', { class: 'hint', text: txt('message', r) }));
    if (txt('settle_note', r)) p.append(el('p', { class: 'hint', text: `settled: ${txt('settle_note', r)}` }));
    const mu = (meta.multipliers || [])[r];
    if (mu && mu.length) {
      const n = run('motion_n', r), w = run('floquet_window', r), e = run('floquet_err', r);
      const over = finite(w) ? `of the ${w}-period map` : 'of the orbit';
      const err = finite(e) ? `, error ${fmt(e)} from the next window` : '';
      const rows = mu.map(([re, im]) => el('tr', {}, el('td', { text: Math.abs(im) > 0 ? `${re.toFixed(6)} ${im < 0 ? '−' : '+'} ${Math.abs(im).toFixed(6)}i` : re.toFixed(6) }), el('td', { text: Math.hypot(re, im).toFixed(6) })));
      p.append(el('h2', { text: `Floquet multipliers (${over}, per ${finite(n) ? n : 1}T${err})` }), el('table', { id: 'panel-multipliers' }, el('tr', {}, el('th', { text: 'μ' }), el('th', { text: '|μ|' })), ...rows));
    }
    const pr = pRows.get(job) || [];
    const made = [];
    let pts = [];
    if (pr.length) {
      const box = el('div', { id: 'panel-poincare' });
      const pick = (which) => select('panel-' + which, meta.state.map((c) => [c, c]), panelState[which], (c) => { panelState[which] = c; openPanel(r); }, which);
      p.append(el('h2', { text: `Poincaré section (${pr.length} points)` }), el('div', {}, pick('x'), ' ', pick('y')), box);
      pts = pr.map((i) => [T.poincare[panelState.x][i], T.poincare[panelState.y][i]]).sort((a, b) => a[0] - b[0]);
      const sc = scatter(box, { xs: pts.map((q) => q[0]), ys: pts.map((q) => q[1]), cat: pts.map(() => 0), cats: [['Poincaré', [214, 39, 40]]], xLabel: panelState.x, yLabel: panelState.y, height: 300, width: 420, size: 4 });
      made.push(sc.u);
      R.panel = { job, charts: made, points: pts, get drawn() { return sc.stat.drawn; }, x: panelState.x, y: panelState.y };
    } else {
      p.append(el('p', { class: 'hint', text: 'no Poincaré points (the spec did not ask for them, or the job stopped)' }));
      R.panel = { job, charts: made, points: [], drawn: 0 };
    }
    const sr = sRows.get(job) || [];
    if (sr.length) {
      const box = el('div', { id: 'panel-spectrum' });
      p.append(el('h2', { text: 'spectrum of Xh' }), box);
      const s = sr.map((i) => [T.spectrum.freq_ratio[i], T.spectrum.amplitude[i]]).sort((a, b) => a[0] - b[0]);
      const sc = scatter(box, { xs: s.map((q) => q[0]), ys: s.map((q) => q[1]), cat: s.map(() => 0), cats: [['amplitude', [31, 119, 180]]], xLabel: 'f / f_m', yLabel: 'amplitude of Xh', height: 220, width: 420, size: 0, lines: true });
      made.push(sc.u);
    }
    const cmd = rerun(r);
    p.append(el('h2', { text: 'run it alone' }), el('pre', { id: 'rerun', text: cmd }));
    if (meta.rerun.seeded) p.append(el('p', { class: 'hint', text: 'this spec seeds each job from the one before (seed_from_previous): single starts from the default initial state, so its attractor may differ' }));
    else if (meta.axes.some((a) => a.column.startsWith('x0_'))) p.append(el('p', { class: 'hint', text: 'single starts from the default initial state (MODEL.md section 6), not from this job\'s initial condition' }));
    p.append(el('button', { type: 'button', text: 'copy', onclick: () => navigator.clipboard && navigator.clipboard.writeText(cmd) }));
  }

  function emptyPanel() {
    if (R.panel && R.panel.charts) for (const c of R.panel.charts) c.destroy();
    R.panel = null;
    const p = $('panel');
    p.textContent = '';
    delete p.dataset.job;
    p.append(el('p', { class: 'hint', text: 'Click a point or cell: its job\'s values, Poincaré section, spectrum and the command that runs it alone appear here.' }));
  }

  function downloadPng() {
    const u = charts[0];
    if (!u) return;
    const a = el('a', { download: `${meta.study.name}-${state.view}.png`, href: u.ctx.canvas.toDataURL('image/png') });
    document.body.append(a);
    a.click();
    a.remove();
  }

  function draw() {
    destroy();
    controls();
    ({ bifurcation, map, lines, poincare: sections, table, branches, curves })[state.view]();
  }

  async function main() {
    try {
      index(await inflate());
      header();
      emptyPanel();
      draw();
      let t;
      window.addEventListener('resize', () => { clearTimeout(t); t = setTimeout(draw, 200); });
      R.t = { ready_ms: performance.now() };
      R.ready = true;
    } catch (e) {
      R.errors.push(String(e));
      document.body.prepend(el('p', { style: 'color:#b00', text: `the report could not be drawn: ${e}` }));
      console.error(e);
    }
  }
  main();
})();
