// /sweeps/ID : progress, plots over mu (mean and std over seeds, one series
// per (delta, beta, rotation)), the mohr and bulk tables, the job list.
'use strict';
(() => {
  const id = GL.page.id;
  const { el } = GL;
  const main = document.getElementById('main');
  const head = el('div', { id: 'sweep-head' });
  const filters = el('div', { class: 'filters', id: 'filters' });
  const charts = el('div', { class: 'charts', id: 'charts' });
  const mohrBox = el('div', { id: 'mohr' }), bulkBox = el('div', { id: 'bulk' }), jobsBox = el('div', { id: 'jobs' });
  main.replaceChildren(el('h1', {}, 'Sweep ' + id), head, filters, charts,
    el('h2', {}, 'Mohr-Coulomb table ', el('a', { href: `/api/v1/sweeps/${id}/mohr?format=csv` }, 'CSV')), mohrBox,
    el('h2', {}, 'Bulk modulus table ', el('a', { href: `/api/v1/sweeps/${id}/bulk?format=csv` }, 'CSV')), bulkBox,
    el('h2', {}, 'Jobs ', el('span', { id: 'job-count', class: 'muted' }), ' ',
      el('a', { href: `/api/v1/sweeps/${id}/jobs?format=csv` }, 'CSV'), ' ',
      el('a', { href: `/api/v1/sweeps/${id}/states?format=csv` }, 'states CSV'), ' ',
      el('a', { href: `/api/v1/sweeps/${id}/cycles?format=csv` }, 'cycles CSV'), ' ',
      el('button', { id: 'compare' }, 'compare selected')), jobsBox);

  const plots = [
    ['mu_m', 'μ_M (Mohr–Coulomb friction)', 'μ_M'],
    ['k_final_mpa', 'K_final', 'K_final / MPa'],
    ['coordination', 'Z (coordination)', 'Z'],
    ['porosity', 'porosity', 'porosity'],
  ].map(([q, title, y]) => ({ q, chart: GL.chart(charts, title, 'μ (grain friction)', y, { grace: '4%' }) }));

  // Filter state: '' = all. Options come from the table's own values.
  const state = { polydispersity: '', angularity: '', rotation: '', status: '' };
  const selects = {};
  for (const [key, label] of [['polydispersity', 'δ'], ['angularity', 'β'], ['rotation', 'rotation'], ['status', 'job status']]) {
    const s = el('select', { id: 'filter-' + key }, el('option', { value: '' }, 'all'));
    s.addEventListener('change', () => { state[key] = s.value; render(); });
    selects[key] = s;
    filters.append(el('label', {}, label + ' ', s));
  }
  const setOptions = (s, values) => {
    const want = ['', ...values.map(String)];
    const have = [...s.options].map((o) => o.value);
    if (want.join('|') === have.join('|')) return;
    const keep = s.value;
    const shown = (v) => (v === '' ? 'all' : v === 'true' ? 'on' : v === 'false' ? 'off' : v);
    s.replaceChildren(...want.map((v) => el('option', { value: v }, shown(v))));
    s.value = want.includes(keep) ? keep : '';
  };
  const uniq = (rows, k) => [...new Set(rows.map((r) => r[k]))].sort((a, b) => (a > b) - (a < b));
  const keep = (r) => ['polydispersity', 'angularity', 'rotation'].every((k) => state[k] === '' || String(r[k]) === state[k]);

  let data = { mohr: [], bulk: [], jobs: [] };
  const sumCols = (first) => [
    { key: 'mu', title: 'μ' }, { key: 'polydispersity', title: 'δ' }, { key: 'angularity', title: 'β' },
    { key: 'rotation', fmt: GL.onOff }, { key: 'jobs_done', title: 'done' }, { key: 'jobs_total', title: 'jobs' },
    ...first.map((q) => ({ key: q + '_mean', title: q, fmt: (v, r) => (v === null ? '' : GL.num(v) + (r[q + '_std'] !== null ? ' ± ' + GL.num(r[q + '_std'], 2) : '')) })),
  ];

  function render() {
    const mohr = data.mohr.filter(keep);
    const groups = new Map();
    for (const r of mohr) {
      const k = `δ=${r.polydispersity} β=${r.angularity} rot ${GL.onOff(r.rotation)}`;
      if (!groups.has(k)) groups.set(k, []);
      groups.get(k).push(r);
    }
    for (const p of plots) {
      p.chart.setData([...groups].map(([label, rows]) => ({
        label, line: true,
        data: rows.filter((r) => r[p.q + '_mean'] !== null).map((r) => ({ x: r.mu, y: r[p.q + '_mean'], err: r[p.q + '_std'] })),
      })));
    }
    mohrBox.replaceChildren(GL.table(sumCols(['mu_m', 'cohesion_mpa', 'coordination', 'porosity', 'entropy']), mohr, { id: 'mohr-table' }));
    bulkBox.replaceChildren(GL.table(sumCols(['k_final_mpa', 'alpha', 'coordination', 'porosity']), data.bulk.filter(keep), { id: 'bulk-table' }));
    const jobs = data.jobs.filter((j) => keep(j) && (state.status === '' || GL.statusName(j.status) === state.status));
    document.getElementById('job-count').textContent = `(${jobs.length} of ${data.jobs.length})`;
    jobsBox.replaceChildren(GL.table([
      { key: 'pick', title: 'compare', fmt: (_, j) => el('input', { type: 'checkbox', value: j.id, class: 'pick', checked: picked.has(String(j.id)) ? '' : null }) },
      { key: 'id', fmt: (v) => el('a', { href: '/jobs/' + v }, String(v)) },
      { key: 'status', text: true, fmt: (v) => el('span', { class: 'status-' + GL.statusName(v) }, GL.statusName(v)) },
      { key: 'mu', title: 'μ' }, { key: 'polydispersity', title: 'δ' }, { key: 'angularity', title: 'β' },
      { key: 'rotation', fmt: GL.onOff }, { key: 'seed' },
      { key: 'cycle', fmt: (v, j) => `${v} / ${j.cycles_planned}` }, { key: 'states_done', title: 'states' },
      { key: 'wall_s', title: 'wall', fmt: GL.duration }, { key: 'eta_s', title: 'ETA', fmt: (v, j) => (GL.statusName(j.status) === 'running' ? GL.duration(v) : '') },
      { key: 'worker_host', title: 'worker', text: true, fmt: (v) => v },
      { key: 'error', text: true, fmt: (v) => (v ? v.split('\n')[0].slice(0, 80) : '') },
    ], jobs, { id: 'jobs-table' }));
  }

  // Ticks survive the list being redrawn by the next poll.
  const picked = new Set();
  jobsBox.addEventListener('change', (e) => { if (e.target.classList.contains('pick')) e.target.checked ? picked.add(e.target.value) : picked.delete(e.target.value); });
  document.getElementById('compare').addEventListener('click', () => {
    const ids = [...picked];
    if (ids.length < 2 || ids.length > 8) { GL.showError('select 2 to 8 jobs to compare'); return; }
    location.href = '/compare?jobs=' + ids.join(',');
  });

  GL.poll(async () => {
    const [sweep, mohr, bulk, jobs] = await Promise.all([
      GL.api('/api/v1/sweeps/' + id), GL.api(`/api/v1/sweeps/${id}/mohr`), GL.api(`/api/v1/sweeps/${id}/bulk`),
      GL.pages(`/api/v1/sweeps/${id}/jobs`, '', 1000),
    ]);
    GL.clearError();
    document.title = `sweep ${id} ${sweep.name} · granlab`;
    const running = jobs.items.filter((j) => GL.statusName(j.status) === 'running');
    const eta = running.length ? Math.max(...running.map((j) => j.eta_s)) : -1;
    head.replaceChildren(el('dl', { class: 'facts' },
      el('dt', {}, 'name'), el('dd', {}, sweep.name || '(unnamed)'),
      el('dt', {}, 'owner'), el('dd', {}, sweep.owner),
      el('dt', {}, 'created'), el('dd', {}, sweep.created_at),
      el('dt', {}, 'progress'), el('dd', { id: 'progress' }, GL.progress(sweep),
        ` ${sweep.done} of ${sweep.jobs} done, ${sweep.running} running, ${sweep.queued} queued` +
        (sweep.failed ? `, ${sweep.failed} failed` : '') + (sweep.cancelled ? `, ${sweep.cancelled} cancelled` : '')),
      el('dt', {}, 'ETA'), el('dd', {}, running.length ? 'running jobs: ' + GL.duration(eta) : '–')));
    data = { mohr: mohr.items, bulk: bulk.items, jobs: jobs.items };
    setOptions(selects.polydispersity, uniq(mohr.items, 'polydispersity'));
    setOptions(selects.angularity, uniq(mohr.items, 'angularity'));
    setOptions(selects.rotation, uniq(mohr.items, 'rotation'));
    setOptions(selects.status, ['queued', 'running', 'done', 'failed', 'cancelled']);
    render();
    return sweep.queued + sweep.running > 0;  // stop polling once nothing can change
  }, 5000);
})();
