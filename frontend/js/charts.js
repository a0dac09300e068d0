// plotly figures of the app, drawn with the vendored plotly.js (window.Plotly).
// The colours and the layout of a trajectory follow the server's charts
// (prefpolicy.reports.charts), so a treatment looks the same in the app and in reports.

import { h } from "./dom.js";

export const COLORS = {
  tumor: "#c0392b",
  toxicity: "#8e44ad",
  dose: "rgba(41, 128, 185, 0.45)",
  survival: "#27ae60",
  reference: "#6b7280",
  path: "#e67e22",
  score: "#1d4ed8",
};
const FONT = { family: 'system-ui, -apple-system, "Segoe UI", Roboto, sans-serif', size: 12, color: "#1f2937" };
const GRID = "#e5e7eb";
// No mode bar: its buttons would sit in the Tab order of every chart, and "share"
// means nothing offline. Hover still reads values; exports are the app's own.
const CONFIG = {
  displaylogo: false,
  displayModeBar: false,
  responsive: true,
};

function plotly() {
  if (!window.Plotly) throw new Error("plotly.js did not load; reload the page.");
  return window.Plotly;
}

function base(title, height) {
  return {
    title: { text: title, x: 0, xanchor: "left", y: 0.98, yanchor: "top", font: { size: 14, color: "#111827" } },
    font: FONT,
    height,
    paper_bgcolor: "#ffffff",
    plot_bgcolor: "#ffffff",
    hoverlabel: { font: { family: FONT.family } },
  };
}

export async function draw(el, data, layout) {
  // plotly sizes a chart to its container when drawn: wait until the view has
  // put the element in the page (a chart drawn detached gets a default width).
  for (let frame = 0; !el.isConnected && frame < 10; frame += 1) {
    await new Promise((resolve) => requestAnimationFrame(resolve));
  }
  if (!el.isConnected) return undefined;
  return plotly().react(el, data, typeof layout === "function" ? layout(el.clientWidth) : layout, CONFIG);
}

/** Free plotly's listeners of every chart inside `root` (before it is dropped). */
export function purge(root) {
  if (!window.Plotly || !root) return;
  for (const el of root.querySelectorAll(".js-plotly-plot")) window.Plotly.purge(el);
}

/** [0, top]: one range for tumor and toxicity, so that shown trajectories compare at a glance. */
export function sizeRange(trajectories) {
  let top = 0;
  for (const t of trajectories) top = Math.max(top, ...t.tumor, ...t.toxicity);
  return [0, top > 0 ? top * 1.08 : 1];
}

/** A tick every month while there is room for its label, else every other month, else plotly's choice. */
function monthTicks(horizon, width) {
  const room = (width - 110) / (horizon + 1);
  if (room >= 26) return { dtick: 1 };
  if (room >= 13) return { dtick: 2 };
  return {};
}

/** [low, 1]: one survival range for charts side by side, low enough to show every curve apart. */
export function survivalRange(trajectories) {
  let low = 1;
  for (const t of trajectories) low = Math.min(low, ...t.survival);
  return [Math.max(0, low - (1 - low) * 0.08 - 0.01), 1.005];
}

/**
 * Tumor and toxicity lines over dose bars, survival underneath, per month.
 * Pass the same `range` (sizeRange of all shown) and `survival` (survivalRange) to
 * charts drawn side by side; `reference` (a trajectory) is drawn as thin grey lines,
 * and `survivalMonth` marks the month whose survival the captions give.
 */
