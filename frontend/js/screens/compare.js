// #/patients/:id/compare?a=S&b=T: two sessions of one patient overlaid (each by the trial its
// report uses): the nine curves, and every parameter with its change (second − first).

import { api } from "../api.js";
import { drawCompareCurves, SIDE_COLORS, SIDE_LABELS } from "../charts.js";
import { h, replace } from "../dom.js";
import { fmtDateTime, num, signed } from "../format.js";
import { catalogue, value } from "../parameters.js";
import { add, breadcrumbs, errorBox, failPage, heading, legendSwatch, linkButton, loading } from "../widgets.js";

/** Two sessions of one patient overlaid: curves, and every parameter with its change. */
export async function viewCompare(root, ctx, { patientId, a, b }) {
  ctx.setTitle("Compare sessions");
  add(root, loading("both sessions"));
  let patient;
  let runs;
  let cat;
  try {
    const [pat, trend, c] = await Promise.all([api.patient(patientId), api.patientTrend(patientId), catalogue()]);
    cat = c;
    patient = pat;
    const pick = (sid) => {
      const x = trend.sessions.find((y) => y.id === sid);
      if (!x) throw new Error(`session ${sid} is not one of ${pat.name}'s sessions`);
      if (x.report_trial_id === null) throw new Error(`session ${sid} has no analysed trial yet`);
      return x;
    };
    const [sa, sb] = [pick(a), pick(b)];
    const [aa, ab] = await Promise.all([api.analysis(sa.report_trial_id), api.analysis(sb.report_trial_id)]);
    runs = [{ label: `Session ${a}`, session: sa, analysis: aa, curves: aa.curves || {} },
      { label: `Session ${b}`, session: sb, analysis: ab, curves: ab.curves || {} }];
    // the Gait Profile Score of each trial, as the trend computes it (default band by age)
    for (const r of runs) r.gps = trend.trials.find((t) => t.trial_id === r.session.report_trial_id) || null;
  } catch (err) {
    failPage(root, "Compare sessions", err, "Could not compare the sessions",
      patient ? linkButton(`Back to ${patient.name}`, `#/patients/${patientId}`) : null);
    return;
  }
  ctx.setTitle(`Compare sessions ${a} and ${b}: ${patient.name}`);
  const pdf = linkButton("Comparison (PDF)", api.comparePdfUrl(patientId, a, b), "btn",
    { download: `compare-${a}-${b}.pdf`, id: "export-compare-pdf" });
  const sides = ["right", "left"].filter((sd) => runs.some((r) => r.analysis.sides && r.analysis.sides[sd]));
  const curvesBox = h("div", { class: "cycle-charts", id: "compare-charts" }, loading("the curves"));
  const legend = h("p", { class: "legend" },
    runs.map((r, i) => h("span", { class: "legend-item" }, h("span", { class: `line-swatch${i ? " dashed" : ""}`, "aria-hidden": "true" }),
      `${r.label} (${fmtDateTime(r.session.started_at)}, trial ${r.session.report_trial_id}): ${i ? "dashed" : "solid"}`)),
    sides.map((side) => legendSwatch(SIDE_COLORS[side], SIDE_LABELS[side])));
  const mean = (r, side, p) => {
    const v = value(r.analysis, side, p);
    return v ? v.mean : undefined;
  };
  // every Table 6 and spatio-temporal parameter of the catalogue, its heading and decimals
  const rows = [...cat.group("table6").map((p) => [`${p.id} ${p.heading}`, p]),
    ...cat.group("spatiotemporal").map((p) => [p.heading, p])];
  const table = h("table", { class: "data", id: "compare-table" },
    h("caption", {}, "Means over the accepted cycles; change = second minus first"),
    h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "Parameter"),
      sides.flatMap((sd) => [runs[0].label, runs[1].label, "Change"].map((c) => h("th", { scope: "col", class: "num" }, `${SIDE_LABELS[sd]}: ${c}`))))),
    h("tbody", {}, rows.map(([label, p]) => h("tr", {}, h("th", { scope: "row" }, label),
      sides.flatMap((sd) => {
        const x = mean(runs[0], sd, p);
        const y = mean(runs[1], sd, p);
        const change = typeof x === "number" && typeof y === "number" ? y - x : undefined;
        return [h("td", { class: "num" }, num(x, p.decimals)), h("td", { class: "num" }, num(y, p.decimals)),
          h("td", { class: "num" }, signed(change, p.decimals))];
      })))));
  replace(root,
    breadcrumbs([["Patients", "#/patients"], [patient.name, `#/patients/${patientId}`], [`Sessions ${a} and ${b}`, null]]),
    heading(`Sessions ${a} and ${b}: ${patient.name}`, h("div", { class: "head-actions" }, pdf)),
    h("section", { "aria-labelledby": "cmp-h" }, h("h2", { id: "cmp-h" }, "Joint angles over the gait cycle"),
      h("p", { class: "muted" }, "Each session shows its trial with the most accepted cycles (as in its report)."),
      legend, curvesBox),
    h("section", { class: "card", "aria-labelledby": "cmpt-h" }, h("h2", { id: "cmpt-h" }, "Parameters"), table));
  root.querySelector("#compare-table").after(gpsTable(runs));
  let normative = null;
  try {
    normative = await api.normative(runs[0].session.report_trial_id);
  } catch (err) {
    normative = null;
  }
  try {
    ctx.onLeave(await drawCompareCurves(curvesBox, runs, normative));
  } catch (err) {
    replace(curvesBox, errorBox(err, "Curves unavailable"));
  }
}

/** The Gait Profile Score (Baker 2009) of both sessions per side and overall, and its change. */
function gpsTable(runs) {
  const gps = (r, key) => {
    if (!r.gps) return undefined;
    if (key === "overall") return r.gps.gps ? r.gps.gps.overall : undefined;
    return r.gps.sides && r.gps.sides[key] ? r.gps.sides[key].gps : undefined;
  };
  const keys = ["right", "left", "overall"].filter((k) => runs.some((r) => typeof gps(r, k) === "number"));
  const ref = runs[0].gps && runs[0].gps.gps ? runs[0].gps.gps.reference : "";
  return h("table", { class: "data", id: "compare-gps" },
    h("caption", {}, `Gait Profile Score (°, RMS of the hip, knee and ankle Gait Variable Scores against ${ref || "the default band"}); lower is closer to normal; change = second minus first`),
    h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "GPS"),
      [runs[0].label, runs[1].label, "Change"].map((c) => h("th", { scope: "col", class: "num" }, c)))),
    h("tbody", {}, keys.map((k) => {
      const x = gps(runs[0], k);
      const y = gps(runs[1], k);
      const change = typeof x === "number" && typeof y === "number" ? y - x : undefined;
      return h("tr", {}, h("th", { scope: "row" }, k === "overall" ? "overall" : SIDE_LABELS[k]),
        h("td", { class: "num" }, num(x, 1)), h("td", { class: "num" }, num(y, 1)), h("td", { class: "num" }, signed(change, 1)));
    })));
}
