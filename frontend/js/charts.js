// Charts: the live 3 x 3 grid of joint angles (hip, knee, ankle x sagittal, frontal,
// transverse; both legs) and the gait-cycle curves of a trial (mean ± SD over 0-100 %).
//
// Live drawing is batched: samples from the WebSocket are queued per plot, and a plot's
// redraw is one Plotly.extendTraces call with everything queued since its last draw, with
// maxPoints = the 10 s window (see LiveChart for how redraws share the frames).

import { h } from "./dom.js";
import { catalogue, catalogueNow } from "./parameters.js";

export const PLOTLY_URL = "/vendor/plotly.min.js";

export const SIDE_COLORS = { right: "#0a5fb0", left: "#b93e00" };
export const SIDE_BANDS = { right: "rgba(10,95,176,0.18)", left: "rgba(185,62,0,0.18)" };
export const SIDE_LABELS = { right: "Right", left: "Left" };
/** Line widths: the left leg's line is wider and drawn first, so where both legs move
 * alike the right leg's line shows inside the left's instead of hiding it. */
export const SIDE_WIDTHS = { right: 2, left: 3.4 };
const DRAW_ORDER = ["left", "right"];

export const JOINTS = ["hip", "knee", "ankle"];
export const PLANES = ["sagittal", "frontal", "transverse"];
export const PLANE_LABELS = { sagittal: "Sagittal", frontal: "Frontal", transverse: "Transverse" };
export const JOINT_LABELS = { hip: "Hip", knee: "Knee", ankle: "Ankle" };

/** joint -> [sagittal, frontal, transverse] angle names (columns are {side}_{name}). */
export const ANGLES = {
  hip: ["hip_flexion", "hip_abduction", "hip_internal_rotation"],
  knee: ["knee_flexion", "knee_abduction", "knee_internal_rotation"],
  ankle: ["ankle_dorsiflexion", "ankle_eversion", "ankle_internal_rotation"],
};

/** The angle catalogue by angle id (GET /api/parameters `angles`: what positive means,
 * shown under each chart), or null when the server could not be asked: the captions then
 * name the joint and plane only. */
async function angleNames() {
  try {
    return (await catalogue()).angleById;
  } catch {
    return null;
  }
}

/** Fixed y ranges of the live charts (degrees); widened when the data goes outside. */
const LIVE_RANGES = {
  hip_flexion: [-30, 60], knee_flexion: [-10, 80], ankle_dorsiflexion: [-40, 30],
};
const DEFAULT_RANGE = [-20, 20];
/** Rows further apart than this many sample intervals are not joined by a line. */
const GAP_INTERVALS = 3;

let plotlyPromise = null;

/** window.Plotly, loading /vendor/plotly.min.js on first use (4.8 MB: only when needed). */
export function loadPlotly() {
  if (window.Plotly) return Promise.resolve(window.Plotly);
  if (!plotlyPromise) {
    plotlyPromise = new Promise((resolve, reject) => {
      const script = document.createElement("script");
      script.src = PLOTLY_URL;
      script.async = true;
      script.onload = () => (window.Plotly ? resolve(window.Plotly)
        : reject(new Error("the chart library loaded but did not start")));
      script.onerror = () => {
        plotlyPromise = null;
        script.remove();
        reject(new Error("the chart library (plotly.min.js) could not be loaded from the "
          + "server, so charts cannot be shown; the numbers below are still correct"));
      };
      document.head.append(script);
    });
  }
  return plotlyPromise;
}

/**
 * Printing (Ctrl+P): plotly draws its SVG at the width the screen gave it, which a printed
 * page cuts off. The print stylesheet gives each gait-cycle chart a fixed size in mm
 * (PRINT_PLOT_MM, the same numbers as app.css's @media print); just before printing (and
 * when the page switches to print media, as headless Chromium's print-to-PDF does) every
 * such plot is redrawn at that size, and back at the screen's size afterwards.
 */
export const PRINT_PLOT_MM = { width: 55, height: 45 };
const MM_PX = 96 / 25.4;
let printHooked = false;

