// The status line under the header: the last message, errors in red. Every error is
// also kept in `errors` (exposed as window.__testbed.errors).

import { is_abort } from './api.js';

export const errors = [];

let line = null;
let clear_timer = null;

export function init_status(el) {
  line = el;
  line.addEventListener('click', (ev) => {
    if (ev.target.closest('.status-dismiss')) show('', 'info');
  });
}

function show(text, kind) {
  if (!line) return;
  clearTimeout(clear_timer);
  line.textContent = '';
  line.className = `status-${kind}`;
  if (!text) return;
  const stamp = new Date().toLocaleTimeString();
  const msg = document.createElement('span');
  msg.className = 'status-text';
  msg.textContent = `${stamp}  ${text}`;
  line.append(msg);
  if (kind === 'error') {
    const n = document.createElement('span');
    n.className = 'status-count';
    n.textContent = errors.length > 1 ? ` (${errors.length} errors so far)` : '';
    const x = document.createElement('button');
    x.type = 'button';
    x.className = 'status-dismiss';
    x.title = 'Dismiss';
    x.textContent = '×';
    line.append(n, x);
  } else {
    // Information fades after a while; errors stay until dismissed or replaced.
    clear_timer = setTimeout(() => { if (line.className === `status-${kind}`) show('', 'info'); }, 15000);
  }
}

/** Shows an informative message. */
export function info(text) {
  show(text, 'info');
}

/** Shows and records an error (an Error, ApiError or string), with a context prefix. */
export function report(err, context = '') {
  if (is_abort(err)) return;
  const message = (context ? `${context}: ` : '') + (err && err.message ? err.message : String(err));
  errors.push({ time: new Date().toISOString(), message });
  if (errors.length > 200) errors.splice(0, errors.length - 200);
  show(message, 'error');
}
