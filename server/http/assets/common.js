// Shared by every page: API reads, polling, DOM helpers, number formats and
// a Chart.js plugin for error bars. Written for granlab; no framework.
'use strict';

const GL = (() => {
  const page = document.body.dataset;

  async function api(path) {
    const r = await fetch(path, { credentials: 'same-origin', headers: { Accept: 'application/json' } });
    if (r.status === 401) { location.href = '/login?next=' + encodeURIComponent(location.pathname + location.search); throw new Error('login needed'); }
    const body = await r.json().catch(() => ({}));
    if (!r.ok) throw new Error((body.error && body.error.message) || ('HTTP ' + r.status));
    return body;
  }

  // Every page of a paginated list, following next_page_token from `token`.
  // Returns the items and the token to resume from later (the last page's
  // last key), so a live page asks only for rows stored since.
  async function pages(path, token, limit) {
    const items = [];
    let next = token || '';
    for (;;) {
      const sep = path.includes('?') ? '&' : '?';
      const p = await api(path + sep + 'limit=' + (limit || 1000) + (next ? '&page_token=' + encodeURIComponent(next) : ''));
      items.push(...p.items);
      if (!p.next_page_token) {
        if (p.items.length) next = lastKey(path, p.items[p.items.length - 1], next);
        return { items, token: next };
      }
      next = p.next_page_token;
    }
  }
  // The token a page would end with: states key on idx, cycles on cycle,
  // lists on id; a sweep's rows on "job_id:key".
  function lastKey(path, row, fallback) {
    const key = path.includes('/states') ? row.idx : path.includes('/cycles') ? row.cycle : row.id;
    if (key === undefined) return fallback;
    return path.startsWith('/api/v1/sweeps/') && (path.includes('/states') || path.includes('/cycles')) ? row.job_id + ':' + key : String(key);
  }

  // Runs `fn` now and then every `ms` while it returns true. One timer at a
  // time (no overlap when a response is slow), paused while the tab is
  // hidden, and nothing kept between rounds but what `fn` keeps itself.
  function poll(fn, ms) {
    let timer = null;
    const round = async () => {
      timer = null;
      // Every fetch leaves a resource-timing entry (Chrome keeps up to 250):
      // a page polling for hours should not carry them.
      if (performance.clearResourceTimings) performance.clearResourceTimings();
      let again = true;
      try { again = await fn(); } catch (e) { showError(e); }
      if (again !== false) timer = setTimeout(tick, ms);
    };
    const tick = () => { if (document.hidden) { timer = setTimeout(tick, ms); return; } round(); };
    round();
    return () => { if (timer) clearTimeout(timer); };
  }

  function el(tag, attrs, ...children) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (k === 'class') e.className = v; else if (k === 'text') e.textContent = v; else if (v !== undefined && v !== null) e.setAttribute(k, v);
    }
    for (const c of children) if (c !== null && c !== undefined) e.append(c instanceof Node ? c : String(c));
    return e;
  }

  // Every page draws into <main id="main">, replacing what stood there.
  const showPage = (...children) => document.getElementById('main').replaceChildren(...children);
  // A link to the CSV form of an /api/v1 resource ('jobs/7/states').
  const csvLink = (resource, text) => el('a', { href: `/api/v1/${resource}?format=csv` }, text);

  function num(v, digits) {
    if (v === null || v === undefined || v === '') return '';
    if (typeof v !== 'number') return String(v);
    if (Number.isInteger(v) && Math.abs(v) < 1e7) return String(v);
    return String(Number(v.toPrecision(digits || 4)));
  }
  const onOff = (b) => (b === true ? 'on' : b === false ? 'off' : String(b));
  function duration(s) {
    if (s === null || s === undefined || s < 0) return '–';
    if (s < 90) return Math.round(s) + ' s';
    if (s < 5400) return Math.round(s / 60) + ' min';
    return (s / 3600).toFixed(1) + ' h';
  }
  const statusName = (s) => String(s).toLowerCase();

  // A table with one row per item; `cols` are {key, title, fmt?, text?}.
  function table(cols, items, attrs) {
    const head = el('tr', {}, ...cols.map((c) => el('th', { class: c.text ? 'text' : '' }, c.title || c.key)));
    const rows = items.map((it) => el('tr', {}, ...cols.map((c) => {
      const v = c.fmt ? c.fmt(it[c.key], it) : num(it[c.key]);
      return el('td', { class: c.text ? 'text' : '', 'data-col': c.key }, v);
    })));
    return el('div', { class: 'scroll' }, el('table', attrs || {}, el('thead', {}, head), el('tbody', {}, ...rows)));
  }

  function progress(s) {
    const bar = el('span', { class: 'bar', title: `${s.done} done, ${s.running} running, ${s.queued} queued, ${s.failed} failed, ${s.cancelled} cancelled` });
    for (const k of ['done', 'running', 'failed', 'cancelled']) if (s[k]) bar.append(el('span', { class: k, style: `width:${(100 * s[k]) / Math.max(1, s.jobs)}%` }));
    return bar;
  }

  function showError(e) {
    let box = document.getElementById('error');
    if (!box) { box = el('p', { id: 'error', class: 'error' }); document.getElementById('main').prepend(box); }
    box.textContent = String(e.message || e);
  }
  function clearError() { const b = document.getElementById('error'); if (b) b.remove(); }

  const palette = ['#2f6fd0', '#d9480f', '#2b8a3e', '#862e9c', '#c92a2a', '#0b7285', '#e67700', '#5c940d', '#364fc7', '#a61e4d'];
  const color = (i) => palette[i % palette.length];

  // Vertical error bars from each point's `err` (one standard deviation).
  const errorBars = {
    id: 'errorBars',
    afterDatasetsDraw(chart) {
      const y = chart.scales.y;
      const ctx = chart.ctx;
      const area = chart.chartArea;
      chart.data.datasets.forEach((ds, i) => {
        if (!chart.isDatasetVisible(i)) return;
        ctx.save();
        ctx.beginPath();
        ctx.rect(area.left, area.top, area.right - area.left, area.bottom - area.top);
        ctx.clip();
        ctx.strokeStyle = ds.borderColor;
        ctx.lineWidth = 1.2;
        chart.getDatasetMeta(i).data.forEach((pt, k) => {
          const d = ds.data[k];
          if (!d || !(d.err > 0)) return;
          const top = y.getPixelForValue(d.y + d.err), bot = y.getPixelForValue(d.y - d.err);
          ctx.beginPath();
          ctx.moveTo(pt.x, top); ctx.lineTo(pt.x, bot);
          ctx.moveTo(pt.x - 4, top); ctx.lineTo(pt.x + 4, top);
          ctx.moveTo(pt.x - 4, bot); ctx.lineTo(pt.x + 4, bot);
          ctx.stroke();
        });
        ctx.restore();
      });
    },
  };

  // A scatter chart in `box`, updated in place by setData() so a page that
  // polls for hours keeps one Chart and one canvas. The canvas carries the
  // number of plotted points (data-points) for tests and screen readers.
  function chart(box, title, xTitle, yTitle, opts) {
    const canvas = el('canvas', { 'aria-label': title });
    const wrap = el('div', { class: 'chart' }, canvas);
    box.append(wrap);
    const c = new Chart(canvas, {
      type: 'scatter',
      data: { datasets: [] },
      plugins: [errorBars],
      options: {
        // Parsing stays on: with parsing off Chart.js takes the data as
        // sorted by x and reads the x range from the first and last points,
        // but a loop's eps_yy goes up and back down.
        animation: false, responsive: true, maintainAspectRatio: false,
        plugins: { title: { display: true, text: title }, legend: { display: true, position: 'bottom', labels: { boxWidth: 12 } } },
        // grace (opts.grace): points and error bars at the ends of the range stay clear of the frame.
        scales: {
          x: { type: 'linear', grace: (opts && opts.grace) || 0, title: { display: true, text: xTitle } },
          y: { grace: (opts && opts.grace) || 0, title: { display: true, text: yTitle } },
        },
        elements: { point: { radius: opts && opts.radius !== undefined ? opts.radius : 3 }, line: { borderWidth: 1.5 } },
      },
    });
    let drawn = '';
    return {
      setData(datasets) {
        // A poll that brings nothing new leaves the chart alone.
        const sig = JSON.stringify(datasets);
        if (sig === drawn) return;
        drawn = sig;
        // The dataset objects Chart.js knows are kept and updated in place
        // (Chart.js keeps per-dataset state keyed on them); only their
        // number changes when series come or go.
        const cur = c.data.datasets;
        datasets.forEach((d, i) => {
          const full = Object.assign({ borderColor: color(i), backgroundColor: color(i), showLine: !!d.line }, d);
          if (!cur[i]) { cur.push(full); return; }
          for (const k of Object.keys(cur[i])) if (!(k in full)) delete cur[i][k];
          Object.assign(cur[i], full);
        });
        cur.length = datasets.length;
        // The y range covers the error bars too, not only the means.
        let lo = Infinity, hi = -Infinity;
        for (const d of datasets) for (const p of d.data) if (p.err > 0) { lo = Math.min(lo, p.y - p.err); hi = Math.max(hi, p.y + p.err); }
        c.options.scales.y.suggestedMin = Number.isFinite(lo) ? lo : undefined;
        c.options.scales.y.suggestedMax = Number.isFinite(hi) ? hi : undefined;
        c.update('none');
        canvas.dataset.points = String(datasets.reduce((n, d) => n + d.data.length, 0));
      },
    };
  }

  return { page, api, pages, poll, el, showPage, csvLink, num, onOff, duration, statusName, table, progress, showError, clearError, chart, color };
})();