function hookPrint(Plotly) {
  if (printHooked) return;
  printHooked = true;
  const plots = () => [...document.querySelectorAll(".chart-cell.cycle .js-plotly-plot")];
  // on paper: smaller text, and room on the right for the "100%" tick label (plotly hides a
  // label that would overflow the plot's div)
  const toPrint = () => plots().forEach((el) => {
    if (!el.dataset.screenLayout) {
      el.dataset.screenLayout = JSON.stringify({ l: el.layout.margin.l, r: el.layout.margin.r, size: el.layout.font.size });
    }
    Plotly.relayout(el, {
      width: Math.floor(PRINT_PLOT_MM.width * MM_PX), height: Math.floor(PRINT_PLOT_MM.height * MM_PX),
      "margin.l": 36, "margin.r": 14, "font.size": 9, "xaxis.tickangle": 0, "xaxis.ticklabeloverflow": "allow",
    });
  });
  const toScreen = () => plots().forEach((el) => {
    const screen = JSON.parse(el.dataset.screenLayout || "null");
    delete el.dataset.screenLayout;
    Plotly.relayout(el, {
      width: null, height: null, autosize: true,
      "xaxis.ticklabeloverflow": null, "xaxis.tickangle": null,
      ...(screen ? { "margin.l": screen.l, "margin.r": screen.r, "font.size": screen.size } : {}),
    }).then(() => Plotly.Plots.resize(el));
  });
  window.addEventListener("beforeprint", toPrint);
  window.addEventListener("afterprint", toScreen);
  const media = window.matchMedia("print");
  media.addEventListener("change", (e) => (e.matches ? toPrint() : toScreen()));
}

const FONT = { family: "system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif", size: 13, color: "#1f2328" };

/** The grid of 9 chart cells with row and column headers as real text (for screen readers). */
function chartGrid(container, { caption, cellClass, names }) {
  const cells = {};
  const grid = h("div", { class: "chart-grid", role: "group", "aria-label": caption });
  grid.append(h("div", { class: "chart-corner", "aria-hidden": "true" }));
  for (const plane of PLANES) grid.append(h("div", { class: "chart-colhead" }, PLANE_LABELS[plane]));
  for (const joint of JOINTS) {
    grid.append(h("div", { class: "chart-rowhead" }, JOINT_LABELS[joint]));
    ANGLES[joint].forEach((angle, i) => {
      const plot = h("div", { class: "chart-plot" });
      const named = names && names[angle];
      const cell = h("figure", { class: `chart-cell ${cellClass}` }, plot,
        h("figcaption", { class: "chart-caption" },
          `${JOINT_LABELS[joint]} ${named ? named.signs : PLANE_LABELS[PLANES[i]].toLowerCase()}`));
      cells[angle] = plot;
      grid.append(cell);
    });
  }
  container.replaceChildren(grid);
  return cells;
}

function baseLayout(extra = {}) {
  return {
    margin: { l: 44, r: 10, t: 6, b: 26 },
    font: FONT,
    showlegend: false,
    paper_bgcolor: "#ffffff",
    plot_bgcolor: "#ffffff",
    xaxis: { showgrid: true, gridcolor: "#e4e7eb", zeroline: false, fixedrange: true,
      tickfont: { size: 12 }, automargin: false },
    yaxis: { showgrid: true, gridcolor: "#e4e7eb", zeroline: true, zerolinecolor: "#8c959f",
      fixedrange: true, tickfont: { size: 12 }, ticksuffix: "°", automargin: false },
    ...extra,
  };
}

