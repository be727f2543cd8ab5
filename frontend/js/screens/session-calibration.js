// The calibration step of the session workspace `ws` (see session.js): the sensor checklist,
// the countdown (the server's calibration window, GET /api/parameters), the stillness of each sensor, then the clinician's decision: accept, or
// reject with a reason. The decision (who, when, why) is stored on the server
// (POST /api/sessions/{id}/calibrations/{cid}/decision); a trial starts only on an accepted
// one. A calibration the core's check refused stays refused: its reason and Try again.

import { api } from "../api.js";
import { h, nextId, replace, text } from "../dom.js";
import { fmtDateTime, STILLNESS_LIMIT_DEG } from "../format.js";
import { sensorLabel, sensorProblem } from "../live.js";
import { catalogue, limitsNow } from "../parameters.js";
import { add, busy, button } from "../widgets.js";

/** The standing calibration's length in seconds, as the server records it
 * (calibration_window_s of GET /api/parameters, core/calibration.py CALIBRATION_WINDOW_S);
 * null until it has come, when the texts leave the number out. */
let calibrationS = null;

/** Fetch the calibration's length once; the step is drawn again with it when it comes. */
function loadCalibrationS(ws) {
  if (calibrationS !== null) return;
  catalogue().then((c) => {
    if (calibrationS !== null || typeof c.calibration_window_s !== "number") return;
    calibrationS = c.calibration_window_s;
    if (ws.panel && ws.panel.isConnected && ws.panel.querySelector("section.calibration")) renderCalibration(ws);
  }).catch(() => {}); // the texts go on without the number
}

/** " (5 s)" once the length is known, "" before. */
const lengthWords = () => (calibrationS === null ? "" : ` (${calibrationS} s)`);
const REJECT_REASONS = ["The patient moved", "A sensor was loose or slipped", "The posture was not upright",
  "Wrong sensor on a segment"];

/** "Calibration 2: accepted by ann (17/12/2026, 12:40)", from a stored calibration. */
export function calibrationWords(c) {
  // the session's numbering only (never the database id, which would skip numbers)
  const name = c.number ? `Calibration ${c.number}` : "The new calibration";
  if (c.verdict === "rejected") return `${name}: refused by the check (${c.reason || "no reason given"})`;
  if (c.imported) return `${name}: from the imported file, not reviewed`;
  if (!c.decision) return `${name}: passed the check, no decision recorded`;
  const who = c.decided_by ? ` by ${c.decided_by}` : "";
  const when = c.decided_at ? ` (${fmtDateTime(c.decided_at)})` : "";
  const why = c.decision === "rejected" && c.decision_reason ? `: ${c.decision_reason}` : "";
  return `${name}: ${c.decision}${who}${when}${why}`;
}

/** Record the decision on the server; the workspace follows the stored answer. */
async function decide(ws, cal, accept, reason) {
  const out = await api.decideCalibration(ws.id, cal.id, accept, reason);
  ws.storeCalibration(out);
  return out;
}

/** Every 100 ms while the countdown is on screen: the seconds left and the progress bar. */
export function showCountdown(ws) {
  if (ws.countdownEl && ws.countdown !== null) {
    if (calibrationS === null) return; // "Hold still" until the length is known
    const left = calibrationS - (performance.now() - ws.countdown) / 1000;
    text(ws.countdownEl, left > 0 ? String(Math.ceil(left)) : "…");
    if (ws.countdownBar) ws.countdownBar.value = Math.min(calibrationS, calibrationS - Math.max(0, left));
    if (ws.countdownText) text(ws.countdownText, left > 0 ? `Hold still: ${left.toFixed(1)} s left` : "Checking the calibration…");
  }
}

