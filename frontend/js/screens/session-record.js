// The record step of the session workspace `ws` (see session.js): the live 3 x 3 grid,
// Start/Stop trial with the trial timer, Recalibrate, and the session's trials.

import { api } from "../api.js";
import { LiveChart, SIDE_COLORS, SIDE_LABELS } from "../charts.js";
import { h, replace, text } from "../dom.js";
import { fmtClock, trialIdText } from "../format.js";
import { busy, button, errorBox, legendSwatch, loading, trialList } from "../widgets.js";
import { conditionFields } from "../conditions.js";
import { importZone } from "./session-import.js";
import { simulationControls } from "./session-simulation.js";
import { poolPanel } from "./session-pool.js";

/** Every 100 ms while a trial records: its running time, from its start on the server's
 * clock (not from when this tab happened to see it recording). */
export function showTrialTime(ws) {
  const ms = ws.trialElapsedMs();
  if (ws.timerEl && ms !== null && ws.engine.state === "recording") text(ws.timerEl, fmtClock(ms / 1000));
}

export function renderRecord(ws) {
  ws.countdownEl = null;
  const st = ws.engine.state;
  const recording = st === "recording";
  if (!ws.recordPanel) {
    ws.startBtn = button("Start trial", (ev) => startTrial(ws, ev.currentTarget), "btn btn-primary btn-big", { id: "start-trial" });
    // the next walk's condition (kept for the walks after it: a visit walks in blocks)
    ws.conditionBox = conditionFields(null, { name: "the next walk" });
    ws.conditionBox.id = "next-condition";
    ws.stopBtn = button("Stop trial", (ev) => stopTrial(ws, ev.currentTarget), "btn btn-danger btn-big", { id: "stop-trial" });
    ws.timerEl = h("span", { class: "trial-timer", id: "trial-timer", role: "timer", "aria-label": "Trial time" }, "00:00.0");
    ws.trialLabel = h("span", { class: "trial-label" });
    ws.recordNote = h("p", { class: "record-note", role: "status" });
    ws.stridesEl = h("p", { class: "live-strides", id: "live-strides", "aria-live": "polite" });
    ws.chartBox = h("div", { class: "live-charts", id: "live-charts" }, loading("the live charts"));
    ws.trialsBox = h("div", { class: "session-trials" });
    // the simulator's walk, chosen per walk (sent with Start trial)
    const device = (ws.sess && ws.sess.device) || {};
    ws.sim = device.driver === "simulator" ? simulationControls(device) : null;
    const legend = h("p", { class: "legend" }, ["right", "left"].map((side) => legendSwatch(SIDE_COLORS[side], `${SIDE_LABELS[side]} leg`)),
      h("span", { class: "muted" }, "Last 10 seconds, degrees"));
    ws.recordPanel = h("section", { class: "record", "aria-labelledby": "rec-h" },
      h("h2", { id: "rec-h", class: "visually-hidden" }, "Live angles and recording"),
      h("div", { class: "record-controls card" }, ws.startBtn, ws.stopBtn, ws.conditionBox,
        h("div", { class: "timer-box" }, ws.trialLabel, ws.timerEl), ws.recordNote, ws.stridesEl, legend,
        button("Recalibrate", () => { ws.step = 1; ws.render(); }, "btn", { id: "recalibrate" }),
        ws.sim ? ws.sim.el : null),
      ws.chartBox, h("h2", {}, "Trials in this session"), ws.trialsBox,
      poolDetails(ws),
      importZone(ws.id, () => ws.resync(false)));
    replace(ws.panel, ws.recordPanel);
    ws.chart = new LiveChart(ws.chartBox, { sides: ["right", "left"], windowS: 10, hold: () => ws.holdDrawing() });
    window.gaitdashLive = ws.chart; // read-only numbers for tests and bench/browser_live.py
    const panel = ws.recordPanel;
    ws.chart.init().then(() => {
      // the sticky sensor bar stays on top; the controls and the 3 x 3 charts fill the screen
      if (ws.recordPanel !== panel) return;
      const bar = document.getElementById("status-bar");
      const top = panel.getBoundingClientRect().top + window.scrollY - (bar ? bar.offsetHeight : 0) - 6;
      window.scrollTo({ top: Math.max(0, top), behavior: "instant" });
    }).catch((err) => replace(ws.chartBox, errorBox(err, "Live charts unavailable")));
    refreshTrials(ws, ws.trials);
  }
  ws.startBtn.hidden = recording;
  ws.stopBtn.hidden = !recording;
  // a trial needs the clinician's acceptance of the calibration (the server checks it too)
  ws.startBtn.disabled = ws.busyTrial || !["calibrated", "stopped"].includes(st) || ws.decision() !== "accepted";
  ws.stopBtn.disabled = Boolean(ws.busyTrial);
  if (ws.sim) ws.sim.setDisabled(recording || Boolean(ws.busyTrial));
  if (recording) {
    const id = ws.engine.trial_id;
    text(ws.trialLabel, `${ws.trialName(id)} recording (${trialIdText(id)}) `);
    if (ws.trialName(id).startsWith("Trial")) {
      ws.learnTrial(id).then(() => {
        if (ws.engine.state === "recording" && ws.engine.trial_id === id) {
          text(ws.trialLabel, `${ws.trialName(id)} recording (${trialIdText(id)}) `);
        }
      });
    }
    if (ws.trialStartedAt === null) trialStartFromServer(ws);
  } else {
    text(ws.trialLabel, "No trial recording ");
    text(ws.timerEl, "00:00.0");
  }
  showStrides(ws);
  text(ws.recordNote, recording ? "The patient walks. Stop at the end of the walk."
    : st === "stopped" && ws.engine.detail ? `Last trial: ${ws.engine.detail}.` : "Start when the patient is ready to walk.");
}

