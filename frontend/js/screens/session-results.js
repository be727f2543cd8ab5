// #/sessions/:id/results[?reference=R&alignment=A]: the session view of the results. The
// accepted cycles of the walks that count (ticked on the session page) pooled: which walks
// and how many cycles, the per-walk breakdown (cycles used and rejected per walk and side),
// the nine curves (mean ± SD over the pooled cycles) against the chosen band, the Table 6
// parameters with their LOW / HIGH flags, the spatio-temporal parameters, GPS and MAP.

import { api } from "../api.js";
import { bandChoice, bandQuery } from "../bands.js";
import { SIDE_LABELS } from "../charts.js";
import { h } from "../dom.js";
import { catalogue } from "../parameters.js";
import { add, breadcrumbs, failPage, heading, linkButton, loading } from "../widgets.js";
import { curvesSection, gpsSection, parameterTable, spatioTable } from "./results.js";

/** The walks a pooled analysis holds and its cycles, in one line (the server's caption:
 * "walks 1, 3, 4; 23 left and 24 right cycles"). */
export function poolWords(pooled) {
  return pooled.caption || "no walk";
}

/** Every condition's pool in one line: "barefoot · self-selected: walks 1, 2; … | orthosis …". */
function poolList(pooled) {
  const pools = (pooled.conditions || []).filter((c) => c.trial_ids.length);
  return pools.length > 1 ? pools.map((c) => `${c.condition}: ${c.caption}`).join(" | ") : poolWords(pooled);
}

