// #/sessions/:id/trials/:trialId: a trial's results. Gait-cycle curves over the normal band,
// Table 6 and spatio-temporal parameters, rejected cycles, the cycles that count (untick and
// recompute), the calibration, and the exports (CSV, ZIP, PDF).

import { api } from "../api.js";
import { bandChoice, bandChooser, bandQuery, flagBadge, rangeText } from "../bands.js";
import { drawCycleCurves, drawMap, gvsLabel, SIDE_COLORS, SIDE_LABELS } from "../charts.js";
import { h, nextId, replace, text } from "../dom.js";
import { timeline, TURN_REASON } from "../timeline.js";
import {
  fmtDateTime, largestSpread, meanSd, num, STILLNESS_LIMIT_DEG, recordedText, trialDuration, trialIdText, trialName,
} from "../format.js";
import { catalogue, value } from "../parameters.js";
import {
  add, analyseAgainButton, breadcrumbs, busy, errorBox, failPage, heading, legendSwatch, linkButton, loading,
} from "../widgets.js";

export async function viewResults(root, ctx, { sessionId, trialId }) {
  ctx.setTitle("Walk results");
  add(root, loading("the results (the first time, the trial is analysed now)"));
  let sess;
  let patient;
  let analysis;
  let analysisError = null;
  let cat;
  try {
    [sess, cat] = await Promise.all([api.session(sessionId), catalogue()]);
    patient = await api.patient(sess.patient_id);
  } catch (err) {
    failPage(root, `Trial ${trialId}`, err, "Could not load the trial");
    return;
  }
  const choice = bandChoice();
  // normal bands are optional: without them (e.g. no normative data) the curves still show
  let normative = null;
  try {
    analysis = await api.analysis(trialId);
    normative = await api.normative(trialId, choice).catch(() => null); // after: it scores the stored curves
  } catch (err) {
    analysisError = err;
  }
  const trial = sess.trials.find((t) => String(t.id) === String(trialId)) || { id: trialId };
  const title = trialName(trial);
  ctx.setTitle(`${title}: ${patient.name}`);
  const csv = linkButton("Download recording (CSV)", api.recordingCsvUrl(trialId), "btn",
    { download: `trial-${trialId}.csv`, id: "export-csv" });
  const zip = linkButton("Trial data (ZIP)", api.exportZipUrl(trialId), "btn", { download: `trial-${trialId}.zip`, id: "export-zip",
    title: "Angles, events, cycles, curves and parameters as CSV, and OpenSim .mot/.sto files" });
  const c3d = linkButton("Angles and events (C3D)", api.exportC3dUrl(trialId), "btn", { download: `trial-${trialId}.c3d`, id: "export-c3d",
    title: "Plug-in Gait angle points (LHipAngles ... RAnkleAngles) and Foot Strike / Foot Off events" });
  const pdf = linkButton("PDF report", api.reportPdfUrl(sessionId, trialId, choice), "btn",
    { download: `report-trial-${trialId}.pdf`, id: "export-pdf" });
  const exports = h("div", { class: "head-actions" }, csv, zip, c3d, pdf,
    linkButton("Session view (walks pooled)", `#/sessions/${sessionId}/results${bandQuery(choice)}`, "btn", { id: "to-session-view" }),
    sess.live ? linkButton("Back to the live session", `#/sessions/${sessionId}`, "btn btn-primary", { id: "back-to-session" }) : null);
  replace(root,
    breadcrumbs([["Patients", "#/patients"], [patient.name, `#/patients/${patient.id}`], [`Session ${sessionId}`, `#/sessions/${sessionId}`], [title, null]]),
    heading(`${title}: ${patient.name}`, exports),
    h("p", { class: "lead" }, `${trial.imported ? `R${recordedText(trial).slice(1)}` : `Recorded ${fmtDateTime(trial.started_at)}`} · ${trialDuration(trial)} · ${trial.n_samples || 0} samples `,
      h("span", { class: "small muted", id: "trial-id" }, `(${trialIdText(trialId)})`)));
  if (analysisError) {
    add(root, errorBox(analysisError, "This walk could not be analysed"),
      h("p", {}, "The recording is kept: you can still download it above. ",
        analyseAgainButton(trialId, ctx, () => ctx.navigate(location.hash))));
    return;
  }
  add(root, recordingNotes(analysis), swapWarning(analysis, trialId, ctx));
  const sides = ["right", "left"].filter((sd) => analysis.sides && analysis.sides[sd]);
  const curves = curvesSection(sides, normative, choice, ctx,
    (sd) => `${SIDE_LABELS[sd]}: mean ± SD of ${analysis.sides[sd].cycles} cycles`);
  // speed and stride length against the population of the patient's age (when the feet had raw signals)
  const stNormals = h("div", { id: "st-normals" },
    normative ? spatioNormals(analysis, sides, cat, normative.spatiotemporal || {}) : null);
  add(root, curves.section,
    // --- time line (js/timeline.js): events, cycles, turns; click a cycle to toggle it ---
    h("section", { "aria-labelledby": "timeline-h" }, h("h2", { id: "timeline-h" }, "Time line"),
      timeline(analysis, sides, trialId, ctx, () => ctx.navigate(location.hash))),
    h("div", { class: "results-tables" },
      h("section", { class: "card", "aria-labelledby": "t6-h" }, h("h2", { id: "t6-h" }, "Discrete parameters (Table 6)"),
        parameterTable(analysis, sides, cat, normative)),
      h("section", { class: "card", "aria-labelledby": "st-h" }, h("h2", { id: "st-h" }, "Spatio-temporal parameters"),
        spatioTable(analysis, sides, cat), stNormals),
      h("section", { class: "card", "aria-labelledby": "rej-h" }, h("h2", { id: "rej-h" }, "Rejected cycles"),
        rejectionsTable(analysis, sides)),
      h("section", { class: "card wide", "aria-labelledby": "cyc-h" }, h("h2", { id: "cyc-h" }, "Cycles that count"),
        cycleChoice(analysis, sides, trialId, ctx)),
      h("section", { class: "card", "aria-labelledby": "calr-h" }, h("h2", { id: "calr-h" }, "Calibration"),
        calibrationSummary(analysis.calibration, analysis.calibration_record))),
    gpsSection(normative && normative.gps, ctx));
  await curves.draw(analysis.curves || {});
}

