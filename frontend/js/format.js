// Values as the screens write them: numbers, dates, durations, and the words for the coded
// values the server sends (sex, affected side, trial state). Parameter labels, units and
// decimals are the catalogue's (parameters.js), not declared here.

/** The clinic's time zone (IANA name from GET /api/health; null: the browser's own). */
let clinicZone = null;

/** Set once at start; a name the browser does not know is ignored (its own zone is used). */
export function setClinicZone(zone) {
  try {
    new Intl.DateTimeFormat(undefined, { timeZone: zone });
    clinicZone = zone;
  } catch {
    clinicZone = null;
  }
}

/** "10 Jan 2026, 10:30 CET": a time on the clinic's clock, the zone named (as the PDFs). */
export function fmtDateTime(iso) {
  if (!iso) return "—";
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return String(iso);
  return d.toLocaleString(undefined, { year: "numeric", month: "short", day: "numeric",
    hour: "2-digit", minute: "2-digit", timeZoneName: "short", ...(clinicZone ? { timeZone: clinicZone } : {}) });
}

export function fmtShortDate(iso) {
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? "—" : d.toLocaleDateString(undefined, { day: "numeric", month: "short", year: "2-digit" });
}

export function fmtDate(value) {
  if (!value) return "—";
  const d = new Date(`${value}T00:00:00`);
  if (Number.isNaN(d.getTime())) return String(value);
  return d.toLocaleDateString(undefined, { year: "numeric", month: "short", day: "numeric" });
}

export function num(x, digits = 1) {
  if (typeof x !== "number" || !Number.isFinite(x)) return "—";
  const v = Number(x.toFixed(digits));
  return (v === 0 ? 0 : v).toFixed(digits); // no "-0.0"
}

/** "+1.2", "−0.4" as num() writes it, "0.0" without a sign. */
export function signed(x, digits) {
  const v = num(x, digits);
  return v === "—" || v.startsWith("-") || Number(v) === 0 ? v : `+${v}`;
}

export function meanSd(v, digits = 1) {
  if (!v || typeof v.mean !== "number") return "—";
  return typeof v.sd === "number" ? `${num(v.mean, digits)} (${num(v.sd, digits)})` : num(v.mean, digits);
}

/** 83.25 -> "01:23.3" (the trial timer). */
export function fmtClock(seconds) {
  const s = Math.max(0, seconds);
  const m = Math.floor(s / 60);
  return `${String(m).padStart(2, "0")}:${(s - m * 60).toFixed(1).padStart(4, "0")}`;
}

/** A trial's length in words: from its time stamps, else from its sample count at its
 * sampling rate (``sampling_rate_hz``, as the session's trials give it; no assumed rate). */
export function trialDuration(t) {
  if (t.started_at && t.stopped_at) {
    const s = (Date.parse(t.stopped_at) - Date.parse(t.started_at)) / 1000;
    if (Number.isFinite(s) && s >= 1) return `${s.toFixed(0)} s`; // imports: both stamps are the upload
  }
  return t.n_samples && t.sampling_rate_hz > 0 ? `${(t.n_samples / t.sampling_rate_hz).toFixed(0)} s` : "—";
}

/** When a walk was recorded, in words. A live walk: its start. An imported recording (its
 * started_at is the upload): the file's own time when it has one ("recorded 10 Mar 2026,
 * 14:05 CET (the file's time), imported on ..."), else "recorded: unknown, imported on ...". */
export function recordedText(t) {
  if (!t || !t.imported) return fmtDateTime(t && t.started_at);
  const imported = `imported on ${fmtDateTime(t.started_at)}`;
  return t.recorded_at ? `recorded ${fmtDateTime(t.recorded_at)} (the file's time), ${imported}`
    : `recorded: unknown, ${imported}`;
}

/** The one name of a walk for the clinician: "Walk 3" (its place in the session, as the
 * session page, the visit panel and the PDF number it), "Trial 12" only while the number is
 * not known. The trial id goes in small print beside it (trialIdText). */
export function trialName(t) {
  return t && t.number ? `Walk ${t.number}` : `Trial ${t && t.id !== undefined ? t.id : "?"}`;
}

/** "trial id 12": the small print next to a walk's name. */
export function trialIdText(id) {
  return `trial id ${id}`;
}

export const SEX = { female: "Female", male: "Male", other: "Other", unknown: "Unknown" };
export const SIDE = { left: "Left", right: "Right", both: "Both", none: "None" };
export const TRIAL_STATES = { recording: "Recording", stopped: "Recorded", interrupted: "Interrupted" };

/** A calibration is accepted when no sensor moved more than this (° RMS) in its window. */
export const STILLNESS_LIMIT_DEG = 2.0;

/** The largest movement (° RMS) of a calibration's {sensor: spread}, undefined if none. */
export function largestSpread(spreadDeg) {
  const values = Object.values(spreadDeg || {}).filter((v) => typeof v === "number");
  return values.length ? Math.max(...values) : undefined;
}
