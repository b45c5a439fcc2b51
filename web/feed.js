// The live feed: the WebSocket /ws of the same origin, reconnected by itself with an
// exponential backoff. The server's first message on every connection is `hello`
// (current experiment, recent history), from which the page resynchronises.

const MIN_DELAY_MS = 500;
const MAX_DELAY_MS = 10000;
// Snapshots come at rate_hz (>= 1 Hz): silence this long means a dead connection.
const SILENCE_MS = 6000;

export class Feed {
  /**
   * @param {object} handlers {hello(msg), snapshot(msg), event(msg), state(state, info)}
   *   state is 'connecting', 'connected' or 'reconnecting'; info {delay_ms, attempt, reason}.
   */
  constructor(handlers, url = Feed.default_url()) {
    this.url = url;
    this.handlers = handlers;
    this.ws = null;
    this.attempt = 0;
    this.retry_timer = null;
    this.watchdog = null;
    this.last_message = 0;
    this.state = 'connecting';
  }

  static default_url() {
    const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
    return `${proto}//${location.host}/ws`;
  }

  start() {
    this._connect();
    // A hidden tab may miss the close of a dead connection; check now and then.
    this.watchdog = setInterval(() => this._check_silence(), 1000);
  }

  _set_state(state, info = {}) {
    this.state = state;
    if (this.handlers.state) this.handlers.state(state, info);
  }

  _connect() {
    this.retry_timer = null;
    let ws;
    try {
      ws = new WebSocket(this.url);
    } catch (e) {
      this._schedule(`cannot open ${this.url}: ${e.message}`);
      return;
    }
    this.ws = ws;
    ws.onopen = () => {
      if (ws !== this.ws) return;
      this.last_message = performance.now();
      this._set_state('connected');
    };
    ws.onmessage = (ev) => {
      if (ws !== this.ws) return;
      this.last_message = performance.now();
      let msg;
      try {
        msg = JSON.parse(ev.data);
      } catch {
        return; // not ours to judge; the server only sends JSON
      }
      if (msg.type === 'hello') {
        this.attempt = 0; // a full handshake: the next drop starts the backoff afresh
        this.handlers.hello?.(msg);
      } else if (msg.type === 'snapshot') {
        this.handlers.snapshot?.(msg);
      } else if (msg.type === 'event') {
        this.handlers.event?.(msg);
      }
    };
    ws.onerror = () => { /* a close always follows */ };
    ws.onclose = (ev) => {
      if (ws !== this.ws) return;
      this.ws = null;
      const why = ev.code === 1006 ? 'connection lost' : `closed (${ev.code}${ev.reason ? ' ' + ev.reason : ''})`;
      this._schedule(why);
    };
  }

  _schedule(reason) {
    if (this.retry_timer) return;
    const base = Math.min(MAX_DELAY_MS, MIN_DELAY_MS * 2 ** this.attempt);
    const delay = Math.round(base * (0.8 + 0.4 * Math.random()));
    this.attempt = Math.min(this.attempt + 1, 10);
    this._set_state('reconnecting', { delay_ms: delay, attempt: this.attempt, reason });
    this.retry_timer = setTimeout(() => this._connect(), delay);
  }

  _check_silence() {
    const ws = this.ws;
    if (!ws || ws.readyState !== WebSocket.OPEN) return;
    if (performance.now() - this.last_message > SILENCE_MS) {
      this.ws = null;
      ws.onclose = null;
      try { ws.close(); } catch { /* already closing */ }
      this._schedule('no data for 6 s');
    }
  }

  /** Connects again now (the user asked). */
  reconnect_now() {
    if (this.ws) return;
    clearTimeout(this.retry_timer);
    this.retry_timer = null;
    this.attempt = 0;
    this._connect();
  }
}
