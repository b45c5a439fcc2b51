// fetch() wrapper for the testbed's JSON API: every failure becomes an ApiError whose
// message names the request and the server's {"error": ...} text. Requests that may
// change something (every method but GET and HEAD) carry the server's token, when the
// page has one (auth.js); a 401 answer tells auth.js, which has the page ask for it.

import { token, unauthorized } from './auth.js';

export class ApiError extends Error {
  /**
   * @param {number} status HTTP status, 0 for a network failure
   * @param {*} body the decoded answer ({"error", "path", "detail", ...}) or null
   */
  constructor(status, body, message) {
    super(message);
    this.name = 'ApiError';
    this.status = status;
    this.body = body;
  }
}

/**
 * Calls the API. `body` is sent as JSON (a string is sent as is). Resolves to the decoded
 * JSON answer (or text); rejects with ApiError on a network failure or a non-2xx status,
 * or with the AbortError of `signal`.
 */
export async function api(method, path, body, { signal } = {}) {
  const init = { method, signal, headers: { Accept: 'application/json' } };
  if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = typeof body === 'string' ? body : JSON.stringify(body);
  }
  const t = token();
  if (t && method !== 'GET' && method !== 'HEAD') init.headers.Authorization = `Bearer ${t}`;
  let res;
  try {
    res = await fetch(path, init);
  } catch (e) {
    if (e && e.name === 'AbortError') throw e;
    throw new ApiError(0, null, `${method} ${path}: the server does not answer (${e && e.message ? e.message : e})`);
  }
  let text;
  try {
    text = await res.text();
  } catch (e) {
    if (e && e.name === 'AbortError') throw e;
    throw new ApiError(res.status, null, `${method} ${path}: the answer was cut off (${e && e.message ? e.message : e})`);
  }
  let data = null;
  if (text) {
    try { data = JSON.parse(text); } catch { data = text; }
  }
  if (!res.ok) {
    if (res.status === 401) unauthorized(data && typeof data === 'object' ? data : null);
    const msg = data && typeof data === 'object' && data.error ? data.error : `HTTP ${res.status} ${res.statusText}`.trim();
    throw new ApiError(res.status, data, `${method} ${path}: ${msg}`);
  }
  return data;
}

export const get = (path, opts) => api('GET', path, undefined, opts);
export const post = (path, body, opts) => api('POST', path, body, opts);
export const patch = (path, body, opts) => api('PATCH', path, body, opts);

/** True for the error of an aborted request (not worth reporting). */
export function is_abort(e) {
  return e && e.name === 'AbortError';
}
