// Start-up and the router: hash routes (#/patients/3) so the server needs to serve only
// index.html; who is logged in; the one notice area for errors in words.
//
// Routes
//   #/setup                          first administrator (only while no user exists)
//   #/login                          log in
//   #/patients[?q=text]              patients, with search
//   #/patients/new                   new patient
//   #/patients/:id                   patient: details, sessions and trials (newest first)
//   #/patients/:id/edit              edit patient
//   #/patients/:id/sessions/new      new session: device
//   #/patients/:id/compare?a=S&b=T[&reference=R&alignment=A]   two sessions overlaid (band chosen)
//   #/sessions/:id                   session: placement, calibration, live view and trials
//   #/sessions/:id/results[?reference=R&alignment=A]  the session's walks pooled (band chosen)
//   #/sessions/:id/trials/:trialId[?reference=R&alignment=A]  results of a trial (band chosen)

import { api, maybeLoggedIn, onUnauthorized } from "./api.js";
import { setClinicZone } from "./format.js";
import { h, text } from "./dom.js";
import { catalogue } from "./parameters.js";
import { viewCompare } from "./screens/compare.js";
import { viewLogin, viewSetup } from "./screens/login.js";
import { viewNewSession } from "./screens/new-session.js";
import { viewPatient } from "./screens/patient.js";
import { viewPatientForm } from "./screens/patient-form.js";
import { viewPatients } from "./screens/patients.js";
import { viewResults } from "./screens/results.js";
import { viewSession } from "./screens/session.js";
import { viewSessionResults } from "./screens/session-results.js";
import { errorBox } from "./widgets.js";

