// The trial's time line (results page): per leg its heel strikes and toe offs, its candidate
// cycles coloured by what became of them (accepted, a turn, left out by the clinician,
// rejected for another reason), and the turns as shaded spans. Clicking a cycle that is the
// clinician's choice (accepted, a turn, or left out) toggles it and recomputes the results
// with the same call as the "Cycles that count" form (POST /api/trials/{id}/cycles).
// Drawn as SVG: every cycle is an element with its own title, focusable and keyboard-usable.

import { api } from "./api.js";
import { SIDE_COLORS, SIDE_LABELS } from "./charts.js";
import { h, s } from "./dom.js";
import { num } from "./format.js";

export const TURN_REASON = "turn";
export const CLINICIAN_REASON = "excluded by the clinician";
export const TIMELINE_COLORS = {
  turn: "#d99a00", clinician: "#9aa0a6", rejected: "#c62828", turnSpan: "rgba(217,154,0,0.16)",
};

const W = 1000;
const LEFT = 60;
const RIGHT = 12;
const ROW_H = 46;
const TOP = 22;

/** What a cycle is, for its colour and whether a click may change it. */
export function cycleKind(c) {
  if (c.accepted) return "accepted";
  if (c.reason === TURN_REASON) return "turn";
  if (c.reason === CLINICIAN_REASON) return "clinician";
  return "rejected";
}

/** The keep flags of every side with one cycle flipped (physiological rejections stay true:
 * the server leaves them out whatever the flag, as the form does with its disabled boxes). */
export function keepWithToggle(analysis, sides, side, index) {
  const keep = {};
  for (const sd of sides) {
    keep[sd] = (analysis.sides[sd].cycle_list || []).map((c) => {
      const kind = cycleKind(c);
      return kind === "rejected" ? true : kind === "accepted";
    });
  }
  keep[side][index] = !keep[side][index];
  return keep;
}

