// The one way the page talks HTTP to the server: JSON in and out, the login cookie, the
// CSRF header on every write, and errors turned into sentences a clinician can act on.

import { bandQuery } from "./bands.js";

const CSRF_KEY = "gaitdash.csrf";

/** A failed request: status (0 = no answer), kind (the server's "error"), detail (words). */
export class ApiError extends Error {
  constructor(status, kind, detail) {
    super(detail);
    this.name = "ApiError";
    this.status = status;
    this.kind = kind;
    this.detail = detail;
  }
}

/** Field names of the API as the forms label them (for validation messages). */
export const FIELD_LABELS = {
  name: "Name",
  identifier: "Identifier",
  birth_date: "Birth date",
  sex: "Sex",
  height_cm: "Height (cm)",
  mass_kg: "Mass (kg)",
  affected_side: "Affected side",
  diagnosis: "Diagnosis",
  notes: "Notes",
  username: "User name",
  password: "Password",
};

export function csrfToken() {
  try {
    return localStorage.getItem(CSRF_KEY);
  } catch {
    return null;
  }
}

function setCsrf(token) {
  try {
    if (token) localStorage.setItem(CSRF_KEY, token);
    else localStorage.removeItem(CSRF_KEY);
  } catch {
    /* private mode: writes will ask to log in again */
  }
}

/** Whether this browser logged in before (so asking /api/auth/me is worth it). */
export function maybeLoggedIn() {
  return Boolean(csrfToken());
}

/** "height_cm: Input should be ..." -> "Height (cm): input should be ..." */
export function humanizeDetail(detail) {
  if (typeof detail !== "string") return "the server refused the request";
  return detail
    .split("; ")
    .map((part) => {
      const m = /^([a-z_]+(?:\.[a-z_0-9]+)*): (.*)$/.exec(part);
      if (!m) return part;
      const field = m[1].split(".").pop();
      const label = FIELD_LABELS[field] || field.replaceAll("_", " ");
      const msg = m[2].replace(/^Value error, /, "");
      return `${label}: ${msg.charAt(0).toLowerCase()}${msg.slice(1)}`;
    })
    .join("; ");
}

/** Per-field messages from a validation error detail ({field: message}). */
export function fieldErrors(err) {
  const out = {};
  if (!(err instanceof ApiError) || typeof err.detail !== "string") return out;
  for (const part of err.detail.split("; ")) {
    const m = /^([A-Za-z ()]+): (.*)$/.exec(part);
    if (!m) continue;
    const field = Object.keys(FIELD_LABELS).find((k) => FIELD_LABELS[k] === m[1]);
    if (field) out[field] = m[2];
  }
  return out;
}

const unauthorizedListeners = new Set();
/** Called (with the ApiError) when the server says the login is missing or expired. */
export function onUnauthorized(fn) {
  unauthorizedListeners.add(fn);
  return () => unauthorizedListeners.delete(fn);
}

