// The calibration step of the session workspace `ws` (see session.js): the sensor checklist,
// the 5 s countdown, the stillness of each sensor, accept or reject with a reason (the
// reasons are kept in the tab's sessionStorage), a refused calibration and Try again.

import { api } from "../api.js";
import { h, nextId, replace, text } from "../dom.js";
import { STILLNESS_LIMIT_DEG } from "../format.js";
import { sensorLabel, sensorProblem } from "../live.js";
import { add, busy, button } from "../widgets.js";

const CALIBRATION_S = 5;
const REJECT_REASONS = ["The patient moved", "A sensor was loose or slipped", "The posture was not upright",
  "Wrong sensor on a segment"];

function rejectionsKey(id) {
  return `gaitdash.rejections.${id}`;
}

/** The rejections given earlier in this session (in this browser tab). */
export function loadRejections(sessionId) {
  try {
    return JSON.parse(sessionStorage.getItem(rejectionsKey(sessionId)) || "[]");
  } catch {
    return [];
  }
}

/** Every 100 ms while the countdown is on screen: the seconds left and the progress bar. */
export function showCountdown(ws) {
  if (ws.countdownEl && ws.countdown !== null) {
    const left = CALIBRATION_S - (performance.now() - ws.countdown) / 1000;
    text(ws.countdownEl, left > 0 ? String(Math.ceil(left)) : "…");
    if (ws.countdownBar) ws.countdownBar.value = Math.min(CALIBRATION_S, CALIBRATION_S - Math.max(0, left));
    if (ws.countdownText) text(ws.countdownText, left > 0 ? `Hold still: ${left.toFixed(1)} s left` : "Checking the calibration…");
  }
}

export function renderCalibration(ws) {
  ws.disposeChart();
  ws.countdownEl = null;
  const st = ws.engine.state;
  const cal = ws.engine.calibration;
  const box = h("section", { class: "card calibration", "aria-labelledby": "cal-h" }, h("h2", { id: "cal-h" }, "Standing calibration"));
  const history = ws.rejections.length ? h("div", { class: "rejections" }, h("h3", {}, "Rejected earlier in this session"),
    h("ul", { class: "plain" }, ws.rejections.map((r) => h("li", {}, `${r.at}: ${r.reason}`)))) : null;
  if (st === "calibrating" || st === "calibration_check") {
    if (ws.countdown === null) ws.countdown = performance.now();
    ws.countdownEl = h("div", { class: "countdown", "aria-hidden": "true" }, "5");
    ws.countdownBar = h("progress", { max: CALIBRATION_S, value: 0, class: "countdown-bar", "aria-label": "Calibration progress" });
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
  if (st === "calibrated" && cal && cal.accepted && !ws.accepted) {
    const reasonName = nextId("reason");
    const other = h("input", { type: "text", id: `${reasonName}-other`, maxlength: 200, "aria-label": "Other reason" });
    const reasons = h("fieldset", { class: "reasons" }, h("legend", {}, "Reject: why?"),
      [...REJECT_REASONS, "Other"].map((r, i) => {
        const rid = `${reasonName}-${i}`;
        return h("div", { class: "radio-line" }, h("input", { type: "radio", name: reasonName, id: rid, value: r, checked: i === 0 }),
          h("label", { for: rid }, r), r === "Other" ? other : null);
      }));
    add(box, h("p", { class: "verdict ok" }, "The sensors were still enough. Accept this calibration, or reject it and try again."),
      spreadTable(cal.spread_deg), calNotes(cal),
      h("div", { class: "actions" },
        button("Accept calibration", () => {
          ws.accepted = true;
          ws.step = 2;
          ws.render();
        }, "btn btn-primary", { id: "accept-calibration" })),
      h("details", { class: "reject-box" }, h("summary", {}, "Reject and try again"), reasons,
        button("Reject and calibrate again", (ev) => {
          const picked = reasons.querySelector("input[type=radio]:checked");
          let reason = picked ? picked.value : "Other";
          if (reason === "Other") reason = other.value.trim() || "Other (no reason given)";
          ws.rejections.push({ at: new Date().toLocaleTimeString(), reason });
          try {
            sessionStorage.setItem(rejectionsKey(ws.id), JSON.stringify(ws.rejections));
          } catch { /* kept in this page only */ }
          calibrate(ws, ev.currentTarget);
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
        h("li", {}, "Start the calibration and keep still for the 5 seconds of the countdown.")),
      sensorChecklist(ws.sensors),
      h("div", { class: "actions" }, startBtn(cal && cal.accepted ? "Calibrate again (5 s)" : "Start calibration (5 s)"),
        cal && cal.accepted && ["calibrated", "stopped"].includes(st)
          ? button("Keep the current calibration", () => { ws.accepted = true; ws.step = 2; ws.render(); }, "btn") : null),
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
    h("caption", {}, `Stillness per sensor: movement during the 5 s (RMS, limit ${STILLNESS_LIMIT_DEG.toFixed(1)}°)`),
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
    ws.accepted = false;
    if (ws.engine.state !== "calibrating") {
      ws.engine = { ...ws.engine, state: "calibrating" };
      ws.render();
    }
  }, ws.ctx, "Could not start the calibration");
}
