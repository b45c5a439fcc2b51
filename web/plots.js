// Plots over time with uPlot (the global `uPlot`, loaded from /vendor/uPlot.iife.min.js):
// the live plots with a sliding window, and helpers for whole-run plots of the store.

const AXIS = {
  stroke: '#2b313b',
  font: '12px system-ui, sans-serif',
  labelFont: '12px system-ui, sans-serif',
  grid: { stroke: '#e4e8ee', width: 1 },
  ticks: { stroke: '#c6ccd5', width: 1 },
};

/** Tick labels of a log axis: only the powers of ten ("1e-3"). */
function log_values(u, splits) {
  return splits.map((v) => {
    if (v === null || !(v > 0)) return '';
    const e = Math.log10(v);
    return Math.abs(e - Math.round(e)) < 1e-6 ? `1e${Math.round(e)}` : '';
  });
}

/** Grid lines of a log axis: powers of ten only (every k-th when there are many). */
function log_splits(u, axis_idx, min, max) {
  if (!(min > 0) || !(max > 0)) return [];
  const lo = Math.ceil(Math.log10(min) - 1e-9), hi = Math.floor(Math.log10(max) + 1e-9);
  const room = Math.max(2, Math.floor((u.height - 30) / 22)); // labels >= 22 px apart
  const k = Math.max(1, Math.ceil((hi - lo + 1) / room));
  const out = [];
  for (let e = hi; e >= lo; e -= k) out.unshift(10 ** e);
  return out;
}

/** The y range of a log axis: whole decades around the data, a default when empty. */
function log_range(u, min, max) {
  if (!(min > 0) || !(max > 0) || !Number.isFinite(min) || !Number.isFinite(max)) return [1e-4, 1];
  let lo = 10 ** Math.floor(Math.log10(min));
  let hi = 10 ** Math.ceil(Math.log10(max));
  // At least three decades, so that the noise floor does not fill the plot.
  if (hi / lo < 1000) lo = hi / 1000;
  return [lo, hi];
}

/** The y range of a linear axis: the data with a margin, never a zero-height range. */
function lin_range(u, min, max) {
  if (!Number.isFinite(min) || !Number.isFinite(max)) return [-1, 1];
  const mag = Math.max(Math.abs(min), Math.abs(max));
  const span = max - min;
  if (span < 1e-9 + 1e-6 * mag) {
    const pad = Math.max(0.1 * mag, 0.05);
    return [min - pad, max + pad];
  }
  return [min - 0.08 * span, max + 0.08 * span];
}

/**
 * A uPlot chart in `el`, sized to it (width always; height too unless opts.height).
 * opts: {series: [{label, stroke, dash, width}], log, x_range(u, min, max), height,
 *        legend, x_label, y_label, hooks, span_gaps}
 * Returns {u, set_data(data), destroy()}.
 */
export function make_plot(el, opts, data) {
  const series = [{ label: 't [s]', value: (u, v) => (v === null ? '—' : v.toFixed(2)) }];
  for (const s of opts.series) {
    series.push({
      label: s.label,
      stroke: s.stroke,
      width: s.width || 1.5,
      dash: s.dash,
      spanGaps: !!opts.span_gaps,
      points: { show: false },
      value: opts.log
        ? (u, v) => (v === null ? '—' : v.toExponential(2))
        : (u, v) => (v === null ? '—' : v.toFixed(3)),
    });
  }
  const y_scale = opts.log ? { distr: 3, log: 10, range: log_range } : { auto: true, range: lin_range };
  if (!opts.log && opts.y_range) y_scale.range = opts.y_range;
  const size = () => ({
    width: Math.max(120, Math.floor(el.clientWidth)),
    height: opts.height || Math.max(60, Math.floor(el.clientHeight)),
  });
  const u = new uPlot({
    ...size(),
    series,
    legend: { show: !!opts.legend, live: !!opts.legend },
    cursor: { drag: { x: false, y: false }, points: { size: 5 } },
    scales: {
      x: { time: false, ...(opts.x_range ? { range: opts.x_range } : {}) },
      y: y_scale,
    },
    axes: [
      { ...AXIS, label: opts.x_label || undefined, size: opts.x_label ? 44 : 30 },
      {
        ...AXIS,
        label: opts.y_label || undefined,
        size: 56,
        // (uPlot's own filter of log ticks would blank some of ours.)
        ...(opts.log ? { values: log_values, splits: log_splits, filter: (u, splits) => splits } : {}),
      },
    ],
    hooks: opts.hooks || {},
  }, data, el);

  let last = size();
  const ro = new ResizeObserver(() => {
    const s = size();
    if (s.width !== last.width || s.height !== last.height) {
      last = s;
      u.setSize(s);
    }
  });
  ro.observe(el);
  return {
    u,
    set_data(d) { u.setData(d); },
    destroy() { ro.disconnect(); u.destroy(); },
  };
}

