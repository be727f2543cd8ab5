// The screens. Each view is `async function (root, ctx, params)`: it fills `root` (a fresh
// <section> that main.js has put into <main>) and may register clean-up with ctx.onLeave.
// ctx: {user, navigate(hash), notify(text), clearNotice(), setTitle(text), loggedIn(user),
//       current() -> true while this view is still the one on screen}.

import { api, describeError, fieldErrors } from "./api.js";
import { LiveChart, SIDE_COLORS, SIDE_LABELS, drawCompareCurves, drawCycleCurves, drawTrend } from "./charts.js";
import { append, h, nextId, replace, s, text } from "./dom.js";

const add = (el, ...children) => append(el, children);
import { LiveSocket, sensorLabel, sensorProblem } from "./live.js";

// --- small helpers -------------------------------------------------------------------------

function heading(title, ...after) {
  return h("div", { class: "page-head" }, h("h1", { tabindex: "-1" }, title), ...after);
}

function fmtDateTime(iso) {
  if (!iso) return "—";
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return String(iso);
  return d.toLocaleString(undefined, { year: "numeric", month: "short", day: "numeric",
    hour: "2-digit", minute: "2-digit" });
}

function fmtShortDate(iso) {
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? "—" : d.toLocaleDateString(undefined, { day: "numeric", month: "short", year: "2-digit" });
}

function fmtDate(value) {
  if (!value) return "—";
  const d = new Date(`${value}T00:00:00`);
  if (Number.isNaN(d.getTime())) return String(value);
  return d.toLocaleDateString(undefined, { year: "numeric", month: "short", day: "numeric" });
}

function num(x, digits = 1) {
  if (typeof x !== "number" || !Number.isFinite(x)) return "—";
  const v = Number(x.toFixed(digits));
  return (v === 0 ? 0 : v).toFixed(digits); // no "-0.0"
}

function meanSd(v, digits = 1) {
  if (!v || typeof v.mean !== "number") return "—";
  return typeof v.sd === "number" ? `${num(v.mean, digits)} (${num(v.sd, digits)})` : num(v.mean, digits);
}

function fmtClock(seconds) {
  const s = Math.max(0, seconds);
  const m = Math.floor(s / 60);
  return `${String(m).padStart(2, "0")}:${(s - m * 60).toFixed(1).padStart(4, "0")}`;
}

const SEX = { female: "Female", male: "Male", other: "Other", unknown: "Unknown" };
const SIDE = { left: "Left", right: "Right", both: "Both", none: "None" };

function loading(what) {
  return h("p", { class: "loading", role: "status" }, `Loading ${what}…`);
}

function errorBox(message) {
  return h("div", { class: "inline-error", role: "alert" }, h("p", {}, message));
}

function button(label, onclick, cls = "btn", extra = {}) {
  return h("button", { type: "button", class: cls, onclick, ...extra }, label);
}

function linkButton(label, href, cls = "btn", extra = {}) {
  return h("a", { class: cls, href, ...extra }, label);
}

/** Run an async action with its button disabled and a busy label; errors -> ctx.notify. */
async function busy(btn, label, fn, ctx, action) {
  const old = btn.textContent;
  btn.disabled = true;
  btn.setAttribute("aria-busy", "true");
  text(btn, label);
  try {
    return await fn();
  } catch (err) {
    ctx.notify(describeError(err, action));
    return undefined;
  } finally {
    btn.disabled = false;
    btn.removeAttribute("aria-busy");
    text(btn, old);
  }
}

/** A labelled form field; returns {wrap, input, error}. */
function field({ name, label, type = "text", required = false, hint, options, attrs = {} }) {
  const id = nextId(name);
  const errId = `${id}-error`;
  const hintId = hint ? `${id}-hint` : null;
  let input;
  if (options) {
    input = h("select", { id, name, required, ...attrs },
      options.map(([value, lab]) => h("option", { value }, lab)));
  } else if (type === "textarea") {
    input = h("textarea", { id, name, rows: 3, required, ...attrs });
  } else {
    input = h("input", { id, name, type, required, ...attrs });
  }
  input.setAttribute("aria-describedby", [hintId, errId].filter(Boolean).join(" "));
  const error = h("p", { class: "field-error", id: errId, hidden: true });
  const wrap = h("div", { class: "field" },
    h("label", { for: id }, label, required ? h("span", { class: "req" }, " (required)") : null),
    hint ? h("p", { class: "hint", id: hintId }, hint) : null, input, error);
  return { wrap, input, error };
}

function setFieldError(f, message) {
  if (message) {
    text(f.error, message);
    f.error.hidden = false;
    f.input.setAttribute("aria-invalid", "true");
  } else {
    text(f.error, "");
    f.error.hidden = true;
    f.input.removeAttribute("aria-invalid");
  }
}

/** Show per-field messages and a summary; focus the first bad field. */
function showFormErrors(summary, fields, errors) {
  for (const [name, f] of Object.entries(fields)) setFieldError(f, errors[name]);
  const names = Object.keys(errors);
  if (!names.length) {
    summary.hidden = true;
    summary.replaceChildren();
    return false;
  }
  replace(summary, h("p", {}, names.length === 1 ? "Please correct this:" : "Please correct these:"),
    h("ul", {}, names.map((n) => {
      const f = fields[n];
      const label = f ? f.wrap.querySelector("label").firstChild.textContent : n;
      return h("li", {}, `${label}: ${errors[n]}`);
    })));
  summary.hidden = false;
  const first = fields[names[0]];
  if (first) first.input.focus();
  return true;
}

// --- first run and login ---------------------------------------------------------------------

export async function viewSetup(root, ctx) {
  ctx.setTitle("First start: create the administrator");
  const summary = h("div", { class: "form-errors", role: "alert", hidden: true });
  const fields = {
    username: field({ name: "username", label: "User name", required: true,
      hint: "Letters, digits and . _ @ - only.", attrs: { autocomplete: "username", maxlength: 64 } }),
    password: field({ name: "password", label: "Password", type: "password", required: true,
      hint: "At least 8 characters.", attrs: { autocomplete: "new-password", maxlength: 256 } }),
    confirm: field({ name: "confirm", label: "Password again", type: "password", required: true,
      attrs: { autocomplete: "new-password", maxlength: 256 } }),
  };
  const submit = h("button", { type: "submit", class: "btn btn-primary" }, "Create administrator and log in");
  const form = h("form", { class: "card form narrow", novalidate: true }, summary,
    Object.values(fields).map((f) => f.wrap), h("div", { class: "actions" }, submit));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const username = fields.username.input.value.trim();
    const password = fields.password.input.value;
    const errors = {};
    if (!username) errors.username = "enter a user name";
    else if (!/^[A-Za-z0-9_.@-]+$/.test(username)) errors.username = "use only letters, digits and . _ @ -";
    if (password.length < 8) errors.password = "use at least 8 characters";
    if (fields.confirm.input.value !== password) errors.confirm = "the two passwords differ";
    if (showFormErrors(summary, fields, errors)) return;
    await busy(submit, "Creating…", async () => {
      await api.setup(username, password);
      await api.login(username, password);
      ctx.loggedIn(await api.me());
      ctx.navigate("#/patients");
    }, ctx, "Could not create the administrator");
  });
  add(root, heading("Welcome to gaitdash"),
    h("p", { class: "lead" }, "This is the first start on this computer. Create the administrator "
      + "account; you can add clinicians' accounts later."), form);
  fields.username.input.focus();
}

export async function viewLogin(root, ctx, { message } = {}) {
  ctx.setTitle("Log in");
  const summary = h("div", { class: "form-errors", role: "alert", hidden: true });
  const fields = {
    username: field({ name: "username", label: "User name", required: true, attrs: { autocomplete: "username" } }),
    password: field({ name: "password", label: "Password", type: "password", required: true,
      attrs: { autocomplete: "current-password" } }),
  };
  const submit = h("button", { type: "submit", class: "btn btn-primary" }, "Log in");
  const form = h("form", { class: "card form narrow", novalidate: true }, summary,
    Object.values(fields).map((f) => f.wrap), h("div", { class: "actions" }, submit));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const errors = {};
    if (!fields.username.input.value.trim()) errors.username = "enter your user name";
    if (!fields.password.input.value) errors.password = "enter your password";
    if (showFormErrors(summary, fields, errors)) return;
    submit.disabled = true;
    text(submit, "Logging in…");
    try {
      await api.login(fields.username.input.value.trim(), fields.password.input.value);
      ctx.loggedIn(await api.me());
      ctx.navigate(ctx.returnTo || "#/patients");
    } catch (err) {
      replace(summary, h("p", {}, describeError(err, "Could not log in")));
      summary.hidden = false;
      fields.password.input.value = "";
      fields.password.input.focus();
    } finally {
      submit.disabled = false;
      text(submit, "Log in");
    }
  });
  add(root, heading("Log in"), message ? h("p", { class: "lead" }, message) : null, form);
  fields.username.input.focus();
}