/**
 * The band chooser and the nine gait-cycle charts against the chosen band: {section,
 * draw(curves)}. legendText(side) words each side's legend entry.
 */
export function curvesSection(sides, normative, choice, ctx, legendText) {
  const curvesBox = h("div", { class: "cycle-charts", id: "cycle-charts" }, loading("the curves"));
  const legend = h("p", { class: "legend" }, sides.map((side) => legendSwatch(SIDE_COLORS[side], legendText(side))),
    h("span", { class: "legend-item" }, h("span", { class: "dash-swatch", "aria-hidden": "true" }), "toe off: stance | swing"),
    normative ? legendSwatch("rgba(120,120,120,0.35)", "normal range") : null);
  const chooser = normative
    ? bandChooser(normative, choice, (next) => ctx.navigate(`${location.hash.split("?")[0]}${bandQuery(next)}`))
    : h("p", { class: "muted", id: "band-caption" }, "No normal band is available for this patient: the curves are shown alone.");
  const section = h("section", { "aria-labelledby": "curves-h" }, h("h2", { id: "curves-h" }, "Joint angles over the gait cycle"),
    h("p", { class: "muted" }, "0 % and 100 % are heel strikes of the same foot; the dashed line is toe off (stance before it, swing after)."),
    chooser, legend, curvesBox);
  const draw = async (curves) => {
    try {
      ctx.onLeave(await drawCycleCurves(curvesBox, curves, normative));
    } catch (err) {
      replace(curvesBox, errorBox(err, "Curves unavailable"));
    }
  };
  return { section, draw };
}

