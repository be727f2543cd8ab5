// #/patients/new and #/patients/:id/edit: the patient's details, checked before sending
// (the server's own messages are shown the same way); editing sends only changed fields.

import { api, fieldErrors } from "../api.js";
import { h } from "../dom.js";
import { limitsNow } from "../parameters.js";
import {
  add, breadcrumbs, failPage, field, formSummary, heading, linkButton, loading, showFormErrors, showFormFailure,
} from "../widgets.js";

/** The patient's fields; the longest texts are the server's (limitsNow). */
const patientFields = (lim) => [
  { name: "name", label: "Name", required: true, attrs: { maxlength: lim.patient_name, autocomplete: "off" } },
  { name: "identifier", label: "Identifier", hint: "Hospital or study number.", attrs: { maxlength: lim.identifier, autocomplete: "off" } },
  { name: "birth_date", label: "Birth date", type: "date" },
  { name: "sex", label: "Sex", options: [["", "Not given"], ["female", "Female"], ["male", "Male"], ["other", "Other"], ["unknown", "Unknown"]] },
  { name: "height_cm", label: "Height (cm)", type: "number", attrs: { min: 31, max: 259, step: "0.1", inputmode: "decimal" } },
  { name: "mass_kg", label: "Mass (kg)", type: "number", attrs: { min: 1.1, max: 399, step: "0.1", inputmode: "decimal" } },
  { name: "affected_side", label: "Affected side", options: [["", "Not given"], ["left", "Left"], ["right", "Right"], ["both", "Both"], ["none", "None"]] },
  { name: "diagnosis", label: "Diagnosis", attrs: { maxlength: lim.diagnosis } },
  { name: "notes", label: "Notes", type: "textarea", attrs: { maxlength: lim.notes } },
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
      failPage(root, "Edit patient", err, "Could not load the patient");
      return;
    }
    root.replaceChildren();
  }
  const summary = formSummary();
  const fields = {};
  for (const def of patientFields(limitsNow())) fields[def.name] = field(def);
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
      else showFormFailure(summary, err, "Could not save the patient");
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