// --- patients ------------------------------------------------------------------------------

export async function viewPatients(root, ctx, { query = "" } = {}) {
  ctx.setTitle("Patients");
  const searchId = nextId("search");
  const search = h("input", { id: searchId, type: "search", value: query, autocomplete: "off",
    placeholder: "Name or identifier", "aria-describedby": `${searchId}-count` });
  const count = h("p", { id: `${searchId}-count`, class: "muted", role: "status" });
  const tableWrap = h("div", { class: "table-wrap" });
  add(root, 
    heading("Patients", linkButton("New patient", "#/patients/new", "btn btn-primary", { id: "new-patient" })),
    h("div", { class: "search-row" }, h("label", { for: searchId }, "Search patients"), search),
    count, tableWrap);

  let seq = 0;
  async function load(q) {
    const mine = ++seq;
    let rows;
    try {
      rows = await api.patients(q);
    } catch (err) {
      if (mine === seq) replace(tableWrap, errorBox(describeError(err, "Could not load the patients")));
      return;
    }
    if (mine !== seq || !ctx.current()) return;
    text(count, rows.length === 1 ? "1 patient" : `${rows.length} patients`);
    if (!rows.length) {
      replace(tableWrap, h("p", { class: "empty" }, q ? `No patient matches “${q}”.`
        : "No patients yet. Create the first one with “New patient”."));
      return;
    }
    const table = h("table", { class: "data patients" },
      h("caption", { class: "visually-hidden" }, "Patients"),
      h("thead", {}, h("tr", {}, ["Name", "Identifier", "Birth date", "Sex", "Affected side", "Diagnosis"]
        .map((c) => h("th", { scope: "col" }, c)))),
      h("tbody", {}, rows.map((p) => h("tr", {},
        h("th", { scope: "row" }, h("a", { href: `#/patients/${p.id}`, class: "patient-link" }, p.name)),
        h("td", {}, p.identifier || "—"), h("td", {}, fmtDate(p.birth_date)),
        h("td", {}, SEX[p.sex] || "—"), h("td", {}, SIDE[p.affected_side] || "—"),
        h("td", {}, p.diagnosis || "—")))));
    replace(tableWrap, table);
  }
  let timer = null;
  search.addEventListener("input", () => {
    clearTimeout(timer);
    timer = setTimeout(() => {
      const q = search.value.trim();
      history.replaceState(null, "", q ? `#/patients?q=${encodeURIComponent(q)}` : "#/patients");
      load(q);
    }, 250);
  });
  ctx.onLeave(() => clearTimeout(timer));
  await load(query);
}

const PATIENT_FIELDS = [
  { name: "name", label: "Name", required: true, attrs: { maxlength: 200, autocomplete: "off" } },
  { name: "identifier", label: "Identifier", hint: "Hospital or study number.", attrs: { maxlength: 64, autocomplete: "off" } },
  { name: "birth_date", label: "Birth date", type: "date" },
  { name: "sex", label: "Sex", options: [["", "Not given"], ["female", "Female"], ["male", "Male"], ["other", "Other"], ["unknown", "Unknown"]] },
  { name: "height_cm", label: "Height (cm)", type: "number", attrs: { min: 31, max: 259, step: "0.1", inputmode: "decimal" } },
  { name: "mass_kg", label: "Mass (kg)", type: "number", attrs: { min: 1.1, max: 399, step: "0.1", inputmode: "decimal" } },
  { name: "affected_side", label: "Affected side", options: [["", "Not given"], ["left", "Left"], ["right", "Right"], ["both", "Both"], ["none", "None"]] },
  { name: "diagnosis", label: "Diagnosis", attrs: { maxlength: 500 } },
  { name: "notes", label: "Notes", type: "textarea", attrs: { maxlength: 5000 } },
];

/** Client-side checks mirroring the server's (so the usual mistakes never leave the page). */
function checkPatient(values) {
  const e = {};
  if (!values.name) e.name = "enter the patient's name";
  if (values.birth_date) {
    const d = new Date(`${values.birth_date}T00:00:00`);
    if (Number.isNaN(d.getTime())) e.birth_date = "enter a date like 1980-05-31";
    else if (d > new Date()) e.birth_date = "the birth date is in the future";
  }
  for (const [k, lo, hi, unit] of [["height_cm", 30, 260, "cm"], ["mass_kg", 1, 400, "kg"]]) {
    if (values[k] === "" || values[k] === null) continue;
    const v = Number(values[k]);
    if (!Number.isFinite(v)) e[k] = "enter a number";
    else if (v <= lo || v >= hi) e[k] = `enter a value between ${lo} and ${hi} ${unit}`;
  }
  return e;
}

export async function viewPatientForm(root, ctx, { id } = {}) {
  const editing = id !== undefined;
  ctx.setTitle(editing ? "Edit patient" : "New patient");
  let patient = null;
  if (editing) {
    add(root, loading("the patient"));
    try {
      patient = await api.patient(id);
    } catch (err) {
      replace(root, heading("Edit patient"), errorBox(describeError(err, "Could not load the patient")));
      return;
    }
    root.replaceChildren();
  }
  const summary = h("div", { class: "form-errors", role: "alert", hidden: true });
  const fields = {};
  for (const def of PATIENT_FIELDS) fields[def.name] = field(def);
  if (patient) {
    for (const [k, f] of Object.entries(fields)) {
      const v = patient[k];
      f.input.value = v === null || v === undefined ? "" : String(v);
    }
  }
  fields.birth_date.input.max = new Date().toISOString().slice(0, 10);
  const submit = h("button", { type: "submit", class: "btn btn-primary" }, editing ? "Save changes" : "Create patient");
  const cancel = linkButton("Cancel", editing ? `#/patients/${id}` : "#/patients", "btn");
  const form = h("form", { class: "card form", novalidate: true, id: "patient-form" }, summary,
    h("div", { class: "form-grid" }, Object.values(fields).map((f) => f.wrap)),
    h("div", { class: "actions" }, submit, cancel));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const values = {};
    for (const [k, f] of Object.entries(fields)) values[k] = f.input.value.trim();
    if (showFormErrors(summary, fields, checkPatient(values))) return;
    const body = {};
    for (const [k, v] of Object.entries(values)) {
      const val = v === "" ? null : ["height_cm", "mass_kg"].includes(k) ? Number(v) : v;
      if (!editing) {
        if (val !== null) body[k] = val;
      } else {
        const old = patient[k] === undefined ? null : patient[k];
        if (val !== old && !(val !== null && old !== null && String(val) === String(old))) body[k] = val;
      }
    }
    submit.disabled = true;
    try {
      const saved = editing ? await api.updatePatient(id, body) : await api.createPatient(body);
      ctx.navigate(`#/patients/${saved.id}`);
    } catch (err) {
      const perField = fieldErrors(err);
      if (Object.keys(perField).length) showFormErrors(summary, fields, perField);
      else {
        replace(summary, h("p", {}, describeError(err, "Could not save the patient")));
        summary.hidden = false;
      }
    } finally {
      submit.disabled = false;
    }
  });
  add(root, 
    editing ? breadcrumbs([["Patients", "#/patients"], [patient.name, `#/patients/${id}`], ["Edit", null]])
      : breadcrumbs([["Patients", "#/patients"], ["New patient", null]]),
    heading(editing ? `Edit ${patient.name}` : "New patient"), form);
  fields.name.input.focus();
}

function breadcrumbs(items) {
  return h("nav", { class: "breadcrumbs", "aria-label": "You are here" }, h("ol", {},
    items.map(([label, href]) => h("li", {}, href ? h("a", { href }, label)
      : h("span", { "aria-current": "page" }, label)))));
}