export async function viewSessionResults(root, ctx, { sessionId }) {
  ctx.setTitle(`Session ${sessionId} results`);
  add(root, loading("the session's walks (walks not analysed yet are analysed now)"));
  const choice = bandChoice();
  let sess;
  let patient;
  let pooled;
  let cat;
  try {
    [sess, cat] = await Promise.all([api.session(sessionId), catalogue()]);
    patient = await api.patient(sess.patient_id);
  } catch (err) {
    failPage(root, `Session ${sessionId}`, err, "Could not load the session");
    return;
  }
  const crumbs = breadcrumbs([["Patients", "#/patients"], [patient.name, `#/patients/${patient.id}`],
    [`Session ${sessionId}`, `#/sessions/${sessionId}`], ["Results (walks pooled)", null]]);
  try {
    pooled = await api.sessionAnalysis(sessionId, choice);
  } catch (err) {
    failPage(root, `Session ${sessionId}: ${patient.name}`, err, "The session's walks could not be pooled",
      linkButton("Choose the walks on the session page", `#/sessions/${sessionId}`, "btn btn-primary"));
    return;
  }
  const included = (pooled.trials || []).filter((t) => t.included);
  const normative = pooled.normative && pooled.normative.reference ? pooled.normative : null;
  ctx.setTitle(`Session ${sessionId}: ${patient.name}`);
  // the typed summary's shape, as a trial's analysis has it (parameters.js reads it)
  const summary = { sides: pooled.sides || {}, symmetry_index_percent: pooled.symmetry_index_percent };
  const sides = ["right", "left"].filter((sd) => summary.sides && summary.sides[sd]);
  const pdf = linkButton("PDF report (these walks)", api.sessionReportPdfUrl(sessionId, included.map((t) => t.number), choice),
    "btn", { download: `report-session-${sessionId}.pdf`, id: "export-session-pdf" });
  const c3d = linkButton("Mean cycle (C3D)", api.sessionC3dUrl(sessionId, included.map((t) => t.number)),
    "btn", { download: `session-${sessionId}-pooled.c3d`, id: "export-session-c3d",
      title: "The pooled mean cycle per side: Plug-in Gait names, frame k = k % of the cycle" });
  root.replaceChildren();
  add(root, crumbs,
    heading(`Session ${sessionId}: ${patient.name}`, h("div", { class: "head-actions" }, pdf, c3d,
      linkButton("Choose the walks", `#/sessions/${sessionId}`, "btn", { id: "choose-walks" }))),
    h("p", { class: "lead", id: "pool-summary" }, `Pooled: ${poolList(pooled)}.`,
      pooled.selection_is_default ? " (The default: every recorded walk not left out with at least 3 accepted cycles "
        + "on each side and no unresolved sensor swap; per condition.)"
        : " (Chosen on the session page.)"),
    viewSwitch(sessionId, pooled.trials || [], choice),
    breakdownTable(pooled.trials || []));
  if (!included.length || !sides.length) {
    add(root, h("p", { class: "empty", id: "pool-empty" },
      "No walk with accepted cycles counts in this session's report: tick at least one on the session page."));
    return;
  }
  // one block per condition (the main one, most walks, first): walks of different conditions
  // are never averaged; the tables of every condition side by side
  const pools = (pooled.conditions || []).filter((c) => c.trial_ids.length);
  const multi = pools.length > 1;
  if (multi) add(root, conditionsSideBySide(pools, cat));
  const draws = [];
  (multi ? pools : [pooled]).forEach((pool, k) => {
    const norm = pool.normative && pool.normative.reference ? pool.normative : null;
    const sum = { sides: pool.sides || {}, symmetry_index_percent: pool.symmetry_index_percent };
    const sds = ["right", "left"].filter((sd) => sum.sides && sum.sides[sd]);
    const curves = curvesSection(sds, norm, choice, ctx,
      (sd) => `${SIDE_LABELS[sd]}: mean ± SD of ${(pool.n_cycles || {})[sd] ?? "?"} pooled cycles`);
    const block = h("section", { class: multi ? "condition-pool" : "pool", dataset: { condition: pool.condition || "" } },
      multi ? h("h2", { class: "condition-head" }, `Condition: ${pool.condition} — ${pool.caption}`) : null,
      curves.section,
      h("div", { class: "results-tables" },
        h("section", { class: "card", "aria-labelledby": "t6-h" }, h("h2", { id: "t6-h" }, "Discrete parameters (Table 6)"),
          parameterTable(sum, sds, cat, norm)),
        h("section", { class: "card", "aria-labelledby": "st-h" }, h("h2", { id: "st-h" }, "Spatio-temporal parameters"),
          spatioTable(sum, sds, cat))),
      gpsSection(pool.gps || (norm && norm.gps), ctx));
    if (k > 0) suffixIds(block, `-c${k + 1}`); // the first condition keeps the page's ids
    add(root, block);
    draws.push(() => curves.draw(pool.curves || {}));
  });
  for (const draw of draws) await draw();
}

/** Ids (and the labels that point at them) made unique in a repeated block. */
function suffixIds(el, suffix) {
  for (const x of el.querySelectorAll("[id]")) x.id += suffix;
  for (const attr of ["aria-labelledby", "for"]) {
    for (const x of el.querySelectorAll(`[${attr}]`)) x.setAttribute(attr, x.getAttribute(attr) + suffix);
  }
}

/** The main parameters of every condition side by side (as Polygon shows conditions). */
function conditionsSideBySide(pools, cat) {
  const ids = ["KFE1", "KFE2", "KFE3", "HFE1", "HFE3", "AFE2", "AFE3"];
  const label = (id) => { const p = cat && cat.byId && cat.byId[id]; return p ? `${id} ${p.label}` : id; };
  const cell = (pool, sd, id) => {
    const v = pool.parameters && pool.parameters[sd] && pool.parameters[sd][id];
    return h("td", { class: "num" }, v && typeof v.mean === "number" ? `${v.mean.toFixed(1)} (${(v.sd ?? NaN).toFixed(1)})` : "—");
  };
  return h("section", { class: "card", id: "conditions", "aria-labelledby": "conditions-h" },
    h("h2", { id: "conditions-h" }, "Conditions side by side"),
    h("p", { class: "muted" }, "Each condition is pooled on its own (footwear, walking aid, speed): walks of different "
      + "conditions are never averaged. Mean (SD) in degrees over each condition's pooled cycles."),
    h("table", { class: "data", id: "conditions-table" },
      h("thead", {},
        h("tr", {}, h("td", {}), pools.map((p) => h("th", { scope: "colgroup", colspan: "2", class: "condition-col" },
          `${p.condition} (${p.walks.length === 1 ? "walk" : "walks"} ${p.walks.join(", ")})`))),
        h("tr", {}, h("th", { scope: "col" }, "Parameter"),
          pools.flatMap(() => ["right", "left"].map((sd) => h("th", { scope: "col", class: "num" }, SIDE_LABELS[sd]))))),
      h("tbody", {}, ids.map((id) => h("tr", {}, h("th", { scope: "row", title: label(id) }, id),
        pools.flatMap((p) => ["right", "left"].map((sd) => cell(p, sd, id))))))));
}