/** For a log plot: values <= 0 or not finite become gaps. */
export function positive_or_null(v) {
  return typeof v === 'number' && v > 0 && Number.isFinite(v) ? v : null;
}

function finite_or_null(v) {
  return typeof v === 'number' && Number.isFinite(v) ? v : null;
}

/**
 * The live plots: |e| (log), v, ω and the wheel torques (τr solid, τl dashed) of every
 * robot of the current experiment, x = experiment time, over a sliding window.
 */
export class LivePlots {
  /** @param {object} els {error, v, omega, tau}: the plot containers */
  constructor(els, color_of, window_s = 30) {
    this.els = els;
    this.color_of = color_of;
    this.window_s = window_s;
    this.names = [];
    this.plots = null;
    this.pending = false;
    this.reset();
  }

  /** Forgets every point (a new experiment). */
  reset() {
    this.t = [];
    this.cols = { error: new Map(), v: new Map(), omega: new Map(), tau_r: new Map(), tau_l: new Map() };
    for (const n of this.names) for (const c of Object.values(this.cols)) c.set(n, []);
    this.request_render();
  }

  get last_t() {
    return this.t.length ? this.t[this.t.length - 1] : -Infinity;
  }

  /** Sets the robots plotted (rebuilds the charts, clears the data, if they changed). */
  set_names(names) {
    if (this.plots && names.length === this.names.length && names.every((n, i) => n === this.names[i])) return;
    this.names = names.slice();
    this._build();
    this.reset();
  }

  _build() {
    if (this.plots) for (const p of Object.values(this.plots)) p.destroy();
    const W = this.window_s;
    const x_range = (u, min, max) => {
      const t1 = this.t.length ? this.t[this.t.length - 1] : 0;
      return t1 <= W ? [0, W] : [t1 - W, t1];
    };
    const per_robot = (dash) => this.names.map((n) => ({ label: n, stroke: this.color_of(n), dash }));
    const empty = (k) => [[], ...Array.from({ length: k }, () => [])];
    const n = this.names.length;
    this.plots = {
      error: make_plot(this.els.error, { series: per_robot(), log: true, x_range }, empty(n)),
      v: make_plot(this.els.v, { series: per_robot(), x_range }, empty(n)),
      omega: make_plot(this.els.omega, { series: per_robot(), x_range }, empty(n)),
      tau: make_plot(this.els.tau, {
        series: this.names.flatMap((nm) => [
          { label: `${nm} τr`, stroke: this.color_of(nm) },
          { label: `${nm} τl`, stroke: this.color_of(nm), dash: [6, 4] },
        ]),
        x_range,
      }, empty(2 * n)),
    };
  }

