// /sweeps/ID : progress, plots over mu (mean and std over seeds, one series
// per (delta, beta, rotation)), the mohr and bulk tables, the job list.
'use strict';
(() => {
  const { el, showPage, csvLink, page: { id } } = GL;
  const head = el('div', { id: 'sweep-head' });
  const filters = el('div', { class: 'filters', id: 'filters' });
  const charts = el('div', { class: 'charts', id: 'charts' });
  const mohrBox = el('div', { id: 'mohr' }), bulkBox = el('div', { id: 'bulk' }), jobsBox = el('div', { id: 'jobs' });
  showPage(el('h1', {}, 'Sweep ' + id), head, filters, charts,
    el('h2', {}, 'Mohr-Coulomb table ', csvLink(`sweeps/${id}/mohr`, 'CSV')), mohrBox,
    el('h2', {}, 'Bulk modulus table ', csvLink(`sweeps/${id}/bulk`, 'CSV')), bulkBox,
    el('h2', {}, 'Jobs ', el('span', { id: 'job-count', class: 'muted' }), ' ',
      csvLink(`sweeps/${id}/jobs`, 'CSV'), ' ', csvLink(`sweeps/${id}/states`, 'states CSV'), ' ',
      csvLink(`sweeps/${id}/cycles`, 'cycles CSV'), ' ',
      el('button', { id: 'compare' }, 'compare selected')), jobsBox,
    el('p', {}, el('button', { id: 'prev' }, '← previous'), ' ', el('button', { id: 'next' }, 'next →')));

  // The job list is one server page at a time (filters applied by the
  // server), so a poll of a 10,000-job sweep reads 200 jobs, not 10,000.
  const kPage = 200;
  const pager = { tokens: [''], at: 0, next: null };
  const jobQuery = () => {
    const q = [];
    for (const k of ['polydispersity', 'angularity', 'rotation', 'status']) if (state[k] !== '') q.push(k + '=' + encodeURIComponent(state[k]));
    q.push('limit=' + kPage);
    if (pager.tokens[pager.at]) q.push('page_token=' + encodeURIComponent(pager.tokens[pager.at]));
    return `/api/v1/sweeps/${id}/jobs?` + q.join('&');
  };

  const plots = [
    ['mu_m', 'μ_M (Mohr–Coulomb friction)', 'μ_M'],
    ['k_final_mpa', 'K_final', 'K_final / MPa'],
    ['coordination', 'Z (coordination)', 'Z'],
    ['porosity', 'porosity', 'porosity'],
    ['a_n', 'a_n (normal-force anisotropy, final loading state)', 'a_n'],
    ['a_t', 'a_t (tangential-force anisotropy, final loading state)', 'a_t'],
  ].map(([q, title, y]) => ({ q, chart: GL.chart(charts, title, 'μ (grain friction)', y, { grace: '4%' }) }));

  // Filter state: '' = all. Options come from the table's own values.
  const state = { polydispersity: '', angularity: '', rotation: '', status: '' };
  const selects = {};
  for (const [key, label] of [['polydispersity', 'δ'], ['angularity', 'β'], ['rotation', 'rotation'], ['status', 'job status']]) {
    const s = el('select', { id: 'filter-' + key }, el('option', { value: '' }, 'all'));
    s.addEventListener('change', () => { state[key] = s.value; pager.tokens = ['']; pager.at = 0; refresh().catch(GL.showError); });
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
    mohrBox.replaceChildren(GL.table(sumCols(['mu_m', 'cohesion_mpa', 'coordination', 'porosity', 'entropy', 'a_c', 'a_n', 'a_t']), mohr, { id: 'mohr-table' }));
    bulkBox.replaceChildren(GL.table(sumCols(['k_final_mpa', 'alpha', 'coordination', 'porosity']), data.bulk.filter(keep), { id: 'bulk-table' }));
    const jobs = data.jobs;
    const first = pager.at * kPage;
    document.getElementById('job-count').textContent = jobs.length
      ? `(${first + 1}–${first + jobs.length} of ${data.total}${data.filtered ? ' matching the filters' : ''})` : '(none match)';
    document.getElementById('prev').disabled = pager.at === 0;
    document.getElementById('next').disabled = !pager.next;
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

  document.getElementById('next').addEventListener('click', () => {
    if (!pager.next) return;
    pager.tokens[pager.at + 1] = pager.next;
    pager.at++;
    refresh().catch(GL.showError);
  });
  document.getElementById('prev').addEventListener('click', () => { if (pager.at > 0) { pager.at--; refresh().catch(GL.showError); } });

  let last = null;  // the latest sweep, mohr and bulk; a filter change reuses them
  async function refresh(full) {
    if (full || !last) {
      const [sweep, mohr, bulk, running] = await Promise.all([
        GL.api('/api/v1/sweeps/' + id), GL.api(`/api/v1/sweeps/${id}/mohr`), GL.api(`/api/v1/sweeps/${id}/bulk`),
        GL.api(`/api/v1/sweeps/${id}/jobs?status=running&limit=1000`),
      ]);
      last = { sweep, mohr, bulk, running: running.items };
    }
    const jobs = await GL.api(jobQuery());
    pager.next = jobs.next_page_token;
    show(last.sweep, last.mohr, last.bulk, last.running, jobs.items);
    return last.sweep;
  }

  function show(sweep, mohr, bulk, running, jobs) {
    GL.clearError();
    document.title = `sweep ${id} ${sweep.name} · granlab`;
    const eta = running.length ? Math.max(...running.map((j) => j.eta_s)) : -1;
    head.replaceChildren(el('dl', { class: 'facts' },
      el('dt', {}, 'name'), el('dd', {}, sweep.name || '(unnamed)'),
      el('dt', {}, 'owner'), el('dd', {}, sweep.owner),
      el('dt', {}, 'created'), el('dd', {}, sweep.created_at),
      el('dt', {}, 'progress'), el('dd', { id: 'progress' }, GL.progress(sweep),
        ` ${sweep.done} of ${sweep.jobs} done, ${sweep.running} running, ${sweep.queued} queued` +
        (sweep.failed ? `, ${sweep.failed} failed` : '') + (sweep.cancelled ? `, ${sweep.cancelled} cancelled` : '')),
      el('dt', {}, 'ETA'), el('dd', {}, running.length ? 'running jobs: ' + GL.duration(eta) : '–')));
    const filtered = ['polydispersity', 'angularity', 'rotation', 'status'].some((k) => state[k] !== '');
    data = { mohr: mohr.items, bulk: bulk.items, jobs, total: sweep.jobs, filtered };
    setOptions(selects.polydispersity, uniq(mohr.items, 'polydispersity'));
    setOptions(selects.angularity, uniq(mohr.items, 'angularity'));
    setOptions(selects.rotation, uniq(mohr.items, 'rotation'));
    setOptions(selects.status, ['queued', 'running', 'done', 'failed', 'cancelled']);
    render();
  }

  GL.poll(async () => {
    const sweep = await refresh(true);
    return sweep.queued + sweep.running > 0;  // stop polling once nothing can change
  }, 5000);
})();
