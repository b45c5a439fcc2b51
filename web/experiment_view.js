// #/experiment/N: one experiment of the store: its metadata, statistics, notes and tags,
// events, a replay of the arena with a time slider, |e| over the whole run, the CSV
// download and the comparison of its |e| with another experiment's.

import { Arena } from './arena.js';
import { make_plot, envelope } from './plots.js';
import { get, patch } from './api.js';
import { info, report } from './status.js';
import { robot_color, scenario_geometry, DEFAULT_GEOMETRY } from './robots.js';
import { h, set_text, fmt, fmt_mag, fmt_when, is_num, nearest_index, lower_index, interp_path, desired_slot } from './util.js';

const TRAIL_S = 20;
const TRAIL_POINTS = 400;
const SPEEDS = [0.5, 1, 2, 5, 10];

/** Statistics of GET .../stats: key → [label, unit, formatter]. */
const STAT_ROWS = [
  ['samples', 'samples', '', (v) => (is_num(v) ? String(v) : '—')],
  ['settled', 'settled', '', (v) => (v === true ? 'yes' : v === false ? 'no' : '—')],
  ['settling_time', 'settling time', 's', (v) => fmt(v, 2)],
  ['rms_error_after_settling', 'RMS |e| after settling', 'm', fmt_mag],
  ['max_error_after_settling', 'max |e| after settling', 'm', fmt_mag],
  ['final_error', 'final |e|', 'm', fmt_mag],
  ['max_torque', 'max |τ|', 'N·m', (v) => fmt(v, 3)],
  ['torque_limit', 'torque limit', 'N·m', (v) => (v === null ? 'none' : fmt(v, 3))],
  ['time_at_torque_limit', 'time at the torque limit', 's', (v) => fmt(v, 2)],
  ['input_latency_p50', 'input latency p50', 'ms', (v) => (is_num(v) ? (v * 1000).toFixed(2) : '—')],
  ['input_latency_p99', 'input latency p99', 'ms', (v) => (is_num(v) ? (v * 1000).toFixed(2) : '—')],
  ['packet_loss_percent', 'packet loss', '%', (v) => fmt(v, 2)],
  ['overruns', 'control overruns', '', (v) => (is_num(v) ? String(v) : '—')],
];

/** Samples (JSON rows) grouped per agent as columns, in time order. */
function tracks_of(rows) {
  const by = new Map();
  for (const s of rows || []) {
    let tr = by.get(s.agent);
    if (!tr) {
      tr = { t: [], x: [], y: [], theta: [], ex: [], ey: [], e: [], v: [], omega: [], tau_r: [], tau_l: [], mode: [] };
      by.set(s.agent, tr);
    }
    tr.t.push(s.t); tr.x.push(s.x); tr.y.push(s.y); tr.theta.push(s.theta);
    tr.ex.push(s.ex); tr.ey.push(s.ey);
    tr.e.push(is_num(s.ex) && is_num(s.ey) ? Math.hypot(s.ex, s.ey) : null);
    tr.v.push(s.v); tr.omega.push(s.omega); tr.tau_r.push(s.tau_r); tr.tau_l.push(s.tau_l);
    tr.mode.push(s.mode);
  }
  for (const tr of by.values()) {
    // The store serves (agent, t) order; make sure, since everything below bisects on t.
    for (let i = 1; i < tr.t.length; i++) {
      if (tr.t[i] < tr.t[i - 1]) {
        const idx = tr.t.map((_, k) => k).sort((a, b) => tr.t[a] - tr.t[b]);
        for (const k of Object.keys(tr)) tr[k] = idx.map((j) => tr[k][j]);
        break;
      }
    }
  }
  return by;
}

function t_end_of(tracks, fallback) {
  let t = 0;
  for (const tr of tracks.values()) if (tr.t.length) t = Math.max(t, tr.t[tr.t.length - 1]);
  return t > 0 ? t : (is_num(fallback) ? fallback : 0);
}

