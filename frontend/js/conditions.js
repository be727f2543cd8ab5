// The condition of a walk (backend core/conditions.py): footwear, walking aid,
// speed instruction and a note. The visit pools walks per condition; the label ("barefoot ·
// self-selected") is the server's (condition_label) and names the group.

import { h, nextId } from "./dom.js";
import { limitsNow } from "./parameters.js";

export const FOOTWEAR = [["barefoot", "Barefoot"], ["shoes", "Shoes"], ["orthosis", "Orthosis"]];
export const AIDS = [["none", "No aid"], ["stick", "Stick"], ["crutches", "Crutches"], ["frame", "Frame"], ["other", "Other aid"]];
export const SPEEDS = [["self-selected", "Self-selected speed"], ["slow", "Slow"], ["fast", "Fast"]];

function choice(what, options, value, prefix) {
  const id = nextId(prefix);
  const sel = h("select", { id, class: `condition-${what}` },
    h("option", { value: "" }, "not given"),
    options.map(([v, label]) => h("option", { value: v, selected: value === v }, label)));
  return [sel, id];
}

/** The condition's fields (`cond`: {footwear, walking_aid, speed, note} or null).
 * `.value()`: the condition as the API takes it, null when nothing is given. */
export function conditionFields(cond, { name = "this walk" } = {}) {
  const c = cond || {};
  const [foot, footId] = choice("footwear", FOOTWEAR, c.footwear, "cond-foot");
  const [aid, aidId] = choice("aid", AIDS, c.walking_aid, "cond-aid");
  const [speed, speedId] = choice("speed", SPEEDS, c.speed, "cond-speed");
  const noteId = nextId("cond-note");
  const note = h("input", { type: "text", id: noteId, class: "condition-note", maxlength: limitsNow().condition_note, value: c.note || "",
    placeholder: "e.g. right AFO" });
  const box = h("fieldset", { class: "condition-fields" },
    h("legend", {}, `Condition of ${name}`),
    h("label", { for: footId }, "Footwear"), foot,
    h("label", { for: aidId }, "Walking aid"), aid,
    h("label", { for: speedId }, "Speed"), speed,
    h("label", { for: noteId }, "Note"), note);
  box.value = () => {
    const out = { footwear: foot.value || null, walking_aid: aid.value || null, speed: speed.value || null,
      note: note.value.trim() || null };
    return Object.values(out).some((v) => v !== null) ? out : null;
  };
  return box;
}
