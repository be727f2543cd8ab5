/**
 * The parameter catalogue (GET /api/parameters, backend core/catalogue.py; with it the
 * joint angles' names and signs, core/angle_catalogue.py, and the calibration's length) and reading a
 * parameter's value out of an analysis summary by it, so that screens need neither their own
 * labels and decimals nor a check of the value's type.
 *
 *   const cat = await catalogue();
 *   for (const p of cat.group("spatiotemporal")) row(p.heading, value(analysis, "right", p), p.decimals);
 */
import { api } from "./api.js";

let pending = null;
let loaded = null;

/** The catalogue, fetched once: {groups, parameters, angles, calibration_window_s, limits,
 * byId, angleById, group(name)}. */
export function catalogue() {
  if (!pending) {
    pending = api.parameters().then((c) => ({
      ...c,
      byId: Object.fromEntries(c.parameters.map((p) => [p.id, p])),
      angleById: Object.fromEntries((c.angles || []).map((a) => [a.id, a])),
      group: (name) => c.parameters.filter((p) => p.group === name),
    }));
    pending.then((c) => { loaded = c; }, () => {});
    pending.catch(() => { pending = null; }); // try again next time
  }
  return pending;
}

/** The catalogue if it has come already, else null: for code that draws without waiting. */
export function catalogueNow() {
  return loaded;
}

/** The server's text field limits (`limits` of GET /api/parameters: the longest text of each
 * field in characters, `password_min` the shortest password); {} before the catalogue came
 * (boot loads it first), and a field then simply has no maxlength: the server still checks. */
export function limitsNow() {
  return (loaded && loaded.limits) || {};
}

/**
 * A parameter's value in a summary (GET /api/trials/{id}/analysis): {mean, sd} for the
 * table6 and spatiotemporal groups (per side), a number for symmetry (side ignored);
 * null when absent.
 */
export function value(summary, side, p) {
  if (!summary) return null;
  if (p.group === "symmetry") {
    const v = (summary.symmetry_index_percent || {})[p.key];
    return typeof v === "number" ? v : null;
  }
  const d = (summary.sides || {})[side];
  if (!d) return null;
  const map = p.group === "table6" ? d.parameters : d.spatiotemporal;
  const v = (map || {})[p.key];
  return v && typeof v === "object" ? v : null;
}
