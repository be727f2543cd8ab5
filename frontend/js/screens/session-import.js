// Importing a recording CSV into a session (the recording-format contract: the calibration
// window, then the trial): drop the file on the zone or choose it, POST
// /api/sessions/{id}/trials/import, and the server's answer in words (what was stored, or
// why the file was refused).

import { api, describeError } from "../api.js";
import { h, nextId, replace } from "../dom.js";
import { fmtDateTime, trialIdText, trialName } from "../format.js";
import { linkButton } from "../widgets.js";

/** The import zone of session `sessionId`; `onImported(out)` after a trial was stored. */
export function importZone(sessionId, onImported) {
  const inputId = nextId("import-file");
  const result = h("div", { class: "import-result", id: "import-result", "aria-live": "polite" });
  const input = h("input", { type: "file", id: inputId, accept: ".csv,text/csv", class: "import-input" });
  const zone = h("section", { class: "import-zone", id: "import-zone", "aria-labelledby": `${inputId}-h` },
    h("h3", { id: `${inputId}-h` }, "Import a recording"),
    h("p", { class: "muted" }, "Drop a recording CSV here (its calibration window, then the walk), or choose the file."),
    h("label", { for: inputId }, "Recording file (CSV) "), input, result);
  let busyNow = false;

  async function send(file) {
    if (!file || busyNow) return;
    busyNow = true;
    replace(result, h("p", { role: "status" }, `Importing ${file.name}…`));
    try {
      const out = await api.importTrial(sessionId, file);
      // the walk's one name, its time as the file says (or unknown), and a calibration
      // that nobody reviewed: it came with the file
      const title = trialName(out);
      const when = out.recorded_at ? `recorded ${fmtDateTime(out.recorded_at)} (the file's time)`
        : "recorded: unknown (the file does not say), imported now";
      replace(result, h("p", { class: "verdict ok", role: "status" },
        `${file.name} was stored as ${title.toLowerCase()} `, h("span", { class: "small muted" }, `(${trialIdText(out.id)})`),
        `: ${out.n_samples} samples, ${when}; its calibration is from the imported file, not reviewed. `,
        linkButton("Results", `#/sessions/${sessionId}/trials/${out.id}`, "btn btn-small",
          { "aria-label": `Results of ${title.toLowerCase()}` })));
      if (onImported) await onImported(out);
    } catch (err) {
      replace(result, h("p", { class: "verdict bad", role: "alert" },
        describeError(err, `${file.name} was not imported`)));
    } finally {
      busyNow = false;
      input.value = "";
    }
  }

  input.addEventListener("change", () => send(input.files && input.files[0]));
  zone.addEventListener("dragover", (ev) => {
    ev.preventDefault();
    zone.classList.add("over");
  });
  zone.addEventListener("dragleave", () => zone.classList.remove("over"));
  zone.addEventListener("drop", (ev) => {
    ev.preventDefault();
    zone.classList.remove("over");
    const files = ev.dataTransfer ? ev.dataTransfer.files : null;
    if (!files || !files.length) return;
    if (files.length > 1) {
      replace(result, h("p", { class: "verdict bad", role: "alert" }, "Drop one recording file at a time."));
      return;
    }
    send(files[0]);
  });
  return zone;
}
