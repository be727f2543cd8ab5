// #/sessions/:id: a live session's workspace (steps Placement -> Calibration -> Record under
// a status bar that stays on top: device state, live-data link, one pill per sensor, the
// drop-out banner), or, for a session that is not live any more, its trials and calibrations.
//
// The Workspace holds the session's state and the parts that are always visible; each step
// draws into ws.panel from its own module (session-placement.js, session-calibration.js,
// session-record.js).

import { api, ApiError } from "../api.js";
import { h, replace, text } from "../dom.js";
import { fmtDateTime, largestSpread, num, trialIdText, trialName } from "../format.js";
import { dropoutWords, LiveSocket, sensorLabel, sensorProblem } from "../live.js";
import {
  add, breadcrumbs, busy, button, confirmDialog, failPage, heading, linkButton, loading, SESSION_STEPS, stepper,
} from "../widgets.js";
import { calibrationWords, renderCalibration, showCountdown } from "./session-calibration.js";
import { importZone } from "./session-import.js";
import { poolPanel } from "./session-pool.js";
import { renderPlacement } from "./session-placement.js";
import { refreshTrials, renderRecord, showStrides, showTrialTime } from "./session-record.js";

/** This long without any live message and the page says so (and greys the pills): the
 * server sends a status every 0.5 s (and angles about 50 times a second while calibrated),
 * so 1.2 s is more than two missed statuses. The silence is the socket's SilenceClock
 * (live.js): judged from message arrival, never from a timer that a busy page fired late,
 * so the page's own stalls cannot trigger it; what is left of the 2 s within which a frozen
 * server must be shown is for messages that a busy page handles late. */
const STALE_MS = 1200;
/** Messages come about every 20 ms while calibrated: this long without one and the charts
 * wait (holdDrawing). */
const QUIET_MS = 250;

export async function viewSession(root, ctx, { id }) {
  ctx.setTitle(`Session ${id}`);
  add(root, loading("the session"));
  let sess;
  let patient;
  try {
    sess = await api.session(id);
    patient = await api.patient(sess.patient_id);
  } catch (err) {
    failPage(root, `Session ${id}`, err, "Could not open the session");
    return;
  }
  ctx.setTitle(`Session ${id}: ${patient.name}`);
  root.replaceChildren();
  const crumbs = breadcrumbs([["Patients", "#/patients"], [patient.name, `#/patients/${patient.id}`], [`Session ${id}`, null]]);
  if (!sess.live) {
    const pool = poolPanel(sess, ctx);
    add(root, crumbs, heading(`Session ${id}: ${patient.name}`),
      h("p", { class: "lead" }, `Started ${fmtDateTime(sess.started_at)} with the ${sess.device.driver} device. `
        + "This session is not live any more (it was ended, or the server restarted): its recorded trials are below."),
      h("div", { class: "head-actions" },
        linkButton("Start a new session", `#/patients/${patient.id}/sessions/new`, "btn btn-primary")),
      pool,
      importZone(id, async () => {
        const again = await api.session(id);
        await pool.refresh(again.trials);
      }),
      h("h2", {}, "Calibrations"), calibrationHistory(sess.calibrations));
    return;
  }
  const ws = new Workspace(root, ctx, sess, patient, crumbs);
  ctx.onLeave(() => ws.destroy());
  ws.start();
}

function calibrationHistory(cals) {
  if (!cals || !cals.length) return h("p", { class: "muted" }, "No calibration in this session.");
  return h("ul", { class: "plain" }, cals.map((c) => h("li", {},
    `${calibrationWords(c)}`
    + (c.spread_deg && Object.keys(c.spread_deg).length ? `, largest movement ${num(largestSpread(c.spread_deg), 2)}° RMS` : ""))));
}