const ROUTES = [
  [/^#\/setup$/, "setup", viewSetup, { open: true }],
  [/^#\/login$/, "login", viewLogin, { open: true }],
  [/^#\/patients\/?(?:\?q=(.*))?$/, "patients", (root, ctx, m) => viewPatients(root, ctx, { query: decodeURIComponent(m[1] || "") })],
  [/^#\/patients\/new$/, "patient-new", (root, ctx) => viewPatientForm(root, ctx, {})],
  [/^#\/patients\/(\d+)$/, "patient", (root, ctx, m) => viewPatient(root, ctx, { id: m[1] })],
  [/^#\/patients\/(\d+)\/edit$/, "patient-edit", (root, ctx, m) => viewPatientForm(root, ctx, { id: m[1] })],
  [/^#\/patients\/(\d+)\/compare\?a=(\d+)&b=(\d+)(?:&.*)?$/, "patient-compare", (root, ctx, m) => viewCompare(root, ctx, { patientId: Number(m[1]), a: Number(m[2]), b: Number(m[3]) })],
  [/^#\/patients\/(\d+)\/sessions\/new$/, "session-new", (root, ctx, m) => viewNewSession(root, ctx, { patientId: m[1] })],
  [/^#\/sessions\/(\d+)$/, "session", (root, ctx, m) => viewSession(root, ctx, { id: Number(m[1]) })],
  [/^#\/sessions\/(\d+)\/results(?:\?.*)?$/, "results", (root, ctx, m) => viewSessionResults(root, ctx, { sessionId: Number(m[1]) })],
  [/^#\/sessions\/(\d+)\/trials\/(\d+)(?:\?.*)?$/, "results", (root, ctx, m) => viewResults(root, ctx, { sessionId: Number(m[1]), trialId: Number(m[2]) })],
];

const app = {
  user: null,
  needsSetup: false,
  leaveFns: [],
  generation: 0,
  returnTo: null,
  loginMessage: null,
  // the current page's guards (a trial recording): asked before the page is left
  guards: [],
  currentHash: null,
  asking: false, // a guard's question is on screen
};

const main = document.getElementById("main");
const noticeBox = document.getElementById("notice");
const noticeText = document.getElementById("notice-text");

function notify(message) {
  text(noticeText, message);
  noticeBox.hidden = false;
}

function clearNotice() {
  noticeBox.hidden = true;
  text(noticeText, "");
}

function showUser() {
  const who = document.getElementById("whoami");
  const nav = document.getElementById("topnav");
  if (app.user) {
    text(document.getElementById("whoami-text"), `Logged in as ${app.user.username} (${app.user.role})`);
    who.hidden = false;
    nav.hidden = false;
  } else {
    who.hidden = true;
    nav.hidden = true;
  }
}

function navigate(hash) {
  if (location.hash === hash) render();
  else location.hash = hash;
}

/** Whether the page may be left for `action` ("log out", "leave this page"): each guard of
 * the current page may ask the clinician first (a dialog of the page's own) and say no. */
async function mayLeave(action) {
  for (const guard of [...app.guards]) {
    if (!(await guard(action))) return false;
  }
  return true;
}

function leave() {
  app.guards = [];
  for (const fn of app.leaveFns.splice(0)) {
    try {
      fn();
    } catch (err) {
      console.warn("clean-up failed", err); // eslint-disable-line no-console
    }
  }
}

async function render() {
  leave();
  const gen = ++app.generation;
  let hash = location.hash || "#/patients";
  if (app.needsSetup && hash !== "#/setup") {
    history.replaceState(null, "", "#/setup");
    hash = "#/setup";
  }
  if (!app.needsSetup && hash === "#/setup") hash = "#/login";
  app.currentHash = location.hash;
  let match = null;
  let route = ROUTES.find(([re]) => (match = re.exec(hash)));
  if (!route) {
    route = ROUTES[2];
    match = ["#/patients"];
    history.replaceState(null, "", "#/patients");
  }
  const [, name, view, opts = {}] = route;
  if (!opts.open && !app.user) {
    app.returnTo = hash;
    history.replaceState(null, "", "#/login");
    return renderLogin(gen);
  }
  if (name === "login" && app.user) {
    history.replaceState(null, "", "#/patients");
    return render();
  }
  const root = h("section", { class: `view view-${name}`, dataset: { view: name } });
  main.replaceChildren(root);
  document.body.dataset.view = name;
  for (const a of document.querySelectorAll(".topnav a")) {
    if (name.startsWith("patient") || name.startsWith("session") || name === "results") a.setAttribute("aria-current", "page");
    else a.removeAttribute("aria-current");
  }
  const ctx = makeCtx(gen);
  try {
    await view(root, ctx, match);
  } catch (err) {
    if (gen === app.generation) {
      root.append(errorBox(err, "This page could not be shown"));
    }
  }
  if (gen === app.generation) focusHeading(root);
}

function makeCtx(gen) {
  return {
    get user() {
      return app.user;
    },
    get returnTo() {
      return app.returnTo;
    },
    navigate: (hash) => {
      clearNotice();
      navigate(hash);
    },
    notify,
    clearNotice,
    setTitle: (t) => {
      document.title = `${t} · gaitdash`;
    },
    loggedIn: (user) => {
      app.user = user;
      app.needsSetup = false;
      app.loginMessage = null;
      showUser();
    },
    onLeave: (fn) => {
      if (gen === app.generation) app.leaveFns.push(fn);
      else fn();
    },
    /** guard(action) -> Promise<boolean>: asked before this page is left (Back, a link, log
     * out); false keeps the page. */
    guardLeave: (guard) => {
      if (gen === app.generation) app.guards.push(guard);
    },
    current: () => gen === app.generation,
  };
}

async function renderLogin(gen) {
  const root = h("section", { class: "view view-login", dataset: { view: "login" } });
  main.replaceChildren(root);
  document.body.dataset.view = "login";
  await viewLogin(root, makeCtx(gen), { message: app.loginMessage });
}

/** Put keyboard focus on the page's heading after a route change (unless a field has it). */
function focusHeading(root) {
  const active = document.activeElement;
  if (active && root.contains(active) && active.matches("input, select, textarea, button")) return;
  const h1 = root.querySelector("h1");
  if (h1) h1.focus({ preventScroll: false });
}

async function boot() {
  document.getElementById("notice-close").addEventListener("click", clearNotice);
  document.getElementById("logout").addEventListener("click", async () => {
    if (app.asking || !(await mayLeave("log out"))) return;
    try {
      await api.logout();
    } catch {
      /* the cookie may be gone already */
    }
    app.user = null;
    app.loginMessage = "You are logged out.";
    showUser();
    navigate("#/login");
  });
  onUnauthorized(() => {
    if (!app.user) return;
    app.user = null;
    api.forget();
    app.loginMessage = "Your login has expired: please log in again.";
    showUser();
    app.returnTo = location.hash;
    navigate("#/login");
  });
  window.addEventListener("hashchange", async () => {
    const target = location.hash;
    if (app.guards.length && app.currentHash !== null && target !== app.currentHash) {
      // Back, Forward or a link while the page has something to lose: stay until decided
      history.replaceState(null, "", app.currentHash);
      if (app.asking) return; // Back pressed again while the question is on screen
      app.asking = true;
      let ok;
      try {
        ok = await mayLeave("leave this page");
      } finally {
        app.asking = false;
      }
      if (!ok) return;
      app.guards = [];
      location.hash = target; // a hashchange of its own renders the target
      return;
    }
    render();
  });
  try {
    // the clinic's time zone (GAITDASH_TIME_ZONE): every time on the pages is shown in it
    const health = await api.health().catch(() => null);
    if (health && health.time_zone) setClinicZone(health.time_zone);
    // the catalogue before the first page: its limits are the forms' maxlength (parameters.js)
    await catalogue().catch(() => null);
    app.needsSetup = (await api.setupNeeded()).needs_setup;
    if (!app.needsSetup && maybeLoggedIn()) {
      try {
        app.user = await api.me();
      } catch {
        api.forget();
        app.user = null;
      }
    }
  } catch (err) {
    main.replaceChildren(h("section", { class: "view" }, h("h1", { tabindex: "-1" }, "gaitdash"),
      errorBox(err, "gaitdash could not start")));
    return;
  }
  showUser();
  await render();
}

boot();