/**
 * Live joint angles: LiveChart(container, {sides: ["right", "left"], windowS: 10}).
 * await chart.init(); chart.push(anglesMessage) for every message; chart.destroy().
 *
 * Each of the 9 plots has its own queue. On an animation frame the plots that waited
 * longest get one Plotly.extendTraces call each (all their queued points, maxPoints = the
 * window), until the frame's time budget is spent (at least one plot per frame). After a
 * frame that drew for D ms, the next D x restFactor ms draw nothing: drawing never takes
 * more than 1 / (1 + restFactor) of the page's thread, however slow the computer, so the
 * WebSocket's messages, the timers and the clinician's clicks always get their turn
 * (a slow computer is not a silent link). Nothing falls behind: a queue holds one window at most (the newest
 * points; older ones are dropped before they are drawn) and each redraw takes all of it,
 * so a slow computer redraws each plot less often, never later. While `hold()` says so
 * (the live link has gone quiet, not yet judged silent) nothing is drawn: a frozen server
 * must be told within 2 s, and drawing would take the thread from the watchdog that tells
 * it. A fast machine redraws
 * all nine every few frames. chart.stats holds the numbers bench/browser_live.py reads.
 */
export class LiveChart {
  constructor(container, { sides = ["right", "left"], windowS = 10, rateHz = 100, displayHz = 50,
    budgetMs = 12, restFactor = 1.5, hold = null } = {}) {
    this.container = container;
    this.sides = DRAW_ORDER.filter((side) => sides.includes(side));
    this.windowS = windowS;
    // every keepEvery-th sample is drawn: 50 points per second still show every gait
    // event, and half the points make each redraw cheaper
    this.keepEvery = Math.max(1, Math.round(rateHz / displayHz));
    this.rateHz = rateHz;
    this.sampleIndex = 0;
    // a break in the lines (a null point) goes where rows are more than GAP_INTERVALS sample
    // intervals apart (a stalled link, a server that stopped sending), or after markGap()
    this.rowDt = null; // the smallest row interval seen: the sample interval
    this.gapPending = false;
    this.maxPoints = Math.round(windowS * rateHz / this.keepEvery);
    this.budgetMs = budgetMs;
    this.restFactor = restFactor;
    // hold(): true while drawing should wait (the link has gone quiet: the thread is left
    // to the watchdog, so a frozen server is told at once; the queue is drawn after)
    this.hold = hold;
    this.restUntil = 0;
    this.plots = {};
    this.queues = {};
    this.lastDrawn = {};
    this.t0 = null;
    this.lastT = -Infinity;
    this.ranges = {};
    this.running = false;
    this.stats = {
      redraws: 0, // extendTraces calls (one plot each)
      gaps: 0, // breaks put into the lines (missed rows, a stalled link)
      frames: 0, // animation frames seen while running
      rested: 0, // frames that drew nothing to leave the thread to the rest of the page
      messages: 0,
      costMs: [], // cost of each plot redraw (last 900)
      // [newest sample time on the server clock (s), epoch ms right after that plot's redraw,
      //  time of the first queued message's newest sample: about the oldest one drawn]
      drawn: [],
      // [newest sample time of a message on the server clock (s), epoch ms when it arrived]
      arrived: [],
      startedAt: null,
    };
  }

  get angles() {
    return JOINTS.flatMap((j) => ANGLES[j]);
  }

  async init() {
    this.Plotly = await loadPlotly();
    const names = await angleNames();
    const cells = chartGrid(this.container, { caption: "Live joint angles, last 10 seconds", cellClass: "live", names });
    const jobs = [];
    for (const angle of this.angles) {
      const range = LIVE_RANGES[angle] || DEFAULT_RANGE;
      this.ranges[angle] = [...range];
      const traces = this.sides.map((side) => ({
        x: [], y: [], type: "scatter", mode: "lines", name: SIDE_LABELS[side],
        line: { color: SIDE_COLORS[side], width: SIDE_WIDTHS[side] * 0.85 }, hoverinfo: "skip",
      }));
      const layout = baseLayout();
      layout.yaxis.range = range;
      layout.yaxis.autorange = false;
      layout.xaxis.ticksuffix = " s";
      this.plots[angle] = cells[angle];
      this.queues[angle] = this._emptyQueue();
      this.lastDrawn[angle] = 0;
      jobs.push(this.Plotly.newPlot(cells[angle], traces, layout,
        { staticPlot: true, displayModeBar: false, responsive: true }));
    }
    await Promise.all(jobs);
    this.running = true;
    this.stats.startedAt = performance.now();
    const loop = () => {
      if (!this.running) return;
      this.stats.frames += 1;
      this._frame();
      this.raf = requestAnimationFrame(loop);
    };
    this.raf = requestAnimationFrame(loop);
  }