function sortNewestFirst(items, key = "started_at") {
  return [...items].sort((a, b) => String(b[key] || "").localeCompare(String(a[key] || "")) || (b.id - a.id));
}

function trialDuration(t, rateHz = 100) {
  if (t.started_at && t.stopped_at) {
    const s = (Date.parse(t.stopped_at) - Date.parse(t.started_at)) / 1000;
    if (Number.isFinite(s) && s >= 1) return `${s.toFixed(0)} s`; // imports: both stamps are the upload
  }
  return t.n_samples ? `${(t.n_samples / rateHz).toFixed(0)} s` : "—";
}

const TRIAL_STATES = { recording: "Recording", stopped: "Recorded", interrupted: "Interrupted" };

function trialList(sessionId, trials) {
  if (!trials.length) return h("p", { class: "muted" }, "No trials recorded in this session.");
  return h("ul", { class: "trial-list" }, sortNewestFirst(trials).map((t) => h("li", { class: "trial-item" },
    h("span", { class: "trial-name" }, `Trial ${t.id}`),
    h("span", {}, fmtDateTime(t.started_at)),
    h("span", {}, trialDuration(t)),
    h("span", { class: `badge badge-${t.state}` }, TRIAL_STATES[t.state] || t.state),
    t.state === "recording" ? null
      : linkButton("Results", `#/sessions/${sessionId}/trials/${t.id}`, "btn btn-small",
        { "aria-label": `Results of trial ${t.id}` }))));
}

export async function viewPatient(root, ctx, { id }) {
  ctx.setTitle("Patient");
  add(root, loading("the patient"));
  let patient;
  let sessions;
  try {
    [patient, sessions] = await Promise.all([api.patient(id), api.patientSessions(id)]);
  } catch (err) {
    replace(root, heading("Patient"), errorBox(describeError(err, "Could not load the patient")));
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
    replace(trendBox, h("h2", { id: "trend-h" }, "Trend across sessions"), errorBox(describeError(err, "Could not load the trend")));
    return;
  }
  const comparable = trend.sessions.filter((x) => x.report_trial_id !== null)
    .sort((x, y) => String(x.started_at || "").localeCompare(String(y.started_at || "")) || x.id - y.id);
  const plotBox = h("div", { id: "trend-charts" });
  replace(trendBox, h("h2", { id: "trend-h" }, "Trend across sessions"),
    trend.trials.length ? h("p", { class: "legend" }, `Every analysed trial, oldest first (${trend.trials.length}); means over its accepted cycles. `,
      ["right", "left"].map((sd) => h("span", { class: "legend-item" }, h("span", { class: "swatch", style: `background:${SIDE_COLORS[sd]}` }), SIDE_LABELS[sd])))
      : h("p", { class: "empty" }, "No analysed trial yet: open a trial's results to analyse it."),
    trend.trials.length ? plotBox : null,
    comparable.length >= 2 ? compareForm(id, comparable, ctx) : null);
  if (trend.trials.length) {
    const labels = trend.trials.map((t) => `S${t.session_id} T${t.trial_id} · ${fmtShortDate(t.date)}`);
    try {
      ctx.onLeave(await drawTrend(plotBox, trend, labels));
    } catch (err) {
      replace(plotBox, errorBox(describeError(err, "Trend chart unavailable")));
    }
  }
}

function sessionOption(x, selected) {
  return h("option", { value: String(x.id), selected }, `Session ${x.id} · ${fmtDateTime(x.started_at)}`);
}

/** Pick two sessions (each shown by its report trial) and open them overlaid. */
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

/** "+1.2", "−0.4" as num() writes it, "0.0" without a sign. */
function signed(x, digits) {
  const v = num(x, digits);
  return v === "—" || v.startsWith("-") || Number(v) === 0 ? v : `+${v}`;
}

const SPATIO = [
  ["Cadence (steps/min)", (d) => d.cadence_steps_per_min, 1],
  ["Stride time (s)", (d) => d.stride_time_s && d.stride_time_s.mean, 2],
  ["Stance (% of cycle)", (d) => d.stance_percent && d.stance_percent.mean, 1],
];

/** Two sessions of one patient overlaid: curves, and every parameter with its change. */
export async function viewCompare(root, ctx, { patientId, a, b }) {
  ctx.setTitle("Compare sessions");
  add(root, loading("both sessions"));
  let patient;
  let runs;
  try {
    const [pat, trend] = await Promise.all([api.patient(patientId), api.patientTrend(patientId)]);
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
  } catch (err) {
    replace(root, heading("Compare sessions"), errorBox(describeError(err, "Could not compare the sessions")),
      patient ? linkButton(`Back to ${patient.name}`, `#/patients/${patientId}`) : null);
    return;
  }
  ctx.setTitle(`Compare sessions ${a} and ${b}: ${patient.name}`);
  const pdf = h("a", { class: "btn", href: api.comparePdfUrl(patientId, a, b), download: `compare-${a}-${b}.pdf`,
    id: "export-compare-pdf" }, "Comparison (PDF)");
  const sides = ["right", "left"].filter((sd) => runs.some((r) => r.analysis.sides && r.analysis.sides[sd]));
  const curvesBox = h("div", { class: "cycle-charts", id: "compare-charts" }, loading("the curves"));
  const legend = h("p", { class: "legend" },
    runs.map((r, i) => h("span", { class: "legend-item" }, h("span", { class: `line-swatch${i ? " dashed" : ""}`, "aria-hidden": "true" }),
      `${r.label} (${fmtDateTime(r.session.started_at)}, trial ${r.session.report_trial_id}): ${i ? "dashed" : "solid"}`)),
    sides.map((side) => h("span", { class: "legend-item" }, h("span", { class: "swatch", style: `background:${SIDE_COLORS[side]}` }), SIDE_LABELS[side])));
  const val = (r, side, f) => (r.analysis.sides && r.analysis.sides[side] ? f(r.analysis.sides[side]) : undefined);
  const rows = [
    ...TABLE6.map(([code, label]) => [`${code} ${label} (°)`, (d) => d.parameters && d.parameters[code] && d.parameters[code].mean, 1]),
    ...SPATIO];
  const table = h("table", { class: "data", id: "compare-table" },
    h("caption", {}, "Means over the accepted cycles; change = second minus first"),
    h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "Parameter"),
      sides.flatMap((sd) => [runs[0].label, runs[1].label, "Change"].map((c) => h("th", { scope: "col", class: "num" }, `${SIDE_LABELS[sd]}: ${c}`))))),
    h("tbody", {}, rows.map(([label, f, digits]) => h("tr", {}, h("th", { scope: "row" }, label),
      sides.flatMap((sd) => {
        const x = val(runs[0], sd, f);
        const y = val(runs[1], sd, f);
        const change = typeof x === "number" && typeof y === "number" ? y - x : undefined;
        return [h("td", { class: "num" }, num(x, digits)), h("td", { class: "num" }, num(y, digits)),
          h("td", { class: "num" }, signed(change, digits))];
      })))));
  replace(root,
    breadcrumbs([["Patients", "#/patients"], [patient.name, `#/patients/${patientId}`], [`Sessions ${a} and ${b}`, null]]),
    heading(`Sessions ${a} and ${b}: ${patient.name}`, h("div", { class: "head-actions" }, pdf)),
    h("section", { "aria-labelledby": "cmp-h" }, h("h2", { id: "cmp-h" }, "Joint angles over the gait cycle"),
      h("p", { class: "muted" }, "Each session shows its trial with the most accepted cycles (as in its report)."),
      legend, curvesBox),
    h("section", { class: "card", "aria-labelledby": "cmpt-h" }, h("h2", { id: "cmpt-h" }, "Parameters"), table));
  let normative = null;
  try {
    normative = await api.normative(runs[0].session.report_trial_id);
  } catch (err) {
    normative = null;
  }
  try {
    ctx.onLeave(await drawCompareCurves(curvesBox, runs, normative));
  } catch (err) {
    replace(curvesBox, errorBox(describeError(err, "Curves unavailable")));
  }
}

// --- new session wizard ----------------------------------------------------------------------

const DRIVER_TEXT = {
  simulator: "Built-in simulator: seven simulated sensors at 100 Hz, standing still, walking while a trial records.",
  replay: "Play back a recording CSV stored on the server computer.",
  "serial-text": "One serial bridge (USB) that forwards all sensors as text lines.",
  "xsens-mti": "Xsens MTi sensors, one serial port per sensor.",
  witmotion: "WitMotion sensors, one serial port per sensor.",
};
const SENSORS = ["pelvis", "right_thigh", "right_shank", "right_foot", "left_thigh", "left_shank", "left_foot"];

