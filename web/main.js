// Entry point: the shared live state (feed, current experiment, robot geometry), the
// header (connection badge, current experiment, E-STOP), hash routing between the views.

import { Feed } from './feed.js';
import { get, post } from './api.js';
import { take_token_from_location, token, set_token, on_unauthorized } from './auth.js';
import { init_status, info, report, errors } from './status.js';
import { set_text, fmt } from './util.js';
import { scenario_geometry } from './robots.js';
import { LiveView } from './live_view.js';
import { ControlView } from './control_view.js';
import { HistoryView } from './history_view.js';
import { ExperimentView } from './experiment_view.js';

const $ = (id) => document.getElementById(id);

/** Shared state and a tiny event bus between the feed and the views. */
class App {
  constructor() {
    this.latest = null;          // the latest snapshot message
    this.hello = null;           // the latest hello message
    this.connected = false;
    this.current = null;         // {id, status, t, duration, name, time_scale, stop_reason, agents}
    this.geometry = new Map();   // robot name → {l, r} [m], from GET /api/robots
    this.exp_geometry = { id: null, map: new Map() }; // agent id → {l, r}, the current scenario's
    this.events = [];            // recent event messages, newest last
    this.listeners = new Map();
    this._robots_fetch = null;
    this._robots_fetched_at = 0;
  }

  on(type, fn) {
    if (!this.listeners.has(type)) this.listeners.set(type, []);
    this.listeners.get(type).push(fn);
  }

  emit(type, ...args) {
    for (const fn of this.listeners.get(type) || []) {
      try {
        fn(...args);
      } catch (e) {
        report(e, `internal error (${type})`);
      }
    }
  }

  /**
   * Merges what a message says about the current experiment (a snapshot's `experiment`,
   * hello's, an event's id/status, or a POST answer). `exp` null = no experiment.
   */
  update_current(exp, { pin = false } = {}) {
    const before = this.current;
    // After a POST told us of a new current experiment, a snapshot serialized just before
    // may still arrive: do not flip back to the old one for a moment.
    if (pin && exp) this.pinned = { id: exp.id, until: performance.now() + 2000 };
    else if (this.pinned && performance.now() < this.pinned.until) {
      if (!exp || exp.id !== this.pinned.id) return;
      this.pinned = null;
    }
    if (!exp) {
      if (before !== null) {
        this.current = null;
        this.emit('current', null, before);
      }
      return;
    }
    const same = before && before.id === exp.id;
    const next = same ? { ...before } : { id: exp.id };
    for (const k of ['status', 't', 'duration', 'name', 'time_scale', 'stop_reason', 'agents', 'waiting_for']) {
      if (exp[k] !== undefined && exp[k] !== null) next[k] = exp[k];
    }
    this.current = next;
    if (!same || before.status !== next.status) {
      this.emit('current', next, before);
      if (!same && next.name === undefined) this._fetch_experiment(next.id);
      if (!same) this._fetch_scenario_geometry(next.id);
      this.refresh_robots(true);
    }
  }

  async _fetch_experiment(id) {
    try {
      const e = await get(`/api/experiments/${id}`);
      if (this.current && this.current.id === id) this.update_current(e);
      // Names and such do not change the status: tell the header anyway.
      this.emit('current-info', this.current);
    } catch (e) {
      report(e, `experiment ${id}`);
    }
  }

  /**
   * The geometry the current experiment gives its agents (a simulated plant plays the
   * scenario's robot; GET /api/robots has the daemon's own parameters).
   */
  async _fetch_scenario_geometry(id, attempt = 0) {
    try {
      const sc = await get(`/api/experiments/${id}/scenario`);
      if (this.current && this.current.id === id) {
        this.exp_geometry = { id, map: scenario_geometry(sc) };
        this.emit('geometry');
      }
    } catch (e) {
      // A just-created experiment reaches the store within a flush: try again.
      if (e.status === 404 && attempt < 4) setTimeout(() => this._fetch_scenario_geometry(id, attempt + 1), 400 * (attempt + 1));
      else report(e, `experiment ${id}: scenario`);
    }
  }

  /** {l, r} of a robot: the current scenario's for its agents, else the daemon's. */
  geometry_of(name) {
    const c = this.current;
    if (c && this.exp_geometry.id === c.id && this.exp_geometry.map.has(name)) return this.exp_geometry.map.get(name);
    return this.geometry.get(name);
  }