export class ExperimentView {
  constructor(root, app) {
    this.root = root;
    this.app = app;
    this.id = null;
    this.token = 0;            // increases on every load: late answers of older loads are dropped
    this.tracks = new Map();
    this.meta = null;
    this.leaders = new Map();
    this.geometry = new Map();
    this.reference = null;
    this.t = 0;
    this.t_end = 0;
    this.playing = false;
    this.error_plot = null;
    this.compare_plot = null;
    this.compare_cache = new Map(); // experiment id → {tracks, t_end, name}

    this.arena = new Arena(root.querySelector('#replay-canvas'));
    this.slider = root.querySelector('#replay-slider');
    this.play_btn = root.querySelector('#replay-play');
    this.speed = root.querySelector('#replay-speed');
    this.time_el = root.querySelector('#replay-time');
    this.replay_body = root.querySelector('#replay-robots tbody');
    this.notes = root.querySelector('#notes');
    this.tags = root.querySelector('#tags');
    this.save_status = root.querySelector('#save-status');
    this.compare_select = root.querySelector('#compare-select');
    this.compare_per_agent = root.querySelector('#compare-per-agent');

    this.speed.replaceChildren(...SPEEDS.map((s) => h('option', { value: String(s) }, `${s}×`)));
    this.speed.value = '1';
    this.slider.addEventListener('input', () => this.seek(parseFloat(this.slider.value)));
    this.play_btn.addEventListener('click', () => (this.playing ? this.pause() : this.play()));
    root.querySelector('#save-notes').addEventListener('click', () => this.save_notes());
    const dirty = () => { set_text(this.save_status, 'unsaved changes'); this.save_status.dataset.state = 'dirty'; };
    this.notes.addEventListener('input', dirty);
    this.tags.addEventListener('input', dirty);
    this.tags.addEventListener('keydown', (ev) => { if (ev.key === 'Enter') this.save_notes(); });
    this.compare_select.addEventListener('change', () => this.update_compare());
    this.compare_per_agent.addEventListener('change', () => this.update_compare());
    root.querySelector('#exp-reload').addEventListener('click', () => this.load(this.id));
    root.querySelector('#exp-rerun').addEventListener('click', () => {
      if (this.id !== null) app.emit('load-scenario', `exp:${this.id}`);
    });
  }

  show(id) {
    // Again when it was still going on: it has more samples now.
    const live = this.meta && ['created', 'running'].includes(this.meta.status);
    if (id !== this.id || live) this.load(id);
    else this.arena.request_draw();
  }

  hide() {
    this.pause();
  }

  // ---- loading ------------------------------------------------------------------------

  async load(id) {
    const token = ++this.token;
    this.pause();
    this.id = id;
    this.tracks = new Map();
    this.reference = null;
    this.meta = null;
    set_text(this.root.querySelector('#exp-title'), `Experiment ${id}`);
    this.root.querySelector('#csv-download').href = `/api/experiments/${id}/samples?format=csv`;
    this.root.querySelector('#csv-download').setAttribute('download', `experiment-${id}-samples.csv`);
    set_text(this.save_status, '');
    this.root.querySelector('#exp-loading').hidden = false;
    this.root.querySelector('.exp-grid').hidden = false;
    this.compare_select.value = '';
    this.root.querySelector('#exp-stats').replaceChildren(h('p', { class: 'hint' }, 'loading…'));
    this.root.querySelector('#exp-events tbody').replaceChildren();
    this.replay_body.replaceChildren();
    this.root.querySelector('#exp-meta').replaceChildren();
    this.notes.value = '';
    this.tags.value = '';
    this.error_plot?.destroy();
    this.error_plot = null;
    this.root.querySelector('#exp-error-plot').replaceChildren();
    this.compare_plot?.destroy();
    this.compare_plot = null;
    this.root.querySelector('#compare-plot').replaceChildren();
    this.root.querySelector('#compare-plot').dataset.series = '0';
    this.t_end = 0;
    this.slider.max = '0';
    this.seek(0);
    this.arena.set_scene(null);
    this.arena.fit();

    const stale = () => token !== this.token;
    const part = (promise, what) => promise.catch((e) => { if (!stale()) report(e, `experiment ${id}: ${what}`); return null; });

    // The metadata first: for an id that does not exist, one message instead of six.
    let meta;
    try {
      meta = await get(`/api/experiments/${id}`);
    } catch (e) {
      if (stale()) return;
      this.root.querySelector('#exp-loading').hidden = true;
      const missing = e.status === 404;
      set_text(this.root.querySelector('#exp-title'), missing ? `No experiment ${id}` : `Experiment ${id}`);
      this.root.querySelector('#exp-meta').replaceChildren(h('p', { class: 'hint' },
        missing ? 'The store has no experiment with this id.' : `Cannot load it: ${e.message}`));
      this.root.querySelector('.exp-grid').hidden = true;
      report(e, `experiment ${id}`);
      return;
    }
    if (stale()) return;
    const scenario_p = part(get(`/api/experiments/${id}/scenario`), 'scenario');
    const reference_p = part(get(`/api/experiments/${id}/reference?points=2000`), 'reference path');
    const samples_p = part(get(`/api/experiments/${id}/samples?format=json`), 'samples');
    part(get(`/api/experiments/${id}/stats`), 'statistics').then((st) => { if (!stale()) this._render_stats(st); });
    part(get(`/api/experiments/${id}/events`), 'events').then((ev) => { if (!stale()) this._render_events(ev); });
    this._load_compare_list(token);

    const scenario = await scenario_p;
    if (stale()) return;
    this.meta = meta;
    this._render_meta(meta);
    // Who leads whom and the robots' geometry: the store's agents, else the scenario.
    this.leaders = new Map();
    this.geometry = scenario_geometry(scenario);
    for (const a of (scenario && scenario.agents) || []) if (a && a.id) this.leaders.set(a.id, a.leader);
    for (const a of (meta && meta.agents) || []) {
      if (a.leader) this.leaders.set(a.id, a.leader);
      if (a.params && a.params.l > 0 && a.params.r > 0) this.geometry.set(a.id, { l: a.params.l, r: a.params.r });
    }
    const ref = await reference_p;
    if (stale()) return;
    if (ref && Array.isArray(ref.t)) this.reference = { t: ref.t, x: ref.x, y: ref.y };
    const rows = await samples_p;
    if (stale()) return;
    this.root.querySelector('#exp-loading').hidden = true;
    this.tracks = tracks_of(rows);
    this.t_end = t_end_of(this.tracks, meta ? meta.duration : 0);
    this.slider.max = String(this.t_end);
    this.slider.step = '0.01';
    this.root.querySelector('#replay-empty').hidden = this.tracks.size > 0;
    this._build_replay_table();
    this._build_error_plot();
    this.seek(0);
    if (!this.tracks.size) this._show_start_poses(scenario);
    this.arena.fit();
    this.update_compare();
  }