const PLACEMENT = [
  ["pelvis", "Pelvis", "On the sacrum (S2, midway between the two posterior superior iliac spines), aligned with "
    + "the walking direction: the sensor's x axis points up (cranially), its z axis backwards (posteriorly). "
    + "It may be tilted, but must face backwards: its heading defines the body's."],
  ["thigh", "Thighs", "Lateral, on the iliotibial tract about 5 cm above the patella."],
  ["shank", "Shanks", "Lateral, on the lower third of the shank about 5 cm above the lateral malleolus."],
  ["foot", "Feet", "Dorsal, over the 3rd and 4th metatarsals about 3 cm above the toe joints."],
];

function placementDiagram() {
  // a schematic person seen from behind (for the pelvis) and from the side (legs)
  const dot = (x, y, label) => [s("rect", { x: x - 9, y: y - 7, width: 18, height: 14, rx: 3, class: "sensor-box" }),
    s("text", { x: x + 14, y: y + 5, class: "sensor-label" }, label)];
  return s("svg", { viewBox: "0 0 360 250", class: "placement-svg", role: "img",
    "aria-label": "Where the sensors go: pelvis on the sacrum, thigh and shank on the outer side of the leg, foot on top of the foot" },
  s("g", { class: "body" },
    s("circle", { cx: 80, cy: 24, r: 16 }),
    s("line", { x1: 80, y1: 40, x2: 80, y2: 118 }),
    s("line", { x1: 80, y1: 60, x2: 52, y2: 110 }), s("line", { x1: 80, y1: 60, x2: 108, y2: 110 }),
    s("line", { x1: 80, y1: 118, x2: 64, y2: 236 }), s("line", { x1: 80, y1: 118, x2: 96, y2: 236 }),
    s("line", { x1: 240, y1: 118, x2: 248, y2: 176 }), s("line", { x1: 248, y1: 176, x2: 244, y2: 232 }),
    s("line", { x1: 244, y1: 232, x2: 280, y2: 236 }), s("circle", { cx: 236, cy: 24, r: 16 }),
    s("line", { x1: 236, y1: 40, x2: 240, y2: 118 })),
  dot(80, 112, "pelvis (x up, z back)"),
  s("text", { x: 40, y: 248, class: "view-label" }, "from behind"),
  dot(236, 150, "thigh"), dot(236, 208, "shank"), dot(266, 226, "foot"),
  s("text", { x: 210, y: 248, class: "view-label" }, "from the side"));
}

function placementPanel() {
  return h("section", { class: "card placement", "aria-labelledby": "placement-h" },
    h("h2", { id: "placement-h" }, "Place the sensors"),
    h("div", { class: "placement-body" },
      h("ol", { class: "placement-list" }, PLACEMENT.map(([, name, how]) => h("li", {}, h("strong", {}, `${name}: `), how))),
      placementDiagram()),
    h("p", { class: "note" }, "Thigh, shank and foot sensors may sit in any orientation: the standing "
      + "calibration works it out. Strap them firmly (elastic band and Velcro, or double-sided tape) so they "
      + "cannot slide during walking."));
}

export async function viewNewSession(root, ctx, { patientId }) {
  ctx.setTitle("New session");
  add(root, loading("the devices"));
  let patient;
  let devices;
  try {
    [patient, devices] = await Promise.all([api.patient(patientId), api.devices()]);
  } catch (err) {
    replace(root, heading("New session"), errorBox(describeError(err, "Could not prepare the session")));
    return;
  }
  ctx.setTitle(`New session: ${patient.name}`);
  const ports = devices.serial_ports || [];
  const drivers = devices.drivers || ["simulator"];
  const radios = drivers.map((d, i) => {
    const id = nextId("driver");
    return h("div", { class: "radio-card" },
      h("input", { type: "radio", name: "driver", id, value: d, checked: drivers.includes("simulator") ? d === "simulator" : i === 0 }),
      h("label", { for: id }, h("strong", {}, d), h("span", { class: "muted" }, DRIVER_TEXT[d] || "")));
  });
  const portOptions = [["", "Choose a port"], ...ports.map((p) => [p.device, `${p.device} ${p.description && p.description !== "n/a" ? `(${p.description})` : ""}`.trim()])];
  const presetField = field({ name: "preset", label: "Simulated gait", options: [["normal", "Normal"], ["stiff_knee", "Stiff right knee"], ["crouch", "Crouch gait"]] });
  const replayField = field({ name: "path", label: "Recording file on the server", hint: "Full path of a recording CSV." });
  const portField = field({ name: "port", label: "Serial port of the bridge", options: portOptions });
  const perSensor = SENSORS.map((sensor) => [sensor, field({ name: `port-${sensor}`, label: sensorLabel(sensor), options: [["", "Not used"], ...portOptions.slice(1)] })]);
  const optionBoxes = {
    simulator: h("div", { class: "options" }, presetField.wrap),
    replay: h("div", { class: "options" }, replayField.wrap),
    "serial-text": h("div", { class: "options" }, portField.wrap),
    ports: h("div", { class: "options form-grid" }, perSensor.map(([, f]) => f.wrap)),
  };
  const notes = field({ name: "notes", label: "Session notes", type: "textarea", attrs: { maxlength: 5000 } });
  const portList = ports.length
    ? h("ul", { class: "port-list" }, ports.map((p) => h("li", {}, h("code", {}, p.device), ` ${p.description && p.description !== "n/a" ? p.description : ""}`)))
    : h("p", { class: "muted" }, "No serial ports found on this computer.");
  const summary = h("div", { class: "form-errors", role: "alert", hidden: true });
  const submit = h("button", { type: "submit", class: "btn btn-primary" }, "Connect and continue");
  const fieldset = h("fieldset", { class: "drivers" }, h("legend", {}, "Device"), radios);
  const form = h("form", { class: "card form", novalidate: true, id: "session-form" }, summary,
    fieldset, Object.values(optionBoxes),
    h("details", { class: "ports" }, h("summary", {}, `Serial ports on this computer (${ports.length})`), portList),
    notes.wrap, h("div", { class: "actions" }, submit, linkButton("Cancel", `#/patients/${patientId}`)));
  const chosen = () => (form.querySelector("input[name=driver]:checked") || {}).value || "simulator";
  const sync = () => {
    const d = chosen();
    for (const [k, box] of Object.entries(optionBoxes)) {
      box.hidden = !(k === d || (k === "ports" && ["xsens-mti", "witmotion"].includes(d)));
    }
  };
  fieldset.addEventListener("change", sync);
  sync();
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const d = chosen();
    const device = { driver: d };
    const errors = {};
    const shown = {};
    if (d === "simulator") device.preset = presetField.input.value;
    if (d === "replay") {
      shown.path = replayField;
      if (!replayField.input.value.trim()) errors.path = "enter the path of the recording";
      device.path = replayField.input.value.trim();
    }
    if (d === "serial-text") {
      shown.port = portField;
      if (!portField.input.value) errors.port = "choose the serial port";
      device.port = portField.input.value;
    }
    if (["xsens-mti", "witmotion"].includes(d)) {
      device.ports = {};
      for (const [sensor, f] of perSensor) if (f.input.value) device.ports[sensor] = f.input.value;
      if (!device.ports.pelvis) {
        errors["port-pelvis"] = "the pelvis sensor is required";
        shown["port-pelvis"] = perSensor[0][1];
      }
    }
    if (showFormErrors(summary, shown, errors)) return;
    const body = { device, sensor_placement: Object.fromEntries(PLACEMENT.map(([k, , how]) => [k, how])) };
    if (notes.input.value.trim()) body.notes = notes.input.value.trim();
    await busy(submit, "Connecting…", async () => {
      const sess = await api.createSession(patientId, body);
      ctx.navigate(`#/sessions/${sess.id}`);
    }, ctx, "Could not connect the device");
  });
  add(root, breadcrumbs([["Patients", "#/patients"], [patient.name, `#/patients/${patientId}`], ["New session", null]]),
    heading(`New session for ${patient.name}`),
    stepper(["Device", "Placement", "Calibration", "Record"], 0), form);
}