class Workspace {
  constructor(root, ctx, sess, patient, crumbs) {
    this.root = root;
    this.ctx = ctx;
    this.sess = sess;
    this.id = sess.id;
    this.patient = patient;
    this.engine = { state: sess.live.state, detail: sess.live.detail, trial_id: sess.live.trial_id,
      calibration: sess.live.calibration };
    this.sensors = sess.live.sensors || [];
    // the session's calibrations as stored (number, core verdict, the clinician's decision)
    this.cals = sess.calibrations || [];
    this.trials = sess.trials || [];
    this.serverOffsetMs = sess.server_time ? Date.parse(sess.server_time) - Date.now() : 0;
    this.trialStartedAt = null; // on the server's clock (ms since the epoch)
    this.setTrialStart(sess.live.trial_started_at, sess.server_time);
    this.step = { connected: 0, calibrating: 1, calibration_check: 1, calibration_failed: 1, calibrated: 1,
      recording: 2, stopped: 2 }[this.engine.state] ?? 0;
    if (this.engine.state === "calibrated" && this.decision() === "accepted") this.step = 2;
    this.countdown = null;
    this.chart = null;
    this.timers = [];
    this.stoppingTrial = false; // see stopping()
    this.stale = false;
    this.link = { state: "connecting" };
    // always visible: link state, sensor strip, drop-out banner
    this.linkEl = h("span", { class: "link-state", role: "status" }, "Connecting to the live data…");
    this.strip = h("ul", { class: "sensor-strip", "aria-label": "Sensor status" });
    this.banner = h("div", { class: "dropout-banner", role: "alert", hidden: true, id: "dropout-banner" });
    // the server's trial writer: samples kept in memory / on disk while the database refuses
    this.storageBanner = h("div", { class: "dropout-banner", role: "alert", hidden: true, id: "storage-banner" });
    this.storage = sess.live.storage || null;
    this.hostBanner = h("div", { class: "dropout-banner", role: "alert", hidden: true, id: "host-banner" });
    this.hostDroppedS = 0;
    this.liveStrides = sess.live.strides || null;
    // the swap check over the trial's first strides (a warning; the trial keeps recording)
    this.swapBanner = h("div", { class: "dropout-banner swap-banner", role: "alert", hidden: true, id: "swap-banner" });
    this.swaps = sess.live.sensor_swaps || null;
    this.stateEl = h("span", { class: "engine-state" });
    this.endBox = h("span", { class: "end-box" });
    this.stepperBox = h("div");
    this.panel = h("div", { class: "panel" });
    add(root, crumbs, heading(`Session ${this.id}: ${patient.name}`, this.endBox),
      h("div", { class: "status-bar", id: "status-bar" },
        h("div", { class: "status-line" }, h("span", { class: "muted" }, "Device: "), this.stateEl, this.linkEl),
        this.strip, this.banner, this.storageBanner, this.hostBanner, this.swapBanner),
      this.stepperBox, this.panel);
    this.renderEnd();
    this.renderStrip();
    this.renderSwaps();
    this.render();
  }

  start() {
    this.socket = new LiveSocket(this.id, {
      onMessage: (m) => this.onMessage(m),
      onConnection: (c) => this.onConnection(c),
      checkAlive: async () => Boolean((await api.session(this.id)).live),
    });
    this.socket.connect();
    this.timers.push(setInterval(() => this.tick(), 100));
    this.ctx.guardLeave((action) => this.confirmStop(action));
    // closing the tab or reloading cannot wait for our dialog: the browser asks instead (the
    // trial goes on recording on the server either way; this only stops an accidental close)
    const onUnload = (e) => {
      if (this.engine.state !== "recording") return;
      e.preventDefault();
      e.returnValue = "";
    };
    window.addEventListener("beforeunload", onUnload);
    this.ctx.onLeave(() => window.removeEventListener("beforeunload", onUnload));
  }