export function renderCalibration(ws) {
  ws.disposeChart();
  ws.countdownEl = null;
  loadCalibrationS(ws);
  const st = ws.engine.state;
  const cal = ws.engine.calibration;
  const box = h("section", { class: "card calibration", "aria-labelledby": "cal-h" }, h("h2", { id: "cal-h" }, "Standing calibration"));
  const rejected = ws.cals.filter((c) => c.decision === "rejected" || c.verdict === "rejected");
  const history = rejected.length ? h("div", { class: "rejections" }, h("h3", {}, "Rejected earlier in this session"),
    h("ul", { class: "plain" }, rejected.map((c) => h("li", {}, calibrationWords(c))))) : null;
  if (st === "calibrating" || st === "calibration_check") {
    if (ws.countdown === null) ws.countdown = performance.now();
    ws.countdownEl = h("div", { class: "countdown", "aria-hidden": "true" },
      calibrationS === null ? "…" : String(Math.ceil(calibrationS)));
    ws.countdownBar = h("progress", { max: calibrationS ?? 1, value: 0, class: "countdown-bar", "aria-label": "Calibration progress" });
    ws.countdownText = h("p", { class: "countdown-text", role: "timer", "aria-live": "off" }, "Hold still");
    add(box, h("p", { class: "lead" }, "The patient stands upright and still, feet hip-width apart, arms by the sides, looking ahead."),
      h("div", { class: "countdown-wrap", id: "countdown" }, ws.countdownEl, h("div", {}, ws.countdownText, ws.countdownBar)),
      sensorChecklist(ws.sensors));
    replace(ws.panel, box);
    ws.tick();
    return;
  }
  ws.countdown = null;
  const startBtn = (label) => button(label, (ev) => calibrate(ws, ev.currentTarget), "btn btn-primary", { id: "start-calibration" });
  const stored = ws.currentCal();
  if (st === "calibrated" && cal && cal.accepted && cal.id !== undefined && !(stored && stored.decision)) {
    const reasonName = nextId("reason");
    const other = h("input", { type: "text", id: `${reasonName}-other`, maxlength: limitsNow().reason, "aria-label": "Other reason" });
    const reasons = h("fieldset", { class: "reasons" }, h("legend", {}, "Reject: why?"),
      [...REJECT_REASONS, "Other"].map((r, i) => {
        const rid = `${reasonName}-${i}`;
        return h("div", { class: "radio-line" }, h("input", { type: "radio", name: reasonName, id: rid, value: r, checked: i === 0 }),
          h("label", { for: rid }, r), r === "Other" ? other : null);
      }));
    const name = stored && stored.number ? `Calibration ${stored.number}` : "The calibration";
    add(box, h("p", { class: "verdict pending", id: "calibration-status", role: "status" },
      `Calibrated, awaiting your decision. ${name} passed the check: the sensors were still enough. `
      + "Accept it, or reject it and try again. No trial can start before you accept it."),
    spreadTable(cal.spread_deg), calNotes(cal),
    h("div", { class: "actions" },
      button("Accept calibration", async (ev) => {
        const out = await busy(ev.currentTarget, "Saving…", () => decide(ws, cal, true), ws.ctx,
          "Could not record the decision");
        if (!out) return;
        ws.step = 2;
        ws.render();
      }, "btn btn-primary", { id: "accept-calibration" })),
      h("details", { class: "reject-box" }, h("summary", {}, "Reject and try again"), reasons,
        button("Reject and calibrate again", async (ev) => {
          const btn = ev.currentTarget;
          const picked = reasons.querySelector("input[type=radio]:checked");
          let reason = picked ? picked.value : "Other";
          if (reason === "Other") reason = other.value.trim() || "Other (no reason given)";
          const out = await busy(btn, "Saving…", () => decide(ws, cal, false, reason), ws.ctx,
            "Could not record the decision");
          if (out) calibrate(ws, btn);
        }, "btn", { id: "reject-calibration" })), history);
  } else if (st === "calibration_failed" && cal) {
    add(box, h("p", { class: "verdict bad", role: "alert" }, `The calibration was refused: ${cal.reason || ws.engine.detail}`),
      cal.spread_deg && typeof cal.spread_deg === "object" ? spreadTable(cal.spread_deg) : null,
      h("p", {}, "Check the sensors, ask the patient to stand still, then try again."),
      h("div", { class: "actions" }, startBtn("Try again")), history);
  } else {
    add(box,
      h("ol", { class: "steps-list" },
        h("li", {}, "Check that every sensor above says it is receiving."),
        h("li", {}, "Ask the patient to stand upright and still, feet hip-width apart, arms by the sides, looking ahead."),
        h("li", {}, `Start the calibration and keep still until the end of the countdown${lengthWords()}.`)),
      sensorChecklist(ws.sensors),
      stored && stored.decision ? h("p", { class: `verdict ${stored.decision === "accepted" ? "ok" : "bad"}`,
        id: "calibration-status", role: "status" }, `${calibrationWords(stored)}.`) : null,
      h("div", { class: "actions" }, startBtn(`${cal && cal.accepted ? "Calibrate again" : "Start calibration"}${lengthWords()}`),
        cal && cal.accepted && ws.decision() === "accepted" && ["calibrated", "stopped"].includes(st)
          ? button("Keep the current calibration", () => { ws.step = 2; ws.render(); }, "btn") : null),
      history);
  }
  replace(ws.panel, box);
}