  /** Fetches the robots' geometry (l, r); at most every 2 s unless forced. */
  refresh_robots(force = false) {
    const now = performance.now();
    if (this._robots_fetch || (!force && now - this._robots_fetched_at < 2000)) return;
    this._robots_fetched_at = now;
    this._robots_fetch = get('/api/robots')
      .then((list) => {
        for (const r of list || []) {
          if (r && r.params && r.params.l > 0 && r.params.r > 0) this.geometry.set(r.name, { l: r.params.l, r: r.params.r });
        }
        this.emit('geometry');
      })
      .catch((e) => report(e, 'robot list'))
      .finally(() => { this._robots_fetch = null; });
  }
}

const app = new App();
window.__testbed = { latest: null, errors, app };

// ---- header ---------------------------------------------------------------------------

function render_header() {
  const c = app.current;
  set_text($('exp-id'), c ? String(c.id) : '');
  set_text($('exp-name'), c && c.name ? c.name : '');
  const status = c && c.status ? c.status : 'none';
  set_text($('exp-status'), status);
  $('exp-status').dataset.status = status;
  const t = c && typeof c.t === 'number' ? `t = ${fmt(c.t, 1)}${typeof c.duration === 'number' ? ` / ${fmt(c.duration, 0)} s` : ' s'}` : '';
  set_text($('exp-time'), t);
  $('exp-summary').classList.toggle('no-experiment', !c);
}

function set_conn(state, detail = {}) {
  const el = $('conn');
  const was = app.connected;
  app.connected = state === 'connected';
  document.body.classList.toggle('feed-down', state === 'reconnecting');
  if (state === 'reconnecting' && was) info('live feed lost: the live view is frozen until it reconnects');
  else if (state === 'connected' && el.dataset.state === 'reconnecting') info('live feed connected again');
  set_text(el, state);
  el.dataset.state = state;
  el.title = state === 'reconnecting'
    ? `${detail.reason || 'not connected'}; next attempt in ${(detail.delay_ms / 1000).toFixed(1)} s (click to retry now)`
    : state === 'connected' ? 'live feed connected (WebSocket /ws)' : 'connecting to the live feed';
}

// ---- E-STOP ---------------------------------------------------------------------------

function show_estop_banner(text, failed) {
  const b = $('estop-banner');
  set_text($('estop-banner-text'), text);
  b.classList.toggle('failed', !!failed);
  b.hidden = false;
}

async function estop() {
  // Sent even if one is in flight: a second press must never be lost.
  show_estop_banner('E-STOP: sending…', false);
  try {
    const r = await post('/api/estop');
    const n = r && typeof r.robots === 'number' ? r.robots : '?';
    show_estop_banner(
      `E-STOP at ${new Date().toLocaleTimeString()}: ${n} robot${n === 1 ? '' : 's'} commanded to zero torque and held until a new experiment is assigned. The running experiment is stopped.`,
      false);
    info('E-STOP sent');
  } catch (e) {
    show_estop_banner(`E-STOP FAILED (${e.message}). Stop the robots by hand!`, true);
    report(e, 'E-STOP');
  }
}

// ---- the store -------------------------------------------------------------------------

// The snapshot's `store` ({ok, error}): while the store cannot write, a banner says so
// (the server has stopped the running experiment: nothing would be recorded).
function show_store(store) {
  const b = $('store-banner');
  const failing = !!store && store.ok === false;
  if (failing) {
    set_text($('store-banner-text'),
      `The experiment store cannot write (${store.error || 'unknown error'}): the running experiment was stopped and none can start until it writes again.`);
  }
  if (b.hidden === failing) b.hidden = !failing;
}

// ---- the token -------------------------------------------------------------------------

// A change was refused with 401: say why and where the token is, and take it here.
function show_token_prompt(body) {
  const where = body && typeof body.token_file === 'string' ? body.token_file : 'testbed.token beside the server\'s database';
  const why = token() ? 'The server refused the token this page has (it may have a new one).' : 'Changes (create, start, stop, notes) need the server\'s token.';
  set_text($('token-prompt-text'),
    `${why} It is in ${where}, and in the address testbed-server prints (…/#token=…). Paste it here, then try again:`);
  $('token-prompt').hidden = false;
  $('token-input').focus();
}

function save_token() {
  const t = $('token-input').value.trim();
  if (!t) { $('token-input').focus(); return; }
  set_token(t);
  $('token-input').value = '';
  $('token-prompt').hidden = true;
  info('token saved for this address: try again');
}

function init_token() {
  take_token_from_location();
  on_unauthorized(show_token_prompt);
  $('token-save').addEventListener('click', save_token);
  $('token-input').addEventListener('keydown', (ev) => {
    if (ev.key === 'Enter') { ev.preventDefault(); save_token(); }
  });
  $('token-dismiss').addEventListener('click', () => { $('token-prompt').hidden = true; });
}

// ---- routing ----------------------------------------------------------------------------

const views = {};
let active = null;

