// #/live: the live arena, the robot panel and the live plots, all fed by the WebSocket.

import { Arena } from './arena.js';
import { LivePlots } from './plots.js';
import { get } from './api.js';
import { report } from './status.js';
import { robot_color, DEFAULT_GEOMETRY } from './robots.js';
import { h, set_text, fmt, fmt_mag, is_num, link_state, desired_slot, err_norm } from './util.js';

const TRAIL_S = 20;      // trail length [s of experiment time]
const WINDOW_S = 30;     // plot window [s]

export class LiveView {
  constructor(root, app) {
    this.root = root;
    this.app = app;
    this.arena = new Arena(root.querySelector('#arena'));
    this.plots = new LivePlots({
      error: root.querySelector('#plot-error'),
      v: root.querySelector('#plot-v'),
      omega: root.querySelector('#plot-omega'),
      tau: root.querySelector('#plot-tau'),
    }, robot_color, WINDOW_S);
    this.tbody = root.querySelector('#robots tbody');
    this.rows = new Map();       // robot name → {tr, cells}
    this.trails = new Map();     // robot name → {k: [], x: [], y: []} (k: time key [s])
    this.exp_id = undefined;     // experiment the trails and plots belong to
    this.reference = null;       // {x, y} of the current experiment, or null
    this.pd_trace = { x: [], y: [] }; // fallback reference: pd as the feed gives it
    this.reference_for = null;   // experiment id whose reference was asked for
    this.legend = root.querySelector('#live-legend');

    app.on('hello', (m) => this.on_hello(m));
    app.on('snapshot', (m) => this.on_snapshot(m));
    app.on('geometry', () => this.render_arena());
  }

  show() {
    this.arena.request_draw();
    this.plots.request_render();
  }

  /** Resynchronise: forget everything, refill from the history of the current experiment. */
  on_hello(msg) {
    const id = msg.experiment ? msg.experiment.id : null;
    this._reset(id);
    for (const snap of msg.history || []) {
      const sid = snap.experiment ? snap.experiment.id : null;
      if (sid === id) this._ingest(snap);
    }
    const mine = (msg.history || []).filter((s) => (s.experiment ? s.experiment.id : null) === id);
    const last = mine[mine.length - 1];
    if (last) this._render(last);
    else { this.render_arena(); this.plots.request_render(); }
    // hello holds the last 10 s; the plots show 30 s: the rest comes from the store.
    if (msg.experiment && msg.experiment.status !== 'created') {
      const first = mine.find((s) => is_num(s.experiment.t));
      const t_first = first ? first.experiment.t : msg.experiment.t;
      const t_now = last && is_num(last.experiment.t) ? last.experiment.t : msg.experiment.t;
      if (is_num(t_first) && is_num(t_now)) this._backfill(id, Math.max(0, t_now - WINDOW_S), t_first);
    }
  }

  /** Fills the plots and trails over [from, to) from the store's samples. */
  async _backfill(id, from, to) {
    if (!(to - from > 0.5)) return;
    const token = (this.backfill_token = (this.backfill_token || 0) + 1);
    let rows;
    try {
      rows = await get(`/api/experiments/${id}/samples?format=json&from=${from.toFixed(3)}&to=${to.toFixed(3)}`);
    } catch (e) {
      if (token === this.backfill_token && this.exp_id === id) report(e, 'earlier samples for the plots');
      return;
    }
    if (token !== this.backfill_token || this.exp_id !== id || !Array.isArray(rows)) return;
    // One point per log tick (all agents), thinned to the feed's 20 Hz.
    const ticks = new Map();
    for (const s of rows) {
      if (!(s.t < to)) continue;
      const k = Math.round(s.t * 1000);
      if (!ticks.has(k)) ticks.set(k, new Map());
      const ex = s.ex, ey = s.ey;
      ticks.get(k).set(s.agent, {
        name: s.agent, x: s.x, y: s.y, theta: s.theta, v: s.v, omega: s.omega,
        e: [ex, ey], error: is_num(ex) && is_num(ey) ? Math.hypot(ex, ey) : null, tau: [s.tau_r, s.tau_l],
      });
    }
    const points = [];
    let last = -Infinity;
    for (const k of [...ticks.keys()].sort((a, b) => a - b)) {
      const t = k / 1000;
      if (t < last + 0.05 - 1e-9) continue;
      last = t;
      points.push({ t, robots: ticks.get(k) });
    }
    if (!points.length) return;
    if (!this.plots.names.length) this.plots.set_names([...points[0].robots.keys()]);
    this.plots.prepend(points);
    // Trails: the points older than what the feed gave.
    for (const p of points) {
      for (const r of p.robots.values()) {
        if (!is_num(r.x) || !is_num(r.y)) continue;
        let tr = this.trails.get(r.name);
        if (!tr) { tr = { k: [], x: [], y: [] }; this.trails.set(r.name, tr); }
        if (tr.pre === undefined) tr.pre = 0; // where the backfill goes: before the feed's points
        if (tr.k.length > tr.pre && p.t >= tr.k[tr.pre]) continue;
        tr.k.splice(tr.pre, 0, p.t); tr.x.splice(tr.pre, 0, r.x); tr.y.splice(tr.pre, 0, r.y);
        tr.pre += 1;
      }
    }
    for (const tr of this.trails.values()) {
      delete tr.pre;
      const newest = tr.k[tr.k.length - 1];
      let drop = 0;
      while (drop < tr.k.length - 1 && tr.k[drop] < newest - TRAIL_S) drop++;
      if (drop) { tr.k.splice(0, drop); tr.x.splice(0, drop); tr.y.splice(0, drop); }
    }
    this.render_arena();
  }

