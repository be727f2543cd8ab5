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
/** The server sends a status every 0.5 s and angles about 50 times a second: this long
 * without any message (judged by SilenceClock, below) means a dead link. The socket is then
 * abandoned, not closed politely: on a hung server or a lost network the close handshake
 * never completes, and waiting for it would never reconnect. */
const SILENCE_MS = 3_000;
/** A socket that has not opened after this long is abandoned the same way. */
const OPEN_TIMEOUT_MS = 5_000;
const MAX_DELAY_MS = 5_000;
/** The watchdog's timer. */
const TICK_MS = 100;

/**
 * How long the server has been silent, judged from message arrival (a slow page is not a silent link).
 *
 * `heard()` is called in the socket's onmessage handler. The page's one thread also draws
 * the charts: while it is busy (a slow or loaded computer), messages wait in the browser's
 * queue and so does the watchdog's timer. A timer that fires late is therefore no evidence
 * of silence: the messages that came during the stall are queued behind it. So the clock
 * counts as silence only the time the page can vouch for:
 *
 * - the time since the last message, less how late the watchdog's ticks fired meanwhile
 *   (and how overdue the next tick is now): a stall of the page adds nothing, and a healthy
 *   socket's queued messages arrive right after the late tick and end the "silence";
 * - a stall is given back once the next tick comes on time (at most ON_TIME_MS late) with
 *   no message in between: the queue was empty, so the stall hid nothing. A frozen server
 *   is thus seen as soon as the page has drawn what it had, not one stall later.
 *
 * When the server is really silent there is soon nothing to draw, the ticks come on time
 * and the silence is seen as it happens.
 */
const ON_TIME_MS = 60;

export class SilenceClock {
  constructor({ tickMs = TICK_MS, now = performance.now() } = {}) {
    this.tickMs = tickMs;
    this.heardAt = now; // the last message (or the start)
    this.lastTickAt = null;
    this.stalledMs = 0; // late ticks since the last message, not yet shown to have hidden nothing
    this.pendingMs = 0; // the last tick's lateness (given back if the next tick is on time)
    this.stalls = 0; // ticks more than 200 ms late (for tests and benches)
    this.longestStallMs = 0;
  }

  /** A message arrived (call from onmessage). */
  heard(now = performance.now()) {
    this.heardAt = now;
    this.stalledMs = 0;
    this.pendingMs = 0;
  }

  _lateMs(now) {
    return this.lastTickAt === null ? 0 : Math.max(0, now - this.lastTickAt - this.tickMs);
  }

  /** The watchdog's timer fired: note how late (how long the page itself was stalled). */
  tick(now = performance.now()) {
    const late = this._lateMs(now);
    if (late <= ON_TIME_MS) {
      this.stalledMs -= this.pendingMs; // on time, no message since: the stall hid nothing
      this.pendingMs = 0;
    } else {
      this.pendingMs = Math.min(late, now - this.heardAt);
      this.stalledMs += this.pendingMs;
    }
    if (late > 200) {
      this.stalls += 1;
      this.longestStallMs = Math.max(this.longestStallMs, late);
    }
    this.lastTickAt = now;
  }

  /** Milliseconds of silence the page can vouch for: since the last message, less the time
   * its own thread was stalled (its timer late) in a way that could hide messages. */
  silentMs(now = performance.now()) {
    const overdue = Math.min(this._lateMs(now), now - this.heardAt);
    return Math.max(0, now - this.heardAt - this.stalledMs - overdue);
  }

  /** Milliseconds since the last message, stalls or not (for "No live data for N s"). */
  sinceMessageMs(now = performance.now()) {
    return Math.max(0, now - this.heardAt);
  }
}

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
    this.silence = new SilenceClock();
    this.openedAt = 0;
    this.timers = { ping: null, retry: null, watchdog: null, clock: null };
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
    // the silence clock ticks for the socket's whole life, between reconnections too
    if (!this.timers.clock) this.timers.clock = setInterval(() => this.silence.tick(), TICK_MS);
    // A socket is only ever dropped for silence the SilenceClock vouches for: a busy page
    // (its timer late) never closes a healthy socket.
    // (the opening too is timed on a clock of its own that a stalled page does not advance)
    const opening = new SilenceClock({ now: openedBy });
    this.timers.watchdog = setInterval(() => {
      const now = performance.now();
      if (ws.readyState !== WebSocket.OPEN) {
        opening.tick(now);
        if (opening.silentMs(now) > OPEN_TIMEOUT_MS) this._abandon(ws, "the server did not answer");
      } else if (Math.min(this.silence.silentMs(now), now - this.openedAt) > SILENCE_MS) {
        this._abandon(ws, `no message from the server for ${SILENCE_MS / 1000} s`);
      }
    }, TICK_MS);
    ws.onopen = () => {
      this.attempt = 0;
      this.openedAt = performance.now();
      this._status({ state: "open" });
      this.timers.ping = setInterval(() => this.send({ type: "ping" }), PING_MS);
    };
    ws.onmessage = (ev) => {
      this.silence.heard(performance.now()); // arrival, before any work on the message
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
        clearInterval(this.timers.clock);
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
    clearInterval(this.timers.clock);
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

/**
 * The drop-out banner's words for the sensors' statuses, or null when all is well:
 * {title, detail}. One sensor or a few: each named, with what to check on a sensor. All of
 * them at once (more than one sensor): one line about the receiver, since seven batteries
 * do not run out in the same second; the sensors are not listed one by one.
 */
export function dropoutWords(sensors, { recording = false } = {}) {
  const problems = sensors.map(sensorProblem).filter(Boolean);
  if (!problems.length) return null;
  const kept = recording ? " The trial keeps recording; the missing samples are marked as gaps." : "";
  if (sensors.length > 1 && problems.length === sensors.length) {
    return {
      title: "No data from any sensor: check the receiver and its USB cable.",
      detail: ` All ${sensors.length} sensors went silent at once, which points to the receiver or`
        + ` the computer it is plugged into, not to the sensors.${kept}`,
    };
  }
  return {
    title: problems.length === 1 ? "A sensor dropped out. " : `${problems.length} sensors dropped out. `,
    detail: `${problems.join("; ")}. Check that it is switched on, charged and within range`
      + `${recording ? "; the trial keeps recording, the missing samples are marked as gaps" : ""}.`,
  };
}