  _emptyQueue() {
    return { x: [], t: [], y: this.sides.map(() => []) };
  }

  /** Queue one ``angles`` message (drawn on the coming frames). */
  push(msg) {
    if (!msg || !Array.isArray(msg.t) || !msg.t.length) return;
    const st = this.stats;
    st.messages += 1;
    st.arrived.push([msg.t[msg.t.length - 1], performance.timeOrigin + performance.now()]);
    if (st.arrived.length > 3000) st.arrived.shift();
    if (msg.t[0] < this.lastT - 1) this.reset(); // a new time base: start the window again
    if (this.t0 === null) this.t0 = msg.t[0];
    let prevT = this.lastT;
    this.lastT = msg.t[msg.t.length - 1];
    const gapS = GAP_INTERVALS * (this.rowDt || 1 / this.rateHz);
    // keep: row indices drawn, -1 before one of them = a break in the lines
    const keep = [];
    for (let i = 0; i < msg.t.length; i += 1) {
      const dt = msg.t[i] - prevT;
      prevT = msg.t[i];
      if (dt > gapS) this.gapPending = true;
      else if (dt > 1e-4 && (this.rowDt === null || dt < this.rowDt)) this.rowDt = dt;
      if (this.sampleIndex % this.keepEvery === 0) {
        if (this.gapPending && this.sampleIndex > 0) {
          keep.push(-1);
          st.gaps = (st.gaps || 0) + 1;
        }
        this.gapPending = false;
        keep.push(i);
      }
      this.sampleIndex += 1;
    }
    if (!keep.length) return;
    const xAt = (i) => Math.round((msg.t[i] - this.t0) * 1000) / 1000;
    // a break sits just before the point after it
    const xs = keep.map((i, j) => (i >= 0 ? xAt(i) : xAt(keep[j + 1]) - 0.001));
    for (const angle of Object.keys(this.queues)) {
      const q = this.queues[angle];
      for (const x of xs) q.x.push(x);
      q.t.push(this.lastT);
      this.sides.forEach((side, k) => {
        const values = msg.angles ? msg.angles[`${side}_${angle}`] : null;
        for (const i of keep) q.y[k].push(values && i >= 0 ? values[i] : null);
      });
      if (q.x.length > this.maxPoints) { // a hidden tab draws nothing: keep one window only
        const cut = q.x.length - this.maxPoints;
        q.x.splice(0, cut);
        q.y.forEach((arr) => arr.splice(0, cut));
      }
    }
  }

  /** The next point starts a new line: nothing is drawn across what was missed. */
  markGap() {
    this.gapPending = true;
  }

  reset() {
    this.t0 = null;
    this.sampleIndex = 0;
    this.gapPending = false;
    this.lastT = -Infinity;
    for (const angle of Object.keys(this.queues)) this.queues[angle] = this._emptyQueue();
    if (!this.Plotly) return;
    for (const plot of Object.values(this.plots)) {
      this.Plotly.restyle(plot, { x: this.sides.map(() => []), y: this.sides.map(() => []) });
    }
  }

  _frame() {
    const start = performance.now();
    if (start < this.restUntil || (this.hold && this.hold())) {
      this.stats.rested += 1;
      return;
    }
    const due = Object.keys(this.queues).filter((a) => this.queues[a].x.length)
      .sort((a, b) => this.lastDrawn[a] - this.lastDrawn[b]);
    for (const angle of due) {
      this.drawPlot(angle);
      if (performance.now() - start >= this.budgetMs) break;
    }
    const end = performance.now();
    this.restUntil = end + (end - start) * this.restFactor;
  }