/** The Gait Profile Score table and the Movement Analysis Profile chart (or null). */
export function gpsSection(gps, ctx) {
  if (!gps || typeof gps.overall !== "number") return null;
  const sides = ["right", "left"].filter((sd) => gps.gvs && gps.gvs[sd]);
  const loo = gps.reference && gps.reference.loo;
  const stat = (st) => (st ? `${num(st.mean, 1)} ± ${num(st.sd, 1)}` : "—");
  const table = h("table", { class: "data", id: "gps-table" },
    h("caption", {}, `Degrees. Against ${gps.reference ? gps.reference.caption : "the band shown"}; lower is closer to normal.`),
    h("thead", {}, h("tr", {}, h("th", { scope: "col" }, ""),
      gps.variables.map((v) => h("th", { scope: "col", class: "num" }, gvsLabel(v))), h("th", { scope: "col", class: "num" }, "GPS"))),
    h("tbody", {}, sides.map((sd) => h("tr", {}, h("th", { scope: "row" }, SIDE_LABELS[sd]),
      gps.variables.map((v) => h("td", { class: "num" }, num(gps.gvs[sd][v], 1))), h("td", { class: "num" }, num(gps.gps[sd], 1)))),
    loo ? h("tr", { class: "reference-row" }, h("th", { scope: "row" }, "Reference subjects (leave-one-out), mean ± SD"),
      gps.variables.map((v) => h("td", { class: "num" }, stat(loo.gvs[v]))), h("td", { class: "num" }, stat(loo.gps_side))) : null));
  const mapBox = h("div", { class: "map-chart", id: "map-chart", role: "img",
    "aria-label": "Movement Analysis Profile: Gait Variable Scores per variable and side, the reference subjects' range as grey boxes" },
  loading("the Movement Analysis Profile"));
  const section = h("section", { class: "card", id: "gps-section", "aria-labelledby": "gps-h" },
    h("h2", { id: "gps-h" }, "Gait Profile Score and Movement Analysis Profile"),
    h("p", { id: "gps-overall" }, h("strong", {}, `GPS overall ${num(gps.overall, 1)}°`),
      loo ? ` (reference subjects' own: ${stat(loo.gps)}°, n = ${loo.gps.n})` : ""),
    table,
    h("p", { class: "map-legend" }, sides.map((sd) => legendSwatch(SIDE_COLORS[sd], `${SIDE_LABELS[sd]} GVS`)),
      loo ? legendSwatch("rgba(120,120,120,0.4)", "reference subjects' GVS, mean ± 1 SD") : null),
    mapBox,
    h("p", { class: "muted" }, "Gait Variable Score (GVS): RMS over the cycle of the patient's mean curve minus the reference mean; "
      + "Gait Profile Score (GPS): RMS of the GVS (Baker et al. 2009). Only the variables the sensors measure (no pelvis, no foot "
      + "progression), so not comparable with a nine-variable laboratory GPS. "
      + (loo ? `Grey boxes: the reference subjects' own GVS, mean ± 1 SD (${loo.method}).` : gps.reference.loo_note)));
  drawMap(mapBox, gps).then((purge) => ctx.onLeave(purge), (err) => replace(mapBox, errorBox(err, "Chart unavailable")));
  return section;
}

/** Table 6: the catalogue's parameters, codes, labels and decimals; with a band, its normal
 * range and each side's LOW / HIGH flag (the flag's title says what it was compared with). */
