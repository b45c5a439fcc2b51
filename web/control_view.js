// #/control: pick a scenario (a file of scenarios/ or a past experiment's), edit it,
// validate it on the server as one types, preview its reference path, and create /
// start / stop the current experiment.

import { Arena } from './arena.js';
import { get, post } from './api.js';
import { info, report } from './status.js';
import { robot_color, scenario_geometry, BUILTIN_ROBOTS, DEFAULT_GEOMETRY } from './robots.js';
import { h, set_text, fmt, fmt_when, debounce, is_num } from './util.js';

const GAIN_KEYS = [
  { key: 'Ke', unit: '1/s', label: 'Ke' },
  { key: 'Kz', unit: '1/s', label: 'Kz' },
  { key: 'L', unit: 'm', label: 'L' },
];
const GAIN_DEFAULTS = { Ke: 1.5, Kz: 10, L: 0.05 };
const LY_COMP = ['none', 'exact', 'smooth'];

/** Does the server's error path `p` fall under the field path `f`? ("" matches all.) */
function path_under(p, f) {
  if (f === '') return true;
  return p === f || (p.startsWith(f) && (p[f.length] === '.' || p[f.length] === '['));
}

/** A number input's value: a number, null for "" (or junk), as the scenario wants it. */
function num_value(input) {
  if (input.value.trim() === '') return null;
  const v = Number(input.value);
  return Number.isFinite(v) ? v : null;
}