  on_snapshot(msg) {
    const id = msg.experiment ? msg.experiment.id : null;
    if (id !== this.exp_id) this._reset(id);
    this._ingest(msg);
    this._render(msg);
  }

  _reset(id) {
    this.exp_id = id;
    this.root.querySelector('#plots-empty').hidden = id !== null;
    this.trails.clear();
    this.pd_trace = { x: [], y: [] };
    this.plots.reset();
    if (this.reference_for !== id) {
      this.reference = null;
      this.reference_for = id;
      if (id !== null) this._fetch_reference(id, 0);
    }
  }

  async _fetch_reference(id, attempt) {
    try {
      const r = await get(`/api/experiments/${id}/reference?points=1000`);
      if (this.reference_for === id && r && Array.isArray(r.x)) {
        this.reference = { x: r.x, y: r.y };
        this.render_arena();
      }
    } catch (e) {
      // The store trails the live state by a flush: a just-created experiment may not be
      // there yet. Try again a few times, then fall back to the pd the feed gives.
      if (e.status === 404 && attempt < 4 && this.reference_for === id) {
        setTimeout(() => this._fetch_reference(id, attempt + 1), 500 * (attempt + 1));
      } else if (this.reference_for === id) {
        report(e, 'reference path (drawing the pd seen so far instead)');
      }
    }
  }

  /** Accumulates one snapshot into the trails and the plots. */
  _ingest(msg) {
    const exp = msg.experiment;
    const key = exp && is_num(exp.t) ? exp.t : msg.t_wall;
    const robots = msg.robots || [];
    for (const r of robots) {
      if (!is_num(r.x) || !is_num(r.y) || (exp && exp.status === 'created')) continue;
      let tr = this.trails.get(r.name);
      if (!tr) { tr = { k: [], x: [], y: [] }; this.trails.set(r.name, tr); }
      const n = tr.x.length;
      const step = n ? Math.hypot(r.x - tr.x[n - 1], r.y - tr.y[n - 1]) : 0;
      if (n && step < 0.002 && key - tr.k[n - 1] < 1) continue;
      // Time going back, or a jump no robot drives (a simulated plant put at its start
      // pose): the trail starts afresh.
      if (n && (key < tr.k[n - 1] || step > 0.3 + 5 * (key - tr.k[n - 1]))) {
        tr.k.length = 0; tr.x.length = 0; tr.y.length = 0;
      }
      tr.k.push(key); tr.x.push(r.x); tr.y.push(r.y);
      let drop = 0;
      while (drop < tr.k.length - 1 && tr.k[drop] < key - TRAIL_S) drop++;
      if (drop) { tr.k.splice(0, drop); tr.x.splice(0, drop); tr.y.splice(0, drop); }
    }
    // pd as the robots following the reference see it (the reference path's fallback).
    const follower = robots.find((r) => r.leader === 'reference' && Array.isArray(r.leader_point));
    if (follower && !this.reference && exp && exp.status === 'running') {
      const [px, py] = follower.leader_point;
      const n = this.pd_trace.x.length;
      if (!n || Math.hypot(px - this.pd_trace.x[n - 1], py - this.pd_trace.y[n - 1]) > 0.01) {
        this.pd_trace.x.push(px); this.pd_trace.y.push(py);
      }
    }
    if (exp) {
      const names = robots.filter((r) => r.leader !== null && r.leader !== undefined).map((r) => r.name);
      this.plots.set_names(names);
      this.plots.push(exp.t, new Map(robots.map((r) => [r.name, r])));
    }
  }