function stepper(steps, active, onPick) {
  return h("ol", { class: "stepper", "aria-label": "Session steps" }, steps.map((label, i) => {
    const content = [h("span", { class: "step-num", "aria-hidden": "true" }, String(i + 1)), ` ${label}`];
    const attrs = { class: `step ${i < active ? "done" : ""} ${i === active ? "active" : ""}` };
    if (i === active) attrs["aria-current"] = "step";
    const item = h("li", attrs);
    if (onPick && onPick(i, true)) add(item, button(content, () => onPick(i), "step-btn"));
    else add(item, h("span", { class: "step-label" }, content));
    return item;
  }));
}

// --- the session workspace (placement, calibration, live recording) ---------------------------

const STILLNESS_LIMIT_DEG = 2.0;
const CALIBRATION_S = 5;
const REJECT_REASONS = ["The patient moved", "A sensor was loose or slipped", "The posture was not upright",
  "Wrong sensor on a segment"];

function rejectionsKey(id) {
  return `gaitdash.rejections.${id}`;
}

export async function viewSession(root, ctx, { id }) {
  ctx.setTitle(`Session ${id}`);
  add(root, loading("the session"));
  let sess;
  let patient;
  try {
    sess = await api.session(id);
    patient = await api.patient(sess.patient_id);
  } catch (err) {
    replace(root, heading(`Session ${id}`), errorBox(describeError(err, "Could not open the session")));
    return;
  }
  ctx.setTitle(`Session ${id}: ${patient.name}`);
  root.replaceChildren();
  const crumbs = breadcrumbs([["Patients", "#/patients"], [patient.name, `#/patients/${patient.id}`], [`Session ${id}`, null]]);
  if (!sess.live) {
    add(root, crumbs, heading(`Session ${id}: ${patient.name}`),
      h("p", { class: "lead" }, `Started ${fmtDateTime(sess.started_at)} with the ${sess.device.driver} device. `
        + "This session is not live any more (it was ended, or the server restarted): its recorded trials are below."),
      h("div", { class: "head-actions" },
        linkButton("Start a new session", `#/patients/${patient.id}/sessions/new`, "btn btn-primary")),
      h("h2", {}, "Trials"), trialList(id, sess.trials),
      h("h2", {}, "Calibrations"), calibrationHistory(sess.calibrations));
    return;
  }
  const ws = new Workspace(root, ctx, sess, patient, crumbs);
  ctx.onLeave(() => ws.destroy());
  ws.start();
}

function calibrationHistory(cals) {
  if (!cals || !cals.length) return h("p", { class: "muted" }, "No calibration in this session.");
  return h("ul", { class: "plain" }, cals.map((c, i) => h("li", {},
    `Calibration ${i + 1}: ${c.verdict === "accepted" ? "accepted" : `rejected (${c.reason || "no reason given"})`}`
    + (c.spread_deg ? `, largest movement ${num(Math.max(...Object.values(c.spread_deg).filter((v) => typeof v === "number")), 2)}° RMS` : ""))));
}

class Workspace {
  constructor(root, ctx, sess, patient, crumbs) {
    this.root = root;
    this.ctx = ctx;
    this.sess = sess;
    this.id = sess.id;
    this.patient = patient;
    this.engine = { state: sess.live.state, detail: sess.live.detail, trial_id: sess.live.trial_id,
      calibration: sess.live.calibration };
    this.sensors = sess.live.sensors || [];
    this.accepted = false;
    this.step = { connected: 0, calibrating: 1, calibration_check: 1, calibration_failed: 1, calibrated: 1,
      recording: 2, stopped: 2 }[this.engine.state] ?? 0;
    this.countdown = null;
    this.chart = null;
    this.trialStartedAt = null;
    this.timers = [];
    try {
      this.rejections = JSON.parse(sessionStorage.getItem(rejectionsKey(this.id)) || "[]");
    } catch {
      this.rejections = [];
    }
    // always visible: link state, sensor strip, drop-out banner
    this.linkEl = h("span", { class: "link-state", role: "status" }, "Connecting to the live data…");
    this.strip = h("ul", { class: "sensor-strip", "aria-label": "Sensor status" });
    this.banner = h("div", { class: "dropout-banner", role: "alert", hidden: true, id: "dropout-banner" });
    this.stateEl = h("span", { class: "engine-state" });
    this.endBox = h("span", { class: "end-box" });
    this.stepperBox = h("div");
    this.panel = h("div", { class: "panel" });
    add(root, crumbs, heading(`Session ${this.id}: ${patient.name}`, this.endBox),
      h("div", { class: "status-bar", id: "status-bar" },
        h("div", { class: "status-line" }, h("span", { class: "muted" }, "Device: "), this.stateEl, this.linkEl),
        this.strip, this.banner),
      this.stepperBox, this.panel);
    this.renderEnd();
    this.renderStrip();
    this.render();
  }

  start() {
    this.socket = new LiveSocket(this.id, {
      onMessage: (m) => this.onMessage(m),
      onConnection: (c) => this.onConnection(c),
      checkAlive: async () => Boolean((await api.session(this.id)).live),
    });
    this.socket.connect();
    this.timers.push(setInterval(() => this.tick(), 100));
  }

  destroy() {
    if (this.socket) this.socket.close();
    for (const t of this.timers) clearInterval(t);
    if (this.chart) this.chart.destroy();
    this.chart = null;
    window.gaitdashLive = undefined;
  }

  // --- messages -------------------------------------------------------------------------
  onConnection(c) {
    if (c.state === "open") text(this.linkEl, "Live data: connected");
    else if (c.state === "connecting") text(this.linkEl, "Connecting to the live data…");
    else if (c.state === "reconnecting") {
      text(this.linkEl, c.delayMs ? `Live data lost: reconnecting in ${(c.delayMs / 1000).toFixed(1)} s (attempt ${c.attempt})`
        : "Live data lost: reconnecting…");
    } else if (c.state === "closed") {
      text(this.linkEl, `Live data ended: ${c.reason}`);
      this.engine.state = "closed";
      this.render();
    }
    this.linkEl.classList.toggle("bad", c.state !== "open");
  }

  onMessage(m) {
    if (m.type === "angles") {
      if (this.chart) this.chart.push(m);
    } else if (m.type === "status") {
      this.sensors = m.sensors || [];
      this.statusAt = performance.now();
      this.renderStrip();
    } else if (m.type === "state") {
      const prev = this.engine.state;
      this.engine = { state: m.state, detail: m.detail, trial_id: m.trial_id, calibration: m.calibration };
      if (m.state === "calibrating" && prev !== "calibrating") {
        this.countdown = performance.now();
        this.accepted = false;
        this.step = 1;
      }
      if (m.state === "recording" && prev !== "recording") {
        this.trialStartedAt = this.trialStartedAt || Date.now();
        this.step = 2;
      }
      if (m.state !== "recording") this.trialStartedAt = null;
      if (m.state === "closed") text(this.linkEl, "Session ended");
      this.render();
    }
  }

  tick() {
    if (this.countdownEl && this.countdown !== null) {
      const left = CALIBRATION_S - (performance.now() - this.countdown) / 1000;
      text(this.countdownEl, left > 0 ? String(Math.ceil(left)) : "…");
      if (this.countdownBar) this.countdownBar.value = Math.min(CALIBRATION_S, CALIBRATION_S - Math.max(0, left));
      if (this.countdownText) text(this.countdownText, left > 0 ? `Hold still: ${left.toFixed(1)} s left` : "Checking the calibration…");
    }
    if (this.timerEl && this.trialStartedAt) text(this.timerEl, fmtClock((Date.now() - this.trialStartedAt) / 1000));
    if (this.statusAt && performance.now() - this.statusAt > 2000 && !this.staleShown) {
      this.staleShown = true;
      this.renderStrip();
    }
  }