  /** Draw one plot's queue with one extendTraces call. */
  drawPlot(angle) {
    const q = this.queues[angle];
    this.queues[angle] = this._emptyQueue();
    const start = performance.now();
    this._widen(angle, q.y);
    this.Plotly.extendTraces(this.plots[angle], { x: this.sides.map(() => q.x.slice()), y: q.y },
      this.sides.map((_, i) => i), this.maxPoints);
    const end = performance.now();
    this.lastDrawn[angle] = end;
    const st = this.stats;
    st.redraws += 1;
    st.costMs.push(end - start);
    if (st.costMs.length > 900) st.costMs.shift();
    st.drawn.push([q.t[q.t.length - 1], performance.timeOrigin + end, q.t[0]]);
    if (st.drawn.length > 5000) st.drawn.shift();
  }

  /** Draw every queued point now (all plots). */
  flush() {
    for (const angle of Object.keys(this.queues)) if (this.queues[angle].x.length) this.drawPlot(angle);
  }

  /** Widen a live y range (never narrow it) when the angles leave it. */
  _widen(angle, ys) {
    let lo = Infinity;
    let hi = -Infinity;
    for (const arr of ys) for (const v of arr) if (v !== null) { if (v < lo) lo = v; if (v > hi) hi = v; }
    const r = this.ranges[angle];
    if (lo < r[0] || hi > r[1]) {
      r[0] = Math.min(r[0], Math.floor((lo - 5) / 10) * 10);
      r[1] = Math.max(r[1], Math.ceil((hi + 5) / 10) * 10);
      this.Plotly.relayout(this.plots[angle], { "yaxis.range": [...r] });
    }
  }

  /** How many breaks the hip flexion plot shows now (null points between drawn ones in its
   * first trace): the gaps the page admits to, for tests. */
  gapCount() {
    const plot = this.plots.hip_flexion;
    if (!plot || !plot.data) return 0;
    const y = plot.data[0].y;
    let n = 0;
    let seen = false;
    for (let i = 0; i < y.length; i += 1) {
      if (y[i] === null || y[i] === undefined) {
        if (seen && i + 1 < y.length && y[i + 1] !== null && y[i + 1] !== undefined) n += 1;
      } else seen = true;
    }
    return n;
  }

  /** How many points the hip flexion plot holds now (its first trace), for tests. */
  pointCount() {
    const plot = this.plots.hip_flexion;
    return plot && plot.data ? plot.data[0].x.length : 0;
  }

  destroy() {
    this.running = false;
    cancelAnimationFrame(this.raf);
    if (this.Plotly) for (const plot of Object.values(this.plots)) this.Plotly.purge(plot);
    this.plots = {};
    this.queues = {};
  }
}

/** 0, 1, ..., 100: the percent-of-cycle axis of every cycle curve. */
const PCT = Array.from({ length: 101 }, (_, i) => i);

/** mean + sign * SD per point (null where either is missing). */
function sdBound(c, sign) {
  return c.mean.map((m, i) => (m === null || c.sd[i] === null ? null : m + sign * c.sd[i]));
}

/** A filled band between two 101-point curves. */
function bandTrace(upper, lower, fillcolor, name) {
  return {
    x: [...PCT, ...PCT.slice().reverse()], y: [...upper, ...lower.slice().reverse()],
    type: "scatter", mode: "lines", fill: "toself", fillcolor,
    line: { width: 0, color: fillcolor }, hoverinfo: "skip", name,
  };
}

/** The grey normal band of one angle, or null when the normative data has none. */
function normalBandTrace(normative, angle) {
  const nb = normative && normative.bands ? normative.bands[angle] : null;
  if (!nb || !Array.isArray(nb.lower) || nb.lower.length !== 101) return null;
  return bandTrace(nb.upper, nb.lower, "rgba(120,120,120,0.22)", "normal range");
}

/** Layout of one cycle chart (0-100 %), in grid row ``row``. */
function cycleLayout(row, extra = {}) {
  const layout = baseLayout(extra);
  layout.xaxis.range = [0, 100];
  layout.xaxis.dtick = 20;
  layout.xaxis.ticksuffix = "%";
  layout.yaxis.autorange = true;
  layout.margin.b = row === JOINTS.length - 1 ? 30 : 26;
  return layout;
}