export function parameterTable(a, sides, cat, normative) {
  const ranges = (normative && normative.table6) || {};
  const caption = normative ? normative.reference.caption : "";
  const withRanges = Object.keys(ranges).length > 0;
  return h("table", { class: "data params", id: "param-table" },
    h("caption", {}, "Degrees, mean (SD) over the accepted cycles",
      withRanges ? `; normal range: mean ± 1 SD of ${caption}${normative.alignment === "offset" ? " (offset-aligned)" : ""}; `
        + "LOW / HIGH: the patient's mean is outside it" : "; no normal band for this patient"),
    h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "Parameter"),
      withRanges ? h("th", { scope: "col", class: "num" }, "Normal range") : null,
      sides.map((sd) => h("th", { scope: "col", class: `num side-${sd}` }, SIDE_LABELS[sd])))),
    h("tbody", {}, cat.group("table6").map((p) => {
      const range = ranges[p.id];
      return h("tr", { dataset: { param: p.id } },
        h("th", { scope: "row" }, h("abbr", { title: p.label }, p.id), h("span", { class: "param-label" }, ` ${p.label}`)),
        withRanges ? h("td", { class: "num range" }, rangeText(range, p.decimals)) : null,
        sides.map((sd) => {
          const v = value(a, sd, p);
          return h("td", { class: "num", dataset: { side: sd } }, meanSd(v, p.decimals), " ",
            flagBadge(v ? v.mean : null, range, caption, p.decimals));
        }));
    })));
}

/** The normal range of each spatio-temporal parameter that has one, with whom it comes from
 * (population, n, ages), and LOW / HIGH where a side's mean lies outside it. */
function spatioNormals(a, sides, cat, ranges) {
  const rows = cat.group("spatiotemporal").filter((p) => ranges[p.id]);
  if (!rows.length) return h("p", { class: "muted" }, "No normal ranges for spatio-temporal parameters without the patient's age.");
  const flag = (p, sd) => {
    const v = value(a, sd, p);
    const m = v && typeof v === "object" ? v.mean : v;
    if (m === null || m === undefined) return "—";
    return m < ranges[p.id].low ? "LOW" : m > ranges[p.id].high ? "HIGH" : "within";
  };
  return h("table", { class: "data spatio-normals", id: "spatio-normals" },
    h("caption", {}, "Normal ranges (mean ± 1 SD of healthy people)"),
    h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "Parameter"), h("th", { scope: "col", class: "num" }, "Normal range"),
      sides.map((sd) => h("th", { scope: "col" }, SIDE_LABELS[sd])), h("th", { scope: "col" }, "Compared with"))),
    h("tbody", {}, rows.map((p) => {
      const r = ranges[p.id];
      return h("tr", {}, h("th", { scope: "row" }, p.heading),
        h("td", { class: "num" }, `${num(r.low, p.decimals)}–${num(r.high, p.decimals)} ${p.unit}`),
        sides.map((sd) => h("td", {}, flag(p, sd))),
        h("td", { class: "muted" }, r.source));
    })));
}

/** The spatio-temporal parameters of the catalogue (cadence too: mean (SD)) and, with both
 * legs, the symmetry index the catalogue gives for each. */
export function spatioTable(a, sides, cat) {
  const symmetryOf = (p) => cat.group("symmetry").find((s) => s.key === p.key);
  const showSi = sides.length === 2;
  const si = (p) => {
    const s = symmetryOf(p);
    const v = s ? value(a, null, s) : null;
    return v === null ? "—" : `${num(v, s.decimals)} ${s.unit}`;
  };
  const rows = [
    ["Accepted cycles", (sd) => String(a.sides[sd].cycles ?? "—"), () => "—"],
    ...cat.group("spatiotemporal").map((p) => [p.heading, (sd) => meanSd(value(a, sd, p), p.decimals), () => si(p)]),
  ];
  return h("table", { class: "data spatio", id: "spatio-table" },
    h("caption", {}, "Mean (SD); symmetry index: 0 % is perfectly symmetric"),
    h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "Parameter"),
      sides.map((sd) => h("th", { scope: "col", class: "num" }, SIDE_LABELS[sd])),
      showSi ? h("th", { scope: "col", class: "num" }, "Symmetry index") : null)),
    h("tbody", {}, rows.map(([label, f, sym]) => h("tr", {}, h("th", { scope: "row" }, label),
      sides.map((sd) => h("td", { class: "num" }, f(sd))),
      showSi ? h("td", { class: "num" }, sym()) : null))));
}

