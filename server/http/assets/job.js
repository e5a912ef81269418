// /jobs/ID : the job's facts, its sigma_yy-eps_yy loops per cycle, per-cycle
// mu_M, entropy over states, and the packing at a stored snapshot. While the
// job runs, only rows stored since the last poll are fetched.
'use strict';
(() => {
  const id = GL.page.id;
  const { el } = GL;
  const main = document.getElementById('main');
  const facts = el('div', { id: 'job-facts' });
  const charts = el('div', { class: 'charts', id: 'charts' });
  const snapBox = el('div', { id: 'snapshot' });
  main.replaceChildren(el('h1', {}, 'Job ' + id), facts, charts,
    el('h2', {}, 'Rows ', el('a', { href: `/api/v1/jobs/${id}/states?format=csv` }, 'states CSV'), ' ',
      el('a', { href: `/api/v1/jobs/${id}/cycles?format=csv` }, 'cycles CSV')),
    el('div', { id: 'cycles' }), el('h2', {}, 'Packing'), snapBox);
  const loops = GL.chart(charts, 'σ_yy – ε_yy loops', 'ε_yy', 'σ_yy / MPa', { radius: 1.5 });
  const muChart = GL.chart(charts, 'μ_M per cycle', 'cycle', 'μ_M');
  const entropy = GL.chart(charts, 'contact-angle entropy over states', 'state', 'entropy', { radius: 1.5 });

  const states = [];
  let statesToken = '';
  let snapshotShown = null;

  function drawFacts(j) {
    const sc = j.scene_json || {};
    const rows = [
      ['status', el('span', { class: 'status-' + GL.statusName(j.status), id: 'job-status' }, GL.statusName(j.status))],
      ['sweep', el('a', { href: '/sweeps/' + j.sweep_id }, 'sweep ' + j.sweep_id)],
      ['parameters', `μ ${j.mu}, δ ${j.polydispersity}, β ${j.angularity}, rotation ${GL.onOff(j.rotation)}, seed ${j.seed}`],
      ['progress', `cycle ${j.cycle} of ${j.cycles_planned}, ${j.states_done} states`],
      ['wall time', GL.duration(j.wall_s) + (GL.statusName(j.status) === 'running' ? ', ETA ' + GL.duration(j.eta_s) : '')],
      ['worker', j.worker_host || '–'], ['code', j.code_version],
      ['grains', sc.grains !== undefined ? String(sc.grains) : (sc.width_rmax ? `box ${sc.width_rmax} × ${sc.height_rmax} r_max` : '–')],
    ];
    if (j.error) rows.push(['error', el('span', { class: 'error' }, j.error)]);
    facts.replaceChildren(el('dl', { class: 'facts' }, ...rows.flatMap(([k, v]) => [el('dt', {}, k), el('dd', {}, v)])));
  }

  function drawStates() {
    const byCycle = new Map();
    for (const s of states) {
      if (s.eps_yy === null || s.sigma_yy_mpa === null) continue;
      if (!byCycle.has(s.cycle)) byCycle.set(s.cycle, []);
      byCycle.get(s.cycle).push({ x: s.eps_yy, y: s.sigma_yy_mpa });
    }
    loops.setData([...byCycle].map(([c, data]) => ({ label: 'cycle ' + c, data, line: true })));
    entropy.setData([{ label: 'entropy', data: states.filter((s) => s.entropy !== null).map((s) => ({ x: s.idx, y: s.entropy })), line: true }]);
  }

  function drawCycles(cycles) {
    muChart.setData([{ label: 'μ_M', line: true, data: cycles.filter((c) => c.mu_m !== null).map((c) => ({ x: c.cycle, y: c.mu_m })) }]);
    document.getElementById('cycles').replaceChildren(GL.table([
      { key: 'cycle' }, { key: 'mu_m', title: 'μ_M' }, { key: 'cohesion_mpa', title: 'c / MPa' }, { key: 'k_final_mpa', title: 'K_final / MPa' },
      { key: 'alpha', title: 'α' }, { key: 'coordination', title: 'Z' }, { key: 'porosity' }, { key: 'entropy' },
      { key: 'complete', fmt: GL.onOff }, { key: 'stationary', fmt: GL.onOff },
    ], cycles, { id: 'cycles-table' }));
  }

  // Grains as discs, contacts as lines whose width follows the normal force
  // (the force chains). One path per kind: 10^4 grains draw in one pass.
  function drawPacking(snap) {
    const canvas = el('canvas', { class: 'packing', width: 640, height: 640, id: 'packing' });
    const xs = snap.x || [], ys = snap.y || [], rs = snap.r || [];
    if (!xs.length) { snapBox.replaceChildren(el('p', { class: 'muted' }, 'this snapshot holds no grain positions')); return; }
    let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
    for (let i = 0; i < xs.length; i++) { x0 = Math.min(x0, xs[i] - rs[i]); x1 = Math.max(x1, xs[i] + rs[i]); y0 = Math.min(y0, ys[i] - rs[i]); y1 = Math.max(y1, ys[i] + rs[i]); }
    const scale = Math.min(canvas.width / (x1 - x0), canvas.height / (y1 - y0));
    canvas.width = Math.ceil((x1 - x0) * scale);
    canvas.height = Math.ceil((y1 - y0) * scale);
    const ctx = canvas.getContext('2d');
    const X = (x) => (x - x0) * scale, Y = (y) => canvas.height - (y - y0) * scale;
    ctx.fillStyle = '#c8d3e6';
    ctx.beginPath();
    for (let i = 0; i < xs.length; i++) { ctx.moveTo(X(xs[i]) + rs[i] * scale, Y(ys[i])); ctx.arc(X(xs[i]), Y(ys[i]), rs[i] * scale, 0, 2 * Math.PI); }
    ctx.fill();
    // The worker's snapshot row (worker/core/snapshot_json.cc): contacts as
    // parallel arrays of particle indices ci, cj and normal forces fn.
    const ci = snap.ci || [], cj = snap.cj || [], fn = snap.fn || [];
    if (ci.length) {
      let fmax = 1e-300;
      for (const f of fn) fmax = Math.max(fmax, Math.abs(f));
      ctx.strokeStyle = '#9b1c1c';
      // The box is periodic in x: a contact across the side walls would be
      // drawn as a line across the whole packing, so it is left out.
      const half = (snap.width || Infinity) / 2;
      for (let k = 0; k < ci.length; k++) {
        const w = 3 * Math.abs(fn[k] || 0) / fmax;
        if (w < 0.15 || Math.abs(xs[ci[k]] - xs[cj[k]]) > half) continue;
        ctx.lineWidth = w;
        ctx.beginPath();
        ctx.moveTo(X(xs[ci[k]]), Y(ys[ci[k]]));
        ctx.lineTo(X(xs[cj[k]]), Y(ys[cj[k]]));
        ctx.stroke();
      }
    }
    canvas.dataset.grains = String(xs.length);
    return canvas;
  }

  async function showSnapshot(list) {
    if (!list.length) { snapBox.replaceChildren(el('p', { class: 'muted' }, 'no snapshot stored for this job')); return; }
    const pick = el('select', { id: 'snapshot-pick' }, ...list.map((s) => el('option', { value: s.index }, `state ${s.index} (cycle ${s.cycle}, ${s.label})`)));
    const holder = el('div', {});
    const load = async () => {
      const t0 = performance.now();
      const snap = await GL.api(`/api/v1/jobs/${id}/snapshots/${pick.value}`);
      const canvas = drawPacking(snap);
      if (canvas) holder.replaceChildren(canvas, el('p', { class: 'muted' }, `${canvas.dataset.grains} grains, drawn in ${Math.round(performance.now() - t0)} ms`));
    };
    pick.addEventListener('change', load);
    snapBox.replaceChildren(pick, holder);
    pick.value = list[list.length - 1].index;
    await load();
  }

  GL.poll(async () => {
    const job = await GL.api('/api/v1/jobs/' + id);
    drawFacts(job);
    const fresh = await GL.pages(`/api/v1/jobs/${id}/states`, statesToken, 5000);
    states.push(...fresh.items);
    statesToken = fresh.token;
    drawStates();
    drawCycles((await GL.pages(`/api/v1/jobs/${id}/cycles`, '', 5000)).items);
    const snaps = (await GL.api(`/api/v1/jobs/${id}/snapshots`)).items;
    if (snapshotShown !== snaps.length) { snapshotShown = snaps.length; await showSnapshot(snaps); }
    GL.clearError();
    const st = GL.statusName(job.status);
    return st === 'running' || st === 'queued';
  }, 5000);
})();
