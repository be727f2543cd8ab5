// The simulator's walk, chosen per walk on the record step: gait, walking
// speed, turns and a sensor swap, sent as `simulation` with Start trial
// (POST /api/sessions/{id}/trials). Only for simulator sessions: a clinic trains, and a demo
// shows every feature (a stiff knee, turns, the swapped-sensor warning), without the API.

import { h } from "../dom.js";
import { field } from "../widgets.js";

const PRESETS = [["normal", "Normal"], ["stiff_knee", "Stiff right knee"], ["crouch", "Crouch gait"]];
const SWAPS = [
  ["none", "None"],
  ["thighs", "Thighs, left ↔ right"],
  ["shanks", "Shanks, left ↔ right"],
  ["feet", "Feet, left ↔ right"],
];

/**
 * The controls, starting from the session's device options (`device`: the session's
 * `device`, e.g. {driver: "simulator", preset: "crouch"}). Returns {el, value(), error(),
 * setDisabled(bool)}: `value()` is the request's `simulation` object; `error()` a sentence
 * when a value cannot be sent (null when all is well).
 */
export function simulationControls(device = {}) {
  const preset = field({ name: "sim-preset", label: "Gait", options: PRESETS, attrs: { "data-sim": "preset" } });
  if (PRESETS.some(([v]) => v === device.preset)) preset.input.value = device.preset;
  const speed = field({
    name: "sim-speed", label: "Walking speed (m/s)", type: "number",
    hint: "0.1 to 3; empty: the gait's own (about 1.2 for normal)",
    attrs: { min: 0.1, max: 3, step: 0.1, inputmode: "decimal", "data-sim": "speed" },
  });
  if (typeof device.walking_speed_m_s === "number") speed.input.value = String(device.walking_speed_m_s);
  const turnsId = "sim-turns";
  const turns = h("input", { type: "checkbox", id: turnsId, name: "sim-turns", "data-sim": "turns" });
  const swap = field({ name: "sim-swap", label: "Sensor swap", options: SWAPS, attrs: { "data-sim": "swap" } });
  const el = h("fieldset", { class: "simulation", id: "simulation" },
    h("legend", {}, "Simulated walk (this walk only)"),
    h("div", { class: "form-grid" }, preset.wrap, speed.wrap,
      h("div", { class: "field field-check" }, h("label", { for: turnsId }, turns, " Turns: 180° after every 5 s of walking")),
      swap.wrap));
  const readSpeed = () => {
    const raw = speed.input.value.trim();
    if (!raw) return null;
    const v = Number(raw);
    return Number.isFinite(v) ? v : NaN;
  };
  return {
    el,
    value() {
      const out = { preset: preset.input.value, turns: turns.checked, swap: swap.input.value };
      const v = readSpeed();
      if (v !== null) out.walking_speed_m_s = v;
      return out;
    },
    error() {
      const v = readSpeed();
      if (v !== null && !(v >= 0.1 && v <= 3)) return "the walking speed must be between 0.1 and 3 m/s (or empty)";
      return null;
    },
    setDisabled(disabled) {
      for (const input of [preset.input, speed.input, turns, swap.input]) input.disabled = disabled;
    },
  };
}
