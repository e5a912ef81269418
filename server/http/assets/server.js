// /server (admins): what the server sees of a cluster run, refreshed every
// 5 s: workers calling, rows stored per second, the store's commit time and
// how busy its single writer is, queue depth. A writer busy near 100% means
// the store, not the workers, sets the pace.
'use strict';
(() => {
  const { el, showPage, num } = GL;
  const box = el('div', { id: 'server-load' });
  showPage(el('h1', {}, 'Server load'), box,
    el('p', { class: 'hint' }, 'Over the last minute; the server also logs this as a "load:" line (--stats-every-s).'));
  const pct = (x) => num(100 * x, 3) + ' %';
  GL.poll(async () => {
    const v = await GL.api('/api/v1/server');
    const rows = [
      ['workers calling', String(v.workers)],
      ['jobs', `${v.running} running, ${v.queued} queued`],
      ['rows stored', `${num(v.rows_per_s, 4)} per second (${v.rows_total} since the server started)`],
      ['batches', `${num(v.batches_per_s, 4)} per second`],
      ['store commits', `${num(v.commits_per_s, 4)} per second, ${num(v.rows_per_commit, 3)} rows each`],
      ['commit time', `mean ${num(v.commit_mean_ms, 3)} ms, longest ${num(v.commit_max_ms, 3)} ms since start`],
      ['writer busy', pct(v.writer_busy)],
      ['window', `${num(v.window_s, 3)} s`],
    ];
    box.replaceChildren(el('dl', { class: 'facts', id: 'server-facts' },
      ...rows.flatMap(([k, val]) => [el('dt', {}, k), el('dd', { 'data-key': k }, val)])));
    return true;
  }, 5000);
})();