export function trajectoryChart(el, traj, { title = "", range, height = 360, legend = true,
  reference = null, survival = null, survivalMonth = null, fan = null, label = null } = {}) {
  const months = traj.month;
  const horizon = months[months.length - 1];
  const treated = months.slice(0, horizon);
  // The dose is on the base axis and the states on the one overlaying it, so that the
  // lines are drawn above the bars (plotly draws an overlaying axis on top).
  // A cohort's lines are each month's median over its patients (no one patient's course):
  // named so, as their hovers are.
  const median = fan ? "median " : "";
  const data = [
    { type: "bar", x: treated, y: traj.dose.slice(0, horizon), name: `${median}dose`, yaxis: "y",
      marker: { color: COLORS.dose }, error_y: fan?.doseError,
      hovertemplate: `${median}dose %{y:.2f}<extra></extra>` },
  ];
  // A cohort's 10–90% bands go under every line; its worst and chosen patients above.
  if (fan) data.push(...fan.bands);
  if (reference) {
    data.push(
      { type: "scatter", mode: "lines", x: months, y: reference.tumor, name: "reference tumor",
        yaxis: "y2", line: { color: COLORS.reference, width: 1.2 },
        hovertemplate: "reference tumor %{y:.2f}<extra></extra>" },
      { type: "scatter", mode: "lines", x: months, y: reference.toxicity, name: "reference toxicity",
        yaxis: "y2", line: { color: COLORS.reference, width: 1.2, dash: "dot" },
        hovertemplate: "reference toxicity %{y:.2f}<extra></extra>" },
      { type: "scatter", mode: "lines", x: months, y: reference.survival, name: "reference survival",
        xaxis: "x2", yaxis: "y3", line: { color: COLORS.reference, width: 1.2 },
        hovertemplate: "reference survival %{y:.3f}<extra></extra>" });
  }
  data.push(
    { type: "scatter", mode: "lines+markers", x: months, y: traj.tumor, name: `${median}tumor`, yaxis: "y2",
      line: { color: COLORS.tumor, width: 2.5 }, marker: { size: 5 },
      hovertemplate: `${median}tumor %{y:.2f}<extra></extra>` },
    { type: "scatter", mode: "lines+markers", x: months, y: traj.toxicity, name: `${median}toxicity`,
      yaxis: "y2", line: { color: COLORS.toxicity, width: 2.5, dash: "dot" },
      marker: { size: 5, symbol: "square" }, hovertemplate: `${median}toxicity %{y:.2f}<extra></extra>` },
    { type: "scatter", mode: "lines", x: months, y: traj.survival, name: `${median}survival`,
      xaxis: "x2", yaxis: "y3", line: { color: COLORS.survival, width: 2 },
      hovertemplate: `${median}survival %{y:.3f}<extra></extra>` });
  if (fan) data.push(...fan.lines);
  if (survivalMonth !== null && survivalMonth <= horizon) {
    data.push({ type: "scatter", mode: "markers", x: [survivalMonth], y: [traj.survival[survivalMonth]],
      name: `survival at month ${survivalMonth}`, xaxis: "x2", yaxis: "y3", cliponaxis: false,
      marker: { size: 8, color: COLORS.survival, line: { color: "#ffffff", width: 1 } },
      hovertemplate: `survival at month ${survivalMonth}: %{y:.3f}<extra></extra>` });
  }
  const layout = trajectoryLayout({ title, height, legend, horizon,
    range: range || sizeRange([traj]), survival: survival || survivalRange([traj]) });
  el.setAttribute("role", "img");
  el.setAttribute("aria-label", label ||
    `${title ? `${title}: ` : ""}${describeTrajectory(traj, survivalMonth)}`);
  return draw(el, data, layout);
}

/**
 * The layout of a treatment's chart: dose bars on the base axis (right, 0–1), tumor and
 * toxicity on the axis overlaying it, survival in a panel underneath; a function of the
 * chart's width, which sets the month ticks.
 */