  // --- the calibration and its decision --------------------------------------------------
  /** The live calibration with what is stored about it (number, decision), or null. */
  currentCal() {
    const cal = this.engine.calibration;
    if (!cal) return null;
    const stored = cal.id !== undefined && cal.id !== null ? this.cals.find((c) => c.id === cal.id) : null;
    return stored ? { ...cal, number: stored.number, decision: stored.decision, decision_reason: stored.decision_reason,
      decided_by: stored.decided_by, decided_at: stored.decided_at } : cal;
  }

  /** The clinician's decision on the live calibration: "accepted", "rejected" or null. */
  decision() {
    const cal = this.currentCal();
    return cal ? cal.decision || null : null;
  }

  /** A stored calibration (its decision included) as the server answered it. */
  storeCalibration(c) {
    const i = this.cals.findIndex((x) => x.id === c.id);
    if (i >= 0) this.cals[i] = { ...this.cals[i], ...c };
    else this.cals.push(c);
  }

  /** What the server knows now: calibrations, trials (and with `engine`, the live state). */
  async resync(engine = false) {
    let sess;
    try {
      sess = await api.session(this.id);
    } catch {
      return; // the next state change or reconnect tries again
    }
    if (!this.socket || this.socket.stopped) return;
    this.cals = sess.calibrations || this.cals;
    this.trials = sess.trials || this.trials;
    if (sess.server_time) this.serverOffsetMs = Date.parse(sess.server_time) - Date.now();
    if (engine && sess.live) {
      const prev = this.engine.state;
      this.engine = { state: sess.live.state, detail: sess.live.detail, trial_id: sess.live.trial_id,
        calibration: sess.live.calibration };
      this.setTrialStart(sess.live.trial_started_at, sess.server_time);
      if (sess.live.state === "recording" && prev !== "recording") this.step = 2;
    }
    if (this.trialsBox) refreshTrials(this, this.trials);
    this.render();
  }

  /** The trial timer runs from the trial's start on the server's clock. */
  setTrialStart(startedAt, serverTime) {
    if (serverTime) this.serverOffsetMs = Date.parse(serverTime) - Date.now();
    this.trialStartedAt = startedAt ? Date.parse(startedAt) : null;
  }

  /** Milliseconds the recording trial has run (server clock), or null. */
  trialElapsedMs() {
    if (this.trialStartedAt === null || Number.isNaN(this.trialStartedAt)) return null;
    return Math.max(0, Date.now() + this.serverOffsetMs - this.trialStartedAt);
  }

  // --- leaving while a trial records ------------------------------------------------------
  /** Asked before the page is left, the session ended or the user logged out: a trial that
   * records is named, and stopped only when the clinician says so. */
  async confirmStop(action) {
    if (this.engine.state !== "recording") return true;
    const id = this.engine.trial_id;
    await this.learnTrial(id);
    const name = this.trialName(id);
    return confirmDialog({
      title: `${name} is recording`,
      message: `${name} is recording (${trialIdText(id)}). Stop it and ${action}?`,
      confirmLabel: `Stop ${name.toLowerCase()} and ${action}`,
      cancelLabel: "Keep recording",
      busyLabel: "Stopping the trial…",
      onConfirm: async () => {
        this.stoppingTrial = true;
        try {
          await api.stopTrial(id);
        } catch (err) {
          if (!(err instanceof ApiError && err.status === 409)) throw err; // 409: stopped already
        } finally {
          this.stoppingTrial = false;
        }
        this.engine = { ...this.engine, state: "stopped" };
        this.trialStartedAt = null;
      },
    });
  }

  /** The one name of trial `id` for the clinician: "Walk 3" (its place in the session, as
   * the server numbers it), "Trial 12" only until the session's list has it. */
  trialName(id) {
    return trialName((this.trials || []).find((t) => t.id === id) || { id });
  }

  /** Ask the server for the session's trials once when trial `id` is not among them (a
   * trial just started, here or in another tab): its walk number. */
  async learnTrial(id) {
    if (id === null || id === undefined || (this.trials || []).some((t) => t.id === id)) return;
    try {
      const sess = await api.session(this.id);
      this.trials = sess.trials || this.trials;
    } catch { /* named by its trial id until the next try */ }
  }

