// The normal band a page compares with: the clinician's choice of reference population and
// alignment (kept in the page's address, so a reload or a shared link keeps it), the chooser
// that sets it, the caption printed next to every band (population, n, ages, speed: the
// server's `reference.caption`), and the LOW / HIGH flags of the Table 6 parameters against
// the ranges the server derives from that band (GET /api/trials/{id}/normative `table6`).

import { h, nextId } from "./dom.js";
import { num } from "./format.js";

/** Words for every reference and condition the server may offer (`choices`); one it adds
 * later is shown by its code. Adults first: Schreiber 2019 referenced to standing is the
 * adults' default, Schwartz 2008 at free speed the children's. */
const REFERENCE_WORDS = {
  schreiber2019: ["Adults", "Schreiber 2019, adults 21–63 y", {
    comfortable: "comfortable speed, referenced to standing (as the sensors are)",
    fast: "fast speed, referenced to standing (as the sensors are)",
    comfortable_imu: "comfortable speed, as standing-calibrated sensors would report it (emulated)",
    fast_imu: "fast speed, as standing-calibrated sensors would report it (emulated)",
    comfortable_absolute: "comfortable speed, absolute (optical)",
    fast_absolute: "fast speed, absolute (optical)",
  }],
  fukuchi2018: ["Adults", "Fukuchi 2018", {
    young: "young adults 21–37 y, absolute (optical)",
    older: "older adults 50–84 y, absolute (optical)",
  }],
  schwartz2008: ["Children", "Schwartz 2008, children 4–17 y", {
    very_slow: "very slow speed", slow: "slow speed", free: "free speed", fast: "fast speed", very_fast: "very fast speed",
  }],
  pinzone2014: ["Children", "Pinzone 2014, children 4.5–18 y", { pooled: "free speed, both centres" }],
};

export const ALIGNMENT_WORDS = {
  published: "as published",
  offset: "shifted to the patient's mean (compare shapes only)",
};

/** {reference, alignment} from a hash's query (`#/…?reference=schreiber2019:fast&alignment=offset`);
 * reference null = the default for the patient's age. */
export function bandChoice(hash = location.hash) {
  const i = hash.indexOf("?");
  const params = new URLSearchParams(i >= 0 ? hash.slice(i + 1) : "");
  const alignment = params.get("alignment");
  return {
    reference: params.get("reference") || null,
    alignment: alignment && ALIGNMENT_WORDS[alignment] ? alignment : "published",
  };
}

/** "?reference=…&alignment=…" for a choice ("" for the defaults). */
export function bandQuery(choice) {
  const params = new URLSearchParams();
  if (choice && choice.reference) params.set("reference", choice.reference);
  if (choice && choice.alignment && choice.alignment !== "published") params.set("alignment", choice.alignment);
  const q = params.toString();
  return q ? `?${q}` : "";
}

/** [[group, [[value, words]...]]...] from the server's choices ("ref[:a|b] | ref2[:c]"). */
export function referenceOptions(choices) {
  const groups = new Map();
  for (const item of String(choices || "").split(" | ")) {
    const m = /^([a-z0-9_]+)(?:\[:(.*)\])?$/.exec(item.trim());
    if (!m) continue;
    const [group, title, conds] = REFERENCE_WORDS[m[1]] || ["Other", m[1], {}];
    if (!groups.has(group)) groups.set(group, []);
    for (const cond of (m[2] || "").split("|").filter(Boolean)) {
      groups.get(group).push([`${m[1]}:${cond}`, `${title}: ${conds[cond] || cond.replaceAll("_", " ")}`]);
    }
  }
  return [...groups.entries()];
}

/**
 * The band chooser: reference population and alignment, and the caption of the band shown.
 * normative: the server's answer for the current choice; onChoose(choice) is called with
 * the new {reference, alignment} (the page puts it in its address and redraws).
 */
export function bandChooser(normative, choice, onChoose) {
  const ref = normative.reference;
  const refId = nextId("band-ref");
  const alId = nextId("band-align");
  const current = `${ref.id}:${ref.condition}`;
  const refSel = h("select", { id: refId, name: "reference" },
    h("option", { value: "", selected: !choice.reference },
      choice.reference ? "Default for the patient's age" : `Default for the patient's age: ${ref.label}`),
    referenceOptions(normative.choices).map(([group, opts]) => h("optgroup", { label: group },
      opts.map(([value, words]) => h("option", { value, selected: Boolean(choice.reference) && value === current }, words)))));
  const alSel = h("select", { id: alId, name: "alignment" },
    Object.entries(ALIGNMENT_WORDS).map(([value, words]) => h("option", { value, selected: value === choice.alignment }, words)));
  const pick = () => onChoose({ reference: refSel.value || null, alignment: alSel.value });
  refSel.addEventListener("change", pick);
  alSel.addEventListener("change", pick);
  return h("form", { class: "band-chooser card", id: "band-chooser", novalidate: true, onsubmit: (ev) => ev.preventDefault() },
    h("div", { class: "band-fields" },
      h("label", { for: refId }, "Normal band (reference population)", refSel),
      h("label", { for: alId }, "Band position", alSel)),
    h("p", { class: "band-caption", id: "band-caption" }, bandCaption(normative)),
    (ref.warnings || []).map((w) => h("p", { class: "band-warning" }, w)));
}

/** The line next to every band: population, n, ages, speed and zero (the server's caption),
 * with the offset-aligned display named. */
export function bandCaption(normative) {
  const ref = normative.reference;
  const shifted = normative.alignment === "offset" ? "; OFFSET-ALIGNED for display (each band shifted to the patient's mean)" : "";
  return `Grey band: mean ± 1 SD of ${ref.caption || `${ref.label}, ${ref.population}`}${shifted}.`;
}

/** 'LOW' below the range, 'HIGH' above it, '' inside or when anything is missing
 * (the server's normative.flag). */
export function flagOf(value, range) {
  if (typeof value !== "number" || !Number.isFinite(value) || !range) return "";
  if (typeof range.low !== "number" || typeof range.high !== "number") return "";
  return value < range.low ? "LOW" : value > range.high ? "HIGH" : "";
}

/** "52.1 to 63.4°": a Table 6 normal range. */
export function rangeText(range, digits = 1, unit = "°") {
  return range ? `${num(range.low, digits)} to ${num(range.high, digits)}${unit}` : "—";
}

/** The flag of one value as a badge that says what it was compared with (its tooltip, and
 * for screen readers the same words beside it), or null inside the range. */
export function flagBadge(value, range, caption, digits = 1) {
  const f = flagOf(value, range);
  if (!f) return null;
  const words = `${f === "LOW" ? "below" : "above"} the normal range ${rangeText(range, digits)} (${caption})`;
  return [h("span", { class: `flag flag-${f.toLowerCase()}`, title: words, "aria-hidden": "true" }, f),
    h("span", { class: "visually-hidden" }, `${f}: ${words}`)];
}