/**
 * Gait-cycle curves of a trial: mean ± 1 SD per angle and side over 0-100 % of the cycle,
 * with each side's toe off (the stance/swing boundary) as a dashed vertical line.
 * curves: analysis.curves = {side: {angle: {mean: [101], sd: [101], cycles}, _toe_off_percent}}.
 */
export async function drawCycleCurves(container, curves, normative = null) {
  const Plotly = await loadPlotly();
  hookPrint(Plotly);
  const names = await angleNames();
  const cells = chartGrid(container, { caption: "Gait-cycle joint angles, mean ± SD", cellClass: "cycle", names });
  const sides = DRAW_ORDER.filter((s) => curves && curves[s]);
  const jobs = [];
  JOINTS.forEach((joint, row) => {
    ANGLES[joint].forEach((angle) => {
      const bands = [];
      const means = [];
      const shapes = [];
      for (const side of sides) {
        const c = curves[side][angle];
        if (!c || !Array.isArray(c.mean)) continue;
        bands.push(bandTrace(sdBound(c, 1), sdBound(c, -1), SIDE_BANDS[side], `${SIDE_LABELS[side]} ± SD`));
        means.push({
          x: PCT, y: c.mean, type: "scatter", mode: "lines", name: SIDE_LABELS[side],
          line: { color: SIDE_COLORS[side], width: SIDE_WIDTHS[side] },
          hovertemplate: `${SIDE_LABELS[side]} %{x}%: %{y:.1f}°<extra></extra>`,
        });
        const to = curves[side]._toe_off_percent;
        if (typeof to === "number" && Number.isFinite(to)) {
          shapes.push({ type: "line", xref: "x", yref: "paper", x0: to, x1: to, y0: 0, y1: 1,
            line: { color: SIDE_COLORS[side], width: 1.5, dash: "dash" } });
        }
      }
      const normal = normalBandTrace(normative, angle);
      // normal band, then SD bands, then means
      const traces = [...(normal ? [normal] : []), ...bands, ...means];
      jobs.push(Plotly.newPlot(cells[angle], traces, cycleLayout(row, { shapes }),
        { displayModeBar: false, responsive: true }));
    });
  });
  await Promise.all(jobs);
  return () => Object.values(cells).forEach((c) => Plotly.purge(c));
}

/**
 * Two sessions overlaid: per angle, session A as mean ± SD (solid line, filled band) and
 * session B as a dashed mean with its ± SD bounds dotted, each side in its own colour.
 * runs: [{label, curves}, {label, curves}] (curves as in drawCycleCurves).
 */
export async function drawCompareCurves(container, runs, normative = null) {
  const Plotly = await loadPlotly();
  hookPrint(Plotly);
  const names = await angleNames();
  const cells = chartGrid(container, { caption: "Gait-cycle joint angles of two sessions", cellClass: "cycle", names });
  const jobs = [];
  const [a, b] = runs;
  JOINTS.forEach((joint, row) => {
    ANGLES[joint].forEach((angle) => {
      const normal = normalBandTrace(normative, angle);
      const traces = normal ? [normal] : [];
      for (const side of DRAW_ORDER) {
        const ca = a.curves && a.curves[side] && a.curves[side][angle];
        const cb = b.curves && b.curves[side] && b.curves[side][angle];
        if (ca && Array.isArray(ca.mean)) {
          traces.push(bandTrace(sdBound(ca, 1), sdBound(ca, -1), SIDE_BANDS[side], `${a.label} ${SIDE_LABELS[side]} ± SD`));
          traces.push({ x: PCT, y: ca.mean, type: "scatter", mode: "lines", name: `${a.label} ${SIDE_LABELS[side]}`,
            line: { color: SIDE_COLORS[side], width: 2.4 },
            hovertemplate: `${a.label} ${SIDE_LABELS[side]} %{x}%: %{y:.1f}°<extra></extra>` });
        }
        if (cb && Array.isArray(cb.mean)) {
          for (const sign of [1, -1]) {
            traces.push({ x: PCT, y: sdBound(cb, sign), type: "scatter", mode: "lines", hoverinfo: "skip",
              name: `${b.label} ${SIDE_LABELS[side]} ${sign > 0 ? "+" : "−"}SD`,
              line: { color: SIDE_COLORS[side], width: 1, dash: "dot" } });
          }
          traces.push({ x: PCT, y: cb.mean, type: "scatter", mode: "lines", name: `${b.label} ${SIDE_LABELS[side]}`,
            line: { color: SIDE_COLORS[side], width: 2.4, dash: "dash" },
            hovertemplate: `${b.label} ${SIDE_LABELS[side]} %{x}%: %{y:.1f}°<extra></extra>` });
        }
      }
      jobs.push(Plotly.newPlot(cells[angle], traces, cycleLayout(row), { displayModeBar: false, responsive: true }));
    });
  });
  await Promise.all(jobs);
  return () => Object.values(cells).forEach((c) => Plotly.purge(c));
}

