// Pieces that several screens use: page heading and error box, buttons and links, form
// fields with their messages, breadcrumbs, the step bar, the trial list, legend swatches.

import { api, describeError } from "./api.js";
import { append, h, nextId, replace, text } from "./dom.js";
import { recordedText, trialDuration, TRIAL_STATES, trialIdText, trialName } from "./format.js";

/** add(el, child, ...): append children (strings, nodes, arrays, null skipped). */
export const add = (el, ...children) => append(el, children);

export function heading(title, ...after) {
  return h("div", { class: "page-head" }, h("h1", { tabindex: "-1" }, title), ...after);
}

export function loading(what) {
  return h("p", { class: "loading", role: "status" }, `Loading ${what}…`);
}

/** What went wrong, in words: describeError(err, action) in an alert box. */
export function errorBox(err, action) {
  return h("div", { class: "inline-error", role: "alert" }, h("p", {}, describeError(err, action)));
}

/** The page could not be shown: its heading, the reason in words, then `after`. */
export function failPage(root, title, err, action, ...after) {
  replace(root, heading(title), errorBox(err, action), ...after);
}

export function button(label, onclick, cls = "btn", extra = {}) {
  return h("button", { type: "button", class: cls, onclick, ...extra }, label);
}

export function linkButton(label, href, cls = "btn", extra = {}) {
  return h("a", { class: cls, href, ...extra }, label);
}

/** Run an async action with its button disabled and a busy label; errors -> ctx.notify. */
export async function busy(btn, label, fn, ctx, action) {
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
export function field({ name, label, type = "text", required = false, hint, options, attrs = {} }) {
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

/** The (hidden until needed) summary of a form's errors, at its top. */
export function formSummary() {
  return h("div", { class: "form-errors", role: "alert", hidden: true });
}

/** The form was refused as a whole (not field by field): why, in its summary. */
export function showFormFailure(summary, err, action) {
  replace(summary, h("p", {}, describeError(err, action)));
  summary.hidden = false;
}

/** Show per-field messages and a summary; focus the first bad field. */
export function showFormErrors(summary, fields, errors) {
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

/** breadcrumbs([["Patients", "#/patients"], ["Ann", null]]): the last one is the page. */
export function breadcrumbs(items) {
  return h("nav", { class: "breadcrumbs", "aria-label": "You are here" }, h("ol", {},
    items.map(([label, href]) => h("li", {}, href ? h("a", { href }, label)
      : h("span", { "aria-current": "page" }, label)))));
}

export const SESSION_STEPS = ["Device", "Placement", "Calibration", "Record"];

/** The session steps; onPick(i, true) says whether step i is a button, onPick(i) goes there. */
export function stepper(steps, active, onPick) {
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

export function sortNewestFirst(items, key = "started_at") {
  return [...items].sort((a, b) => String(b[key] || "").localeCompare(String(a[key] || "")) || (b.id - a.id));
}

/** A walk's state as a badge: "Not analysed" (with the reason as its tooltip) for a walk
 * whose analysis failed, never the green "Recorded". */
export function trialBadge(t) {
  if (t.state !== "recording" && t.analysis_problem) {
    return h("span", { class: "badge badge-failed", title: t.analysis_problem }, "Not analysed");
  }
  return h("span", { class: `badge badge-${t.state}` }, TRIAL_STATES[t.state] || t.state);
}

/** "Analyse again" for a walk whose analysis failed: POST, then `after()` (e.g. reload). */
export function analyseAgainButton(trialId, ctx, after, label = "Analyse again") {
  const b = h("button", { type: "button", class: "btn btn-small analyse-again", dataset: { trial: String(trialId) } }, label);
  b.addEventListener("click", async () => {
    const ok = await busy(b, "Analysing…", () => api.analyseAgain(trialId), ctx, "The walk could not be analysed");
    if (ok !== undefined && after) await after();
  });
  return b;
}

/** The trials of a session, newest first, each with a link to its results. */
export function trialList(sessionId, trials) {
  if (!trials.length) return h("p", { class: "muted" }, "No trials recorded in this session.");
  // with its place in the session where the server gives it: "Walk 2 (Trial 7) · barefoot"
  // (the results page is titled by the trial)
  const name = (t) => `${trialName(t)}${t.label ? ` · ${t.label}` : ""}`;
  return h("ul", { class: "trial-list" }, sortNewestFirst(trials).map((t) => h("li", { class: "trial-item" },
    h("span", { class: "trial-name" }, name(t), " ", h("span", { class: "small muted" }, `(${trialIdText(t.id)})`),
      t.excluded_from_reports ? h("span", { class: "muted" }, " (left out of reports)") : null),
    h("span", {}, recordedText(t)),
    h("span", {}, trialDuration(t)),
    trialBadge(t),
    t.state === "recording" ? null
      : linkButton("Results", `#/sessions/${sessionId}/trials/${t.id}`, "btn btn-small",
        { "aria-label": `Results of trial ${t.id}` }),
    t.analysis_problem ? h("span", { class: "trial-problem" }, `Not analysed: ${t.analysis_problem}`) : null)));
}

/** One entry of a chart legend: a colour swatch and its words. */
export function legendSwatch(color, label) {
  return h("span", { class: "legend-item" }, h("span", { class: "swatch", style: `background:${color}` }), label);
}

/**
 * The page's own confirmation, a modal <dialog> (never window.confirm): resolves true once
 * the clinician confirms and `onConfirm` (async, e.g. stopping the trial) has succeeded,
 * false on the cancel button or Escape. A failed `onConfirm` shows its reason and stays open.
 */
export function confirmDialog({ title, message, confirmLabel, cancelLabel, busyLabel = "Working…", onConfirm }) {
  return new Promise((resolve) => {
    const titleId = nextId("dialog-title");
    const problem = h("p", { class: "inline-error", role: "alert", hidden: true });
    let no;
    const yes = button(confirmLabel, async () => {
      if (onConfirm) {
        yes.disabled = true;
        no.disabled = true;
        text(yes, busyLabel);
        try {
          await onConfirm();
        } catch (err) {
          text(problem, describeError(err, "It did not work"));
          problem.hidden = false;
          yes.disabled = false;
          no.disabled = false;
          text(yes, confirmLabel);
          return;
        }
      }
      close(true);
    }, "btn btn-danger", { id: "guard-confirm" });
    no = button(cancelLabel, () => close(false), "btn btn-primary", { id: "guard-cancel" });
    const dlg = h("dialog", { class: "guard-dialog", id: "guard-dialog", "aria-labelledby": titleId },
      h("h2", { id: titleId }, title), h("p", { class: "guard-message" }, message), problem,
      h("div", { class: "actions" }, no, yes));
    let done = false;
    function close(value) {
      if (done) return;
      done = true;
      dlg.close();
      dlg.remove();
      resolve(value);
    }
    dlg.addEventListener("cancel", (ev) => {
      ev.preventDefault();
      if (!no.disabled) close(false);
    });
    document.body.append(dlg);
    dlg.showModal();
    no.focus();
  });
}