function rejectionsTable(a, sides) {
  const rows = [];
  for (const sd of sides) for (const r of a.sides[sd].rejections || []) rows.push([sd, r]);
  const counts = sides.map((sd) => `${SIDE_LABELS[sd]}: ${a.sides[sd].rejected_cycles || 0} rejected, ${a.sides[sd].cycles || 0} accepted`).join(" · ");
  if (!rows.length) return h("div", {}, h("p", {}, counts), h("p", { class: "muted" }, "No cycle was rejected."));
  return h("div", {}, h("p", {}, counts), h("table", { class: "data", id: "rejections-table" },
    h("thead", {}, h("tr", {}, ["Side", "From (s)", "To (s)", "Reason"].map((c) => h("th", { scope: "col" }, c)))),
    h("tbody", {}, rows.map(([sd, r]) => h("tr", {}, h("td", {}, SIDE_LABELS[sd]), h("td", { class: "num" }, num(r.start, 2)),
      h("td", { class: "num" }, num(r.end, 2)), h("td", {}, r.reason || "—"))))));
}

const CLINICIAN_REASON = "excluded by the clinician";

/** One checkbox per candidate cycle (cycle_list order). Cycles the analysis rejected stay
 * out, with their reason; the clinician can leave out accepted ones, or take them back. */
function cycleChoice(a, sides, trialId, ctx) {
  const boxes = {};
  const form = h("form", { class: "cycle-choice", id: "cycle-choice", novalidate: true });
  for (const side of sides) {
    const list = a.sides[side].cycle_list || [];
    boxes[side] = [];
    const items = list.map((c, i) => {
      const auto = !c.accepted && c.reason !== CLINICIAN_REASON && c.reason !== TURN_REASON;
      const id = nextId(`cycle-${side}`);
      const box = h("input", { type: "checkbox", id, checked: Boolean(c.accepted), disabled: auto,
        dataset: { side, index: String(i) } });
      boxes[side].push(box);
      return h("div", { class: "cycle-item" }, box,
        h("label", { for: id }, `Cycle ${i + 1}: ${num(c.start, 2)}–${num(c.end, 2)} s`),
        auto ? h("span", { class: "reason" }, `rejected: ${c.reason}`) : null);
    });
    form.append(h("fieldset", {}, h("legend", {}, `${SIDE_LABELS[side]} leg: ${list.length} cycles found`),
      list.length ? h("div", { class: "cycle-list" }, items) : h("p", { class: "muted" }, "No cycle was found.")));
  }
  const status = h("p", { class: "field-error", role: "alert", id: "cycle-choice-error", hidden: true });
  const apply = h("button", { type: "submit", class: "btn btn-primary", id: "apply-cycles" }, "Recompute with the ticked cycles");
  form.append(h("p", { class: "muted" }, "Untick a cycle to leave it out (a stumble, a turn, the patient stopping). "
    + "Curves and parameters are recomputed from the ticked cycles; the recording itself is not changed."),
  status, h("div", { class: "form-actions" }, apply));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const empty = sides.filter((side) => boxes[side].length && !boxes[side].some((b) => b.checked));
    if (empty.length) {
      status.hidden = false;
      text(status, `Keep at least one cycle of the ${empty.map((sd) => SIDE_LABELS[sd].toLowerCase()).join(" and the ")} leg.`);
      return;
    }
    status.hidden = true;
    const keep = {};
    for (const side of sides) keep[side] = boxes[side].map((b) => b.disabled || b.checked);
    const done = await busy(apply, "Recomputing…", () => api.chooseCycles(trialId, keep), ctx, "Could not recompute the results");
    if (done) ctx.navigate(location.hash);
  });
  return form;
}

/** Swapped sensors: the likely swap named, "Swap and recompute", and the
 * correction in force (with the way back to the samples as recorded). */
