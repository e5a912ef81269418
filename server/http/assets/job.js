// /jobs/ID : the job's facts, its sigma_yy-eps_yy loops per cycle, per-cycle
// mu_M, entropy over states, and the packing at a stored snapshot. While the
// job runs, only rows stored since the last poll are fetched.
'use strict';
(() => {
  const { el, showPage, csvLink, page: { id } } = GL;
  const facts = el('div', { id: 'job-facts' });
  const charts = el('div', { class: 'charts', id: 'charts' });
  const snapBox = el('div', { id: 'snapshot' });
  showPage(el('h1', {}, 'Job ' + id), facts, charts,
    el('h2', {}, 'Rows ', csvLink(`jobs/${id}/states`, 'states CSV'), ' ', csvLink(`jobs/${id}/cycles`, 'cycles CSV')),
    el('div', { id: 'cycles' }), el('h2', {}, 'Packing'), snapBox);
  const loops = GL.chart(charts, 'σ_yy – ε_yy loops', 'ε_yy', 'σ_yy / MPa', { radius: 1.5 });
  const muChart = GL.chart(charts, 'μ_M per cycle', 'cycle', 'μ_M');
  const entropy = GL.chart(charts, 'contact-angle entropy over states', 'state', 'entropy', { radius: 1.5 });
  const aniso = GL.chart(charts, 'fabric and force anisotropies; ½Σ a_k cos 2(θ_k − 90°) beside the measured q/p', 'state', 'anisotropy, q/p', { radius: 0 });
  const bulk = GL.chart(charts, 'K(σ_yy) along loading, with the fitted power law', 'σ_yy / MPa', 'K / MPa', { radius: 1.5 });
  const mohr = GL.chart(charts, 'Mohr circles of loading states, Mohr–Coulomb envelopes', 'σ / MPa', 'τ / MPa', { radius: 0 });
  const roseBox = el('div', { class: 'chart', id: 'rose' });
  charts.append(roseBox);
  const cycleRows = new Map();  // cycle -> the worker's cycle row (immutable once stored)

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
      ['worker', j.worker_host || '–'], ['physics', j.physics_version],
      ['queued by build', j.code_version], ['run by build', j.worker_build || '–'],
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
    // Rows of older workers have no anisotropies (null): the chart stays empty.
    const series = (key, label) => ({ label, line: true, data: states.filter((s) => s[key] !== null && s[key] !== undefined).map((s) => ({ x: s.idx, y: s[key] })) });
    aniso.setData([series('a_c', 'a_c'), series('a_n', 'a_n'), series('a_t', 'a_t'), series('a_l', 'a_l'),
      series('q_over_p_sff', '½Σ a_k cos 2(θ_k − 90°)'), series('q_over_p_lw', 'q/p (Love–Weber)')].filter((d) => d.data.length));
  }

  // The CLI's choice (client/plot_job.cc): first, middle and last cycle; per
  // cycle its loading states (the carried state, the previous cycle's last,
  // first), at most 12 circles, always the largest; envelope tau = c + mu_M sigma.
  function drawMohr(cycles) {
    if (!cycles.length) { mohr.setData([]); return; }
    const first = cycles[0].cycle, last = cycles[cycles.length - 1].cycle;
    const pick = [...new Set([first, Math.floor((first + last) / 2), last])];
    const sets = [];
    let smax = 0;
    for (const c of pick) {
      const prev = states.filter((s) => s.cycle === c - 1);
      const load = (prev.length ? [prev[prev.length - 1]] : []).concat(states.filter((s) => s.cycle === c && s.phase === 'load'));
      const peak = Math.max(0, ...load.map((s) => s.sigma_yy_mpa || 0));
      const stressed = load.filter((s) => s.sigma_yy_mpa > 1e-6 * peak && s.sigma_xx_mpa !== null);
      const drawn = [];
      for (let k = 0; k < 12 && k < stressed.length; k++) {
        const i = stressed.length <= 12 ? k : stressed.length - 1 - Math.floor((k * (stressed.length - 1)) / 11);
        if (drawn[drawn.length - 1] !== stressed[i]) drawn.push(stressed[i]);
      }
      const pts = [];
      for (const s of drawn) {
        const C = 0.5 * (s.sigma_yy_mpa + s.sigma_xx_mpa), R = 0.5 * Math.abs(s.sigma_yy_mpa - s.sigma_xx_mpa);
        for (let k = 0; k <= 48; k++) pts.push({ x: C + R * Math.cos((Math.PI * k) / 48), y: R * Math.sin((Math.PI * k) / 48) });
        pts.push({ x: NaN, y: NaN });  // a gap between circles
        smax = Math.max(smax, C + R);
      }
      sets.push({ label: 'cycle ' + c, data: pts, line: true, borderColor: GL.color(sets.length), backgroundColor: GL.color(sets.length) });
    }
    pick.forEach((c, k) => {
      const row = cycles.find((r) => r.cycle === c);
      if (!row || row.mu_m === null || row.cohesion_mpa === null) return;
      // The envelope in its cycle's colour, dashed.
      sets.push({ label: `envelope ${c}: μ_M ${GL.num(row.mu_m, 3)}, c ${GL.num(row.cohesion_mpa, 3)} MPa`, line: true, borderDash: [6, 4],
        borderColor: GL.color(k), backgroundColor: GL.color(k),
        data: [{ x: 0, y: row.cohesion_mpa }, { x: smax, y: row.cohesion_mpa + row.mu_m * smax }] });
    });
    mohr.setData(sets);
  }

  // Each cycle's K curve (the worker's k_curve_mpa) and the fit of the
  // summary cycle (the limit cycle, else the last): K0 + a (σ/σ0 - 1)^α.
  async function drawBulk(cycles, limitCycle) {
    for (const c of cycles) if (!cycleRows.has(c.cycle)) cycleRows.set(c.cycle, await GL.api(`/api/v1/jobs/${id}/cycles/${c.cycle}`));
    const rows = cycles.map((c) => cycleRows.get(c.cycle));
    const sets = rows.map((r) => ({ label: 'cycle ' + r.cycle, line: true,
      data: (r.k_curve_mpa || []).filter((p) => Array.isArray(p) && p.length === 2).map(([x, y]) => ({ x, y })) }));
    const lc = rows.find((r) => r.cycle === limitCycle) || rows[rows.length - 1];
    if (lc && [lc.k0_mpa, lc.a_mpa, lc.alpha, lc.sigma0_mpa].every((v) => typeof v === 'number' && Number.isFinite(v)) && lc.sigma0_mpa > 0) {
      const smax = Math.max(0, ...(lc.k_curve_mpa || []).map((p) => p[0]));
      if (smax > lc.sigma0_mpa) {
        const fit = [];
        for (let k = 0; k <= 60; k++) { const x = lc.sigma0_mpa + ((smax - lc.sigma0_mpa) * k) / 60; fit.push({ x, y: lc.k0_mpa + lc.a_mpa * Math.pow(x / lc.sigma0_mpa - 1, lc.alpha) }); }
        sets.push({ label: `fit, cycle ${lc.cycle}: α ${GL.num(lc.alpha, 3)}`, data: fit, line: true, borderDash: [6, 4], borderColor: '#000', backgroundColor: '#000', pointRadius: 0 });
      }
    }
    bulk.setData(sets);
  }

  // Contact directions from the vertical, folded into [-90°, 90°) in
  // angle_bins bins (dem/entropy.h); a contact line has no sense,
  // so each bin is drawn both ways. Radius: share of contacts.
  async function drawRose() {
    const lastCycle = Math.max(0, ...states.map((s) => s.cycle));
    const load = states.filter((s) => s.cycle === lastCycle && s.phase === 'load');
    const picks = [states[0], load[load.length - 1]].filter((s, i, a) => s && a.indexOf(s) === i);
    const rows = [];
    for (const s of picks) rows.push(await GL.api(`/api/v1/jobs/${id}/states/${s.idx}`));
    const canvas = el('canvas', { width: 560, height: 300, 'aria-label': 'contact-angle rose' });
    const ctx = canvas.getContext('2d');
    const cx = 280, cy = 165, R = 120;
    ctx.font = '12px system-ui, sans-serif';
    ctx.fillStyle = '#666';
    ctx.textAlign = 'center';
    ctx.fillText('contact-angle rose (0° = vertical)', cx, 16);
    ctx.strokeStyle = '#d8dde6';
    for (const f of [0.5, 1]) { ctx.beginPath(); ctx.arc(cx, cy, R * f, 0, 2 * Math.PI); ctx.stroke(); }
    let fmax = 0;
    const shares = rows.map((r) => { const n = (r.angle_counts || []).reduce((a, b) => a + b, 0) || 1; return (r.angle_counts || []).map((c) => c / n); });
    for (const sh of shares) for (const v of sh) fmax = Math.max(fmax, v);
    shares.forEach((sh, k) => {
      const N = sh.length;
      ctx.strokeStyle = GL.color(k);
      ctx.fillStyle = GL.color(k) + '40';
      for (const sense of [0, Math.PI]) {
        ctx.beginPath();
        for (let b = 0; b < N; b++) {
          const r = (R * sh[b]) / (fmax || 1);
          const a0 = -Math.PI / 2 + (Math.PI * b) / N + sense, a1 = a0 + Math.PI / N;
          // From the vertical, clockwise: canvas angle = phi - 90°.
          ctx.moveTo(cx, cy);
          ctx.arc(cx, cy, r, a0 - Math.PI / 2, a1 - Math.PI / 2);
          ctx.closePath();
        }
        ctx.fill();
        ctx.stroke();
      }
      ctx.fillStyle = GL.color(k);
      ctx.textAlign = 'left';
      ctx.fillText(`state ${rows[k].index} (cycle ${rows[k].cycle}, ${rows[k].phase})`, 10, 40 + 16 * k);
    });
    canvas.dataset.states = String(rows.length);
    roseBox.replaceChildren(canvas);
  }

  function drawCycles(cycles) {
    muChart.setData([{ label: 'μ_M', line: true, data: cycles.filter((c) => c.mu_m !== null).map((c) => ({ x: c.cycle, y: c.mu_m })) }]);
    document.getElementById('cycles').replaceChildren(GL.table([
      { key: 'cycle' }, { key: 'mu_m', title: 'μ_M' }, { key: 'cohesion_mpa', title: 'c / MPa' }, { key: 'k_final_mpa', title: 'K_final / MPa' },
      { key: 'alpha', title: 'α' }, { key: 'coordination', title: 'Z' }, { key: 'porosity' }, { key: 'entropy' },
      { key: 'a_c' }, { key: 'a_n' }, { key: 'a_t' }, { key: 'loop_work_mj_m3', title: 'loop work / MJ m⁻³' },
      { key: 'strain_ratchet', title: 'ratchet' },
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
    // The worker's snapshot row (dem/snapshot_json.cc): contacts as
    // parallel arrays of particle indices ci, cj and normal forces fn.
    const ci = snap.ci || [], cj = snap.cj || [], fn = snap.fn || [];
    if (ci.length) {
      let fmax = 1e-300;
      for (const f of fn) fmax = Math.max(fmax, Math.abs(f));
      ctx.strokeStyle = '#9b1c1c';
      // The box is periodic in x: a contact across the side walls would be
      // drawn as a line across the whole packing, so it is left out. Line
      // widths in 8 classes, one path each: 2 10^4 contacts are 8 strokes.
      const half = (snap.width || Infinity) / 2;
      const classes = Array.from({ length: 8 }, () => []);
      for (let k = 0; k < ci.length; k++) {
        const f = Math.abs(fn[k] || 0) / fmax;
        if (f < 0.05 || Math.abs(xs[ci[k]] - xs[cj[k]]) > half) continue;
        classes[Math.min(7, Math.floor(f * 8))].push(k);
      }
      classes.forEach((list, c) => {
        if (!list.length) return;
        ctx.lineWidth = (3 * (c + 0.5)) / 8;
        ctx.beginPath();
        for (const k of list) { ctx.moveTo(X(xs[ci[k]]), Y(ys[ci[k]])); ctx.lineTo(X(xs[cj[k]]), Y(ys[cj[k]])); }
        ctx.stroke();
      });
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
      const t1 = performance.now();
      const canvas = drawPacking(snap);
      const t2 = performance.now();
      if (canvas) holder.replaceChildren(canvas, el('p', { class: 'muted', id: 'packing-caption' },
        `${canvas.dataset.grains} grains, fetched and drawn in ${Math.round(t2 - t0)} ms (drawn in ${Math.round(t2 - t1)} ms)`));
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
    const cycles = (await GL.pages(`/api/v1/jobs/${id}/cycles`, '', 5000)).items;
    drawCycles(cycles);
    drawMohr(cycles);
    await drawBulk(cycles, job.limit_cycle);
    if (fresh.items.length && states.length) await drawRose();
    const snaps = (await GL.api(`/api/v1/jobs/${id}/snapshots`)).items;
    if (snapshotShown !== snaps.length) { snapshotShown = snaps.length; await showSnapshot(snaps); }
    GL.clearError();
    const st = GL.statusName(job.status);
    return st === 'running' || st === 'queued';
  }, 5000);
})();