export function trajectoryLayout({ title, height, legend, horizon, range, survival }) {
  const xrange = [-0.5, horizon + 0.5];
  return (width) => ({
    ...base(title, height),
    margin: { l: 56, r: 52, t: legend ? 44 : 34, b: 44 },
    bargap: 0.3,
    hovermode: "x unified",
    showlegend: legend,
    legend: { orientation: "h", x: 1, xanchor: "right", y: 1.0, yanchor: "bottom", font: { size: 11 } },
    xaxis: { anchor: "y", range: xrange, showticklabels: false, gridcolor: GRID, ...monthTicks(horizon, width) },
    xaxis2: { anchor: "y3", matches: "x", range: xrange, gridcolor: GRID,
      title: { text: "month", standoff: 4 }, ...monthTicks(horizon, width) },
    yaxis: { domain: [0.36, 1], side: "right", range: [0, 1], dtick: 0.25, showgrid: false,
      zeroline: false, title: { text: "dose" } },
    yaxis2: { overlaying: "y", side: "left", range, gridcolor: GRID,
      zeroline: false, title: { text: "tumor, toxicity" } },
    yaxis3: { domain: [0, 0.24], range: survival, nticks: 3,
      gridcolor: GRID, zeroline: false, title: { text: "survival" } },
  });
}

/** One legend for charts drawn side by side (each chart then draws none). */
export function trajectoryLegend(reference = null) {
  const item = (cls, text) => h("li", {}, h("span", { class: `key key-${cls}`, "aria-hidden": "true" }), text);
  return h("ul", { class: "chart-legend", "aria-label": "Chart legend" },
    item("tumor", "tumor size"), item("toxicity", "toxicity"), item("dose", "dose (right axis, 0–1)"),
    item("survival", "survival (lower panel)"),
    reference ? item("reference", `reference: ${reference.label} (thin grey)`) : null);
}

export function describeTrajectory(traj, survivalMonth = null) {
  const last = traj.month.length - 1;
  const month = survivalMonth === null ? last : Math.min(survivalMonth, last);
  const doses = traj.dose.slice(0, last);
  const mean = doses.reduce((a, b) => a + b, 0) / Math.max(1, doses.length);
  return `tumor ${traj.tumor[0].toFixed(2)} → ${traj.tumor[last].toFixed(2)} ` +
    `(peak ${Math.max(...traj.tumor).toFixed(2)}), toxicity peak ${Math.max(...traj.toxicity).toFixed(2)}, ` +
    `mean dose ${mean.toFixed(2)}, survival at month ${month} ${traj.survival[month].toFixed(3)}`;
}

/** The policy's dose over (tumor, toxicity), with the path its own patient takes; for a
 * cohort, every patient's path thin (`paths`) and `traj` (named `pathName`) on top. */
export function doseMapChart(el, map, traj, { height = 420, paths = null, pathName = "patient's path" } = {}) {
  const others = (paths || []).map((p, k) => ({ type: "scatter", mode: "lines", x: p.tumor, y: p.toxicity,
    name: "every patient's path", legendgroup: "paths", showlegend: k === 0, cliponaxis: false,
    line: { color: "rgba(230, 126, 34, 0.35)", width: 1 }, hoverinfo: "skip" }));
  const data = [
    { type: "heatmap", x: map.tumor, y: map.toxicity, z: map.dose, zmin: 0, zmax: 1,
      colorscale: [[0, "#f7fbff"], [0.25, "#c6dbef"], [0.5, "#6baed6"], [0.75, "#2171b5"], [1, "#08306b"]],
      colorbar: { title: { text: "dose" }, thickness: 14, len: 0.9 },
      hovertemplate: "tumor %{x:.2f}<br>toxicity %{y:.2f}<br>dose %{z:.2f}<extra></extra>" },
    ...unvisited(map),
    ...others,
    { type: "scatter", mode: "lines+markers", x: traj.tumor, y: traj.toxicity,
      name: `${pathName}, month 0 →`, line: { color: COLORS.path, width: 2.5 }, cliponaxis: false,
      marker: { size: traj.month.map((m) => (m === 0 ? 12 : 7)), color: COLORS.path,
        symbol: traj.month.map((m) => (m === 0 ? "diamond" : "circle")), line: { color: "#ffffff", width: 1 } },
      text: traj.month.map((m) => `month ${m}`),
      hovertemplate: "%{text}<br>tumor %{x:.2f}<br>toxicity %{y:.2f}<extra></extra>" },
  ];
  const layout = {
    ...base("Dose it gives at each (tumor, toxicity)", height),
    margin: { l: 60, r: 20, t: 44, b: 52 },
    showlegend: true,
    legend: { orientation: "h", x: 0, y: -0.2, yanchor: "top" },
    xaxis: { title: { text: "tumor size M" }, range: [map.tumor[0], map.tumor[map.tumor.length - 1]] },
    yaxis: { title: { text: "toxicity W" }, range: [map.toxicity[0], map.toxicity[map.toxicity.length - 1]] },
  };
  el.setAttribute("role", "img");
  el.setAttribute("aria-label", "Heatmap of the recommended policy's dose over tumor size and " +
    `toxicity, from ${Math.min(...map.dose.flat()).toFixed(2)} to ${Math.max(...map.dose.flat()).toFixed(2)}`);
  return draw(el, data, layout);
}

