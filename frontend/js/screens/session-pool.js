// The visit on the session page: the walks (trials) of the session and which of them count in
// its report (a tick box each; by default every recorded walk with accepted cycles that was not
// left out), each walk's label ("barefoot", "with orthosis") and notes, leaving a walk out of
// reports (soft, with a reason, confirmed; nothing is deleted), and the visit's notes. Every
// choice is saved on the server at once (PUT /api/sessions/{id}/report-trials, PATCH
// /api/trials/{id}, PATCH /api/sessions/{id}), so a second tab sees it on reload; the line
// above the walks says what the report pools now (walks, cycles per side).

import { api, describeError } from "../api.js";
import { SIDE_LABELS } from "../charts.js";
import { h, nextId, replace, text } from "../dom.js";
import { recordedText, trialDuration } from "../format.js";
import { limitsNow } from "../parameters.js";
import { analyseAgainButton, busy, confirmDialog, errorBox, linkButton, loading, trialBadge, trialList } from "../widgets.js";
import { conditionFields } from "../conditions.js";
import { poolWords } from "./session-results.js";

/** The visit panel of session `sess` (GET /api/sessions/{id}); `.refresh()` reloads it. */
export function poolPanel(sess, ctx) {
  const id = sess.id;
  const poolLine = h("p", { class: "pool-line", id: "pool-line", role: "status" });
  const trialsBox = h("div", { class: "walks", id: "walks" }, loading("the walks"));
  const panel = h("section", { class: "visit", id: "visit", "aria-labelledby": "walks-h" },
    h("h2", { id: "walks-h" }, "Walks of this visit"),
    h("p", { class: "muted" }, "Tick the walks that count in the report: the session's results, its PDF, the comparison "
      + "and the trend pool their accepted cycles, per condition (footwear, walking aid, speed). By default a walk counts "
      + "with at least 3 accepted cycles on each side and no unresolved sensor swap. A false start or an empty import can be "
      + "left out of reports; nothing is deleted."),
    poolLine, trialsBox,
    h("div", { class: "form-actions" },
      linkButton("Session results (walks pooled)", `#/sessions/${id}/results`, "btn btn-primary", { id: "session-results" })),
    sessionNotes(sess, ctx));
  let trials = sess.trials || [];
  const refresh = async (fresh = null) => {
    if (fresh) trials = fresh;
    if (!trials.length) {
      text(poolLine, "");
      replace(trialsBox, trialList(id, trials));
      return;
    }
    let pooled;
    try {
      pooled = await api.sessionAnalysis(id);
    } catch (err) {
      text(poolLine, "");
      replace(trialsBox, errorBox(err, "Could not show which walks count"), trialList(id, trials));
      return;
    }
    const pools = (pooled.conditions || []).filter((c) => c.trial_ids.length);
    text(poolLine, pools.length > 1
      ? `The report pools per condition: ${pools.map((c) => `${c.condition}: ${c.caption}`).join(" | ")}`
        + (pooled.selection_is_default ? " (the default choice)." : " (chosen here).")
      : `The report pools ${poolWords(pooled)}` + (pooled.selection_is_default ? " (the default choice)." : " (chosen here)."));
    const byId = new Map((pooled.trials || []).map((t) => [t.trial_id, t]));
    const rows = [...trials].sort((x, y) => x.id - y.id).map((t) => trialRow(id, t, byId.get(t.id), ctx, refresh));
    replace(trialsBox, h("ul", { class: "walk-list" }, rows),
      pooled.selection_is_default ? null : h("p", {}, h("button", { type: "button", class: "btn btn-small", id: "walks-default",
        onclick: async (ev) => {
          const ok = await busy(ev.currentTarget, "Saving…", () => api.setReportTrials(id, null), ctx, "Could not go back to the default walks");
          if (ok !== undefined) await refresh();
        } }, "Back to the default choice of walks")));
  };
  panel.refresh = refresh;
  refresh();
  return panel;
}

