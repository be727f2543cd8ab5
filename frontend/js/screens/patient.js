// #/patients/:id: the patient's details, the trend across sessions with the form that opens
// two sessions compared, and the sessions newest first, each with its trials.

import { api } from "../api.js";
import { drawTrend, SIDE_COLORS, SIDE_LABELS } from "../charts.js";
import { h, nextId, replace, text } from "../dom.js";
import { fmtDate, fmtDateTime, fmtShortDate, num, SEX, SIDE } from "../format.js";
import {
  add, breadcrumbs, errorBox, failPage, heading, legendSwatch, linkButton, loading, sortNewestFirst, trialList,
} from "../widgets.js";

export async function viewPatient(root, ctx, { id }) {
  ctx.setTitle("Patient");
  add(root, loading("the patient"));
  let patient;
  let sessions;
  try {
    [patient, sessions] = await Promise.all([api.patient(id), api.patientSessions(id)]);
  } catch (err) {
    failPage(root, "Patient", err, "Could not load the patient");
    return;
  }
  ctx.setTitle(patient.name);
  const details = [["Identifier", patient.identifier], ["Birth date", fmtDate(patient.birth_date)],
    ["Sex", SEX[patient.sex]], ["Height", patient.height_cm ? `${num(patient.height_cm, 0)} cm` : null],
    ["Mass", patient.mass_kg ? `${num(patient.mass_kg, 1)} kg` : null],
    ["Affected side", SIDE[patient.affected_side]], ["Diagnosis", patient.diagnosis], ["Notes", patient.notes]];
  const sessionItems = sortNewestFirst(sessions).map((sess) => h("li", { class: "card session-card" },
    h("div", { class: "session-head" },
      h("h3", {}, `Session ${sess.id}`),
      h("span", { class: "muted" }, `${fmtDateTime(sess.started_at)} · ${sess.device || "device"} · `
        + `${sess.trials.length} ${sess.trials.length === 1 ? "trial" : "trials"}`),
      linkButton("Open session", `#/sessions/${sess.id}`, "btn btn-small", { "aria-label": `Open session ${sess.id}` })),
    trialList(sess.id, sess.trials)));
  replace(root,
    breadcrumbs([["Patients", "#/patients"], [patient.name, null]]),
    heading(patient.name,
      h("div", { class: "head-actions" },
        linkButton("New session", `#/patients/${id}/sessions/new`, "btn btn-primary", { id: "new-session" }),
        linkButton("Edit details", `#/patients/${id}/edit`, "btn"))),
    h("dl", { class: "card details" }, details.map(([k, v]) => [h("dt", {}, k), h("dd", {}, v || "—")])),
    h("h2", {}, "Sessions"),
    sessions.length ? h("ul", { class: "sessions" }, sessionItems)
      : h("p", { class: "empty" }, "No sessions yet. Start one with “New session”."));
  if (!sessions.length) return;
  const trendBox = h("section", { class: "card", id: "trend", "aria-labelledby": "trend-h" },
    h("h2", { id: "trend-h" }, "Trend across sessions"), loading("the trend"));
  root.querySelector(".details").after(trendBox);
  let trend;
  try {
    trend = await api.patientTrend(id);
  } catch (err) {
    replace(trendBox, h("h2", { id: "trend-h" }, "Trend across sessions"), errorBox(err, "Could not load the trend"));
    return;
  }
  // one point per session (its pooled walks), oldest first; its walks as faint dots
  const comparable = trend.sessions.filter((x) => x.point)
    .sort((x, y) => String(x.started_at || "").localeCompare(String(y.started_at || "")) || x.id - y.id);
  const plotBox = h("div", { id: "trend-charts" });
  const ref = comparable.length && comparable[0].point.gps ? comparable[0].point.gps.reference : "";
  replace(trendBox, h("h2", { id: "trend-h" }, "Trend across sessions"),
    comparable.length ? h("p", { class: "legend" }, `One point per session (${comparable.length}), oldest first: the mean over the `
      + "accepted cycles of the walks that count in its report; the faint dots are those walks one by one. Gait Profile Score "
      + "(GPS, Baker 2009): RMS of the hip, knee and ankle Gait Variable Scores against the default normal band for the "
      + `patient's age${ref ? ` (${ref})` : ""}; lower is closer to normal. `,
    ["right", "left"].map((sd) => legendSwatch(SIDE_COLORS[sd], SIDE_LABELS[sd])))
      : h("p", { class: "empty" }, "No session has a walk with accepted cycles yet: open a session to choose its walks."),
    comparable.length ? h("ul", { class: "plain", id: "trend-sessions" }, comparable.map((x) => h("li", {},
      `Session ${x.id} (${fmtShortDate(x.started_at)}): ${x.point.caption}`))) : null,
    comparable.length ? plotBox : null,
    comparable.length >= 2 ? compareForm(id, comparable, ctx) : null);
  if (comparable.length) {
    const points = comparable.map((x) => ({ label: `S${x.id} · ${fmtShortDate(x.started_at)}`, sides: x.point.sides,
      walks: x.walks || [] }));
    try {
      const parameters = trend.gps_parameter ? [...trend.parameters, trend.gps_parameter] : trend.parameters;
      ctx.onLeave(await drawTrend(plotBox, parameters, points));
    } catch (err) {
      replace(plotBox, errorBox(err, "Trend chart unavailable"));
    }
  }
}

function sessionOption(x, selected) {
  return h("option", { value: String(x.id), selected }, `Session ${x.id} · ${fmtDateTime(x.started_at)}`);
}

/** Pick two sessions (each its pooled walks) and open them overlaid. */
function compareForm(patientId, sessions, ctx) {
  const idA = nextId("compare-a");
  const idB = nextId("compare-b");
  const selA = h("select", { id: idA, name: "a" }, sessions.map((x, i) => sessionOption(x, i === 0)));
  const selB = h("select", { id: idB, name: "b" }, sessions.map((x, i) => sessionOption(x, i === sessions.length - 1)));
  const err = h("p", { class: "field-error", role: "alert", hidden: true });
  const form = h("form", { class: "compare-form", id: "compare-form", novalidate: true },
    h("label", { for: idA }, "First session (solid)", selA),
    h("label", { for: idB }, "Second session (dashed)", selB),
    h("button", { type: "submit", class: "btn btn-primary" }, "Compare"), err);
  form.addEventListener("submit", (ev) => {
    ev.preventDefault();
    if (selA.value === selB.value) {
      err.hidden = false;
      text(err, "Choose two different sessions.");
      return;
    }
    ctx.navigate(`#/patients/${patientId}/compare?a=${selA.value}&b=${selB.value}`);
  });
  return h("div", {}, h("h3", {}, "Compare two sessions"), form);
}
