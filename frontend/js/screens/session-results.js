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
    h("p", { class: "lead", id: "pool-summary" }, `Pooled: ${poolWords(pooled)}.`,
      pooled.selection_is_default ? " (The default: every recorded walk with accepted cycles that was not left out.)"
        : " (Chosen on the session page.)"),
    viewSwitch(sessionId, pooled.trials || [], choice),
    breakdownTable(pooled.trials || []));
  if (!included.length || !sides.length) {
    add(root, h("p", { class: "empty", id: "pool-empty" },
      "No walk with accepted cycles counts in this session's report: tick at least one on the session page."));
    return;
  }
  const curves = curvesSection(sides, normative, choice, ctx,
    (sd) => `${SIDE_LABELS[sd]}: mean ± SD of ${(pooled.n_cycles || {})[sd] ?? "?"} pooled cycles`);
  add(root, curves.section,
    h("div", { class: "results-tables" },
      h("section", { class: "card", "aria-labelledby": "t6-h" }, h("h2", { id: "t6-h" }, "Discrete parameters (Table 6)"),
        parameterTable(summary, sides, cat, normative)),
      h("section", { class: "card", "aria-labelledby": "st-h" }, h("h2", { id: "st-h" }, "Spatio-temporal parameters"),
        spatioTable(summary, sides, cat))),
    gpsSection(pooled.gps || (normative && normative.gps), ctx));
  await curves.draw(pooled.curves || {});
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
    if (t.included) return "counts";
    if (t.state === "recording") return "still recording";
    if (t.problem) return t.problem; // "no samples", "could not be analysed: <why>"
    return "not ticked";
  };
  return h("section", { class: "card", "aria-labelledby": "walks-h" }, h("h2", { id: "walks-h" }, "Walks of this session"),
    h("table", { class: "data", id: "walk-breakdown" },
      h("caption", {}, "Cycles used and rejected per walk and side; only the walks that count are pooled"),
      h("thead", {}, h("tr", {}, ["Walk", "Label", "In the report", "Right used", "Right rejected", "Left used",
        "Left rejected", "Rejection reasons"].map((c) => h("th", { scope: "col" }, c)))),
      h("tbody", {}, trials.map((t) => h("tr", { dataset: { trial: String(t.trial_id) }, class: t.included ? "included" : "left-out" },
        h("th", { scope: "row" }, `Walk ${t.number}`),
        h("td", {}, t.label || "—"),
        h("td", {}, why(t)),
        cell(t, "right", "used"), cell(t, "right", "rejected"), cell(t, "left", "used"), cell(t, "left", "rejected"),
        h("td", {}, reasonsText(t.rejection_reasons)))))));
}

/** {side: {reason: count}} -> "Right: turn (2); Left: no toe off detected (1)" */
function reasonsText(reasons) {
  const parts = ["right", "left"].filter((sd) => reasons && reasons[sd] && Object.keys(reasons[sd]).length)
    .map((sd) => `${SIDE_LABELS[sd]}: ${Object.entries(reasons[sd]).map(([r, n]) => `${r} (${n})`).join(", ")}`);
  return parts.length ? parts.join("; ") : "—";
}
