// The live WebSocket of a session: messages by type, a ping every 10 s, and reconnection
// after a blip (Wi-Fi hiccup, server restart) with a growing pause: 0.5, 1, 2, 4, 5, 5 ... s.
//
// Messages (server -> page, see backend/gaitdash/services/live.py):
//   {type: "angles", t: [s...], angles: {column: [deg | null ...]}}   ~30 per second
//   {type: "status", sensors: [{sensor, connected, rate_hz, samples, dropped,
//                               last_sample_age_s, latency_ms, message}]}  every 0.5 s
//   {type: "state", state, detail, trial_id, calibration}
//   {type: "error", detail} and {type: "pong"}

const PING_MS = 10_000;
/** The server sends a status every 0.5 s: this long without any message means a dead link.
 * The socket is then abandoned, not closed politely: on a hung server or a lost network the
 * close handshake never completes, and waiting for it would never reconnect. */
const SILENCE_MS = 3_000;
/** A socket that has not opened after this long is abandoned the same way. */
const OPEN_TIMEOUT_MS = 5_000;
const MAX_DELAY_MS = 5_000;

export class LiveSocket {
  /**
   * @param {number} sessionId
   * @param {{onMessage: function(object), onConnection: function(object),
   *          checkAlive?: function(): Promise<boolean>}} handlers
   *   onConnection gets {state: "connecting"|"open"|"reconnecting"|"closed", attempt,
   *   delayMs, reason}; checkAlive is asked after repeated failures whether the session is
   *   still live at all (a refused socket looks like a network failure to the page).
   */
  constructor(sessionId, handlers) {
    this.sessionId = sessionId;
    this.handlers = handlers;
    this.ws = null;
    this.attempt = 0;
    this.stopped = false;
    this.lastMessageAt = 0;
    this.timers = { ping: null, retry: null, watchdog: null };
    this.messages = 0;
    this.abandoned = 0;
  }

  get url() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    return `${proto}//${location.host}/api/sessions/${encodeURIComponent(this.sessionId)}/live`;
  }

  connect() {
    if (this.stopped) return;
    this._status({ state: this.attempt ? "reconnecting" : "connecting", attempt: this.attempt });
    let ws;
    try {
      ws = new WebSocket(this.url); // the login cookie goes with it (same origin)
    } catch (err) {
      this._scheduleRetry(String(err));
      return;
    }
    this.ws = ws;
    const openedBy = performance.now();
    this.timers.watchdog = setInterval(() => {
      if (ws.readyState !== WebSocket.OPEN) {
        if (performance.now() - openedBy > OPEN_TIMEOUT_MS) this._abandon(ws, "the server did not answer");
      } else if (performance.now() - this.lastMessageAt > SILENCE_MS) {
        this._abandon(ws, `no message from the server for ${SILENCE_MS / 1000} s`);
      }
    }, 250);
    ws.onopen = () => {
      this.attempt = 0;
      this.lastMessageAt = performance.now();
      this._status({ state: "open" });
      this.timers.ping = setInterval(() => this.send({ type: "ping" }), PING_MS);
    };
    ws.onmessage = (ev) => {
      this.lastMessageAt = performance.now();
      this.messages += 1;
      let msg;
      try {
        msg = JSON.parse(ev.data);
      } catch {
        return;
      }
      if (msg && typeof msg.type === "string") this.handlers.onMessage(msg);
    };
    ws.onclose = (ev) => {
      this._clearTimers();
      if (this.ws === ws) this.ws = null;
      if (this.stopped) return;
      this._scheduleRetry(ev.reason || "the connection to the server was lost");
    };
    // onerror is always followed by onclose: nothing to do here
    ws.onerror = () => {};
  }

  /** Drop a hung socket without waiting for its close to complete, and connect anew. */
  _abandon(ws, reason) {
    ws.onopen = null;
    ws.onmessage = null;
    ws.onclose = null;
    ws.onerror = null;
    try {
      ws.close(4000, reason);
    } catch {
      /* closing already */
    }
    this._clearTimers();
    if (this.ws === ws) this.ws = null;
    this.abandoned += 1;
    if (!this.stopped) this._scheduleRetry(reason);
  }

  async _scheduleRetry(reason) {
    this.attempt += 1;
    if (this.attempt >= 3 && this.handlers.checkAlive) {
      let alive = true;
      try {
        alive = await this.handlers.checkAlive();
      } catch {
        alive = true; // the server may be restarting: keep trying
      }
      if (this.stopped) return;
      if (!alive) {
        this.stopped = true;
        this._status({ state: "closed", reason: "this session is no longer live on the server" });
        return;
      }
    }
    const delayMs = Math.min(MAX_DELAY_MS, 500 * 2 ** (this.attempt - 1));
    this._status({ state: "reconnecting", attempt: this.attempt, delayMs, reason });
    this.timers.retry = setTimeout(() => this.connect(), delayMs);
  }

  send(obj) {
    if (this.ws && this.ws.readyState === WebSocket.OPEN) this.ws.send(JSON.stringify(obj));
  }

  close() {
    this.stopped = true;
    this._clearTimers();
    clearTimeout(this.timers.retry);
    if (this.ws) {
      try {
        this.ws.close(1000, "page left");
      } catch {
        /* already closed */
      }
    }
    this.ws = null;
  }

  _clearTimers() {
    clearInterval(this.timers.ping);
    clearInterval(this.timers.watchdog);
  }

  _status(s) {
    if (this.handlers.onConnection) this.handlers.onConnection(s);
  }
}

/** Sensor names as people say them: "right_shank" -> "Right shank". */
export function sensorLabel(name) {
  const t = String(name).replaceAll("_", " ");
  return t.charAt(0).toUpperCase() + t.slice(1);
}

/** Whether a sensor status means "no data": disconnected or silent for more than 0.5 s. */
export function sensorProblem(s) {
  if (!s.connected) return `${sensorLabel(s.sensor)} is not connected${s.message ? ` (${s.message})` : ""}`;
  const age = s.last_sample_age_s;
  if (age !== null && age !== undefined && age > 0.5) {
    return `${sensorLabel(s.sensor)} has sent no data for ${age.toFixed(1)} s`;
  }
  return null;
}
