// The server's token (docs/api.md, "Authorization"): every change (create, start, stop,
// notes) needs it; reading does not. testbed-server prints the dashboard's address as
// http://127.0.0.1:PORT/#token=TOKEN; the page takes the token from there, keeps it in
// localStorage (per origin) and removes it from the address bar. When a change is
// refused with 401, the page asks for the token (main.js shows the prompt).

const KEY = 'testbed.token';
let memory = '';  // when localStorage is unavailable (private mode, file policy)

/** The token kept for this origin, or ''. */
export function token() {
  try {
    return localStorage.getItem(KEY) || memory;
  } catch {
    return memory;
  }
}

/** Keeps `t` (trimmed) as the token; '' forgets it. */
export function set_token(t) {
  memory = (t || '').trim();
  try {
    if (memory) localStorage.setItem(KEY, memory);
    else localStorage.removeItem(KEY);
  } catch { /* kept in memory only */ }
}

/**
 * Takes "#token=..." (the whole fragment, or "&token=..." after a route) from the
 * address, keeps it, and replaces the address without it so it is neither shown, nor
 * bookmarked, nor kept in the history. Returns whether a token was found.
 */
export function take_token_from_location() {
  const m = /(?:^#|&)token=([^&]*)/.exec(location.hash);
  if (!m) return false;
  let value = m[1];
  try { value = decodeURIComponent(value); } catch { /* taken as written */ }
  set_token(value);
  const rest = location.hash.replace(m[0], '').replace(/^#&/, '#');
  history.replaceState(null, '', location.pathname + location.search + (rest && rest !== '#' ? rest : '#/live'));
  return true;
}

const listeners = [];

/** Calls `fn(error_body)` whenever the server refuses a request with 401. */
export function on_unauthorized(fn) {
  listeners.push(fn);
}

/** Called by api.js on a 401 answer. */
export function unauthorized(body) {
  for (const fn of listeners) {
    try { fn(body); } catch { /* a listener's problem is not the request's */ }
  }
}
