// /compare?jobs=A,B,... : two to eight jobs from any sweeps, their loops and
// per-cycle mu_M overlaid, their scene parameters side by side with the
// rows that differ highlighted.
'use strict';
(() => {
  const ids = GL.page.jobs.split(',');
  const { el, showPage } = GL;
  const charts = el('div', { class: 'charts', id: 'charts' });
  const params = el('div', { id: 'params' });
  showPage(el('h1', {}, 'Compare jobs ' + ids.join(', ')), charts, el('h2', {}, 'Scene parameters'), params);
  const loops = GL.chart(charts, 'σ_yy – ε_yy (all cycles)', 'ε_yy', 'σ_yy / MPa', { radius: 1 });
  const mu = GL.chart(charts, 'μ_M per cycle', 'cycle', 'μ_M');
  const tokens = ids.map(() => '');
  const states = ids.map(() => []);

  function drawParams(jobs) {
    const scenes = jobs.map((j) => Object.assign({}, j.scene_json || {}, { status: GL.statusName(j.status), sweep: j.sweep_id }));
    const keys = [...new Set(scenes.flatMap((s) => Object.keys(s)))].sort();
    const show = (v) => (v === undefined ? '–' : typeof v === 'object' ? JSON.stringify(v) : typeof v === 'boolean' ? GL.onOff(v) : GL.num(v, 6));
    const head = el('tr', {}, el('th', { class: 'text' }, 'parameter'), ...jobs.map((j) => el('th', {}, el('a', { href: '/jobs/' + j.id }, 'job ' + j.id))));
    // What differs first: with ~50 scene keys the differences would
    // otherwise be below the fold.
    const rows = keys.map((k) => {
      const vals = scenes.map((s) => show(s[k]));
      const differs = new Set(vals).size > 1;
      return { differs, row: el('tr', { class: differs ? 'diff' : '', 'data-key': k }, el('td', { class: 'text' }, k), ...vals.map((v) => el('td', {}, v))) };
    }).sort((a, b) => b.differs - a.differs).map((r) => r.row);
    params.replaceChildren(el('p', { class: 'muted' }, 'parameters that differ between the jobs come first, highlighted'),
      el('div', { class: 'scroll' }, el('table', { id: 'params-table' }, el('thead', {}, head), el('tbody', {}, ...rows))));
  }

  GL.poll(async () => {
    const jobs = await Promise.all(ids.map((id) => GL.api('/api/v1/jobs/' + id)));
    const fresh = await Promise.all(ids.map((id, i) => GL.pages(`/api/v1/jobs/${id}/states`, tokens[i], 5000)));
    fresh.forEach((f, i) => { states[i].push(...f.items); tokens[i] = f.token; });
    const cycles = await Promise.all(ids.map((id) => GL.pages(`/api/v1/jobs/${id}/cycles`, '', 5000)));
    const label = (j) => `job ${j.id}: μ ${j.mu}, δ ${j.polydispersity}, β ${j.angularity}, rot ${GL.onOff(j.rotation)}, seed ${j.seed}`;
    loops.setData(jobs.map((j, i) => ({
      label: label(j), line: true,
      data: states[i].filter((s) => s.eps_yy !== null && s.sigma_yy_mpa !== null).map((s) => ({ x: s.eps_yy, y: s.sigma_yy_mpa })),
    })));
    mu.setData(jobs.map((j, i) => ({ label: label(j), line: true, data: cycles[i].items.filter((c) => c.mu_m !== null).map((c) => ({ x: c.cycle, y: c.mu_m })) })));
    drawParams(jobs);
    GL.clearError();
    return jobs.some((j) => ['running', 'queued'].includes(GL.statusName(j.status)));
  }, 5000);
})();