  // --- always-visible parts ----------------------------------------------------------------
  renderStrip() {
    const stale = this.statusAt && performance.now() - this.statusAt > 2000;
    this.staleShown = Boolean(stale);
    const problems = [];
    replace(this.strip, this.sensors.map((st) => {
      const problem = sensorProblem(st);
      if (problem) problems.push(problem);
      const rate = st.rate_hz ? `${Math.round(st.rate_hz)} Hz` : "waiting";
      return h("li", { class: `sensor-pill ${problem ? "bad" : "ok"}`, dataset: { sensor: st.sensor } },
        h("span", { class: "dot", "aria-hidden": "true" }), h("span", { class: "sensor-name" }, sensorLabel(st.sensor)),
        h("span", { class: "sensor-rate" }, problem ? "no data" : rate),
        h("span", { class: "visually-hidden" }, problem ? `: ${problem}` : ": receiving"));
    }));
    if (problems.length) {
      replace(this.banner, h("strong", {}, problems.length === 1 ? "A sensor dropped out. " : `${problems.length} sensors dropped out. `),
        `${problems.join("; ")}. Check that it is switched on, charged and within range`
        + `${this.engine.state === "recording" ? "; the trial keeps recording, the missing samples are marked as gaps" : ""}.`);
      this.banner.hidden = false;
    } else {
      this.banner.hidden = true;
      this.banner.replaceChildren();
    }
  }

  renderEnd() {
    const endBtn = button("End session", () => {
      replace(this.endBox, h("span", {}, "Disconnect the sensors and end this session? "),
        button("Yes, end session", async (ev) => {
          await busy(ev.currentTarget, "Ending…", async () => {
            await api.closeSession(this.id);
            this.ctx.navigate(`#/patients/${this.patient.id}`);
          }, this.ctx, "Could not end the session");
        }, "btn btn-danger"),
        button("Keep it open", () => this.renderEnd(), "btn"));
      this.endBox.querySelector(".btn-danger").focus();
    }, "btn", { id: "end-session" });
    replace(this.endBox, endBtn);
  }

  render() {
    const stateWords = {
      connected: "connected", calibrating: "calibrating", calibration_check: "checking the calibration",
      calibrated: "calibrated", calibration_failed: "calibration failed", recording: "recording",
      stopped: "ready", closed: "session ended",
    };
    const detail = this.engine.detail && this.engine.detail.length <= 40 && this.engine.detail !== this.engine.state
      ? ` (${this.engine.detail})` : ""; // long details (a refusal) are in the panel below
    text(this.stateEl, `${stateWords[this.engine.state] || this.engine.state}${detail} · `);
    const canRecord = this.engine.calibration && this.engine.calibration.accepted
      && (this.accepted || ["recording", "stopped"].includes(this.engine.state));
    replace(this.stepperBox, stepper(["Device", "Placement", "Calibration", "Record"], this.step + 1, (i, ask) => {
      const ok = i === 1 || i === 2 || (i === 3 && canRecord);
      if (ask) return ok && i !== this.step + 1 && this.engine.state !== "recording" && this.engine.state !== "closed";
      this.step = i - 1;
      this.render();
      return true;
    }));
    if (this.engine.state === "closed") {
      this.disposeChart();
      replace(this.panel, h("section", { class: "card" }, h("h2", {}, "This session has ended"),
        h("p", {}, "The sensors are disconnected. Recorded trials stay on the patient's page."),
        linkButton("Back to the patient", `#/patients/${this.patient.id}`, "btn btn-primary")));
      return;
    }
    if (this.step === 0) this.renderPlacement();
    else if (this.step === 1) this.renderCalibration();
    else this.renderRecord();
  }

  disposeChart() {
    if (this.chart) this.chart.destroy();
    this.chart = null;
    this.recordPanel = null;
    this.timerEl = null;
  }

  renderPlacement() {
    this.disposeChart();
    this.countdownEl = null;
    const next = button("Sensors are in place: go to calibration", () => {
      this.step = 1;
      this.render();
      this.panel.querySelector("button.btn-primary")?.focus();
    }, "btn btn-primary", { id: "to-calibration" });
    replace(this.panel, placementPanel(), h("div", { class: "actions" }, next));
  }

  renderCalibration() {
    this.disposeChart();
    this.countdownEl = null;
    const st = this.engine.state;
    const cal = this.engine.calibration;
    const box = h("section", { class: "card calibration", "aria-labelledby": "cal-h" }, h("h2", { id: "cal-h" }, "Standing calibration"));
    const history = this.rejections.length ? h("div", { class: "rejections" }, h("h3", {}, "Rejected earlier in this session"),
      h("ul", { class: "plain" }, this.rejections.map((r) => h("li", {}, `${r.at}: ${r.reason}`)))) : null;
    if (st === "calibrating" || st === "calibration_check") {
      if (this.countdown === null) this.countdown = performance.now();
      this.countdownEl = h("div", { class: "countdown", "aria-hidden": "true" }, "5");
      this.countdownBar = h("progress", { max: CALIBRATION_S, value: 0, class: "countdown-bar", "aria-label": "Calibration progress" });
      this.countdownText = h("p", { class: "countdown-text", role: "timer", "aria-live": "off" }, "Hold still");
      add(box, h("p", { class: "lead" }, "The patient stands upright and still, feet hip-width apart, arms by the sides, looking ahead."),
        h("div", { class: "countdown-wrap", id: "countdown" }, this.countdownEl, h("div", {}, this.countdownText, this.countdownBar)),
        this.sensorChecklist());
      replace(this.panel, box);
      this.tick();
      return;
    }
    this.countdown = null;
    const startBtn = (label) => button(label, (ev) => this.calibrate(ev.currentTarget), "btn btn-primary", { id: "start-calibration" });
    if (st === "calibrated" && cal && cal.accepted && !this.accepted) {
      const reasonName = nextId("reason");
      const other = h("input", { type: "text", id: `${reasonName}-other`, maxlength: 200, "aria-label": "Other reason" });
      const reasons = h("fieldset", { class: "reasons" }, h("legend", {}, "Reject: why?"),
        [...REJECT_REASONS, "Other"].map((r, i) => {
          const rid = `${reasonName}-${i}`;
          return h("div", { class: "radio-line" }, h("input", { type: "radio", name: reasonName, id: rid, value: r, checked: i === 0 }),
            h("label", { for: rid }, r), r === "Other" ? other : null);
        }));
      add(box, h("p", { class: "verdict ok" }, "The sensors were still enough. Accept this calibration, or reject it and try again."),
        this.spreadTable(cal.spread_deg), this.calNotes(cal),
        h("div", { class: "actions" },
          button("Accept calibration", () => {
            this.accepted = true;
            this.step = 2;
            this.render();
          }, "btn btn-primary", { id: "accept-calibration" })),
        h("details", { class: "reject-box" }, h("summary", {}, "Reject and try again"), reasons,
          button("Reject and calibrate again", (ev) => {
            const picked = reasons.querySelector("input[type=radio]:checked");
            let reason = picked ? picked.value : "Other";
            if (reason === "Other") reason = other.value.trim() || "Other (no reason given)";
            this.rejections.push({ at: new Date().toLocaleTimeString(), reason });
            try {
              sessionStorage.setItem(rejectionsKey(this.id), JSON.stringify(this.rejections));
            } catch { /* kept in this page only */ }
            this.calibrate(ev.currentTarget);
          }, "btn", { id: "reject-calibration" })), history);
    } else if (st === "calibration_failed" && cal) {
      add(box, h("p", { class: "verdict bad", role: "alert" }, `The calibration was refused: ${cal.reason || this.engine.detail}`),
        cal.spread_deg && typeof cal.spread_deg === "object" ? this.spreadTable(cal.spread_deg) : null,
        h("p", {}, "Check the sensors, ask the patient to stand still, then try again."),
        h("div", { class: "actions" }, startBtn("Try again")), history);
    } else {
      add(box, 
        h("ol", { class: "steps-list" },
          h("li", {}, "Check that every sensor above says it is receiving."),
          h("li", {}, "Ask the patient to stand upright and still, feet hip-width apart, arms by the sides, looking ahead."),
          h("li", {}, "Start the calibration and keep still for the 5 seconds of the countdown.")),
        this.sensorChecklist(),
        h("div", { class: "actions" }, startBtn(cal && cal.accepted ? "Calibrate again (5 s)" : "Start calibration (5 s)"),
          cal && cal.accepted && ["calibrated", "stopped"].includes(st)
            ? button("Keep the current calibration", () => { this.accepted = true; this.step = 2; this.render(); }, "btn") : null),
        history);
    }
    replace(this.panel, box);
  }