  destroy() {
    if (this.socket) this.socket.close();
    for (const t of this.timers) clearInterval(t);
    if (this.chart) this.chart.destroy();
    this.chart = null;
    window.gaitdashLive = undefined;
  }

  // --- messages -------------------------------------------------------------------------
  onConnection(c) {
    this.link = c;
    this.renderLink();
    if (c.state === "closed") {
      this.engine.state = "closed";
      this.render();
    }
  }

  /** The live-data line: connected, reconnecting, or how long nothing has come. */
  renderLink() {
    const c = this.link;
    let words;
    if (c.state === "open") words = "Live data: connected";
    else if (c.state === "connecting") words = "Connecting to the live data…";
    else if (c.state === "reconnecting") {
      words = c.delayMs ? `Live data lost: reconnecting in ${(c.delayMs / 1000).toFixed(1)} s (attempt ${c.attempt})`
        : "Live data lost: reconnecting…";
    } else if (c.state === "closed") words = this.engine.state === "closed" && !c.reason ? "Session ended" : `Live data ended: ${c.reason}`;
    if (this.stale && c.state !== "closed") {
      const n = Math.floor(this.socket.silence.sinceMessageMs() / 1000);
      words = `No live data for ${n} s, the recording may be affected`
        + (c.state === "open" ? "" : `. ${words}`);
    }
    text(this.linkEl, words || "");
    this.linkEl.classList.toggle("bad", this.stale || c.state !== "open");
    this.linkEl.classList.toggle("stale", this.stale);
  }

  onMessage(m) {
    if (this.stale) { // data again after a stall: what changed meanwhile is asked for
      this.stale = false;
      this.renderLink();
      this.renderStrip();
      this.resync(true);
    }
    if (m.type === "decision") {
      this.storeCalibration({ id: m.calibration_id, ...m.decision });
      this.render();
    } else if (m.type === "angles") {
      if (this.chart) this.chart.push(m);
    } else if (m.type === "status") {
      this.sensors = m.sensors || [];
      this.storage = m.storage || null;
      this.hostDroppedS = m.host_dropped_s || 0;
      this.liveStrides = m.strides || null;
      this.statusAt = performance.now();
      this.renderStrip();
      showStrides(this);
    } else if (m.type === "state") {
      const prev = this.engine;
      this.engine = { state: m.state, detail: m.detail, trial_id: m.trial_id, calibration: m.calibration };
      if (m.calibration && m.calibration.decision !== undefined && m.calibration.id !== undefined) {
        this.storeCalibration({ id: m.calibration.id, number: m.calibration.number, decision: m.calibration.decision,
          decision_reason: m.calibration.decision_reason, decided_by: m.calibration.decided_by,
          decided_at: m.calibration.decided_at });
      }
      this.swaps = m.sensor_swaps || null;
      this.renderSwaps();
      if (m.state === "calibrating" && prev.state !== "calibrating") {
        this.countdown = performance.now();
        this.step = 1;
      }
      if (m.state === "recording" && prev.state !== "recording") this.step = 2;
      this.setTrialStart(m.state === "recording" ? m.trial_started_at : null, m.server_time);
      if (m.state === "closed") {
        // a session process that stopped says why and what was kept
        this.link = m.detail && m.detail !== "closed" ? { state: "closed", reason: m.detail } : { state: "closed" };
        this.renderLink();
      }
      this.render();
      // another tab started or stopped a trial, a calibration was stored: the lists follow
      const calId = (c) => (c ? c.id : null);
      if (m.state !== prev.state || m.trial_id !== prev.trial_id || calId(m.calibration) !== calId(prev.calibration)) {
        this.resync(false);
      }
    }
  }