/** JSON indented by 2, with arrays of numbers ([x, y, heading]) on one line. */
function pretty_json(value) {
  // (No quotes inside: strings are left exactly as they are.)
  return JSON.stringify(value, null, 2).replace(/\[\s*([^[\]{}"]*?)\s*\]/g,
    (m, inner) => `[${inner.split(/,\s*/).join(', ')}]`);
}

function describe_reference(ref) {
  if (!ref || typeof ref !== 'object') return 'no reference';
  const parts = [];
  for (const [k, v] of Object.entries(ref)) {
    if (k === 'type') continue;
    if (k === 'points' && Array.isArray(v)) { parts.push(`${v.length} waypoints`); continue; }
    parts.push(`${k} ${Array.isArray(v) ? `[${v.join(', ')}]` : v}`);
  }
  return `${ref.type || '?'}${parts.length ? ': ' + parts.join(', ') : ''}`;
}

export class ControlView {
  constructor(root, app) {
    this.root = root;
    this.app = app;
    this.draft = null;            // the scenario being edited (a plain object)
    this.loaded_from = '';
    // Requests are never aborted (an aborted request is a "failed request" in the
    // browser's log); an answer that a newer request superseded is dropped instead.
    this.check_seq = 0;
    this.preview_seq = 0;
    this.last_check_ok = false;
    this.loaded_lists = false;

    this.picker = root.querySelector('#scenario-picker');
    this.form = root.querySelector('#scenario-form');
    this.json = root.querySelector('#scenario-json');
    this.form_error = root.querySelector('#form-error');
    this.form_check = root.querySelector('#form-check');
    this.action_msg = root.querySelector('#action-msg');
    this.preview = new Arena(root.querySelector('#preview-canvas'));
    this.btn_create = root.querySelector('#create');
    this.btn_start = root.querySelector('#start');
    this.btn_stop = root.querySelector('#stop');

    this.check_soon = debounce(() => this.check(), 350);
    this.json_soon = debounce(() => this._json_edited(), 400);

    this.picker.addEventListener('change', () => this.load_choice(this.picker.value));
    root.querySelector('#picker-refresh').addEventListener('click', () => this.load_lists());
    this.json.addEventListener('input', () => this.json_soon());
    this.form.addEventListener('submit', (ev) => ev.preventDefault());
    this.btn_create.addEventListener('click', () => this.create());
    this.btn_start.addEventListener('click', () => this.start());
    this.btn_stop.addEventListener('click', () => this.stop());

    app.on('current', () => this._render_current());
    app.on('current-info', () => this._render_current());
    app.on('snapshot', () => this._render_current_time());
    app.on('event', (ev) => this._add_event(ev));
    // "Re-run" from an experiment's page: pick its scenario here.
    app.on('load-scenario', (value) => {
      this.pending_choice = value;
      if (location.hash === '#/control') this.load_lists();
      else location.hash = '#/control';
    });
    this._render_current();
  }

  show() {
    if (!this.loaded_lists || this.pending_choice) this.load_lists();
    this.preview.request_draw();
  }

  // ---- picker -----------------------------------------------------------------------

  async load_lists() {
    this.loaded_lists = true;
    const previous = this.picker.value;
    const [files, exps] = await Promise.allSettled([
      get('/api/scenarios'),
      get('/api/experiments?limit=100&offset=0'),
    ]);
    const groups = [];
    if (files.status === 'fulfilled' && files.value && Array.isArray(files.value.scenarios)) {
      const g = h('optgroup', { label: `Scenario files (${files.value.dir || 'scenarios/'})` });
      for (const s of files.value.scenarios) {
        const desc = s.error
          ? `${s.name} (does not load: ${s.error})`
          : `${s.name} — ${s.agents} agent${s.agents === 1 ? '' : 's'}, ${fmt(s.duration, 0)} s, ${s.reference}`;
        g.append(h('option', { value: `file:${s.name}` }, desc));
      }
      groups.push(g);
    } else if (files.status === 'rejected') {
      report(files.reason, 'scenario files');
    }
    if (exps.status === 'fulfilled' && exps.value && Array.isArray(exps.value.experiments)) {
      const g = h('optgroup', { label: 'Past experiments (their scenario)' });
      for (const e of exps.value.experiments) {
        g.append(h('option', { value: `exp:${e.id}` }, `#${e.id} ${e.name} — ${e.status}, ${fmt_when(e.created)}`));
      }
      if (g.children.length) groups.push(g);
    } else if (exps.status === 'rejected') {
      report(exps.reason, 'experiment list');
    }
    const placeholder = h('option', { value: '', disabled: true }, groups.length ? 'Choose a scenario…' : 'No scenarios available');
    this.picker.replaceChildren(placeholder, ...groups);
    const values = [...this.picker.options].map((o) => o.value);
    if (this.pending_choice) {
      const want = this.pending_choice;
      this.pending_choice = null;
      if (!values.includes(want)) this.picker.append(h('option', { value: want }, want.replace(/^exp:/, 'experiment #')));
      this.picker.value = want;
      this.load_choice(want);
    } else if (previous && values.includes(previous)) {
      this.picker.value = previous;
    } else if (!this.draft) {
      // First visit: load the first file (or the newest experiment's scenario).
      const first = values.find((v) => v.startsWith('file:')) || values.find((v) => v.startsWith('exp:'));
      if (first) {
        this.picker.value = first;
        this.load_choice(first);
      } else {
        this.picker.value = '';
      }
    } else {
      this.picker.value = '';
    }
  }

  async load_choice(value) {
    if (!value) return;
    const [kind, name] = [value.slice(0, value.indexOf(':')), value.slice(value.indexOf(':') + 1)];
    const url = kind === 'file' ? `/api/scenarios/${encodeURIComponent(name)}` : `/api/experiments/${encodeURIComponent(name)}/scenario`;
    try {
      const scenario = await get(url);
      if (this.picker.value !== value) return; // the user picked another one meanwhile
      if (!scenario || typeof scenario !== 'object' || Array.isArray(scenario)) throw new Error('the answer is not a scenario object');
      this.set_draft(scenario, kind === 'file' ? `scenarios/${name}.json` : `experiment #${name}`);
      info(`loaded ${kind === 'file' ? `scenario ${name}` : `the scenario of experiment #${name}`}`);
    } catch (e) {
      report(e, 'load scenario');
    }
  }

  /** Replaces the scenario being edited, rebuilds the form, validates. */
  set_draft(scenario, from) {
    this.draft = structuredClone(scenario);
    this.loaded_from = from || this.loaded_from;
    this._build_form();
    this._sync_json(true);
    this.check();
  }

  // ---- the form -------------------------------------------------------------------

  _build_form() {
    const d = this.draft;
    const field_error = (path) => h('span', { class: 'field-error', dataset: { for: path }, 'aria-live': 'polite' });
    const changed = () => { this._sync_json(false); this._mark_pending(); this.check_soon(); };

    // A number input bound to obj()[key]; optional ones are deleted when empty.
    const number = (path, get_obj, key, { optional = false, placeholder = '', step = 'any', min, cleanup } = {}) => {
      const obj = get_obj(false);
      const v = obj ? obj[key] : undefined;
      const input = h('input', {
        type: 'number', step, min, inputmode: 'decimal', placeholder,
        dataset: { path }, 'aria-label': path,
      });
      if (v !== undefined && v !== null) input.value = String(v);
      input.addEventListener('input', () => {
        const value = num_value(input);
        if (value === null && optional) {
          const o = get_obj(false);
          if (o) delete o[key];
          if (cleanup) cleanup();
        } else {
          get_obj(true)[key] = value;
        }
        changed();
      });
      return input;
    };

    const select = (path, options, value, onchange) => {
      const opts = [...new Set([...options, ...(value !== undefined ? [value] : [])])];
      const s = h('select', { dataset: { path }, 'aria-label': path },
        opts.map((o) => h('option', { value: o }, o)));
      if (value !== undefined) s.value = value;
      s.addEventListener('change', () => { onchange(s.value); changed(); });
      return s;
    };

    const labelled = (text, unit, input, path) =>
      h('label', { class: 'field' },
        h('span', { class: 'field-label' }, text, unit ? h('span', { class: 'unit' }, ` [${unit}]`) : null),
        input, field_error(path));

    // ---- general
    const name_input = h('input', { type: 'text', dataset: { path: 'name' }, 'aria-label': 'name', value: d.name ?? '' });
    name_input.addEventListener('input', () => { d.name = name_input.value; changed(); });
    const gains = () => d.gains;
    const gains_obj = (create) => { if (create && (!d.gains || typeof d.gains !== 'object')) d.gains = {}; return d.gains; };
    const drop_empty_gains = () => { if (d.gains && Object.keys(d.gains).length === 0) delete d.gains; };

    const general = h('fieldset', { class: 'general' },
      h('legend', {}, 'Scenario'),
      h('div', { class: 'field-row' },
        labelled('Name', '', name_input, 'name'),
        labelled('Duration', 's', number('duration', (c) => d, 'duration', { min: 0 }), 'duration')),
      h('div', { class: 'field-row gains-row' },
        h('span', { class: 'row-title' }, 'Gains, every agent'),
        GAIN_KEYS.map((g) => labelled(g.label, g.unit,
          number(`gains.${g.key}`, gains_obj, g.key, { optional: true, placeholder: String(GAIN_DEFAULTS[g.key]), cleanup: drop_empty_gains }),
          `gains.${g.key}`)),
        field_error('gains')),
      h('div', { class: 'field-row' },
        h('span', { class: 'row-title' }, 'Reference'),
        h('span', { class: 'reference-summary' }, describe_reference(d.reference)),
        h('span', { class: 'hint' }, '(edit it in the scenario JSON below)'),
        field_error('reference')),
      h('div', { class: 'field-row other-errors' }, field_error('')));

    // ---- agents
    const agents = Array.isArray(d.agents) ? d.agents : [];
    const robot_names = [...Object.keys(d.robots && typeof d.robots === 'object' ? d.robots : {}), ...Object.keys(BUILTIN_ROBOTS)];
    const ids = agents.map((a) => a && a.id).filter((x) => typeof x === 'string');
    const rows = agents.map((a, i) => {
      const p = `agents[${i}]`;
      const agent = (create) => a;
      const offset = (create) => {
        if (create && !Array.isArray(a.offset)) a.offset = [0, 0];
        return a.offset;
      };
      const agent_gains = (create) => { if (create && (!a.gains || typeof a.gains !== 'object')) a.gains = {}; return a.gains; };
      const drop_empty_agent_gains = () => { if (a.gains && Object.keys(a.gains).length === 0) delete a.gains; };
      const inherited = (k) => {
        const g = gains();
        return String(g && is_num(g[k]) ? g[k] : GAIN_DEFAULTS[k]);
      };
      return h('tr', { dataset: { agent: String(i) } },
        h('th', { scope: 'row' },
          h('span', { class: 'swatch', style: { background: robot_color(a.id) } }), String(a.id ?? `#${i + 1}`),
          field_error(p)),
        h('td', {}, select(`${p}.robot`, robot_names, a.robot, (v) => { a.robot = v; }), field_error(`${p}.robot`)),
        h('td', {}, select(`${p}.leader`, ['reference', ...ids.filter((x) => x !== a.id)], a.leader, (v) => { a.leader = v; }),
          field_error(`${p}.leader`)),
        h('td', { class: 'pair' },
          h('span', { class: 'pair-inputs' },
            number(`${p}.offset[0]`, offset, 0, { placeholder: '0' }),
            number(`${p}.offset[1]`, offset, 1, { placeholder: '0' })),
          field_error(`${p}.offset`)),
        h('td', {}, select(`${p}.ly_comp`, LY_COMP, a.ly_comp ?? 'none', (v) => { a.ly_comp = v; }), field_error(`${p}.ly_comp`)),
        h('td', { class: 'triple' },
          h('span', { class: 'pair-inputs' },
            GAIN_KEYS.map((g) => number(`${p}.gains.${g.key}`, agent_gains, g.key,
              { optional: true, placeholder: inherited(g.key), cleanup: drop_empty_agent_gains }))),
          field_error(`${p}.gains`)));
    });
    const table = h('table', { class: 'agents-table' },
      h('thead', {}, h('tr', {},
        h('th', {}, 'Agent'), h('th', {}, 'Robot'), h('th', {}, 'Leader'),
        h('th', {}, 'Offset Lxoff, Lyoff ', h('span', { class: 'unit' }, '[m]')),
        h('th', {}, 'ly_comp'),
        h('th', {}, 'Gain overrides Ke ', h('span', { class: 'unit' }, '[1/s]'), ', Kz ', h('span', { class: 'unit' }, '[1/s]'), ', L ', h('span', { class: 'unit' }, '[m]')))),
      h('tbody', {}, rows));
    const agents_set = h('fieldset', { class: 'agents' },
      h('legend', {}, `Agents (${agents.length})`),
      h('div', { class: 'table-scroll' }, table),
      h('p', { class: 'hint' }, 'Empty gain overrides inherit the scenario gains (shown greyed). Lxoff ≥ 0 along the track; Lyoff > 0: leader on the follower\'s left. smooth needs 0 < Lxoff < 0.9.'),
      field_error('agents'));

    const source = h('p', { class: 'hint loaded-from' }, this.loaded_from ? `Loaded from ${this.loaded_from}; edits stay in this page until you press Create.` : '');
    this.form.replaceChildren(source, general, agents_set);
  }

  /** Writes the draft into the JSON editor (unless the user is typing in it). */
  _sync_json(force) {
    if (!force && document.activeElement === this.json) return;
    this.json.value = pretty_json(this.draft);
    this._set_local_json_error('');
  }

  _set_local_json_error(text) {
    const el = this.root.querySelector('.field-error[data-for="json"]');
    if (el) set_text(el, text);
    this.json.classList.toggle('invalid', !!text);
  }

  _json_edited() {
    let parsed;
    try {
      parsed = JSON.parse(this.json.value);
    } catch (e) {
      this._set_local_json_error(`not valid JSON: ${e.message}`);
      set_text(this.form_error, `Scenario JSON: ${e.message}`);
      this._set_buttons_check(false);
      return;
    }
    if (!parsed || typeof parsed !== 'object' || Array.isArray(parsed)) {
      this._set_local_json_error('a scenario is a JSON object');
      set_text(this.form_error, 'Scenario JSON: a scenario is a JSON object');
      return;
    }
    this._set_local_json_error('');
    this.draft = parsed;
    this._build_form();
    this.check();
  }

  // ---- validation ------------------------------------------------------------------

  _mark_pending() {
    set_text(this.form_check, 'checking…');
    this.form_check.dataset.state = 'pending';
  }

  _set_buttons_check(ok) {
    this.last_check_ok = ok;
  }

  /**
   * POST /api/scenarios/check with the draft; shows the result. The server answers an
   * invalid scenario with 200 {ok: false, error, path, detail} (older servers: a 400 with
   * the same body). Resolves to 'valid', 'invalid', 'failed' or 'stale'.
   */
  async check() {
    this.check_soon.cancel();
    if (!this.draft) return;
    const seq = ++this.check_seq;
    this._mark_pending();
    let verdict;
    try {
      const r = await post('/api/scenarios/check', this.draft);
      verdict = r && r.ok === false ? { invalid: r } : { valid: r };
    } catch (e) {
      verdict = e.status === 400 && e.body && typeof e.body === 'object' ? { invalid: e.body } : { failed: e };
    }
    if (seq !== this.check_seq) return 'stale'; // the draft changed meanwhile
    if (verdict.valid) {
      const r = verdict.valid;
      this.show_errors(null);
      const n = Array.isArray(r.agents) ? r.agents.length : r.agents;
      set_text(this.form_check, `valid: ${n} agent${n === 1 ? '' : 's'}, ${fmt(r.duration, 1)} s${r.reference ? `, ${r.reference} reference` : ''}`);
      this.form_check.dataset.state = 'ok';
      this._set_buttons_check(true);
    } else if (verdict.invalid) {
      this.show_errors(verdict.invalid);
      set_text(this.form_check, 'invalid');
      this.form_check.dataset.state = 'error';
      this._set_buttons_check(false);
    } else {
      set_text(this.form_check, 'cannot check');
      this.form_check.dataset.state = 'error';
      report(verdict.failed, 'scenario check');
      return 'failed';
    }
    this.update_preview();
    return verdict.valid ? 'valid' : 'invalid';
  }

  /**
   * Shows the server's 400 ({error, path, detail}) next to the field its path names (the
   * deepest field whose path contains it) and in the summary; null clears every message.
   */
  show_errors(body) {
    for (const el of this.root.querySelectorAll('.field-error')) {
      if (el.dataset.for === 'json') continue;
      set_text(el, '');
      el.closest('.field, td, th, .field-row')?.classList.remove('has-error');
    }
    for (const el of this.form.querySelectorAll('[aria-invalid]')) el.removeAttribute('aria-invalid');
    if (!body) {
      set_text(this.form_error, '');
      return;
    }
    const message = body.error || 'invalid scenario';
    set_text(this.form_error, message);
    const path = typeof body.path === 'string' ? body.path : '';
    let best = null;
    for (const el of this.root.querySelectorAll('.field-error[data-for]')) {
      const f = el.dataset.for;
      if (f === 'json') continue;
      if (path_under(path, f) && (!best || f.length > best.dataset.for.length)) best = el;
    }
    if (best) {
      const f = best.dataset.for;
      // At the field itself the detail is enough; elsewhere say which key it is about.
      const detail = body.detail || message;
      set_text(best, f === '' ? message : (path === f ? detail : `${path.slice(f.length).replace(/^\./, '')}: ${detail}`));
      best.closest('.field, td, th, .field-row')?.classList.add('has-error');
    }
    for (const input of this.form.querySelectorAll('[data-path]')) {
      const p = input.dataset.path;
      if (path && (path_under(p, path) || path_under(path, p))) input.setAttribute('aria-invalid', 'true');
    }
  }

  /** Preview: the reference path of the draft and the agents at their start poses. */
  async update_preview() {
    const d = this.draft;
    const geometry = scenario_geometry(d);
    const robots = (Array.isArray(d.agents) ? d.agents : []).filter((a) => a && Array.isArray(a.start)).map((a) => {
      const g = geometry.get(a.id) || DEFAULT_GEOMETRY;
      return {
        name: a.id, color: robot_color(a.id),
        // Scenario headings are in degrees (a human-facing file).
        x: a.start[0], y: a.start[1], theta: (Number(a.start[2]) || 0) * Math.PI / 180,
        l: g.l, r: g.r, ghost: true,
      };
    });
    if (!this.last_check_ok) {
      ++this.preview_seq; // an answer still on its way is out of date
      this.preview.set_scene({ reference: null, robots });
      return;
    }
    const seq = ++this.preview_seq;
    try {
      const ref = await post('/api/scenarios/reference?points=800', d);
      if (seq !== this.preview_seq) return;
      const first = ref && ref.x && ref.x.length ? [ref.x[0], ref.y[0]] : null;
      this.preview.set_scene({ reference: { x: ref.x, y: ref.y }, reference_point: first, robots });
    } catch (e) {
      if (seq !== this.preview_seq) return;
      this.preview.set_scene({ reference: null, robots });
      report(e, 'reference preview');
    }
  }

  // ---- actions -------------------------------------------------------------------

  _action(text, kind = 'info') {
    set_text(this.action_msg, text);
    this.action_msg.dataset.state = kind;
  }

  async create() {
    if (!this.draft) { this._action('Load a scenario first.', 'error'); return; }
    this.btn_create.disabled = true;
    // Check first (also what is still waiting for the debounce): a scenario known to be
    // invalid is not sent, its messages are already next to the fields.
    const verdict = await this.check();
    if (verdict === 'invalid') {
      this._action(`Not created: ${this.form_error.textContent}`, 'error');
      this.btn_create.disabled = false;
      return;
    }
    try {
      const r = await post('/api/experiments', this.draft);
      this.show_errors(null);
      this._action(`Created experiment #${r.id}. Start it once every robot daemon it names is connected.`, 'ok');
      info(`created experiment #${r.id}`);
      this.app.update_current({ id: r.id, status: 'created', name: this.draft.name, duration: this.draft.duration, t: 0 }, { pin: true });
      this.load_lists(); // the new experiment joins the picker's past experiments
    } catch (e) {
      if (e.status === 400 && e.body && typeof e.body === 'object') {
        this.show_errors(e.body);
        this._action(`Not created: ${e.body.error || e.message}`, 'error');
      } else {
        this._action(`Not created: ${e.body && e.body.error ? e.body.error : e.message}`, 'error');
        report(e, 'create');
      }
    } finally {
      this.btn_create.disabled = false;
    }
  }

  async start() {
    const c = this.app.current;
    if (!c) { this._action('No current experiment: create one first.', 'error'); return; }
    try {
      const r = await post(`/api/experiments/${c.id}/start`);
      this._action(`Started experiment #${c.id}.`, 'ok');
      this.app.update_current(r && r.id === c.id ? r : { id: c.id, status: 'running' }, { pin: true });
    } catch (e) {
      const waiting = e.body && Array.isArray(e.body.waiting_for) && e.body.waiting_for.length
        ? ` (waiting for ${e.body.waiting_for.join(', ')})` : '';
      this._action(`Not started: ${e.body && e.body.error ? e.body.error : e.message}${waiting && !String(e.body?.error).includes('waiting') ? waiting : ''}`, 'error');
      report(e, 'start');
    }
  }

  async stop() {
    const c = this.app.current;
    if (!c) { this._action('No current experiment.', 'error'); return; }
    try {
      await post(`/api/experiments/${c.id}/stop`);
      this._action(`Stopped experiment #${c.id}.`, 'ok');
    } catch (e) {
      this._action(`Not stopped: ${e.body && e.body.error ? e.body.error : e.message}`, 'error');
      report(e, 'stop');
    }
  }

  // ---- current experiment and events --------------------------------------------------

  _render_current() {
    const c = this.app.current;
    const el = this.root.querySelector('#control-current');
    const status = c ? c.status : null;
    this.btn_start.disabled = !c || status !== 'created';
    this.btn_stop.disabled = !c || !(status === 'running' || status === 'created');
    if (!c) {
      el.replaceChildren(h('span', {}, 'No current experiment.'));
      return;
    }
    const waiting = Array.isArray(c.waiting_for) && c.waiting_for.length && status === 'created'
      ? h('div', { class: 'hint' }, `waiting for robot daemons: ${c.waiting_for.join(', ')}`) : null;
    el.replaceChildren(
      h('div', {}, h('strong', {}, `#${c.id} ${c.name || ''}`), ' ',
        h('span', { class: 'status-pill', dataset: { status } }, status || '?'), ' ',
        h('span', { class: 'current-time' }, this._time_text(c)),
        c.stop_reason ? h('span', { class: 'hint' }, ` (${c.stop_reason})`) : null),
      ...(waiting ? [waiting] : []));
  }

  _time_text(c) {
    return is_num(c.t) ? `t = ${fmt(c.t, 1)}${is_num(c.duration) ? ` / ${fmt(c.duration, 0)}` : ''} s` : '';
  }

  _render_current_time() {
    const c = this.app.current;
    const el = this.root.querySelector('#control-current .current-time');
    if (c && el) set_text(el, this._time_text(c));
  }

  _add_event(ev) {
    const list = this.root.querySelector('#control-events');
    const detail = ev.detail && Object.keys(ev.detail).length
      ? Object.entries(ev.detail).map(([k, v]) => `${k}=${typeof v === 'object' ? JSON.stringify(v) : v}`).join(' ') : '';
    const li = h('li', {},
      h('span', { class: 'ev-t' }, is_num(ev.t) ? `${ev.t.toFixed(2)} s` : new Date((ev.t_wall || 0) * 1000).toLocaleTimeString()),
      ev.experiment !== null && ev.experiment !== undefined ? h('span', { class: 'ev-exp' }, `#${ev.experiment}`) : null,
      ev.agent ? h('span', { class: 'ev-agent', style: { color: robot_color(ev.agent) } }, ev.agent) : null,
      h('span', { class: 'ev-kind' }, ev.kind),
      detail ? h('span', { class: 'ev-detail' }, detail) : null);
    list.prepend(li);
    while (list.children.length > 60) list.lastChild.remove();
  }
}