  sensorChecklist() {
    return h("ul", { class: "check-list", "aria-label": "Sensors" }, this.sensors.map((st) => {
      const problem = sensorProblem(st);
      return h("li", { class: problem ? "bad" : "ok" }, h("span", { class: "mark", "aria-hidden": "true" }, problem ? "✗" : "✓"),
        ` ${sensorLabel(st.sensor)}: ${problem ? problem.replace(`${sensorLabel(st.sensor)} `, "") : `receiving ${Math.round(st.rate_hz || 0)} Hz`}`);
    }));
  }

  spreadTable(spread) {
    const rows = Object.entries(spread || {});
    const still = (v) => typeof v === "number" && v <= STILLNESS_LIMIT_DEG;
    return h("table", { class: "data spread", id: "spread-table" },
      h("caption", {}, `Stillness per sensor: movement during the 5 s (RMS, limit ${STILLNESS_LIMIT_DEG.toFixed(1)}°)`),
      h("thead", {}, h("tr", {}, ["Sensor", "Movement", "", "Verdict"].map((c) => h("th", { scope: "col" }, c)))),
      h("tbody", {}, rows.map(([sensor, v]) => h("tr", { class: still(v) ? "ok" : "bad" },
        h("th", { scope: "row" }, sensorLabel(sensor)),
        h("td", { class: "num" }, typeof v === "number" ? `${v.toFixed(2)}°` : "—"),
        h("td", {}, h("meter", { min: 0, max: 2 * STILLNESS_LIMIT_DEG, low: STILLNESS_LIMIT_DEG * 0.5,
          high: STILLNESS_LIMIT_DEG, optimum: 0, value: typeof v === "number" ? Math.min(v, 2 * STILLNESS_LIMIT_DEG) : 0,
          "aria-label": `${sensorLabel(sensor)} movement` })),
        h("td", {}, still(v) ? "Still" : "Moved too much")))));
  }

  calNotes(cal) {
    const items = [];
    const warned = (cal.warnings || []).some((w) => /pelvis/i.test(w));
    if (typeof cal.pelvis_tilt_deg === "number" && !warned) items.push(`Pelvis sensor tilt from vertical: ${cal.pelvis_tilt_deg.toFixed(0)}° (the calibration corrects tilt up to 45°).`);
    for (const w of cal.warnings || []) items.push(`Note: ${w}.`);
    return items.length ? h("ul", { class: "plain notes" }, items.map((t) => h("li", {}, t))) : null;
  }

  async calibrate(btn) {
    await busy(btn, "Starting…", async () => {
      await api.calibrate(this.id);
      this.countdown = performance.now();
      this.accepted = false;
      if (this.engine.state !== "calibrating") {
        this.engine = { ...this.engine, state: "calibrating" };
        this.render();
      }
    }, this.ctx, "Could not start the calibration");
  }

  renderRecord() {
    this.countdownEl = null;
    const st = this.engine.state;
    const recording = st === "recording";
    if (!this.recordPanel) {
      this.startBtn = button("Start trial", (ev) => this.startTrial(ev.currentTarget), "btn btn-primary btn-big", { id: "start-trial" });
      this.stopBtn = button("Stop trial", (ev) => this.stopTrial(ev.currentTarget), "btn btn-danger btn-big", { id: "stop-trial" });
      this.timerEl = h("span", { class: "trial-timer", id: "trial-timer", role: "timer", "aria-label": "Trial time" }, "00:00.0");
      this.trialLabel = h("span", { class: "trial-label" });
      this.recordNote = h("p", { class: "record-note", role: "status" });
      this.chartBox = h("div", { class: "live-charts", id: "live-charts" }, loading("the live charts"));
      this.trialsBox = h("div", { class: "session-trials" });
      const legend = h("p", { class: "legend" }, ["right", "left"].map((side) => h("span", { class: "legend-item" },
        h("span", { class: "swatch", style: `background:${SIDE_COLORS[side]}` }), `${SIDE_LABELS[side]} leg`)),
      h("span", { class: "muted" }, "Last 10 seconds, degrees"));
      this.recordPanel = h("section", { class: "record", "aria-labelledby": "rec-h" },
        h("h2", { id: "rec-h", class: "visually-hidden" }, "Live angles and recording"),
        h("div", { class: "record-controls card" }, this.startBtn, this.stopBtn,
          h("div", { class: "timer-box" }, this.trialLabel, this.timerEl), this.recordNote, legend,
          button("Recalibrate", () => { this.step = 1; this.accepted = false; this.render(); }, "btn", { id: "recalibrate" })),
        this.chartBox, h("h2", {}, "Trials in this session"), this.trialsBox);
      replace(this.panel, this.recordPanel);
      this.chart = new LiveChart(this.chartBox, { sides: ["right", "left"], windowS: 10 });
      window.gaitdashLive = this.chart; // read-only numbers for tests and bench/browser_live.py
      const panel = this.recordPanel;
      this.chart.init().then(() => {
        // the sticky sensor bar stays on top; the controls and the 3 x 3 charts fill the screen
        if (this.recordPanel !== panel) return;
        const bar = document.getElementById("status-bar");
        const top = panel.getBoundingClientRect().top + window.scrollY - (bar ? bar.offsetHeight : 0) - 6;
        window.scrollTo({ top: Math.max(0, top), behavior: "instant" });
      }).catch((err) => replace(this.chartBox, errorBox(describeError(err, "Live charts unavailable"))));
      this.refreshTrials();
    }
    this.startBtn.hidden = recording;
    this.stopBtn.hidden = !recording;
    this.startBtn.disabled = this.busyTrial || !["calibrated", "stopped"].includes(st);
    this.stopBtn.disabled = Boolean(this.busyTrial);
    if (recording) {
      text(this.trialLabel, `Trial ${this.engine.trial_id} recording `);
      if (!this.trialStartedAt) this.trialStartFromServer();
    } else {
      text(this.trialLabel, "No trial recording ");
      text(this.timerEl, "00:00.0");
    }
    text(this.recordNote, recording ? "The patient walks. Stop at the end of the walk."
      : st === "stopped" && this.engine.detail ? `Last trial: ${this.engine.detail}.` : "Start when the patient is ready to walk.");
  }

  async trialStartFromServer() {
    try {
      const sess = await api.session(this.id);
      const t = sess.trials.find((x) => x.id === this.engine.trial_id);
      if (t && t.started_at && !this.trialStartedAt) this.trialStartedAt = Date.parse(t.started_at);
    } catch { /* the timer starts from now */ }
    if (!this.trialStartedAt) this.trialStartedAt = Date.now();
  }

  async refreshTrials() {
    try {
      const sess = await api.session(this.id);
      if (this.trialsBox) replace(this.trialsBox, trialList(this.id, sess.trials));
    } catch (err) {
      if (this.trialsBox) replace(this.trialsBox, errorBox(describeError(err, "Could not list the trials")));
    }
  }

  async startTrial(btn) {
    this.busyTrial = true;
    await busy(btn, "Starting…", async () => {
      const out = await api.startTrial(this.id);
      this.trialStartedAt = Date.now();
      this.engine = { ...this.engine, state: "recording", trial_id: out.id };
    }, this.ctx, "Could not start the trial");
    this.busyTrial = false;
    this.render();
    if (this.engine.state === "recording") this.stopBtn.focus();
  }

  async stopTrial(btn) {
    const trialId = this.engine.trial_id;
    this.busyTrial = true;
    text(this.recordNote, "Stopping and analysing the trial…");
    const ok = await busy(btn, "Analysing…", async () => {
      await api.stopTrial(trialId);
      return true;
    }, this.ctx, "Could not stop the trial");
    this.busyTrial = false;
    if (ok) this.ctx.navigate(`#/sessions/${this.id}/trials/${trialId}`);
    else this.render();
  }
}

// --- results -----------------------------------------------------------------------------

const TABLE6 = [
  ["HFE1", "Maximum hip flexion in stance"], ["HFE2", "Maximum hip extension in stance"],
  ["HFE3", "Maximum hip flexion in swing"], ["KFE1", "Maximum knee flexion in loading response"],
  ["KFE2", "Maximum knee extension in stance"], ["KFE3", "Maximum knee flexion in swing"],
  ["AFE1", "Maximum plantarflexion in loading response"], ["AFE2", "Maximum dorsiflexion in stance"],
  ["AFE3", "Maximum plantarflexion in swing"],
];

