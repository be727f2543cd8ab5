// #/sessions/:id: a live session's workspace (steps Placement -> Calibration -> Record under
// a status bar that stays on top: device state, live-data link, one pill per sensor, the
// drop-out banner), or, for a session that is not live any more, its trials and calibrations.
//
// The Workspace holds the session's state and the parts that are always visible; each step
// draws into ws.panel from its own module (session-placement.js, session-calibration.js,
// session-record.js).

import { api } from "../api.js";
import { h, replace, text } from "../dom.js";
import { fmtDateTime, largestSpread, num } from "../format.js";
import { LiveSocket, sensorLabel, sensorProblem } from "../live.js";
import {
  add, breadcrumbs, busy, button, failPage, heading, linkButton, loading, SESSION_STEPS, stepper, trialList,
} from "../widgets.js";
import { loadRejections, renderCalibration, showCountdown } from "./session-calibration.js";
import { renderPlacement } from "./session-placement.js";
import { renderRecord, showTrialTime } from "./session-record.js";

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
    add(root, crumbs, heading(`Session ${id}: ${patient.name}`),
      h("p", { class: "lead" }, `Started ${fmtDateTime(sess.started_at)} with the ${sess.device.driver} device. `
        + "This session is not live any more (it was ended, or the server restarted): its recorded trials are below."),
      h("div", { class: "head-actions" },
        linkButton("Start a new session", `#/patients/${patient.id}/sessions/new`, "btn btn-primary")),
      h("h2", {}, "Trials"), trialList(id, sess.trials),
      h("h2", {}, "Calibrations"), calibrationHistory(sess.calibrations));
    return;
  }
  const ws = new Workspace(root, ctx, sess, patient, crumbs);
  ctx.onLeave(() => ws.destroy());
  ws.start();
}

function calibrationHistory(cals) {
  if (!cals || !cals.length) return h("p", { class: "muted" }, "No calibration in this session.");
  return h("ul", { class: "plain" }, cals.map((c, i) => h("li", {},
    `Calibration ${i + 1}: ${c.verdict === "accepted" ? "accepted" : `rejected (${c.reason || "no reason given"})`}`
    + (c.spread_deg ? `, largest movement ${num(largestSpread(c.spread_deg), 2)}° RMS` : ""))));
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
    this.accepted = false;
    this.step = { connected: 0, calibrating: 1, calibration_check: 1, calibration_failed: 1, calibrated: 1,
      recording: 2, stopped: 2 }[this.engine.state] ?? 0;
    this.countdown = null;
    this.chart = null;
    this.trialStartedAt = null;
    this.timers = [];
    this.rejections = loadRejections(this.id);
    // always visible: link state, sensor strip, drop-out banner
    this.linkEl = h("span", { class: "link-state", role: "status" }, "Connecting to the live data…");
    this.strip = h("ul", { class: "sensor-strip", "aria-label": "Sensor status" });
    this.banner = h("div", { class: "dropout-banner", role: "alert", hidden: true, id: "dropout-banner" });
    // the server's trial writer: samples kept in memory / on disk while the database refuses
    this.storageBanner = h("div", { class: "dropout-banner", role: "alert", hidden: true, id: "storage-banner" });
    this.storage = sess.live.storage || null;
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
        this.strip, this.banner, this.storageBanner, this.swapBanner),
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
    if (c.state === "open") text(this.linkEl, "Live data: connected");
    else if (c.state === "connecting") text(this.linkEl, "Connecting to the live data…");
    else if (c.state === "reconnecting") {
      text(this.linkEl, c.delayMs ? `Live data lost: reconnecting in ${(c.delayMs / 1000).toFixed(1)} s (attempt ${c.attempt})`
        : "Live data lost: reconnecting…");
    } else if (c.state === "closed") {
      text(this.linkEl, `Live data ended: ${c.reason}`);
      this.engine.state = "closed";
      this.render();
    }
    this.linkEl.classList.toggle("bad", c.state !== "open");
  }

  onMessage(m) {
    if (m.type === "angles") {
      if (this.chart) this.chart.push(m);
    } else if (m.type === "status") {
      this.sensors = m.sensors || [];
      this.storage = m.storage || null;
      this.statusAt = performance.now();
      this.renderStrip();
    } else if (m.type === "state") {
      const prev = this.engine.state;
      this.engine = { state: m.state, detail: m.detail, trial_id: m.trial_id, calibration: m.calibration };
      this.swaps = m.sensor_swaps || null;
      this.renderSwaps();
      if (m.state === "calibrating" && prev !== "calibrating") {
        this.countdown = performance.now();
        this.accepted = false;
        this.step = 1;
      }
      if (m.state === "recording" && prev !== "recording") {
        this.trialStartedAt = this.trialStartedAt || Date.now();
        this.step = 2;
      }
      if (m.state !== "recording") this.trialStartedAt = null;
      if (m.state === "closed") text(this.linkEl, "Session ended");
      this.render();
    }
  }

  tick() {
    showCountdown(this);
    showTrialTime(this);
    if (this.statusAt && performance.now() - this.statusAt > 2000 && !this.staleShown) {
      this.staleShown = true;
      this.renderStrip();
    }
  }

  // --- always-visible parts ----------------------------------------------------------------
  renderStrip() {
    const stale = this.statusAt && performance.now() - this.statusAt > 2000;
    this.staleShown = Boolean(stale);
    const problems = [];
    replace(this.strip, this.sensors.map((st) => {
      const problem = sensorProblem(st);
      if (problem) problems.push(problem);
      const rate = st.rate_hz ? `${Math.round(st.rate_hz)} Hz` : "waiting";
      return h("li", { class: `sensor-pill ${problem ? "bad" : "ok"}`, dataset: { sensor: st.sensor } },
        h("span", { class: "dot", "aria-hidden": "true" }), h("span", { class: "sensor-name" }, sensorLabel(st.sensor)),
        h("span", { class: "sensor-rate" }, problem ? "no data" : rate),
        h("span", { class: "visually-hidden" }, problem ? `: ${problem}` : ": receiving"));
    }));
    if (problems.length) {
      replace(this.banner, h("strong", {}, problems.length === 1 ? "A sensor dropped out. " : `${problems.length} sensors dropped out. `),
        `${problems.join("; ")}. Check that it is switched on, charged and within range`
        + `${this.engine.state === "recording" ? "; the trial keeps recording, the missing samples are marked as gaps" : ""}.`);
      this.banner.hidden = false;
    } else {
      this.banner.hidden = true;
      this.banner.replaceChildren();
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
    const endBtn = button("End session", () => {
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
    const detail = this.engine.detail && this.engine.detail.length <= 40 && this.engine.detail !== this.engine.state
      ? ` (${this.engine.detail})` : ""; // long details (a refusal) are in the panel below
    text(this.stateEl, `${stateWords[this.engine.state] || this.engine.state}${detail} · `);
    const canRecord = this.engine.calibration && this.engine.calibration.accepted
      && (this.accepted || ["recording", "stopped"].includes(this.engine.state));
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