// the analysis's own warnings (samples missing and their likely cause, a step that could
// not run); the swapped-sensor ones have their card below
function recordingNotes(a) {
  const notes = (a.warnings || []).filter((w) => !w.startsWith("Sensors probably swapped"));
  if (!notes.length) return null;
  return h("section", { class: "card alert-card", id: "recording-notes", role: "alert", "aria-label": "About this recording" },
    h("h2", {}, "About this recording"),
    h("ul", { class: "plain" }, notes.map((w) => h("li", {}, w))));
}

function swapWarning(a, trialId, ctx) {
  const sw = a.sensor_swaps;
  if (!sw) return null;
  const applied = Object.entries(sw.applied || {});
  const parts = [];
  for (const f of sw.findings || []) {
    const btn = h("button", { type: "button", class: "btn btn-primary", id: "swap-recompute" }, "Swap and recompute");
    btn.addEventListener("click", async () => {
      const done = await busy(btn, "Recomputing…", () => api.swapSensors(trialId, f.pairs), ctx, "Could not swap and recompute");
      if (done) ctx.navigate(location.hash);
    });
    parts.push(h("div", { class: "swap-finding" },
      h("p", {}, h("strong", {}, "Sensors probably swapped: "), `${f.label} `,
        h("span", { class: "muted" }, `(confidence ${Math.round(100 * f.confidence)} %)`)),
      h("p", { class: "swap-evidence" }, f.evidence),
      h("p", {}, "Until this is resolved, the angles of the segments named are not the patient's. "
        + "Swapping recomputes the calibration and the analysis with these sensors exchanged; the samples as "
        + "recorded are kept."),
      h("div", { class: "form-actions" }, btn)));
  }
  if (applied.length) {
    const undo = h("button", { type: "button", class: "btn", id: "swap-reset" }, "Back to the sensors as recorded");
    undo.addEventListener("click", async () => {
      const done = await busy(undo, "Recomputing…", () => api.swapSensors(trialId, [], true), ctx, "Could not recompute");
      if (done) ctx.navigate(location.hash);
    });
    parts.push(h("div", { class: "swap-applied", id: "swap-applied" },
      h("p", {}, h("strong", {}, "Sensors swapped for this analysis: "),
        applied.map(([label, src]) => `${label.replace("_", " ")} uses the ${src.replace("_", " ")} sensor's samples`).join("; "), "."),
      h("div", { class: "form-actions" }, undo)));
  }
  if (!parts.length) return null;
  return h("section", { class: (sw.findings || []).length ? "card alert-card" : "card", id: "swap-warning",
    role: (sw.findings || []).length ? "alert" : null, "aria-label": "Swapped sensors" }, parts);
}

function calibrationSummary(cal, record) {
  if (!cal) return h("p", { class: "muted" }, "No calibration information.");
  const largest = largestSpread(cal.spread_deg);
  // record: the stored calibration, numbered as on the session page and in the PDF
  return h("ul", { class: "plain" },
    record ? h("li", { id: "calibration-record" }, `Calibration ${record.number} of this session, `
      + (record.imported ? "from the imported file, not reviewed" : record.decision ? `${record.decision}${record.decided_by ? ` by ${record.decided_by}` : ""}`
        + `${record.decided_at ? ` (${fmtDateTime(record.decided_at)})` : ""}` : "no decision recorded")) : null,
    cal.window ? h("li", {}, `Window: ${num(cal.window[0], 1)} to ${num(cal.window[1], 1)} s of the export`) : null,
    largest !== undefined ? h("li", {}, `Largest sensor movement: ${largest.toFixed(2)}° RMS (limit ${STILLNESS_LIMIT_DEG.toFixed(1)}°)`) : null,
    typeof cal.pelvis_tilt_deg === "number" ? h("li", {}, `Pelvis sensor tilt: ${cal.pelvis_tilt_deg.toFixed(0)}°`) : null,
    (cal.warnings || []).map((w) => h("li", {}, `Note: ${w}`)));
}