  tick() {
    showCountdown(this);
    showTrialTime(this);
    const silentMs = this.socket.silence.silentMs();
    if (silentMs > STALE_MS && !this.stale && this.engine.state !== "closed" && !this.socket.stopped) {
      this.stale = true;
      if (this.chart) this.chart.markGap(); // nothing is drawn across the silence
      this.renderStrip();
    }
    if (this.stale) this.renderLink(); // the seconds count up
  }

  /** The live charts wait while the link has gone quiet (no message for QUIET_MS, not yet
   * judged silent): the page's thread is left to the watchdog, so a frozen server is told
   * within 2 s even on a slow computer; what was queued is drawn when data comes again or
   * once the silence is shown. */
  holdDrawing() {
    return !this.stale && Boolean(this.socket) && this.socket.silence.sinceMessageMs() > QUIET_MS;
  }

  // --- always-visible parts ----------------------------------------------------------------
  /** A trial is being stopped: by this page (`stoppingTrial`, from the click until the
   * results open) or, as the server says, stored and analysed now ("stopped" with the
   * detail "analysing the trial" or "storing and analysing the trial", services/acquisition.py). */
  stopping() {
    if (this.stoppingTrial) return true;
    return this.engine.state === "stopped" && /^(analysing|storing and analysing) the trial/.test(this.engine.detail || "");
  }

  renderStrip() {
    const stale = this.stale;
    // while a trial stops the server is busy storing and analysing it: late samples then say
    // nothing about the sensors, and no drop-out is shown (the next trial's data decides)
    const quiet = this.stopping();
    const sensors = quiet ? [] : this.sensors;
    replace(this.strip, this.sensors.map((st) => {
      const problem = quiet ? null : sensorProblem(st);
      const rate = st.rate_hz ? `${Math.round(st.rate_hz)} Hz` : "waiting";
      // stale: the last news is too old to say anything about the sensor now (grey)
      const cls = stale ? "stale" : problem ? "bad" : "ok";
      return h("li", { class: `sensor-pill ${cls}`, dataset: { sensor: st.sensor } },
        h("span", { class: "dot", "aria-hidden": "true" }), h("span", { class: "sensor-name" }, sensorLabel(st.sensor)),
        h("span", { class: "sensor-rate" }, stale ? "no news" : problem ? "no data" : rate),
        h("span", { class: "visually-hidden" }, stale ? ": no live data" : problem ? `: ${problem}` : ": receiving"));
    }));
    const words = dropoutWords(sensors, { recording: this.engine.state === "recording" });
    if (words) {
      replace(this.banner, h("strong", {}, words.title), words.detail);
      this.banner.hidden = false;
    } else {
      this.banner.hidden = true;
      this.banner.replaceChildren();
    }
    if (this.hostDroppedS > 0) {
      replace(this.hostBanner, h("strong", {}, "The computer is too busy. "),
        `The server could not keep up with the sensors and dropped ${this.hostDroppedS.toFixed(1)} s `
        + "of samples (every sensor at once, not a sensor fault). Close other programs; "
        + "repeat any walk recorded meanwhile if it matters.");
      this.hostBanner.hidden = false;
    } else {
      this.hostBanner.hidden = true;
    }
    if (this.storage) {
      replace(this.storageBanner, h("strong", {}, "Storage problem. "),
        `${this.storage.problem}. The recording is kept ${this.storage.kept}, `
        + `${Math.round(this.storage.buffered_s)} s buffered; it is stored as soon as the database `
        + "can be written again. Do not close the server.");
      this.storageBanner.hidden = false;
    } else {
      this.storageBanner.hidden = true;
      this.storageBanner.replaceChildren();
    }
  }

