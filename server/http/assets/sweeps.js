// / : every sweep the caller may see, with status counts and progress.
'use strict';
(() => {
  const filter = GL.el('input', { type: 'search', id: 'filter', placeholder: 'name or owner', size: 24 });
  const onlyActive = GL.el('input', { type: 'checkbox', id: 'active' });
  GL.showPage(GL.el('h1', {}, 'Sweeps'),
    GL.el('div', { class: 'filters' }, GL.el('label', {}, 'filter ', filter), GL.el('label', {}, onlyActive, ' queued or running only')),
    GL.el('div', { id: 'sweeps' }));
  const box = document.getElementById('sweeps');
  let all = [];
  const shown = () => {
    const f = filter.value.trim().toLowerCase();
    return all.filter((s) => (!f || s.name.toLowerCase().includes(f) || s.owner.toLowerCase().includes(f)) &&
      (!onlyActive.checked || s.queued + s.running > 0));
  };
  filter.addEventListener('input', () => draw());
  onlyActive.addEventListener('change', () => draw());
  GL.poll(async () => {
    all = (await GL.pages('/api/v1/sweeps', '', 1000)).items;
    GL.clearError();
    draw();
    return true;  // new sweeps may appear at any time
  }, 10000);

  function draw() {
    const items = shown();
    if (!items.length) {
      box.replaceChildren(GL.el('p', { class: 'muted' }, all.length ? 'No sweep matches the filter.' : 'No sweeps yet. Submit one with `granlab submit`.'));
      return;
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
  }
})();
