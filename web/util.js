// Small DOM and formatting helpers shared by every view.

/**
 * Creates an element: h('td', {class: 'x', dataset: {robot: 'a1'}}, 'text', child).
 * Strings become text nodes (never parsed as HTML); null/undefined children are skipped.
 */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === null || v === undefined || v === false) continue;
    if (k === 'class') el.className = v;
    else if (k === 'dataset') Object.assign(el.dataset, v);
    else if (k === 'style' && typeof v === 'object') Object.assign(el.style, v);
    else if (k.startsWith('on') && typeof v === 'function') el.addEventListener(k.slice(2), v);
    else if (k === 'text') el.textContent = v;
    else if (v === true) el.setAttribute(k, '');
    else el.setAttribute(k, String(v));
  }
  append(el, children);
  return el;
}

function append(el, children) {
  for (const c of children) {
    if (c === null || c === undefined || c === false) continue;
    if (Array.isArray(c)) append(el, c);
    else el.append(c instanceof Node ? c : String(c));
  }
}

/** Sets textContent only when it changed (cheap updates at 20 Hz). */
export function set_text(el, text) {
  if (el.textContent !== text) el.textContent = text;
}

const DASH = '—';

export function is_num(v) {
  return typeof v === 'number' && Number.isFinite(v);
}

/** A fixed-point number, or a dash for null / NaN. */
export function fmt(v, digits = 3) {
  if (!is_num(v)) return DASH;
  // No "-0.000" for a tiny negative value.
  if (Math.abs(v) < 0.5 * 10 ** -digits) v = 0;
  return v.toFixed(digits);
}

/** A magnitude that spans decades (|e|): exponential below 1e-3. */
export function fmt_mag(v) {
  if (!is_num(v)) return DASH;
  const a = Math.abs(v);
  if (a !== 0 && a < 1e-3) return v.toExponential(2);
  return v.toFixed(4);
}

/** Seconds as "12.34 s". */
export function fmt_s(v, digits = 2) {
  return is_num(v) ? `${v.toFixed(digits)} s` : DASH;
}

/**
 * A store time (ISO 8601 string, or Unix seconds; "" / 0 = not yet) in the viewer's
 * local time, "2024-06-10 14:03:12".
 */
export function fmt_when(t) {
  if (t === '' || t === 0 || t === null || t === undefined) return DASH;
  const d = typeof t === 'number' ? new Date(t * 1000) : new Date(t);
  if (Number.isNaN(d.getTime())) return String(t);
  const p = (n) => String(n).padStart(2, '0');
  return `${d.getFullYear()}-${p(d.getMonth() + 1)}-${p(d.getDate())} ${p(d.getHours())}:${p(d.getMinutes())}:${p(d.getSeconds())}`;
}

/** Calls fn once, `ms` after the last call. */
export function debounce(fn, ms) {
  let timer = null;
  const d = (...args) => {
    clearTimeout(timer);
    timer = setTimeout(() => { timer = null; fn(...args); }, ms);
  };
  d.cancel = () => { clearTimeout(timer); timer = null; };
  return d;
}

/** Index of the last element of the sorted array `a` that is <= x (0 if none). */
export function lower_index(a, x) {
  let lo = 0, hi = a.length - 1;
  if (hi < 0) return -1;
  if (x <= a[0]) return 0;
  if (x >= a[hi]) return hi;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (a[mid] <= x) lo = mid; else hi = mid;
  }
  return lo;
}

/** Index of the element of the sorted array `a` nearest to x (-1 if empty). */
export function nearest_index(a, x) {
  const i = lower_index(a, x);
  if (i < 0 || i >= a.length - 1) return i;
  return x - a[i] <= a[i + 1] - x ? i : i + 1;
}

/** Linear interpolation of the path (ts, xs, ys) at time t; null if empty. */
export function interp_path(path, t) {
  if (!path || !path.t || path.t.length === 0) return null;
  const i = lower_index(path.t, t);
  const j = Math.min(i + 1, path.t.length - 1);
  const t0 = path.t[i], t1 = path.t[j];
  const a = t1 > t0 ? Math.min(1, Math.max(0, (t - t0) / (t1 - t0))) : 0;
  return [path.x[i] + a * (path.x[j] - path.x[i]), path.y[i] + a * (path.y[j] - path.y[i])];
}

/**
 * Link state of a robot, from its link and mode: link lost → "lost"; holding → "holding";
 * stopped / estop(ped) / fault (a hardware drive fault) → "stopped"; otherwise "connected".
 */
export function link_state(link, mode) {
  if (link === 'lost') return 'lost';
  if (mode === 'holding') return 'holding';
  if (typeof mode === 'string' && (mode === 'stopped' || mode === 'fault' || mode.startsWith('estop')))
    return 'stopped';
  return 'connected';
}

/** |e| from e = [ex, ey], or the given error. */
export function err_norm(e, error) {
  if (is_num(error)) return error;
  if (Array.isArray(e) && is_num(e[0]) && is_num(e[1])) return Math.hypot(e[0], e[1]);
  return null;
}

/**
 * The desired slot of a robot: slot = p − R(θ)·e, with e = [ex, ey] the body-frame
 * tracking error (the point where the formation wants the robot).
 */
export function desired_slot(x, y, theta, e) {
  if (!is_num(x) || !is_num(y) || !is_num(theta) || !Array.isArray(e) || !is_num(e[0]) || !is_num(e[1]))
    return null;
  const c = Math.cos(theta), s = Math.sin(theta);
  return { x: x - (c * e[0] - s * e[1]), y: y - (s * e[0] + c * e[1]), theta };
}