/** Grey over the states no treatment of the session reached (the API's `coverage`). */
function unvisited(map) {
  if (!map.coverage) return [];
  const z = map.coverage.visited.map((row) => row.map((seen) => (seen ? null : 1)));
  return [{ type: "heatmap", x: map.tumor, y: map.toxicity, z, zmin: 0, zmax: 1,
    colorscale: [[0, "rgba(90, 90, 90, 0.55)"], [1, "rgba(90, 90, 90, 0.55)"]], showscale: false,
    hoverinfo: "skip", name: "never visited", meta: "unvisited" }];
}

/**
 * J_t's weights as one (tumor × toxicity) heatmap per dose bin, on one colour scale
 * centred on zero. `layout` is the API's bin layout (shape, order, labels).
 */
export function utilityChart(el, weights, layout) {
  const [nTumor, nToxicity, nDose] = layout.shape;
  const { tumor: tumorLabels, toxicity: toxicityLabels, dose: doseLabels } = layout.labels;
  // Five panels a row where they fit, fewer on a narrow page (titles must not overlap).
  const room = el.clientWidth || 1000;
  const cols = Math.min(room < 640 ? 2 : room < 900 ? 3 : 5, nDose);
  const rows = Math.ceil(nDose / cols);
  const gapX = 0.035;
  const gapY = 0.14;
  const width = (1 - gapX * (cols - 1)) / cols;
  const height = (1 - gapY * (rows - 1)) / rows;
  const extent = Math.max(1e-12, ...weights.map(Math.abs));
  const data = [];
  const figure = {
    ...base("", 230 * rows + 90),
    margin: { l: 76, r: 24, t: 36, b: 64 },
    coloraxis: {
      cmin: -extent, cmax: extent, cmid: 0,
      colorscale: [[0, "#b2182b"], [0.25, "#ef8a62"], [0.5, "#f7f7f7"], [0.75, "#67a9cf"], [1, "#2166ac"]],
      colorbar: { title: { text: "weight", side: "right" }, thickness: 14, len: 0.8 },
    },
    annotations: [],
  };
  for (let d = 0; d < nDose; d += 1) {
    const row = Math.floor(d / cols);
    const col = d % cols;
    const n = d + 1;
    const x0 = col * (width + gapX);
    const y1 = 1 - row * (height + gapY);
    const z = [];
    // Rows follow toxicity and columns tumor; the flat index is
    // (tumor · nToxicity + toxicity) · nDose + dose, the layout's order.
    for (let w = 0; w < nToxicity; w += 1) {
      z.push(Array.from({ length: nTumor }, (_, m) => weights[(m * nToxicity + w) * nDose + d]));
    }
    data.push({
      type: "heatmap", x: tumorLabels, y: toxicityLabels, z, coloraxis: "coloraxis",
      xaxis: `x${n}`, yaxis: `y${n}`, xgap: 1, ygap: 1,
      hovertemplate: `dose ${doseLabels[d]}<br>tumor %{x}<br>toxicity %{y}<br>weight %{z:.3g}<extra></extra>`,
    });
    const last = row === rows - 1 || d + cols >= nDose;
    figure[`xaxis${n}`] = { domain: [x0, x0 + width], anchor: `y${n}`, type: "category",
      tickfont: { size: 10 }, tickangle: 0, showticklabels: true, ticks: "", showgrid: false,
      title: last ? { text: "tumor", standoff: 6 } : undefined };
    figure[`yaxis${n}`] = { domain: [y1 - height, y1], anchor: `x${n}`, type: "category",
      tickfont: { size: 10 }, showticklabels: col === 0, ticks: "", showgrid: false,
      title: col === 0 ? { text: "toxicity" } : undefined };
    figure.annotations.push({ text: `<b>dose ${doseLabels[d]}</b>`, showarrow: false,
      xref: "paper", yref: "paper", x: x0 + width / 2, y: y1, yanchor: "bottom", xanchor: "center",
      font: { size: 12 } });
  }
  el.setAttribute("role", "img");
  el.setAttribute("aria-label", `Heatmaps of what the system learned: the weights over tumor and toxicity bins, ` +
    `one per dose range (${doseLabels.join(", ")}); weights range from ${Math.min(...weights).toPrecision(3)} ` +
    `to ${Math.max(...weights).toPrecision(3)}`);
  return draw(el, data, figure);
}