  /** No samples: the reference path and the scenario's start poses (hollow). */
  _show_start_poses(scenario) {
    const agents = (scenario && Array.isArray(scenario.agents)) ? scenario.agents : [];
    this.arena.set_scene({
      reference: this.reference,
      reference_point: interp_path(this.reference, 0),
      robots: agents.filter((a) => a && Array.isArray(a.start)).map((a) => {
        const g = this.geometry.get(a.id) || DEFAULT_GEOMETRY;
        // Scenario headings are in degrees.
        return { name: a.id, color: robot_color(a.id), x: a.start[0], y: a.start[1],
          theta: (Number(a.start[2]) || 0) * Math.PI / 180, l: g.l, r: g.r, ghost: true };
      }),
    });
  }

  _render_meta(m) {
    const el = this.root.querySelector('#exp-meta');
    if (!m) { el.replaceChildren(h('p', { class: 'hint' }, 'no metadata')); return; }
    set_text(this.root.querySelector('#exp-title'), `Experiment ${m.id}: ${m.name || ''}`);
    this.notes.value = m.notes || '';
    this.tags.value = (Array.isArray(m.tags) ? m.tags : []).join(', ');
    const item = (k, v) => h('div', { class: 'meta-item' }, h('span', { class: 'meta-k' }, k), h('span', { class: 'meta-v' }, v));
    const agents = (m.agents || []).map((a) => h('span', { class: 'chip' },
      h('span', { class: 'swatch', style: { background: robot_color(a.id) } }),
      `${a.id} ← ${a.leader || '?'}${Array.isArray(a.offset) ? ` (${a.offset.map((v) => fmt(v, 2)).join(', ')} m)` : ''}`));
    el.replaceChildren(h('div', { class: 'meta' },
      item('status', h('span', { class: 'status-pill', dataset: { status: m.status } }, m.status || '?')),
      m.stop_reason ? item('stop reason', m.stop_reason) : null,
      item('kind', m.kind || '—'),
      item('created', fmt_when(m.created)),
      item('started', fmt_when(m.started)),
      item('ended', fmt_when(m.ended)),
      item('duration', `${fmt(m.duration, 1)} s`),
      item('time scale', is_num(m.time_scale) ? `${m.time_scale}×` : '—'),
      m.git_commit ? item('build', `${m.software_version || ''} ${m.git_commit}`.trim()) : null,
      item('agents', agents.length ? agents : '—')));
  }