function route() {
  const hash = location.hash || '#/live';
  let name = 'live', param = null;
  let m;
  if (hash === '#/live' || hash === '#/' || hash === '') name = 'live';
  else if (hash === '#/control') name = 'control';
  else if (hash === '#/history') name = 'history';
  else if ((m = /^#\/experiment\/(\d+)$/.exec(hash))) { name = 'experiment'; param = parseInt(m[1], 10); }
  else { location.replace('#/live'); return; }
  for (const [k, v] of Object.entries(views)) {
    const on = k === name;
    v.root.hidden = !on;
    if (!on && active === k) v.hide?.();
  }
  for (const a of document.querySelectorAll('#nav a')) {
    const on = a.dataset.route === name || (name === 'experiment' && a.dataset.route === 'history');
    if (on) a.setAttribute('aria-current', 'page'); else a.removeAttribute('aria-current');
  }
  if (active !== name || name === 'experiment') window.scrollTo(0, 0);
  active = name;
  views[name].show?.(param);
  document.title = `${name === 'experiment' ? `Experiment ${param}` : name[0].toUpperCase() + name.slice(1)} · Formation testbed`;
}

// ---- start ------------------------------------------------------------------------------

function start() {
  init_token();  // before routing: the address may carry #token=
  init_status($('status-line'));
  window.addEventListener('error', (ev) => report(ev.error || ev.message, 'script error'));
  window.addEventListener('unhandledrejection', (ev) => { ev.preventDefault(); report(ev.reason, 'unhandled'); });

  views.live = new LiveView($('live-view'), app);
  views.control = new ControlView($('control-view'), app);
  views.history = new HistoryView($('history-view'), app);
  views.experiment = new ExperimentView($('experiment-view'), app);
  window.__testbed.views = views;

  $('estop').addEventListener('click', () => estop());
  // Escape anywhere on the page, inputs included, is the E-STOP.
  document.addEventListener('keydown', (ev) => {
    if (ev.key === 'Escape' && !ev.repeat) {
      ev.preventDefault();
      estop();
    }
  }, true);
  $('estop-dismiss').addEventListener('click', () => { $('estop-banner').hidden = true; });
  $('conn').addEventListener('click', () => feed.reconnect_now());

  // The live view fills the window below the header, banner and status line.
  const chrome = () => {
    const root = document.documentElement.style;
    const top = $('topbar').offsetHeight;
    const banner = ($('estop-banner').hidden ? 0 : $('estop-banner').offsetHeight) +
      ($('store-banner').hidden ? 0 : $('store-banner').offsetHeight);
    const prompt = $('token-prompt').hidden ? 0 : $('token-prompt').offsetHeight;
    root.setProperty('--header-h', `${top}px`);
    root.setProperty('--chrome-h', `${top + banner + prompt + $('status-line').offsetHeight}px`);
  };
  const ro = new ResizeObserver(chrome);
  for (const id of ['topbar', 'estop-banner', 'store-banner', 'token-prompt', 'status-line']) ro.observe($(id));
  chrome();

  app.on('current', render_header);
  app.on('current-info', render_header);

  const feed = new Feed({
    state: (s, d) => set_conn(s, d),
    hello: (msg) => {
      app.hello = msg;
      window.__testbed.hello = msg;
      app.update_current(msg.experiment);
      app.refresh_robots(true);
      app.emit('hello', msg);
      render_header();
    },
    snapshot: (msg) => {
      app.latest = msg;
      window.__testbed.latest = msg;
      app.update_current(msg.experiment);
      app.emit('snapshot', msg);
      show_store(msg.store);
      render_header();
    },
    event: (msg) => {
      app.events.push(msg);
      if (app.events.length > 300) app.events.splice(0, app.events.length - 300);
      if (msg.experiment !== null && msg.experiment !== undefined) {
        app.update_current({ id: msg.experiment, status: msg.status || undefined });
      }
      if (msg.kind === 'estop') {
        show_estop_banner(`E-STOP at ${new Date((msg.t_wall || Date.now() / 1000) * 1000).toLocaleTimeString()}: every robot at zero torque, held until a new experiment is assigned.`, false);
      }
      if (msg.kind === 'store_failed') show_store({ ok: false, error: msg.detail && msg.detail.error });
      if (msg.kind === 'store_recreated') info(`Store: ${msg.detail && msg.detail.incident}`);
      if (msg.kind === 'joined' || msg.kind === 'assigned') app.refresh_robots(true);
      app.emit('event', msg);
      render_header();
    },
  });
  window.__testbed.feed = feed;
  set_conn('connecting');
  feed.start();
  app.refresh_robots(true);

  window.addEventListener('hashchange', route);
  route();
}

start();
