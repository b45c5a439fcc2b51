// #/history: the experiments of the store, newest first, paged.

import { get } from './api.js';
import { report } from './status.js';
import { h, set_text, fmt, fmt_when, debounce } from './util.js';

const PAGE = 25;

export class HistoryView {
  constructor(root, app) {
    this.root = root;
    this.app = app;
    this.offset = 0;
    this.total = 0;
    this.visible = false;
    this.tbody = root.querySelector('#history-list tbody');
    this.page_info = root.querySelector('#history-page');
    this.prev = root.querySelector('#history-prev');
    this.next = root.querySelector('#history-next');
    this.prev.addEventListener('click', () => { this.offset = Math.max(0, this.offset - PAGE); this.load(); });
    this.next.addEventListener('click', () => { this.offset += PAGE; this.load(); });
    root.querySelector('#history-refresh').addEventListener('click', () => this.load());
    this.tbody.addEventListener('click', (ev) => {
      const tr = ev.target.closest('tr[data-id]');
      if (tr) location.hash = `#/experiment/${tr.dataset.id}`;
    });
    this.tbody.addEventListener('keydown', (ev) => {
      const tr = ev.target.closest('tr[data-id]');
      if (tr && (ev.key === 'Enter' || ev.key === ' ')) { ev.preventDefault(); location.hash = `#/experiment/${tr.dataset.id}`; }
    });
    // A status change of the current experiment shows in the list.
    const reload = debounce(() => { if (this.visible) this.load(); }, 500);
    app.on('current', reload);
  }

  show() {
    this.visible = true;
    this.load();
  }

  hide() {
    this.visible = false;
  }

  async load() {
    try {
      const r = await get(`/api/experiments?limit=${PAGE}&offset=${this.offset}`);
      this.total = r.total || 0;
      if (this.offset > 0 && this.offset >= this.total) {
        this.offset = Math.max(0, Math.floor((this.total - 1) / PAGE) * PAGE);
        if (this.total > 0) return this.load();
      }
      this._render(r.experiments || []);
    } catch (e) {
      report(e, 'experiment list');
    }
  }

  _render(list) {
    const rows = list.map((e) => h('tr', { dataset: { id: String(e.id) }, tabindex: 0, title: `Open experiment ${e.id}` },
      h('td', { class: 'num' }, String(e.id)),
      h('td', {}, e.name || ''),
      h('td', {}, e.kind || ''),
      h('td', {}, h('span', { class: 'status-pill', dataset: { status: e.status } }, e.status || '')),
      h('td', {}, fmt_when(e.created)),
      h('td', { class: 'num' }, fmt(e.duration, 1)),
      h('td', { class: 'num' }, e.agents === undefined ? '—' : String(Array.isArray(e.agents) ? e.agents.length : e.agents)),
      h('td', {}, (Array.isArray(e.tags) ? e.tags : []).map((t) => h('span', { class: 'tag' }, t)))));
    if (!rows.length) {
      rows.push(h('tr', { class: 'empty' }, h('td', { colspan: 8 }, 'No experiments in the store yet.')));
    }
    this.tbody.replaceChildren(...rows);
    const from = this.total ? this.offset + 1 : 0;
    const to = Math.min(this.total, this.offset + list.length);
    set_text(this.page_info, `${from}–${to} of ${this.total}`);
    this.prev.disabled = this.offset === 0;
    this.next.disabled = this.offset + PAGE >= this.total;
  }
}