/** Session view (here) and the per-walk views, the band choice carried along. */
function viewSwitch(sessionId, trials, choice) {
  return h("nav", { class: "view-switch", "aria-label": "Results views" },
    h("span", { class: "muted" }, "Per walk: "),
    trials.filter((t) => t.state !== "recording").map((t) => linkButton(
      `Walk ${t.number}${t.label ? ` (${t.label})` : ""}`, `#/sessions/${sessionId}/trials/${t.trial_id}${bandQuery(choice)}`,
      "btn btn-small", { "aria-label": `Results of walk ${t.number} alone` })));
}

/** Cycles used and rejected per walk and side, whether each walk counts, and why not. */
function breakdownTable(trials) {
  const cell = (t, sd, key) => {
    const c = t.cycles && t.cycles[sd];
    return h("td", { class: "num" }, c && typeof c[key] === "number" ? String(c[key]) : "—");
  };
  const why = (t) => {
    if (t.excluded_from_reports) return `left out of reports${t.excluded_reason ? `: ${t.excluded_reason}` : ""}`;
    if (t.included) return t.differs ? "counts — differs from the other walks" : "counts";
    if (t.state === "recording") return "still recording";
    if (t.problem) return t.problem; // "no samples", "could not be analysed: <why>"
    if (t.default_reason) return `left out: ${t.default_reason}`;
    return "not ticked";
  };
  return h("section", { class: "card", "aria-labelledby": "walks-h" }, h("h2", { id: "walks-h" }, "Walks of this session"),
    h("table", { class: "data", id: "walk-breakdown" },
      h("caption", {}, "Cycles used and rejected per walk and side; only the walks that count are pooled"),
      h("thead", {}, h("tr", {}, ["Walk", "Label", "Condition", "In the report", "Right used", "Right rejected", "Left used",
        "Left rejected", "Rejection reasons"].map((c) => h("th", { scope: "col" }, c)))),
      h("tbody", {}, trials.map((t) => h("tr", { dataset: { trial: String(t.trial_id) }, class: t.included ? "included" : "left-out" },
        h("th", { scope: "row" }, `Walk ${t.number}`),
        h("td", {}, t.label || "—"),
        h("td", {}, t.condition_label || "—"),
        h("td", {}, why(t) + (t.swap_note ? `; ${t.swap_note}` : "")),
        cell(t, "right", "used"), cell(t, "right", "rejected"), cell(t, "left", "used"), cell(t, "left", "rejected"),
        h("td", {}, reasonsText(t.rejection_reasons)))))));
}

/** {side: {reason: count}} -> "Right: turn (2); Left: no toe off detected (1)" */
function reasonsText(reasons) {
  const parts = ["right", "left"].filter((sd) => reasons && reasons[sd] && Object.keys(reasons[sd]).length)
    .map((sd) => `${SIDE_LABELS[sd]}: ${Object.entries(reasons[sd]).map(([r, n]) => `${r} (${n})`).join(", ")}`);
  return parts.length ? parts.join("; ") : "—";
}