  /**
   * Adds one snapshot at experiment time t; `robots` maps name → snapshot robot.
   * Ignored unless t moves forward.
   */
  push(t, robots) {
    if (!(t > this.last_t)) return;
    this.t.push(t);
    for (const n of this.names) {
      const r = robots.get(n);
      const tau = r && Array.isArray(r.tau) ? r.tau : [null, null];
      this.cols.error.get(n).push(positive_or_null(r ? r.error : null));
      this.cols.v.get(n).push(finite_or_null(r ? r.v : null));
      this.cols.omega.get(n).push(finite_or_null(r ? r.omega : null));
      this.cols.tau_r.get(n).push(finite_or_null(tau[0]));
      this.cols.tau_l.get(n).push(finite_or_null(tau[1]));
    }
    // Keep the window (and a second more, so the left edge is never empty).
    const keep_from = t - this.window_s - 1;
    let drop = 0;
    while (drop < this.t.length && this.t[drop] < keep_from) drop++;
    if (drop > 0) {
      this.t.splice(0, drop);
      for (const c of Object.values(this.cols)) for (const a of c.values()) a.splice(0, drop);
    }
    this.request_render();
  }

  /**
   * Adds older points in front (a backfill from the store): points [{t, robots: Map}] in
   * time order; only those before the first point already there are taken.
   */
  prepend(points) {
    const first = this.t.length ? this.t[0] : Infinity;
    const older = points.filter((p) => p.t < first);
    if (!older.length) return;
    const saved = { t: this.t, cols: this.cols };
    this.reset();
    for (const p of older) this.push(p.t, p.robots);
    this.t.push(...saved.t);
    for (const [k, c] of Object.entries(this.cols)) {
      for (const [name, a] of c) {
        const rest = saved.cols[k].get(name) || new Array(saved.t.length).fill(null);
        for (let i = 0; i < rest.length; i++) a.push(rest[i]);
      }
    }
    // Trim to the window again, measured from the newest point.
    const keep_from = this.t[this.t.length - 1] - this.window_s - 1;
    let drop = 0;
    while (drop < this.t.length && this.t[drop] < keep_from) drop++;
    if (drop > 0) {
      this.t.splice(0, drop);
      for (const c of Object.values(this.cols)) for (const a of c.values()) a.splice(0, drop);
    }
    this.request_render();
  }

  request_render() {
    if (this.pending || !this.plots) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      this.render();
    });
  }

  render() {
    if (!this.plots) return;
    const t = this.t;
    const col = (k) => this.names.map((n) => this.cols[k].get(n));
    this.plots.error.set_data([t, ...col('error')]);
    this.plots.v.set_data([t, ...col('v')]);
    this.plots.omega.set_data([t, ...col('omega')]);
    this.plots.tau.set_data([t, ...this.names.flatMap((n) => [this.cols.tau_r.get(n), this.cols.tau_l.get(n)])]);
  }
}

/**
 * Resamples tracks onto one time grid of `bins` bins over [0, t_max], keeping the maximum
 * of each bin (peaks survive on a log plot). tracks: [{t: [...], v: [...]}].
 * Returns [x, y_track0, y_track1, ...] for uPlot, gaps as null.
 */
export function envelope(tracks, t_max, bins = 1500) {
  // No more bins than samples per track: a bin without a sample would be a gap.
  const longest = Math.max(0, ...tracks.map((tr) => tr.t.length));
  const n = Math.max(2, Math.min(bins, Math.floor(longest / 1.5)));
  const dt = t_max > 0 ? t_max / n : 1;
  const x = Array.from({ length: n }, (_, i) => (i + 0.5) * dt);
  const ys = tracks.map((tr) => {
    const y = new Array(n).fill(null);
    for (let i = 0; i < tr.t.length; i++) {
      const v = tr.v[i];
      if (!(v > 0) || !Number.isFinite(v)) continue;
      const k = Math.min(n - 1, Math.max(0, Math.floor(tr.t[i] / dt)));
      if (y[k] === null || v > y[k]) y[k] = v;
    }
    return y;
  });
  return [x, ...ys];
}
