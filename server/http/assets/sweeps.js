// / : every sweep the caller may see, with status counts and progress.
'use strict';
(() => {
  const main = document.getElementById('main');
  main.replaceChildren(GL.el('h1', {}, 'Sweeps'), GL.el('div', { id: 'sweeps' }));
  const box = document.getElementById('sweeps');
  GL.poll(async () => {
    const { items } = await GL.pages('/api/v1/sweeps', '', 1000);
    GL.clearError();
    if (!items.length) {
      box.replaceChildren(GL.el('p', { class: 'muted' }, 'No sweeps yet. Submit one with `granlab submit`.'));
      return true;
    }
    const cols = [
      { key: 'id', fmt: (v) => GL.el('a', { href: '/sweeps/' + v }, String(v)) },
      { key: 'name', text: true, fmt: (v, s) => GL.el('a', { href: '/sweeps/' + s.id }, v || '(unnamed)') },
      { key: 'owner', text: true, fmt: (v) => v },
      { key: 'created_at', title: 'created', text: true, fmt: (v) => v.replace('T', ' ').replace('Z', ' UTC') },
      { key: 'jobs' }, { key: 'queued' }, { key: 'running' }, { key: 'done' }, { key: 'failed' }, { key: 'cancelled' },
      { key: 'progress', text: true, fmt: (_, s) => GL.el('span', {}, GL.progress(s), ' ' + Math.round((100 * s.done) / Math.max(1, s.jobs)) + ' %') },
    ];
    box.replaceChildren(GL.table(cols, items, { id: 'sweeps-table' }));
    return true;  // new sweeps may appear at any time
  }, 10000);
})();