/** Smallest y span of a trend chart, per unit: differences below it are within the
 * trial-to-trial variability of healthy walking. */
const TREND_MIN_SPAN = { deg: 10, "steps/min": 10, s: 0.2, "% of cycle": 5 };

/**
 * The trend of key parameters across a patient's sessions: one small chart per parameter,
 * one point per session along x (oldest first), one line per side, and each session's walks
 * as faint dots at its x.
 * parameters: [{key, label, unit, decimals}]; points: [{label, sides: {side: {key: value}},
 * walks: [{number, sides}]}] (GET /api/patients/{id}/trend, sessions[].point and .walks).
 */
export async function drawTrend(container, parameters, points) {
  const Plotly = await loadPlotly();
  const grid = h("div", { class: "trend-grid", role: "group", "aria-label": "Trend of key parameters across sessions" });
  const plots = [];
  const jobs = [];
  const labels = points.map((pt) => pt.label);
  const at = (sides, side, key) => (sides && sides[side] && typeof sides[side][key] === "number" ? sides[side][key] : null);
  for (const p of parameters) {
    const plot = h("div", { class: "trend-plot" });
    grid.append(h("figure", { class: "trend-cell" }, h("figcaption", { class: "chart-caption" }, `${p.label} (${p.unit})`), plot));
    plots.push(plot);
    const sides = DRAW_ORDER.filter((side) => points.some((pt) => pt.sides && pt.sides[side]));
    const trialDots = sides.map((side) => {
      const dots = points.flatMap((pt) => (pt.walks || []).map((w) => [pt.label, at(w.sides, side, p.key), w.number]))
        .filter((d) => d[1] !== null);
      return {
        x: dots.map((d) => d[0]), y: dots.map((d) => d[1]), text: dots.map((d) => `walk ${d[2]}`),
        type: "scatter", mode: "markers", name: `${SIDE_LABELS[side]} walks`,
        marker: { color: SIDE_COLORS[side], size: 6, opacity: 0.3 },
        hovertemplate: `${SIDE_LABELS[side]} %{x}, %{text}: %{y:.${p.decimals}f} ${p.unit}<extra></extra>`,
      };
    });
    const lines = sides.map((side) => ({
      x: labels, y: points.map((pt) => at(pt.sides, side, p.key)),
      type: "scatter", mode: "lines+markers", name: SIDE_LABELS[side], connectgaps: true,
      line: { color: SIDE_COLORS[side], width: SIDE_WIDTHS[side] }, marker: { size: side === "left" ? 11 : 7 },
      hovertemplate: `${SIDE_LABELS[side]} %{x} (session): %{y:.${p.decimals}f} ${p.unit}<extra></extra>`,
    }));
    const traces = [...trialDots, ...lines];
    const layout = baseLayout();
    layout.xaxis.type = "category";
    layout.xaxis.tickfont = { size: 11 };
    layout.xaxis.range = [-0.4, labels.length - 0.6];
    layout.yaxis.ticksuffix = "";
    layout.yaxis.zeroline = false;
    // a minimum span, so that a change of a tenth of a degree does not fill the chart
    const values = traces.flatMap((t) => t.y).filter((v) => typeof v === "number");
    const span = TREND_MIN_SPAN[p.unit] || 0;
    if (values.length) {
      const lo = Math.min(...values);
      const hi = Math.max(...values);
      const pad = Math.max(span - (hi - lo), 0) / 2 + (hi - lo) * 0.08;
      layout.yaxis.range = [lo - pad, hi + pad];
    } else layout.yaxis.autorange = true;
    layout.margin = { l: 48, r: 10, t: 6, b: 44 };
    jobs.push({ plot, traces, layout });
  }
  container.replaceChildren(grid);
  await Promise.all(jobs.map((j) => Plotly.newPlot(j.plot, j.traces, j.layout, { displayModeBar: false, responsive: true })));
  return () => plots.forEach((pl) => Plotly.purge(pl));
}