/** One walk: counts or not, what it holds, its label and notes, leaving it out. */
function trialRow(sessionId, t, p, ctx, refresh) {
  const number = p ? p.number : t.number; // never the trial id: "Walk 12" would be a wrong number
  const name = `Walk ${number}`;
  const boxId = nextId("walk-count");
  const excluded = Boolean(p && p.excluded_from_reports);
  const analysable = Boolean(p) && t.state !== "recording";
  const box = h("input", { type: "checkbox", id: boxId, class: "walk-count", checked: Boolean(p && p.included),
    disabled: !analysable || excluded, dataset: { trial: String(t.id) } });
  box.addEventListener("change", async () => {
    if (box.checked && p && p.swap_suspected) {
      // a probable swap: its angles are not the patient's until resolved; ask once more
      box.checked = false;
      const sure = await confirmDialog({
        title: `Include ${name.toLowerCase()} in the report?`,
        message: `The analysis of ${name.toLowerCase()} found that sensors were probably swapped: until this is resolved `
          + "(on its results page: Swap and recompute), its angles are not the patient's and would change the pooled values.",
        confirmLabel: `Include ${name.toLowerCase()} anyway`,
        cancelLabel: "Keep it out",
      });
      if (!sure) return;
      box.checked = true;
    }
    const list = [...document.querySelectorAll("#walks input.walk-count")];
    const ticked = list.filter((b) => b.checked).map((b) => Number(b.dataset.trial));
    list.forEach((b) => { b.disabled = true; });
    try {
      await api.setReportTrials(sessionId, ticked);
    } catch (err) {
      ctx.notify(describeError(err, "Could not save which walks count"));
    }
    await refresh();
  });
  const cycles = p && p.cycles ? ["right", "left"].filter((sd) => p.cycles[sd])
    .map((sd) => `${SIDE_LABELS[sd]} ${p.cycles[sd].used ?? 0} cycles used, ${p.cycles[sd].rejected ?? 0} rejected`).join(" · ") : "";
  const label = h("input", { type: "text", value: (p && p.label) || "", maxlength: limitsNow().trial_label, "aria-label": `Label of ${name.toLowerCase()}`,
    placeholder: "e.g. barefoot, with orthosis", class: "walk-label" });
  const notes = h("input", { type: "text", value: (p && p.notes) || "", maxlength: limitsNow().notes, "aria-label": `Notes on ${name.toLowerCase()}`,
    class: "walk-notes" });
  const saved = h("span", { class: "muted saved", role: "status" });
  const save = h("button", { type: "submit", class: "btn btn-small", "aria-label": `Save the label and notes of ${name.toLowerCase()}` }, "Save");
  const form = h("form", { class: "walk-edit", novalidate: true }, label, notes, save, saved);
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const ok = await busy(save, "Saving…", () => api.updateTrial(t.id, { label: label.value.trim() || null, notes: notes.value.trim() || null }),
      ctx, `Could not save ${name.toLowerCase()}`);
    if (ok !== undefined) text(saved, "Saved");
  });
  return h("li", { class: `walk-item${excluded ? " excluded" : ""}`, dataset: { trial: String(t.id) } },
    h("div", { class: "walk-head" }, box,
      h("label", { for: boxId }, `${name} counts in the report`),
      h("span", { class: "muted" }, `${recordedText(t)} · `
        + `${p && typeof p.duration_s === "number" ? `${p.duration_s.toFixed(0)} s` : trialDuration(t)}`),
      trialBadge(t),
      t.state === "recording" ? null : linkButton("Results", `#/sessions/${sessionId}/trials/${t.id}`, "btn btn-small",
        { "aria-label": `Results of ${name.toLowerCase()}` })),
    cycles ? h("p", { class: "walk-cycles" }, cycles) : null,
    p && p.problem ? h("p", { class: "walk-problem", role: "status" }, h("strong", {}, "Not analysed. "),
      `${p.problem.replace(/^could not be analysed: /, "")}. The samples are kept. `,
      t.state === "recording" ? null : analyseAgainButton(t.id, ctx, async () => refresh((await api.session(sessionId)).trials))) : null,
    p && !p.problem && !p.included && !excluded && analysable && !cycles ? h("p", { class: "muted" }, "No accepted cycle.") : null,
    p ? trialMarks(p) : null,
    p ? form : null,
    p ? conditionEdit(name, t.id, p, ctx, refresh) : null,
    p ? leaveOut(name, t.id, p, ctx, refresh) : null);
}

/** What the clinician must know about a walk's place in the pool: its condition, why the
 * default leaves it out, a swap check that could not run, a walk unlike the others. */
function trialMarks(p) {
  const marks = [h("li", { class: "walk-condition" }, `Condition: ${p.condition_label}`
    + (p.condition && p.condition.note ? ` (${p.condition.note})` : ""))];
  if (p.default_reason && !p.excluded_from_reports) {
    marks.push(h("li", { class: p.included ? "walk-mark warn" : "walk-mark left-out" },
      p.included ? `Counts by your choice, although: ${p.default_reason}` : `Left out: ${p.default_reason}`));
  }
  if (p.swap_note) marks.push(h("li", { class: "walk-mark" }, p.swap_note[0].toUpperCase() + p.swap_note.slice(1)));
  if (p.differs && p.consistency) {
    const c = p.consistency;
    marks.push(h("li", { class: "walk-mark warn walk-differs" }, "Differs from the other walks of its condition: "
      + `${SIDE_LABELS[c.side] || c.side} ${c.angle.replace(/_/g, " ")} mean curve ${c.rms_deg.toFixed(1)}° RMS from theirs, `
      + `${c.ratio.toFixed(1)} × their cycle-to-cycle SD. Check the walk (condition, sensors) before pooling it.`));
  }
  return h("ul", { class: "walk-marks plain" }, marks);
}