  _render_stats(s) {
    const el = this.root.querySelector('#exp-stats');
    if (!s || !s.agents || typeof s.agents !== 'object') {
      el.replaceChildren(h('p', { class: 'hint' }, 'no statistics'));
      return;
    }
    const names = Object.keys(s.agents);
    if (!names.length) {
      el.replaceChildren(h('p', { class: 'hint' }, 'No statistics: no samples recorded.'));
      return;
    }
    const known = new Set(STAT_ROWS.map((r) => r[0]));
    const extra = [...new Set(names.flatMap((n) => Object.keys(s.agents[n] || {})))].filter((k) => !known.has(k));
    const rows = [...STAT_ROWS, ...extra.map((k) => [k, k.replace(/_/g, ' '), '', (v) => (is_num(v) ? fmt(v, 4) : v === null ? '—' : String(v))])];
    const table = h('table', { class: 'stats-table' },
      h('thead', {}, h('tr', {}, h('th', {}, 'statistic'),
        names.map((n) => h('th', { class: 'num' }, h('span', { class: 'swatch', style: { background: robot_color(n) } }), n)))),
      h('tbody', {}, rows.map(([key, label, unit, f]) => h('tr', { dataset: { stat: key } },
        h('th', { scope: 'row' }, label, unit ? h('span', { class: 'unit' }, ` [${unit}]`) : null),
        names.map((n) => h('td', { class: 'num' }, f((s.agents[n] || {})[key])))))));
    const summary = is_num(s.min_distance)
      ? h('p', {}, `Closest approach: ${fmt(s.min_distance, 3)} m`,
        Array.isArray(s.closest_pair) ? ` between ${s.closest_pair.join(' and ')}` : '', '.')
      : null;
    el.replaceChildren(h('div', { class: 'table-scroll' }, table), ...(summary ? [summary] : []));
  }

  _render_events(events) {
    const tbody = this.root.querySelector('#exp-events tbody');
    const list = Array.isArray(events) ? events : [];
    set_text(this.root.querySelector('#exp-events-count'), `(${list.length})`);
    tbody.replaceChildren(...list.map((ev) => h('tr', { dataset: { kind: ev.kind } },
      h('td', { class: 'num' }, fmt(ev.t, 3)),
      h('td', {}, fmt_when(ev.wall)),
      h('td', {}, ev.agent ? h('span', { style: { color: robot_color(ev.agent) }, class: 'agent-name' }, ev.agent) : '—'),
      h('td', {}, ev.kind),
      h('td', { class: 'detail' }, ev.detail && Object.keys(ev.detail).length ? JSON.stringify(ev.detail) : ''))));
  }

  // ---- notes and tags -----------------------------------------------------------------

  async save_notes() {
    if (this.id === null) return;
    const id = this.id;
    const tags = this.tags.value.split(',').map((t) => t.trim()).filter((t) => t.length > 0);
    set_text(this.save_status, 'saving…');
    this.save_status.dataset.state = 'pending';
    try {
      const r = await patch(`/api/experiments/${id}`, { notes: this.notes.value, tags });
      if (id !== this.id) return;
      if (r && Array.isArray(r.tags)) this.tags.value = r.tags.join(', ');
      set_text(this.save_status, 'saved');
      this.save_status.dataset.state = 'ok';
      info(`experiment ${id}: notes and tags saved`);
    } catch (e) {
      set_text(this.save_status, `not saved: ${e.body && e.body.error ? e.body.error : e.message}`);
      this.save_status.dataset.state = 'error';
      report(e, 'save notes');
    }
  }

  // ---- replay -------------------------------------------------------------------------

  _build_replay_table() {
    this.replay_cells = new Map();
    const rows = [];
    for (const name of this.tracks.keys()) {
      const cells = {};
      const td = (cls) => (cells[cls] = h('td', { class: cls }));
      rows.push(h('tr', { dataset: { robot: name } },
        h('th', { scope: 'row', class: 'name' }, h('span', { class: 'swatch', style: { background: robot_color(name) } }), name),
        td('x'), td('y'), td('theta'), td('error'), td('v'), td('omega'), td('mode')));
      this.replay_cells.set(name, cells);
    }
    this.replay_body.replaceChildren(...rows);
  }