/** The last strides' speed and stride length per foot, from the live status message
 * (`ws.liveStrides`, see services/live.py): "Last strides: L 1.32 m/s (1.45 m, 3 strides), …";
 * "—" for a foot without strides yet or without gyroscope and accelerometer. */
export function showStrides(ws) {
  if (!ws.stridesEl) return;
  const st = ws.engine.state === "recording" ? ws.liveStrides : null;
  ws.stridesEl.hidden = !st;
  if (!st) return;
  const side = (name, letter) => {
    const v = st.sides && st.sides[name];
    if (!st.available || !v || !v.n || v.speed_m_s === null) return `${letter} —`;
    return `${letter} ${v.speed_m_s.toFixed(2)} m/s (${v.stride_length_m.toFixed(2)} m, ${v.n} stride${v.n === 1 ? "" : "s"})`;
  };
  const sides = ["left", "right"].filter((s) => st.sides && s in st.sides);
  const values = sides.length ? sides.map((s) => side(s, s === "left" ? "L" : "R")).join(", ") : "—";
  replace(ws.stridesEl, h("strong", {}, "Last strides: "), values, h("span", { class: "muted" }, ` (${st.message})`));
}

/** The recording trial's start as the server stored it (when no state message said). */
async function trialStartFromServer(ws) {
  if (ws.askingStart) return;
  ws.askingStart = true;
  try {
    const sess = await api.session(ws.id);
    const t = sess.trials.find((x) => x.id === ws.engine.trial_id);
    if (ws.trialStartedAt === null) {
      const start = (sess.live && sess.live.trial_started_at) || (t && t.started_at);
      if (start) ws.setTrialStart(start, sess.server_time);
    }
  } catch { /* the timer shows 00:00.0 until the next state message */ }
  ws.askingStart = false;
}

/** The session's trials (`trials` as the server listed them, or asked for now). */
export async function refreshTrials(ws, trials = null) {
  try {
    const list = trials || (await api.session(ws.id)).trials;
    if (ws.trialsBox) replace(ws.trialsBox, trialList(ws.id, list));
    if (ws.pool && ws.poolBox && ws.poolBox.open) ws.pool.refresh(list);
  } catch (err) {
    if (ws.trialsBox) replace(ws.trialsBox, errorBox(err, "Could not list the trials"));
  }
}

/** The visit (walks that count, labels, notes; session-pool.js), folded away while the
 * patient walks: opened, it is loaded (and kept up to date as trials stop). */
function poolDetails(ws) {
  ws.poolBox = h("details", { class: "visit-details", id: "visit-details" },
    h("summary", {}, "Walks that count in the report, labels and notes"));
  ws.poolBox.addEventListener("toggle", () => {
    if (!ws.poolBox.open) return;
    if (!ws.pool) {
      ws.pool = poolPanel({ ...ws.sess, trials: ws.trials }, ws.ctx);
      ws.poolBox.append(ws.pool);
    } else ws.pool.refresh(ws.trials);
  });
  return ws.poolBox;
}

async function startTrial(ws, btn) {
  const problem = ws.sim && ws.sim.error();
  if (problem) {
    ws.ctx.notify(`Could not start the trial: ${problem}.`);
    return;
  }
  ws.busyTrial = true;
  await busy(btn, "Starting…", async () => {
    const condition = ws.conditionBox ? ws.conditionBox.value() : null;
    const body = { ...(condition ? { condition } : {}), ...(ws.sim ? { simulation: ws.sim.value() } : {}) };
    const out = await api.startTrial(ws.id, Object.keys(body).length ? body : undefined);
    if (ws.engine.state !== "recording" || ws.trialStartedAt === null) ws.setTrialStart(out.started_at || null);
    ws.engine = { ...ws.engine, state: "recording", trial_id: out.id };
  }, ws.ctx, "Could not start the trial");
  ws.busyTrial = false;
  ws.render();
  if (ws.engine.state === "recording") ws.stopBtn.focus();
}

async function stopTrial(ws, btn) {
  const trialId = ws.engine.trial_id;
  ws.busyTrial = true;
  ws.stoppingTrial = true; // no drop-out banner while the server stores and analyses it
  ws.renderStrip();
  text(ws.recordNote, "Stopping and analysing the trial…");
  const ok = await busy(btn, "Analysing…", async () => {
    await api.stopTrial(trialId);
    ws.engine = { ...ws.engine, state: "stopped" }; // leaving for the results needs no question
    return true;
  }, ws.ctx, "Could not stop the trial");
  ws.busyTrial = false;
  if (ok) ws.ctx.navigate(`#/sessions/${ws.id}/trials/${trialId}`); // stopping until we leave
  else {
    ws.stoppingTrial = false;
    ws.render();
  }
}