/** The walk's condition, changed after the walk (PATCH /api/trials/{id}, audited). */
function conditionEdit(name, trialId, p, ctx, refresh) {
  const fields = conditionFields(p.condition, { name: name.toLowerCase() });
  const save = h("button", { type: "submit", class: "btn btn-small", "aria-label": `Save the condition of ${name.toLowerCase()}` },
    "Save condition");
  // saved: the panel reloads and the walk's "Condition: …" line says what is stored now
  const form = h("form", { class: "walk-condition-edit", novalidate: true }, fields, save);
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const ok = await busy(save, "Saving…", () => api.updateTrial(trialId, { condition: fields.value() }), ctx,
      `Could not save the condition of ${name.toLowerCase()}`);
    if (ok !== undefined) await refresh();
  });
  const details = h("details", { class: "walk-condition-details" }, h("summary", {}, "Change the condition"), form);
  return details;
}

/** "Leave this walk out of reports" (asks for a reason and a confirmation), or, for a walk
 * left out, its reason and the way back. */
function leaveOut(name, trialId, p, ctx, refresh) {
  const lower = name.toLowerCase();
  if (p.excluded_from_reports) {
    const back = h("button", { type: "button", class: "btn btn-small" }, `Take ${lower} back into reports`);
    back.addEventListener("click", async () => {
      const ok = await busy(back, "Saving…", () => api.updateTrial(trialId, { excluded_from_reports: false }), ctx, `Could not take ${lower} back`);
      if (ok !== undefined) await refresh();
    });
    return h("p", { class: "walk-excluded" }, h("strong", {}, "Left out of reports"),
      p.excluded_reason ? `: ${p.excluded_reason}. ` : ". ", back);
  }
  const reasonId = nextId("leave-reason");
  const reason = h("input", { type: "text", id: reasonId, maxlength: limitsNow().reason, placeholder: "e.g. false start, patient stopped" });
  const err = h("span", { class: "field-error", role: "alert", hidden: true });
  const confirm = h("button", { type: "submit", class: "btn btn-small btn-danger" }, `Leave ${lower} out`);
  const cancel = h("button", { type: "button", class: "btn btn-small" }, "Cancel");
  const ask = h("form", { class: "leave-out", hidden: true, novalidate: true },
    h("label", { for: reasonId }, `Why is ${lower} left out of reports?`), reason, confirm, cancel, err);
  const open = h("button", { type: "button", class: "btn btn-small" }, "Leave this walk out of reports…");
  open.addEventListener("click", () => {
    ask.hidden = false;
    open.hidden = true;
    reason.focus();
  });
  cancel.addEventListener("click", () => {
    ask.hidden = true;
    open.hidden = false;
  });
  ask.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    if (!reason.value.trim()) {
      err.hidden = false;
      text(err, "Give a reason: it is kept with the walk and in the audit log.");
      return;
    }
    const ok = await busy(confirm, "Saving…", () => api.updateTrial(trialId,
      { excluded_from_reports: true, excluded_reason: reason.value.trim() }), ctx, `Could not leave ${lower} out`);
    if (ok !== undefined) await refresh();
  });
  return h("div", { class: "walk-leave" }, open, ask);
}

/** The visit's notes (the session's), saved on the server. */
function sessionNotes(sess, ctx) {
  const areaId = nextId("visit-notes");
  const area = h("textarea", { id: areaId, rows: "3", maxlength: limitsNow().notes });
  area.value = sess.notes || "";
  const saved = h("span", { class: "muted saved", role: "status" });
  const save = h("button", { type: "submit", class: "btn" }, "Save visit notes");
  const form = h("form", { class: "visit-notes", id: "visit-notes-form", novalidate: true },
    h("label", { for: areaId }, "Visit notes"), area, h("div", { class: "form-actions" }, save, saved));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const ok = await busy(save, "Saving…", () => api.updateSession(sess.id, { notes: area.value.trim() || null }),
      ctx, "Could not save the visit notes");
    if (ok !== undefined) text(saved, "Saved");
  });
  return form;
}