  seek(t) {
    if (!is_num(t)) return;
    this.t = Math.min(Math.max(0, t), this.t_end);
    if (parseFloat(this.slider.value) !== this.t) this.slider.value = String(this.t);
    set_text(this.time_el, `${this.t.toFixed(2)} s`);
    this._render_replay();
    this.error_plot?.u.redraw(false, false);
  }

  play() {
    if (this.t_end <= 0) return;
    if (this.t >= this.t_end) this.seek(0);
    this.playing = true;
    set_text(this.play_btn, '❚❚ Pause');
    this.play_btn.setAttribute('aria-pressed', 'true');
    let last = performance.now();
    const step = (now) => {
      if (!this.playing) return;
      const dt = Math.min(0.25, (now - last) / 1000); // a background tab does not jump
      last = now;
      const speed = parseFloat(this.speed.value) || 1;
      this.seek(this.t + dt * speed);
      if (this.t >= this.t_end) { this.pause(); return; }
      this.raf = requestAnimationFrame(step);
    };
    this.raf = requestAnimationFrame(step);
  }

  pause() {
    this.playing = false;
    cancelAnimationFrame(this.raf);
    set_text(this.play_btn, '▶ Play');
    this.play_btn.setAttribute('aria-pressed', 'false');
  }

  /** The pose of an agent at time t: the stored sample nearest to t. */
  _pose(name, t) {
    const tr = this.tracks.get(name);
    if (!tr || !tr.t.length) return null;
    const i = nearest_index(tr.t, t);
    return { i, tr, x: tr.x[i], y: tr.y[i], theta: tr.theta[i] };
  }

  _render_replay() {
    const t = this.t;
    const robots = [];
    for (const name of this.tracks.keys()) {
      const p = this._pose(name, t);
      if (!p) continue;
      const { tr, i } = p;
      const leader = this.leaders.get(name);
      let leader_point = null;
      if (leader === 'reference') leader_point = interp_path(this.reference, t);
      else if (leader) {
        const lp = this._pose(leader, t);
        if (lp) leader_point = [lp.x, lp.y];
      }
      // Trail: the last TRAIL_S seconds, thinned to TRAIL_POINTS.
      const i0 = lower_index(tr.t, t - TRAIL_S);
      const stride = Math.max(1, Math.floor((i - i0) / TRAIL_POINTS));
      const trail = { x: [], y: [] };
      for (let k = i0; k <= i; k += stride) { trail.x.push(tr.x[k]); trail.y.push(tr.y[k]); }
      trail.x.push(tr.x[i]); trail.y.push(tr.y[i]);
      const g = this.geometry.get(name) || this.app.geometry.get(name) || DEFAULT_GEOMETRY;
      robots.push({
        name, color: robot_color(name),
        x: p.x, y: p.y, theta: p.theta, l: g.l, r: g.r,
        slot: desired_slot(p.x, p.y, p.theta, [tr.ex[i], tr.ey[i]]),
        leader_point, trail,
      });
      const c = this.replay_cells.get(name);
      if (c) {
        set_text(c.x, fmt(p.x, 3));
        set_text(c.y, fmt(p.y, 3));
        set_text(c.theta, fmt(p.theta, 3));
        set_text(c.error, fmt_mag(tr.e[i]));
        set_text(c.v, fmt(tr.v[i], 3));
        set_text(c.omega, fmt(tr.omega[i], 3));
        set_text(c.mode, tr.mode[i] || '—');
      }
    }
    this.arena.set_scene({
      reference: this.reference,
      reference_point: interp_path(this.reference, t),
      robots,
    });
  }

  // ---- plots ----------------------------------------------------------------------

  _build_error_plot() {
    this.error_plot?.destroy();
    this.error_plot = null;
    const el = this.root.querySelector('#exp-error-plot');
    el.replaceChildren();
    const names = [...this.tracks.keys()];
    if (!names.length) return;
    const data = envelope(names.map((n) => ({ t: this.tracks.get(n).t, v: this.tracks.get(n).e })), this.t_end, 1500);
    const view = this;
    this.error_plot = make_plot(el, {
      series: names.map((n) => ({ label: n, stroke: robot_color(n) })),
      log: true, legend: true, height: 230, x_label: 't [s]', y_label: '|e| [m]', span_gaps: true,
      x_range: () => [0, Math.max(view.t_end, 1e-3)],
      hooks: {
        // The replay time as a vertical line; a click seeks there.
        draw: [(u) => {
          const x = Math.round(u.valToPos(view.t, 'x', true));
          const ctx = u.ctx;
          ctx.save();
          ctx.strokeStyle = '#d32f2f';
          ctx.lineWidth = 1.5 * devicePixelRatio;
          ctx.beginPath();
          ctx.moveTo(x, u.bbox.top);
          ctx.lineTo(x, u.bbox.top + u.bbox.height);
          ctx.stroke();
          ctx.restore();
        }],
        ready: [(u) => {
          u.over.addEventListener('click', () => {
            const left = u.cursor.left;
            if (is_num(left) && left >= 0) view.seek(u.posToVal(left, 'x'));
          });
        }],
      },
    }, data);
  }

