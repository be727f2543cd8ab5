// #/patients[?q=text]: the patients, with a search box (name or identifier, as you type; the
// search is kept in the address so Back returns to it).

import { api } from "../api.js";
import { h, nextId, replace, text } from "../dom.js";
import { fmtDate, SEX, SIDE } from "../format.js";
import { add, errorBox, heading, linkButton } from "../widgets.js";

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
      if (mine === seq) replace(tableWrap, errorBox(err, "Could not load the patients"));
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