export async function viewResults(root, ctx, { sessionId, trialId }) {
  ctx.setTitle(`Trial ${trialId} results`);
  add(root, loading("the results (the first time, the trial is analysed now)"));
  let sess;
  let patient;
  let analysis;
  let analysisError = null;
  try {
    sess = await api.session(sessionId);
    patient = await api.patient(sess.patient_id);
  } catch (err) {
    replace(root, heading(`Trial ${trialId}`), errorBox(describeError(err, "Could not load the trial")));
    return;
  }
  try {
    analysis = await api.analysis(trialId);
  } catch (err) {
    analysisError = err;
  }
  const trial = sess.trials.find((t) => String(t.id) === String(trialId)) || {};
  ctx.setTitle(`Trial ${trialId}: ${patient.name}`);
  const csv = h("a", { class: "btn", href: api.recordingCsvUrl(trialId), download: `trial-${trialId}.csv`, id: "export-csv" }, "Download recording (CSV)");
  const zip = h("a", { class: "btn", href: api.exportZipUrl(trialId), download: `trial-${trialId}.zip`, id: "export-zip",
    title: "Angles, events, cycles, curves and parameters as CSV, and OpenSim .mot/.sto files" }, "Trial data (ZIP)");
  const pdf = h("a", { class: "btn", href: api.reportPdfUrl(sessionId, trialId), download: `report-trial-${trialId}.pdf`,
    id: "export-pdf" }, "PDF report");
  const exports = h("div", { class: "head-actions" }, csv, zip, pdf,
    sess.live ? linkButton("Back to the live session", `#/sessions/${sessionId}`, "btn btn-primary", { id: "back-to-session" }) : null);
  replace(root,
    breadcrumbs([["Patients", "#/patients"], [patient.name, `#/patients/${patient.id}`], [`Session ${sessionId}`, `#/sessions/${sessionId}`], [`Trial ${trialId}`, null]]),
    heading(`Trial ${trialId}: ${patient.name}`, exports),
    h("p", { class: "lead" }, `Recorded ${fmtDateTime(trial.started_at)} · ${trialDuration(trial)} · ${trial.n_samples || 0} samples`));
  if (analysisError) {
    add(root, errorBox(describeError(analysisError, "This trial could not be analysed")),
      h("p", {}, "The recording is kept: you can still download it above."));
    return;
  }
  const sides = ["right", "left"].filter((sd) => analysis.sides && analysis.sides[sd]);
  const curvesBox = h("div", { class: "cycle-charts", id: "cycle-charts" }, loading("the curves"));
  const legend = h("p", { class: "legend" }, sides.map((side) => h("span", { class: "legend-item" },
    h("span", { class: "swatch", style: `background:${SIDE_COLORS[side]}` }),
    `${SIDE_LABELS[side]}: mean ± SD of ${analysis.sides[side].cycles} cycles`)),
  h("span", { class: "legend-item" }, h("span", { class: "dash-swatch", "aria-hidden": "true" }), "toe off: stance | swing"));
  add(root, 
    h("section", { "aria-labelledby": "curves-h" }, h("h2", { id: "curves-h" }, "Joint angles over the gait cycle"),
      h("p", { class: "muted" }, "0 % and 100 % are heel strikes of the same foot; the dashed line is toe off (stance before it, swing after)."),
      legend, curvesBox),
    h("div", { class: "results-tables" },
      h("section", { class: "card", "aria-labelledby": "t6-h" }, h("h2", { id: "t6-h" }, "Discrete parameters (Table 6)"),
        parameterTable(analysis, sides)),
      h("section", { class: "card", "aria-labelledby": "st-h" }, h("h2", { id: "st-h" }, "Spatio-temporal parameters"),
        spatioTable(analysis, sides)),
      h("section", { class: "card", "aria-labelledby": "rej-h" }, h("h2", { id: "rej-h" }, "Rejected cycles"),
        rejectionsTable(analysis, sides)),
      h("section", { class: "card wide", "aria-labelledby": "cyc-h" }, h("h2", { id: "cyc-h" }, "Cycles that count"),
        cycleChoice(analysis, sides, trialId, ctx)),
      h("section", { class: "card", "aria-labelledby": "calr-h" }, h("h2", { id: "calr-h" }, "Calibration"),
        calibrationSummary(analysis.calibration))));
  // normal bands are optional: without them (e.g. no normative data) the curves still show
  let normative = null;
  try {
    normative = await api.normative(trialId);
    const ref = normative.reference;
    const note = `Grey band: normal range (mean ± SD), ${ref.label} — ${ref.population}; ` +
      `${ref.measurement}. IMU frames can differ from marker-based frames by a constant offset: ` +
      "compare shapes and ranges.";
    add(legend, h("span", { class: "legend-item" },
      h("span", { class: "swatch", style: "background:rgba(120,120,120,0.35)" }), "normal range"));
    curvesBox.before(h("p", { class: "muted", id: "normative-note" }, note));
  } catch (err) {
    normative = null;
  }
  try {
    const purge = await drawCycleCurves(curvesBox, analysis.curves || {}, normative);
    ctx.onLeave(purge);
  } catch (err) {
    replace(curvesBox, errorBox(describeError(err, "Curves unavailable")));
  }
}

function sideHeaders(sides, first) {
  return h("thead", {}, h("tr", {}, h("th", { scope: "col" }, first),
    sides.map((sd) => h("th", { scope: "col", class: `num side-${sd}` }, SIDE_LABELS[sd]))));
}

function parameterTable(a, sides) {
  return h("table", { class: "data params", id: "param-table" },
    h("caption", {}, "Degrees, mean (SD) over the accepted cycles"),
    sideHeaders(sides, "Parameter"),
    h("tbody", {}, TABLE6.map(([code, label]) => h("tr", {},
      h("th", { scope: "row" }, h("abbr", { title: label }, code), h("span", { class: "param-label" }, ` ${label}`)),
      sides.map((sd) => h("td", { class: "num" }, meanSd((a.sides[sd].parameters || {})[code])))))));
}

function spatioTable(a, sides) {
  const si = a.symmetry_index_percent || {};
  const rows = [
    ["Accepted cycles", (sd) => String(a.sides[sd].cycles ?? "—")],
    ["Cadence (steps/min)", (sd) => num(a.sides[sd].cadence_steps_per_min, 1)],
    ["Stride time (s)", (sd) => meanSd(a.sides[sd].stride_time_s, 2), "stride_time_s"],
    ["Step time (s)", (sd) => meanSd(a.sides[sd].step_time_s, 2), "step_time_s"],
    ["Stance (% of cycle)", (sd) => meanSd(a.sides[sd].stance_percent, 1), "stance_percent"],
    ["Swing (% of cycle)", (sd) => meanSd(a.sides[sd].swing_percent, 1), "swing_percent"],
  ];
  const showSi = sides.length === 2;
  return h("table", { class: "data spatio", id: "spatio-table" },
    h("caption", {}, "Mean (SD); symmetry index: 0 % is perfectly symmetric"),
    h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "Parameter"),
      sides.map((sd) => h("th", { scope: "col", class: "num" }, SIDE_LABELS[sd])),
      showSi ? h("th", { scope: "col", class: "num" }, "Symmetry index") : null)),
    h("tbody", {}, rows.map(([label, f, key]) => h("tr", {}, h("th", { scope: "row" }, label),
      sides.map((sd) => h("td", { class: "num" }, f(sd))),
      showSi ? h("td", { class: "num" }, key && typeof si[key] === "number" ? `${num(si[key], 1)} %` : "—") : null))));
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
      const auto = !c.accepted && c.reason !== CLINICIAN_REASON;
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

function calibrationSummary(cal) {
  if (!cal) return h("p", { class: "muted" }, "No calibration information.");
  const spread = Object.values(cal.spread_deg || {}).filter((v) => typeof v === "number");
  return h("ul", { class: "plain" },
    cal.window ? h("li", {}, `Window: ${num(cal.window[0], 1)} to ${num(cal.window[1], 1)} s of the export`) : null,
    spread.length ? h("li", {}, `Largest sensor movement: ${Math.max(...spread).toFixed(2)}° RMS (limit ${STILLNESS_LIMIT_DEG.toFixed(1)}°)`) : null,
    typeof cal.pelvis_tilt_deg === "number" ? h("li", {}, `Pelvis sensor tilt: ${cal.pelvis_tilt_deg.toFixed(0)}°`) : null,
    (cal.warnings || []).map((w) => h("li", {}, `Note: ${w}`)));
}