  _render(msg) {
    this.latest = msg;
    this._render_table(msg);
    this.render_arena();
  }

  render_arena() {
    const msg = this.latest;
    const robots = msg ? msg.robots || [] : [];
    const in_exp = !!(msg && msg.experiment);
    const ref_follower = robots.find((r) => r.leader === 'reference' && Array.isArray(r.leader_point));
    const scene = {
      reference: this.reference || (this.pd_trace.x.length > 1 ? this.pd_trace : null),
      reference_point: ref_follower ? ref_follower.leader_point : null,
      robots: robots.map((r) => {
        const part = r.leader !== null && r.leader !== undefined;
        const g = (part ? this.app.geometry_of(r.name) : this.app.geometry.get(r.name)) || DEFAULT_GEOMETRY;
        return {
          name: r.name,
          color: robot_color(r.name),
          x: r.x, y: r.y, theta: r.theta,
          l: g.l, r: g.r,
          slot: part ? desired_slot(r.x, r.y, r.theta, r.e) : null,
          leader_point: part ? r.leader_point : null,
          trail: this.trails.get(r.name) || null,
          faded: in_exp && !part,
        };
      }),
    };
    this.arena.set_scene(scene);
    this._render_legend(robots);
  }

  _render_legend(robots) {
    const names = robots.map((r) => r.name).join(',');
    if (this.legend.dataset.names === names) return;
    this.legend.dataset.names = names;
    this.legend.replaceChildren(...robots.map((r) =>
      h('span', { class: 'chip' }, h('span', { class: 'swatch', style: { background: robot_color(r.name) } }), r.name)));
  }

  _render_table(msg) {
    const robots = msg.robots || [];
    const seen = new Set();
    for (const r of robots) {
      seen.add(r.name);
      let row = this.rows.get(r.name);
      if (!row) row = this._make_row(r.name);
      const c = row.cells;
      const state = link_state(r.link, r.mode);
      set_text(c.link, state);
      c.link.dataset.state = state;
      set_text(c.rtt, fmt(r.rtt_ms, 2));
      set_text(c.loss, fmt(r.loss_percent, 1));
      const reason = r.stop_reason && r.stop_reason !== 'none' ? ` (${r.stop_reason})` : '';
      set_text(c.mode, r.mode ? `${r.mode}${reason}` : '—');
      c.mode.dataset.mode = r.mode || '';
      set_text(c.leader, r.leader || '—');
      set_text(c.error, fmt_mag(err_norm(r.e, r.error)));
      set_text(c.v, fmt(r.v, 3));
      set_text(c.omega, fmt(r.omega, 3));
      const tau = Array.isArray(r.tau) ? r.tau : [null, null];
      set_text(c.tau_r, fmt(tau[0], 3));
      set_text(c.tau_l, fmt(tau[1], 3));
      set_text(c.x, fmt(r.x, 3));
      set_text(c.y, fmt(r.y, 3));
      row.tr.classList.toggle('idle', !!msg.experiment && (r.leader === null || r.leader === undefined));
    }
    for (const [name, row] of this.rows) {
      if (!seen.has(name)) { row.tr.remove(); this.rows.delete(name); }
    }
    // Keep the table in the snapshot's (id) order.
    let prev = null;
    for (const r of robots) {
      const tr = this.rows.get(r.name).tr;
      const want = prev ? prev.nextSibling : this.tbody.firstChild;
      if (tr !== want) this.tbody.insertBefore(tr, want);
      prev = tr;
    }
    const empty = this.root.querySelector('#robots-empty');
    if (empty) empty.hidden = robots.length > 0;
  }

  _make_row(name) {
    const cells = {};
    const td = (cls) => (cells[cls.replace('-', '_')] = h('td', { class: cls }));
    const tr = h('tr', { dataset: { robot: name } },
      h('th', { scope: 'row', class: 'name' },
        h('span', { class: 'swatch', style: { background: robot_color(name) } }), name),
      td('link'), td('rtt'), td('loss'), td('mode'), td('leader'), td('error'), td('v'), td('omega'),
      td('tau-r'), td('tau-l'), td('x'), td('y'));
    const row = { tr, cells };
    this.rows.set(name, row);
    this.tbody.append(tr);
    return row;
  }
}