/**
 * The recommended treatment after each answer: its peaks of tumor and toxicity and its
 * survival figure, with the reference treatment's as dashed lines. `points` are
 * {answers, peak_tumor, peak_toxicity, survival, survival_month}.
 */
export function progressChart(el, points, reference = null, { height = 300 } = {}) {
  const x = points.map((p) => p.answers);
  const line = (y, name, color, dash, axis = "y") => ({ type: "scatter", mode: "lines+markers", x, y,
    name, yaxis: axis, line: { color, width: 2, shape: "hv", dash }, marker: { size: 5 },
    hovertemplate: `${name} %{y:.2f}<extra></extra>` });
  const data = [
    line(points.map((p) => p.peak_tumor), "peak tumor", COLORS.tumor),
    line(points.map((p) => p.peak_toxicity), "peak toxicity", COLORS.toxicity, "dot"),
    line(points.map((p) => p.survival), "survival", COLORS.survival, undefined, "y2"),
  ];
  const month = points.length ? points[0].survival_month : reference?.survival_month;
  const shapes = [];
  if (reference && points.length) {
    const flat = (y, yref, color) => ({ type: "line", xref: "x", yref, x0: x[0], x1: x[x.length - 1],
      y0: y, y1: y, line: { color, width: 1.2, dash: "dash" } });
    shapes.push(flat(reference.score, "y", COLORS.reference), flat(reference.survival, "y2", COLORS.survival));
  }
  const layout = {
    ...base("The recommendation over the answers", height),
    margin: { l: 56, r: 56, t: 40, b: 48 },
    hovermode: "x unified",
    legend: { orientation: "h", x: 1, xanchor: "right", y: 1.0, yanchor: "bottom", font: { size: 11 } },
    xaxis: { title: { text: "answers" }, gridcolor: GRID, dtick: points.length > 20 ? undefined : 1 },
    yaxis: { title: { text: "peak" }, gridcolor: GRID, rangemode: "tozero" },
    yaxis2: { title: { text: `survival at month ${month ?? "–"}` }, overlaying: "y", side: "right",
      range: [0, 1], dtick: 0.25, showgrid: false },
    shapes,
  };
  el.setAttribute("role", "img");
  const last = points[points.length - 1];
  el.setAttribute("aria-label", last
    ? `The recommendation after each of ${points.length} answers: peak tumor ` +
      `${points[0].peak_tumor.toFixed(2)} to ${last.peak_tumor.toFixed(2)}, peak toxicity ` +
      `${points[0].peak_toxicity.toFixed(2)} to ${last.peak_toxicity.toFixed(2)}, survival ` +
      `${points[0].survival.toFixed(2)} to ${last.survival.toFixed(2)}`
    : "No answers yet");
  return draw(el, data, layout);
}