/** One request. Resolves to the JSON body (or null for an empty one); rejects with ApiError. */
export async function request(method, path, body) {
  const headers = { Accept: "application/json" };
  const init = { method, headers, credentials: "same-origin", cache: "no-store" };
  if (body instanceof FormData) {
    init.body = body; // a file upload: the browser sets the multipart Content-Type
  } else if (body !== undefined) {
    headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  if (method !== "GET" && method !== "HEAD") {
    const token = csrfToken();
    if (token) headers["X-CSRF-Token"] = token;
  }
  let response;
  try {
    response = await fetch(path, init);
  } catch {
    throw new ApiError(0, "network",
      "the server did not answer: check that gaitdash is running on this computer, then try again");
  }
  const type = response.headers.get("content-type") || "";
  let data = null;
  if (type.includes("application/json")) {
    try {
      data = await response.json();
    } catch {
      data = null;
    }
  }
  if (!response.ok) {
    const kind = (data && data.error) || `http_${response.status}`;
    let detail = data && data.detail ? humanizeDetail(data.detail)
      : `the server answered ${response.status} ${response.statusText}`.trim();
    if (response.status === 403 && /CSRF/i.test(detail)) {
      detail = "this tab's login has expired: please log in again";
    }
    const err = new ApiError(response.status, kind, detail);
    if (response.status === 401 || (response.status === 403 && kind === "forbidden" && /log in again/.test(detail))) {
      for (const fn of unauthorizedListeners) fn(err);
    }
    throw err;
  }
  return data;
}

const get = (path) => request("GET", path);
const post = (path, body) => request("POST", path, body === undefined ? {} : body);
const patch = (path, body) => request("PATCH", path, body);
const q = encodeURIComponent;

export const api = {
  health: () => get("/api/health"),
  /** the parameter catalogue (labels, units, decimals); public, see parameters.js */
  parameters: () => get("/api/parameters"),
  setupNeeded: () => get("/api/auth/setup"),
  setup: (username, password, setupCode) => post("/api/auth/setup",
    setupCode ? { username, password, setup_code: setupCode } : { username, password }),
  async login(username, password) {
    const out = await post("/api/auth/login", { username, password });
    setCsrf(out.csrf_token);
    return out;
  },
  async logout() {
    try {
      await post("/api/auth/logout");
    } finally {
      setCsrf(null);
    }
  },
  forget: () => setCsrf(null),
  me: () => get("/api/auth/me"),

  patients: (search) => get(`/api/patients${search ? `?q=${q(search)}` : ""}`),
  patient: (id) => get(`/api/patients/${q(id)}`),
  createPatient: (body) => post("/api/patients", body),
  updatePatient: (id, body) => patch(`/api/patients/${q(id)}`, body),
  patientSessions: (id) => get(`/api/patients/${q(id)}/sessions`),
  patientTrend: (id) => get(`/api/patients/${q(id)}/trend`),
  /** choice: the band (bands.js); the comparison PDF takes its reference (bands as published) */
  comparePdfUrl: (patientId, a, b, choice) => `/api/patients/${q(patientId)}/compare.pdf?a=${q(a)}&b=${q(b)}`
    + `${choice && choice.reference ? `&reference=${q(choice.reference)}` : ""}`,

  devices: () => get("/api/devices"),
  createSession: (patientId, body) => post(`/api/patients/${q(patientId)}/sessions`, body),
  session: (id) => get(`/api/sessions/${q(id)}`),
  calibrate: (id) => post(`/api/sessions/${q(id)}/calibration`),
  /** body: {condition?: {footwear, walking_aid, speed, note}} (the walk's condition) and,
   * for a simulator walk, {simulation?: {preset, walking_speed_m_s, turns, swap}} */
  startTrial: (id, body) => post(`/api/sessions/${q(id)}/trials`, body),
  /** accept: true, or false with a reason; stored and audited on the server */
  decideCalibration: (id, calibrationId, accept, reason) => post(
    `/api/sessions/${q(id)}/calibrations/${q(calibrationId)}/decision`, reason ? { accept, reason } : { accept }),
  /** a recording CSV (File) as a trial of the session */
  importTrial(id, file) {
    const form = new FormData();
    form.append("file", file, file.name);
    return request("POST", `/api/sessions/${q(id)}/trials/import`, form);
  },
  stopTrial: (trialId) => post(`/api/trials/${q(trialId)}/stop`),
  closeSession: (id) => post(`/api/sessions/${q(id)}/close`),
  analysis: (trialId) => get(`/api/trials/${q(trialId)}/analysis`),
  /** "Analyse again": recompute the walk's analysis from its stored samples (audited) */
  analyseAgain: (trialId) => post(`/api/trials/${q(trialId)}/analysis`),
  /** keep: {side: [bool per candidate cycle, in cycle_list order]} -> the new analysis */
  chooseCycles: (trialId, keep) => post(`/api/trials/${q(trialId)}/cycles`, { keep }),
  swapSensors: (trialId, pairs, reset = false) => post(`/api/trials/${q(trialId)}/swap`, { pairs, reset }),
  /** choice: {reference, alignment} (bands.js); null = the default for the patient's age */
  normative: (trialId, choice) => get(`/api/trials/${q(trialId)}/normative${bandQuery(choice)}`),
  /** the session's pooled analysis of the walks that count (choice as for normative) */
  sessionAnalysis: (id, choice) => get(`/api/sessions/${q(id)}/analysis${bandQuery(choice)}`),
  /** trialIds: the walks that count in the session's report; null = back to the default */
  setReportTrials: (id, trialIds) => request("PUT", `/api/sessions/${q(id)}/report-trials`, { trials: trialIds }),
  /** body: {label?, notes?, excluded_from_reports?, excluded_reason?} */
  updateTrial: (trialId, body) => patch(`/api/trials/${q(trialId)}`, body),
  updateSession: (id, body) => patch(`/api/sessions/${q(id)}`, body),
  recordingCsvUrl: (trialId) => `/api/trials/${q(trialId)}/recording.csv`,
  exportZipUrl: (trialId) => `/api/trials/${q(trialId)}/export.zip`,
  exportC3dUrl: (trialId) => `/api/trials/${q(trialId)}/export.c3d`,
  reportPdfUrl: (sessionId, trialId, choice) => `/api/sessions/${q(sessionId)}/report.pdf?trial=${q(trialId)}${bandQuery(choice).replace("?", "&")}`,
  /** the pooled report of the walks given (walk numbers, 1 = the session's first; empty =
   * the session's stored choice) */
  sessionReportPdfUrl: (sessionId, trialNumbers, choice) => {
    const params = new URLSearchParams(bandQuery(choice).slice(1));
    if (trialNumbers && trialNumbers.length) params.set("trials", trialNumbers.join(","));
    const qs = params.toString();
    return `/api/sessions/${q(sessionId)}/report.pdf${qs ? `?${qs}` : ""}`;
  },
  /** the pooled mean cycle of the walks given (walk numbers) as C3D */
  sessionC3dUrl: (sessionId, trialNumbers) => {
    const qs = trialNumbers && trialNumbers.length ? `?trials=${trialNumbers.join(",")}` : "";
    return `/api/sessions/${q(sessionId)}/export.c3d${qs}`;
  },
};

/** "Could not save the patient: the server did not answer ..." */
export function describeError(err, action) {
  const detail = err instanceof ApiError ? err.detail : (err && err.message) || String(err);
  return action ? `${action}: ${detail}` : detail.charAt(0).toUpperCase() + detail.slice(1);
}