/** The time line as a <figure>; ``onChosen`` runs after a successful toggle. */
export function timeline(analysis, sides, trialId, ctx, onChosen) {
  const cycles = sides.flatMap((sd) => analysis.sides[sd].cycle_list || []);
  const turns = analysis.turns || [];
  const times = [
    ...cycles.flatMap((c) => [c.start, c.end]),
    ...turns.flatMap((t) => [t.start_s, t.end_s]),
    ...sides.flatMap((sd) => [...(analysis.sides[sd].heel_strike_times_s || []), ...(analysis.sides[sd].toe_off_times_s || [])]),
  ].filter((x) => typeof x === "number");
  const status = h("p", { class: "muted", id: "timeline-status", role: "status" });
  if (!times.length) {
    return h("figure", { class: "timeline", id: "timeline" },
      h("p", { class: "muted" }, "No steps or turns were found in this trial."));
  }
  const t0 = Math.floor(Math.min(...times));
  const t1 = Math.ceil(Math.max(...times));
  const span = Math.max(t1 - t0, 1);
  const x = (t) => LEFT + ((t - t0) / span) * (W - LEFT - RIGHT);
  const height = TOP + sides.length * ROW_H + 26;
  const svg = s("svg", { viewBox: `0 0 ${W} ${height}`, class: "timeline-svg", role: "group",
    "aria-label": "Time line of the trial: steps, cycles and turns" });

  // turns: shaded spans over every row, the angle above
  for (const [i, t] of turns.entries()) {
    const a = x(t.start_s);
    const b = x(t.end_s);
    const label = `Turn ${i + 1}: ${num(t.start_s, 1)}–${num(t.end_s, 1)} s, ${num(Math.abs(t.angle_deg), 0)}° ${t.angle_deg >= 0 ? "left" : "right"}`;
    svg.append(s("rect", { x: a, y: TOP - 6, width: Math.max(b - a, 1), height: sides.length * ROW_H + 6,
      fill: TIMELINE_COLORS.turnSpan, class: "turn-span", "data-index": i },
    s("title", {}, label)));
    svg.append(s("text", { x: (a + b) / 2, y: TOP - 9, "text-anchor": "middle", class: "turn-label" },
      `${t.angle_deg >= 0 ? "↶" : "↷"} ${num(Math.abs(t.angle_deg), 0)}°`));
  }

  for (const [row, side] of sides.entries()) {
    const y = TOP + row * ROW_H;
    const sd = analysis.sides[side];
    svg.append(s("text", { x: 4, y: y + 22, class: "row-label" }, SIDE_LABELS[side]));
    // cycles
    for (const [i, c] of (sd.cycle_list || []).entries()) {
      if (typeof c.start !== "number" || typeof c.end !== "number") continue;
      const kind = cycleKind(c);
      const choosable = kind !== "rejected";
      const fill = kind === "accepted" ? SIDE_COLORS[side] : TIMELINE_COLORS[kind];
      const what = kind === "accepted" ? "counts" : `rejected: ${c.reason}`;
      const hint = choosable ? (kind === "accepted" ? " (click to leave it out)" : " (click to keep it)") : "";
      const rect = s("rect", {
        x: x(c.start) + 1, y: y + 8, width: Math.max(x(c.end) - x(c.start) - 2, 1), height: 16, rx: 3,
        fill, "fill-opacity": kind === "accepted" ? 0.75 : 0.9,
        class: `cycle cycle-${kind}${choosable ? " choosable" : ""}`,
        "data-side": side, "data-index": i, "data-kind": kind, "data-reason": c.reason || "",
        ...(choosable ? { tabindex: 0, role: "button" } : {}),
        "aria-label": `${SIDE_LABELS[side]} cycle ${i + 1}: ${num(c.start, 2)}–${num(c.end, 2)} s, ${what}${hint}`,
      }, s("title", {}, `${SIDE_LABELS[side]} cycle ${i + 1}: ${num(c.start, 2)}–${num(c.end, 2)} s, ${what}${hint}`));
      if (choosable) {
        const toggle = async () => {
          if (svg.getAttribute("aria-busy") === "true") return;
          svg.setAttribute("aria-busy", "true");
          status.textContent = "Recomputing…";
          try {
            await api.chooseCycles(trialId, keepWithToggle(analysis, sides, side, i));
            status.textContent = "";
            onChosen();
          } catch (err) {
            status.textContent = "";
            ctx.notify(`Could not recompute the results: ${err.message || err}`);
          } finally {
            svg.removeAttribute("aria-busy");
          }
        };
        rect.addEventListener("click", toggle);
        rect.addEventListener("keydown", (ev) => {
          if (ev.key === "Enter" || ev.key === " ") { ev.preventDefault(); toggle(); }
        });
      }
      svg.append(rect);
    }
    // events: heel strikes ▼ above the bar, toe offs ▲ below it
    for (const t of sd.heel_strike_times_s || []) {
      const cx = x(t);
      svg.append(s("path", { d: `M${cx - 4},${y + 1} L${cx + 4},${y + 1} L${cx},${y + 7} Z`, fill: SIDE_COLORS[side], class: "ev-hs" },
        s("title", {}, `${SIDE_LABELS[side]} heel strike ${num(t, 2)} s`)));
    }
    for (const t of sd.toe_off_times_s || []) {
      const cx = x(t);
      svg.append(s("path", { d: `M${cx - 4},${y + 31} L${cx + 4},${y + 31} L${cx},${y + 25} Z`, fill: "none",
        stroke: SIDE_COLORS[side], "stroke-width": 1.5, class: "ev-to" },
      s("title", {}, `${SIDE_LABELS[side]} toe off ${num(t, 2)} s`)));
    }
  }
  // time axis
  const axisY = TOP + sides.length * ROW_H;
  svg.append(s("line", { x1: LEFT, x2: W - RIGHT, y1: axisY, y2: axisY, stroke: "#888" }));
  const step = [1, 2, 5, 10, 20, 30, 60, 120, 300].find((d) => span / d <= 12) || 600;
  for (let t = Math.ceil(t0 / step) * step; t <= t1; t += step) {
    svg.append(s("line", { x1: x(t), x2: x(t), y1: axisY, y2: axisY + 4, stroke: "#888" }));
    svg.append(s("text", { x: x(t), y: axisY + 16, "text-anchor": "middle", class: "tick" }, `${t} s`));
  }

  const key = (color, label, extra = {}) => h("span", { class: "legend-item" },
    h("span", { class: "swatch", style: `background:${color}`, ...extra }), label);
  const legend = h("p", { class: "timeline-legend" },
    sides.map((sd) => key(SIDE_COLORS[sd], `${SIDE_LABELS[sd]}: counts`)),
    key(TIMELINE_COLORS.turn, "rejected: turn"),
    key(TIMELINE_COLORS.clinician, "left out by the clinician"),
    key(TIMELINE_COLORS.rejected, "rejected (stride time, toe off, pause…)"),
    key(TIMELINE_COLORS.turnSpan, "turn"),
    h("span", { class: "legend-item" }, "▼ heel strike · △ toe off"));
  return h("figure", { class: "timeline", id: "timeline" }, legend, svg,
    h("figcaption", { class: "muted" }, `${turns.length} turn${turns.length === 1 ? "" : "s"}. `
      + "Click a cycle to leave it out or take it back in (turns are the clinician's choice; other rejections are not)."),
    status);
}