function sensorChecklist(sensors) {
  return h("ul", { class: "check-list", "aria-label": "Sensors" }, sensors.map((st) => {
    const problem = sensorProblem(st);
    return h("li", { class: problem ? "bad" : "ok" }, h("span", { class: "mark", "aria-hidden": "true" }, problem ? "✗" : "✓"),
      ` ${sensorLabel(st.sensor)}: ${problem ? problem.replace(`${sensorLabel(st.sensor)} `, "") : `receiving ${Math.round(st.rate_hz || 0)} Hz`}`);
  }));
}

function spreadTable(spread) {
  const rows = Object.entries(spread || {});
  const still = (v) => typeof v === "number" && v <= STILLNESS_LIMIT_DEG;
  return h("table", { class: "data spread", id: "spread-table" },
    h("caption", {}, `Stillness per sensor: movement during the calibration${lengthWords()} (RMS, limit ${STILLNESS_LIMIT_DEG.toFixed(1)}°)`),
    h("thead", {}, h("tr", {}, ["Sensor", "Movement", "", "Verdict"].map((c) => h("th", { scope: "col" }, c)))),
    h("tbody", {}, rows.map(([sensor, v]) => h("tr", { class: still(v) ? "ok" : "bad" },
      h("th", { scope: "row" }, sensorLabel(sensor)),
      h("td", { class: "num" }, typeof v === "number" ? `${v.toFixed(2)}°` : "—"),
      h("td", {}, h("meter", { min: 0, max: 2 * STILLNESS_LIMIT_DEG, low: STILLNESS_LIMIT_DEG * 0.5,
        high: STILLNESS_LIMIT_DEG, optimum: 0, value: typeof v === "number" ? Math.min(v, 2 * STILLNESS_LIMIT_DEG) : 0,
        "aria-label": `${sensorLabel(sensor)} movement` })),
      h("td", {}, still(v) ? "Still" : "Moved too much")))));
}

function calNotes(cal) {
  const items = [];
  const warned = (cal.warnings || []).some((w) => /pelvis/i.test(w));
  if (typeof cal.pelvis_tilt_deg === "number" && !warned) items.push(`Pelvis sensor tilt from vertical: ${cal.pelvis_tilt_deg.toFixed(0)}° (the calibration corrects tilt up to 45°).`);
  for (const w of cal.warnings || []) items.push(`Note: ${w}.`);
  return items.length ? h("ul", { class: "plain notes" }, items.map((t) => h("li", {}, t))) : null;
}

async function calibrate(ws, btn) {
  await busy(btn, "Starting…", async () => {
    await api.calibrate(ws.id);
    ws.countdown = performance.now();
    if (ws.engine.state !== "calibrating") {
      ws.engine = { ...ws.engine, state: "calibrating" };
      ws.render();
    }
  }, ws.ctx, "Could not start the calibration");
}