  /** The live swapped-sensor warning of the current trial, with a link to its results. */
  renderSwaps() {
    const sw = this.swaps;
    if (!sw || !sw.findings || !sw.findings.length) {
      this.swapBanner.hidden = true;
      this.swapBanner.replaceChildren();
      return;
    }
    const f = sw.findings[0];
    replace(this.swapBanner, h("strong", {}, "Sensors probably swapped: "), `${f.label}. `,
      h("span", { class: "swap-evidence" }, f.evidence), " ",
      this.engine.state === "recording"
        ? "The trial keeps recording: check the sensors after it; the results page can swap and recompute."
        : h("a", { href: `#/sessions/${this.id}/trials/${sw.trial_id}`, id: "swap-results-link" },
          "Open the results to swap and recompute"));
    this.swapBanner.hidden = false;
  }

  renderEnd() {
    const endBtn = button("End session", async () => {
      if (this.engine.state === "recording") { // the trial is named and stopped first
        if (!(await this.confirmStop("end the session"))) return;
        await busy(endBtn, "Ending…", async () => {
          await api.closeSession(this.id);
          this.engine = { ...this.engine, state: "closed" };
          this.ctx.navigate(`#/patients/${this.patient.id}`);
        }, this.ctx, "Could not end the session");
        return;
      }
      replace(this.endBox, h("span", {}, "Disconnect the sensors and end this session? "),
        button("Yes, end session", async (ev) => {
          await busy(ev.currentTarget, "Ending…", async () => {
            await api.closeSession(this.id);
            this.ctx.navigate(`#/patients/${this.patient.id}`);
          }, this.ctx, "Could not end the session");
        }, "btn btn-danger"),
        button("Keep it open", () => this.renderEnd(), "btn"));
      this.endBox.querySelector(".btn-danger").focus();
    }, "btn", { id: "end-session" });
    replace(this.endBox, endBtn);
  }

  /** The state line, the step bar and the current step's panel. */
  render() {
    const stateWords = {
      connected: "connected", calibrating: "calibrating", calibration_check: "checking the calibration",
      calibrated: "calibrated", calibration_failed: "calibration failed", recording: "recording",
      stopped: "ready", closed: "session ended",
    };
    const cal = this.currentCal();
    const decision = this.decision();
    if (this.engine.state === "calibrated" && cal && cal.accepted) {
      // the core's check passed; the clinician decides
      stateWords.calibrated = decision === "accepted" ? `calibrated, calibration ${cal.number || ""} accepted`.replace("  ", " ")
        : decision === "rejected" ? "calibration rejected: calibrate again" : "calibrated, awaiting your decision";
    }
    const detail = this.engine.state !== "calibrated" && this.engine.detail && this.engine.detail.length <= 40
      && this.engine.detail !== this.engine.state ? ` (${this.engine.detail})` : ""; // long ones: in the panel
    text(this.stateEl, `${stateWords[this.engine.state] || this.engine.state}${detail} · `);
    const canRecord = cal && cal.accepted && (decision === "accepted" || this.engine.state === "recording");
    replace(this.stepperBox, stepper(SESSION_STEPS, this.step + 1, (i, ask) => {
      const ok = i === 1 || i === 2 || (i === 3 && canRecord);
      if (ask) return ok && i !== this.step + 1 && this.engine.state !== "recording" && this.engine.state !== "closed";
      this.step = i - 1;
      this.render();
      return true;
    }));
    if (this.engine.state === "closed") {
      this.disposeChart();
      replace(this.panel, h("section", { class: "card" }, h("h2", {}, "This session has ended"),
        h("p", {}, "The sensors are disconnected. Recorded trials stay on the patient's page."),
        linkButton("Back to the patient", `#/patients/${this.patient.id}`, "btn btn-primary")));
      return;
    }
    if (this.step === 0) renderPlacement(this);
    else if (this.step === 1) renderCalibration(this);
    else renderRecord(this);
  }

  /** Leaving the record step: the live charts go (they are built again on return). */
  disposeChart() {
    if (this.chart) this.chart.destroy();
    this.chart = null;
    this.recordPanel = null;
    this.timerEl = null;
  }
}
