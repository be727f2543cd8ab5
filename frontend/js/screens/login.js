// First start (#/setup: the first administrator, only while no account exists) and log in.

import { api } from "../api.js";
import { h, text } from "../dom.js";
import { limitsNow } from "../parameters.js";
import { add, busy, field, formSummary, heading, showFormErrors, showFormFailure } from "../widgets.js";

function accountForm(summary, fields, submit) {
  return h("form", { class: "card form narrow", novalidate: true }, summary,
    Object.values(fields).map((f) => f.wrap), h("div", { class: "actions" }, submit));
}

export async function viewSetup(root, ctx) {
  ctx.setTitle("First start: create the administrator");
  const summary = formSummary();
  const lim = limitsNow(); // the server's; without them the server's own check speaks
  const fields = {
    username: field({ name: "username", label: "User name", required: true,
      hint: "Letters, digits and . _ @ - only.", attrs: { autocomplete: "username", maxlength: lim.username } }),
    password: field({ name: "password", label: "Password", type: "password", required: true,
      hint: lim.password_min ? `At least ${lim.password_min} characters.` : null,
      attrs: { autocomplete: "new-password", maxlength: lim.password } }),
    confirm: field({ name: "confirm", label: "Password again", type: "password", required: true,
      attrs: { autocomplete: "new-password", maxlength: lim.password } }),
  };
  // from another computer the server asks for the one-time code it printed in its log
  const { code_needed: codeNeeded } = await api.setupNeeded();
  if (codeNeeded) {
    fields.code = field({ name: "setup_code", label: "Set-up code", required: true,
      hint: "Printed in the server's log when it started (XXXX-XXXX): needed when setting up "
        + "from another computer than the server.", attrs: { autocomplete: "off" } });
  }
  const submit = h("button", { type: "submit", class: "btn btn-primary" }, "Create administrator and log in");
  const form = accountForm(summary, fields, submit);
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const username = fields.username.input.value.trim();
    const password = fields.password.input.value;
    const errors = {};
    if (!username) errors.username = "enter a user name";
    else if (!/^[A-Za-z0-9_.@-]+$/.test(username)) errors.username = "use only letters, digits and . _ @ -";
    if (password.length < (lim.password_min || 0)) errors.password = `use at least ${lim.password_min} characters`;
    if (fields.confirm.input.value !== password) errors.confirm = "the two passwords differ";
    const code = fields.code ? fields.code.input.value.trim() : "";
    if (fields.code && !code) errors.code = "enter the set-up code from the server's log";
    if (showFormErrors(summary, fields, errors)) return;
    await busy(submit, "Creating…", async () => {
      await api.setup(username, password, code);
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
  const summary = formSummary();
  const fields = {
    username: field({ name: "username", label: "User name", required: true, attrs: { autocomplete: "username" } }),
    password: field({ name: "password", label: "Password", type: "password", required: true,
      attrs: { autocomplete: "current-password" } }),
  };
  const submit = h("button", { type: "submit", class: "btn btn-primary" }, "Log in");
  const form = accountForm(summary, fields, submit);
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
      showFormFailure(summary, err, "Could not log in");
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