/** The short name of a Gait Variable Score (an angle id; the MAP's bars and the GPS
 * table's columns): the angle catalogue's `short`, the id itself before the catalogue came. */
export function gvsLabel(angle, names = null) {
  const cat = names || (catalogueNow() || {}).angleById;
  return (cat && cat[angle] && cat[angle].short) || angle;
}

/**
 * The Movement Analysis Profile (Baker 2009): per variable, the Gait Variable Score of each
 * side as a bar, the reference subjects' own leave-one-out GVS as a grey box (mean ± 1 SD),
 * and the GPS (per side) as the last group. gps: the server's gait_profile answer.
 */
export async function drawMap(container, gps) {
  const Plotly = await loadPlotly();
  const vars = gps.variables || [];
  const names = await angleNames();
  const x = [...vars.map((v) => gvsLabel(v, names)), "GPS"];
  const sides = DRAW_ORDER.filter((sd) => gps.gvs && gps.gvs[sd]).reverse(); // right first
  const traces = sides.map((sd) => ({
    x, y: [...vars.map((v) => gps.gvs[sd][v] ?? null), gps.gps ? gps.gps[sd] ?? null : null],
    type: "bar", name: SIDE_LABELS[sd], marker: { color: SIDE_COLORS[sd] },
    hovertemplate: `${SIDE_LABELS[sd]} %{x}: %{y:.1f}°<extra></extra>`,
  }));
  const loo = gps.reference && gps.reference.loo;
  const shapes = [];
  if (loo) {
    const stats = [...vars.map((v) => loo.gvs[v]), loo.gps_side];
    stats.forEach((st, i) => {
      if (!st) return;
      shapes.push({ type: "rect", xref: "x", yref: "y", x0: i - 0.45, x1: i + 0.45,
        y0: Math.max(0, st.mean - st.sd), y1: st.mean + st.sd, layer: "below",
        fillcolor: "rgba(120,120,120,0.25)", line: { width: 0 } });
      shapes.push({ type: "line", xref: "x", yref: "y", x0: i - 0.45, x1: i + 0.45, y0: st.mean, y1: st.mean,
        line: { color: "#57606a", width: 1.5 } });
    });
  }
  // the legend is the page's (text beside the chart), not plotly's
  const layout = baseLayout({ barmode: "group", shapes });
  layout.margin = { l: 48, r: 10, t: 10, b: 60 };
  layout.xaxis.type = "category";
  // plotly's autorange ignores shapes: the range holds the bars and the reference boxes
  const tops = [...traces.flatMap((t) => t.y), ...shapes.map((sh) => sh.y1)].filter((v) => typeof v === "number");
  layout.yaxis.range = [0, Math.max(1, ...tops) * 1.08];
  layout.yaxis.title = { text: "GVS (°)" };
  const plot = h("div", { class: "map-plot" });
  container.replaceChildren(plot);
  await Plotly.newPlot(plot, traces, layout, { displayModeBar: false, responsive: true });
  return () => Plotly.purge(plot);
}