  async _load_compare_list(token) {
    try {
      const r = await get('/api/experiments?limit=200&offset=0');
      if (token !== this.token) return;
      const others = (r.experiments || []).filter((e) => e.id !== this.id);
      this.compare_select.replaceChildren(
        h('option', { value: '' }, others.length ? '— none —' : '— no other experiment —'),
        ...others.map((e) => h('option', { value: String(e.id) }, `#${e.id} ${e.name} (${e.status}, ${fmt_when(e.created)})`)));
      this.compare_select.value = '';
    } catch (e) {
      if (token === this.token) report(e, 'experiment list (compare)');
    }
  }

  async _compare_data(id) {
    if (this.compare_cache.has(id)) return this.compare_cache.get(id);
    const [rows, meta] = await Promise.all([
      get(`/api/experiments/${id}/samples?format=json`),
      get(`/api/experiments/${id}`).catch(() => null),
    ]);
    const tracks = tracks_of(rows);
    const d = { tracks, t_end: t_end_of(tracks, meta ? meta.duration : 0), name: meta ? meta.name : '' };
    // Only ended experiments are cached (a live one still grows).
    if (meta && !['created', 'running'].includes(meta.status)) this.compare_cache.set(id, d);
    return d;
  }

  /**
   * The comparison plot: per experiment the max over its agents of |e| at each time
   * (or, "per agent", one curve per agent; the other experiment's dashed), log scale.
   */
  async update_compare() {
    const token = this.token;
    const el = this.root.querySelector('#compare-plot');
    const other_id = this.compare_select.value ? parseInt(this.compare_select.value, 10) : null;
    const per_agent = this.compare_per_agent.checked;
    let other = null;
    if (other_id !== null) {
      try {
        set_text(this.root.querySelector('#compare-note'), 'loading…');
        other = await this._compare_data(other_id);
      } catch (e) {
        report(e, `compare with experiment ${other_id}`);
      }
      set_text(this.root.querySelector('#compare-note'), '');
      if (token !== this.token || this.compare_select.value !== String(other_id ?? '')) return;
    }
    const sets = [{ id: this.id, tracks: this.tracks, t_end: this.t_end, dash: undefined }];
    if (other) sets.push({ id: other_id, tracks: other.tracks, t_end: other.t_end, dash: [7, 4] });
    const series = [];
    const tracks = [];
    const exp_colors = ['#1d2733', '#d2691e'];
    sets.forEach((s, k) => {
      if (per_agent) {
        for (const [name, tr] of s.tracks) {
          series.push({ label: `#${s.id} ${name}`, stroke: robot_color(name), dash: s.dash });
          tracks.push({ t: tr.t, v: tr.e });
        }
      } else if (s.tracks.size) {
        // All agents' samples together: the envelope's max per bin is the max over agents.
        const t = [], v = [];
        for (const tr of s.tracks.values()) {
          for (let i = 0; i < tr.t.length; i++) { t.push(tr.t[i]); v.push(tr.e[i]); }
        }
        series.push({ label: `#${s.id} max |e|`, stroke: exp_colors[k], width: 2, dash: s.dash });
        tracks.push({ t, v });
      }
    });
    this.compare_plot?.destroy();
    this.compare_plot = null;
    el.replaceChildren();
    el.dataset.series = String(series.length);
    if (!series.length) return;
    const t_end = Math.max(...sets.map((s) => s.t_end), 1e-3);
    this.compare_plot = make_plot(el, {
      series, log: true, legend: true, height: 230, x_label: 't [s]', y_label: '|e| [m]', span_gaps: true,
      x_range: () => [0, t_end],
    }, envelope(tracks, t_end, 1200));
  }
}
