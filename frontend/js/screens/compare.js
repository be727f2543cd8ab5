// #/patients/:id/compare?a=S&b=T: two sessions of one patient overlaid, each the pool of the
// walks that count in its report (which walks, said on the page): the nine curves, and every
// parameter with its change (second − first) and its LOW / HIGH flag against the band.

import { api } from "../api.js";
import { bandChoice, bandChooser, bandQuery, flagBadge, rangeText } from "../bands.js";
import { drawCompareCurves, SIDE_COLORS, SIDE_LABELS } from "../charts.js";
import { h, replace } from "../dom.js";
import { fmtDateTime, num, signed } from "../format.js";
import { catalogue, value } from "../parameters.js";
import { add, breadcrumbs, errorBox, failPage, heading, legendSwatch, linkButton, loading } from "../widgets.js";
import { poolWords } from "./session-results.js";

/** One side of the comparison: the session's pooled analysis (the walks that count in its
 * report; GET /api/sessions/{id}/analysis). */
async function sessionRun(x, choice) {
  const pooled = await api.sessionAnalysis(x.id, choice);
  if (!pooled.sides || !Object.keys(pooled.sides).length) {
    throw new Error(`session ${x.id} has no walk with accepted cycles in its report (tick one on its session page)`);
  }
  return { label: `Session ${x.id}`, session: x, analysis: { sides: pooled.sides }, curves: pooled.curves || {},
    holds: poolWords(pooled), gps: pooled.gps || null, normative: pooled.normative || null };
}

/** Two sessions of one patient overlaid: curves, and every parameter with its change. */
export async function viewCompare(root, ctx, { patientId, a, b }) {
  ctx.setTitle("Compare sessions");
  add(root, loading("both sessions"));
  let patient;
  let runs;
  let cat;
  let normative = null;
  const choice = bandChoice();
  try {
    const [pat, trend, c] = await Promise.all([api.patient(patientId), api.patientTrend(patientId), catalogue()]);
    cat = c;
    patient = pat;
    const pick = (sid) => {
      const x = trend.sessions.find((y) => y.id === sid);
      if (!x) throw new Error(`session ${sid} is not one of ${pat.name}'s sessions`);
      return x;
    };
    const [sa, sb] = [pick(a), pick(b)];
    runs = await Promise.all([sa, sb].map((x) => sessionRun(x, choice)));
    normative = runs[0].normative;
  } catch (err) {
    failPage(root, "Compare sessions", err, "Could not compare the sessions",
      patient ? linkButton(`Back to ${patient.name}`, `#/patients/${patientId}`) : null);
    return;
  }
  ctx.setTitle(`Compare sessions ${a} and ${b}: ${patient.name}`);
  const pdf = linkButton("Comparison (PDF)", api.comparePdfUrl(patientId, a, b, choice), "btn",
    { download: `compare-${a}-${b}.pdf`, id: "export-compare-pdf" });
  const sides = ["right", "left"].filter((sd) => runs.some((r) => r.analysis.sides && r.analysis.sides[sd]));
  const curvesBox = h("div", { class: "cycle-charts", id: "compare-charts" }, loading("the curves"));
  const legend = h("p", { class: "legend" },
    runs.map((r, i) => h("span", { class: "legend-item" }, h("span", { class: `line-swatch${i ? " dashed" : ""}`, "aria-hidden": "true" }),
      `${r.label} (${fmtDateTime(r.session.started_at)}, ${r.holds}): ${i ? "dashed" : "solid"}`)),
    sides.map((side) => legendSwatch(SIDE_COLORS[side], SIDE_LABELS[side])));
  const mean = (r, side, p) => {
    const v = value(r.analysis, side, p);
    return v ? v.mean : undefined;
  };
  // every Table 6 and spatio-temporal parameter of the catalogue, its heading and decimals
  const rows = [...cat.group("table6").map((p) => [`${p.id} ${p.heading}`, p]),
    ...cat.group("spatiotemporal").map((p) => [p.heading, p])];
  const ranges = (normative && normative.table6) || {};
  const caption = normative ? normative.reference.caption : "";
  const flagged = (p, v) => (p.group === "table6" ? flagBadge(v, ranges[p.id], caption, p.decimals) : null);
  const table = h("table", { class: "data", id: "compare-table" },
    h("caption", {}, "Means over the accepted cycles; change = second minus first",
      Object.keys(ranges).length ? `; Table 6 normal range: mean ± 1 SD of ${caption}; LOW / HIGH: the session's mean is outside it` : ""),
    h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "Parameter"),
      Object.keys(ranges).length ? h("th", { scope: "col", class: "num" }, "Normal range") : null,
      sides.flatMap((sd) => [runs[0].label, runs[1].label, "Change"].map((c) => h("th", { scope: "col", class: "num" }, `${SIDE_LABELS[sd]}: ${c}`))))),
    h("tbody", {}, rows.map(([label, p]) => h("tr", { dataset: { param: p.id } }, h("th", { scope: "row" }, label),
      Object.keys(ranges).length ? h("td", { class: "num range" }, p.group === "table6" ? rangeText(ranges[p.id], p.decimals) : "") : null,
      sides.flatMap((sd) => {
        const x = mean(runs[0], sd, p);
        const y = mean(runs[1], sd, p);
        const change = typeof x === "number" && typeof y === "number" ? y - x : undefined;
        return [h("td", { class: "num", dataset: { run: "a", side: sd } }, num(x, p.decimals), " ", flagged(p, x)),
          h("td", { class: "num", dataset: { run: "b", side: sd } }, num(y, p.decimals), " ", flagged(p, y)),
          h("td", { class: "num" }, signed(change, p.decimals))];
      })))));
  replace(root,
    breadcrumbs([["Patients", "#/patients"], [patient.name, `#/patients/${patientId}`], [`Sessions ${a} and ${b}`, null]]),
    heading(`Sessions ${a} and ${b}: ${patient.name}`, h("div", { class: "head-actions" }, pdf)),
    h("section", { "aria-labelledby": "cmp-h" }, h("h2", { id: "cmp-h" }, "Joint angles over the gait cycle"),
      h("p", { class: "muted", id: "compare-walks" }, runs.map((r) => `${r.label}: ${r.holds}. `),
        "Each session is the pool of the walks that count in its report (ticked on its session page)."),
      normative ? bandChooser(normative, choice, (next) => ctx.navigate(
        `#/patients/${patientId}/compare?a=${a}&b=${b}${bandQuery(next).replace("?", "&")}`)) : null,
      legend, curvesBox),
    h("section", { class: "card", "aria-labelledby": "cmpt-h" }, h("h2", { id: "cmpt-h" }, "Parameters"), table));
  root.querySelector("#compare-table").after(gpsTable(runs));
  try {
    ctx.onLeave(await drawCompareCurves(curvesBox, runs, normative));
  } catch (err) {
    replace(curvesBox, errorBox(err, "Curves unavailable"));
  }
}

/** The Gait Profile Score (Baker 2009) of both sessions per side and overall, and its change. */
function gpsTable(runs) {
  // r.gps: normative.gait_profile's answer {gps: {side: deg}, overall, reference: {caption}}
  const gps = (r, key) => {
    if (!r.gps) return undefined;
    return key === "overall" ? r.gps.overall : (r.gps.gps || {})[key];
  };
  const keys = ["right", "left", "overall"].filter((k) => runs.some((r) => typeof gps(r, k) === "number"));
  const ref = runs[0].gps && runs[0].gps.reference ? runs[0].gps.reference.caption : "";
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
