// #/patients/:id/sessions/new: the device step. The drivers the server offers (simulator
// preselected), the serial ports it sees, the port choice for serial drivers, notes.

import { api } from "../api.js";
import { h, nextId } from "../dom.js";
import { sensorLabel } from "../live.js";
import { limitsNow } from "../parameters.js";
import {
  add, breadcrumbs, busy, failPage, field, formSummary, heading, linkButton, loading, SESSION_STEPS, showFormErrors,
  stepper,
} from "../widgets.js";
import { PLACEMENT } from "./session-placement.js";

const DRIVER_TEXT = {
  simulator: "Built-in simulator: seven simulated sensors at 100 Hz, standing still, walking while a trial records.",
  replay: "Play back a recording CSV stored on the server computer.",
  "serial-text": "One serial bridge (USB) that forwards all sensors as text lines.",
  "xsens-mti": "Xsens MTi sensors, one serial port per sensor.",
  witmotion: "WitMotion sensors, one serial port per sensor.",
};
const SENSORS = ["pelvis", "right_thigh", "right_shank", "right_foot", "left_thigh", "left_shank", "left_foot"];

export async function viewNewSession(root, ctx, { patientId }) {
  ctx.setTitle("New session");
  add(root, loading("the devices"));
  let patient;
  let devices;
  try {
    [patient, devices] = await Promise.all([api.patient(patientId), api.devices()]);
  } catch (err) {
    failPage(root, "New session", err, "Could not prepare the session");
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
  const presetField = field({ name: "preset", label: "Simulated gait", hint: "The first walk's; each walk can change it on the record step.", options: [["normal", "Normal"], ["stiff_knee", "Stiff right knee"], ["crouch", "Crouch gait"]] });
  const replayField = field({ name: "recording", label: "Recording on the server", hint: "File name of a recording CSV in the server's recordings folder (<data dir>/recordings)." });
  const portField = field({ name: "port", label: "Serial port of the bridge", options: portOptions });
  const perSensor = SENSORS.map((sensor) => [sensor, field({ name: `port-${sensor}`, label: sensorLabel(sensor), options: [["", "Not used"], ...portOptions.slice(1)] })]);
  const optionBoxes = {
    simulator: h("div", { class: "options" }, presetField.wrap),
    replay: h("div", { class: "options" }, replayField.wrap),
    "serial-text": h("div", { class: "options" }, portField.wrap),
    ports: h("div", { class: "options form-grid" }, perSensor.map(([, f]) => f.wrap)),
  };
  const notes = field({ name: "notes", label: "Session notes", type: "textarea", attrs: { maxlength: limitsNow().notes } });
  const portList = ports.length
    ? h("ul", { class: "port-list" }, ports.map((p) => h("li", {}, h("code", {}, p.device), ` ${p.description && p.description !== "n/a" ? p.description : ""}`)))
    : h("p", { class: "muted" }, "No serial ports found on this computer.");
  const summary = formSummary();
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
      shown.recording = replayField;
      if (!replayField.input.value.trim()) errors.recording = "enter the name of the recording";
      device.recording = replayField.input.value.trim();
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
    stepper(SESSION_STEPS, 0), form);
}
