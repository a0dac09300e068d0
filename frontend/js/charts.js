// plotly figures of the app, drawn with the vendored plotly.js (window.Plotly).
// The colours and the layout of a trajectory follow the server's charts
// (prefpolicy.charts), so a treatment looks the same in the app and in reports.

import { h } from "./dom.js";

const COLORS = {
  tumor: "#c0392b",
  toxicity: "#8e44ad",
  dose: "rgba(41, 128, 185, 0.45)",
  survival: "#27ae60",
  path: "#e67e22",
  score: "#1d4ed8",
};
const FONT = { family: 'system-ui, -apple-system, "Segoe UI", Roboto, sans-serif', size: 12, color: "#1f2937" };
const GRID = "#e5e7eb";
const CONFIG = {
  displaylogo: false,
  responsive: true,
  modeBarButtonsToRemove: ["select2d", "lasso2d", "autoScale2d"],
  toImageButtonOptions: { format: "png", scale: 2 },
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

async function draw(el, data, layout) {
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

/**
 * Tumor and toxicity lines over dose bars, survival underneath, per month.
 * Pass the same `range` (sizeRange of all shown) to charts drawn side by side.
 */
export function trajectoryChart(el, traj, { title = "", range, height = 360, legend = true } = {}) {
  const months = traj.month;
  const horizon = months[months.length - 1];
  const treated = months.slice(0, horizon);
  const data = [
    { type: "bar", x: treated, y: traj.dose.slice(0, horizon), name: "dose", yaxis: "y2",
      marker: { color: COLORS.dose }, hovertemplate: "dose %{y:.2f}<extra></extra>" },
    { type: "scatter", mode: "lines+markers", x: months, y: traj.tumor, name: "tumor",
      line: { color: COLORS.tumor, width: 2.5 }, marker: { size: 5 },
      hovertemplate: "tumor %{y:.2f}<extra></extra>" },
    { type: "scatter", mode: "lines+markers", x: months, y: traj.toxicity, name: "toxicity",
      line: { color: COLORS.toxicity, width: 2.5, dash: "dot" }, marker: { size: 5, symbol: "square" },
      hovertemplate: "toxicity %{y:.2f}<extra></extra>" },
    { type: "scatter", mode: "lines", x: months, y: traj.survival, name: "survival",
      xaxis: "x2", yaxis: "y3", line: { color: COLORS.survival, width: 2 },
      hovertemplate: "survival %{y:.3f}<extra></extra>" },
  ];
  const xrange = [-0.5, horizon + 0.5];
  const layout = (width) => ({
    ...base(title, height),
    margin: { l: 56, r: 52, t: legend ? 44 : 34, b: 44 },
    bargap: 0.3,
    hovermode: "x unified",
    showlegend: legend,
    legend: { orientation: "h", x: 1, xanchor: "right", y: 1.0, yanchor: "bottom", font: { size: 11 } },
    xaxis: { anchor: "y", range: xrange, showticklabels: false, gridcolor: GRID, ...monthTicks(horizon, width) },
    xaxis2: { anchor: "y3", matches: "x", range: xrange, gridcolor: GRID,
      title: { text: "month", standoff: 4 }, ...monthTicks(horizon, width) },
    yaxis: { domain: [0.36, 1], range: range || sizeRange([traj]), gridcolor: GRID, zeroline: false,
      title: { text: "tumor, toxicity" } },
    yaxis2: { overlaying: "y", side: "right", range: [0, 1], dtick: 0.25, showgrid: false,
      title: { text: "dose" } },
    yaxis3: { domain: [0, 0.24], range: [0, 1.02], dtick: 0.5, gridcolor: GRID, zeroline: false,
      title: { text: "survival" } },
  });
  el.setAttribute("role", "img");
  el.setAttribute("aria-label", `${title ? `${title}: ` : ""}${describeTrajectory(traj)}`);
  return draw(el, data, layout);
}

/** One legend for charts drawn side by side (each chart then draws none). */
export function trajectoryLegend() {
  const item = (cls, text) => h("li", {}, h("span", { class: `key key-${cls}`, "aria-hidden": "true" }), text);
  return h("ul", { class: "chart-legend", "aria-label": "Chart legend" },
    item("tumor", "tumor size"), item("toxicity", "toxicity"), item("dose", "dose (right axis, 0–1)"),
    item("survival", "survival (lower panel)"));
}

export function describeTrajectory(traj) {
  const last = traj.month.length - 1;
  const doses = traj.dose.slice(0, last);
  const mean = doses.reduce((a, b) => a + b, 0) / Math.max(1, doses.length);
  return `tumor ${traj.tumor[0].toFixed(2)} → ${traj.tumor[last].toFixed(2)} ` +
    `(peak ${Math.max(...traj.tumor).toFixed(2)}), toxicity peak ${Math.max(...traj.toxicity).toFixed(2)}, ` +
    `mean dose ${mean.toFixed(2)}, survival at month ${last} ${traj.survival[last].toFixed(3)}`;
}

/** The policy's dose over (tumor, toxicity), with the path its own patient takes. */
export function doseMapChart(el, map, traj, { height = 420 } = {}) {
  const data = [
    { type: "heatmap", x: map.tumor, y: map.toxicity, z: map.dose, zmin: 0, zmax: 1,
      colorscale: [[0, "#f7fbff"], [0.25, "#c6dbef"], [0.5, "#6baed6"], [0.75, "#2171b5"], [1, "#08306b"]],
      colorbar: { title: { text: "dose" }, thickness: 14, len: 0.9 },
      hovertemplate: "tumor %{x:.2f}<br>toxicity %{y:.2f}<br>dose %{z:.2f}<extra></extra>" },
    { type: "scatter", mode: "lines+markers", x: traj.tumor, y: traj.toxicity,
      name: "patient's path, month 0 →", line: { color: COLORS.path, width: 2.5 },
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

/**
 * J_t's weights as one (tumor × toxicity) heatmap per dose bin, on one colour scale
 * centred on zero. `layout` is the API's bin layout (shape, order, labels).
 */
export function utilityChart(el, weights, layout) {
  const [nTumor, nToxicity, nDose] = layout.shape;
  const { tumor: tumorLabels, toxicity: toxicityLabels, dose: doseLabels } = layout.labels;
  const cols = Math.min(5, nDose);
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
  el.setAttribute("aria-label", `Heatmaps of the learned utility's weights over tumor and toxicity bins, ` +
    `one per dose range (${doseLabels.join(", ")}); weights range from ${Math.min(...weights).toPrecision(3)} ` +
    `to ${Math.max(...weights).toPrecision(3)}`);
  return draw(el, data, figure);
}

/** Emulated sessions: the true score of the recommended policy after each expert call. */
export function bestScoreChart(el, points) {
  const data = [{ type: "scatter", mode: "lines+markers", x: points.map((p) => p.calls),
    y: points.map((p) => p.score), line: { color: COLORS.score, width: 2, shape: "hv" },
    marker: { size: 6 }, name: "best score",
    hovertemplate: "%{x} expert calls<br>score %{y:.3f}<extra></extra>" }];
  const layout = {
    ...base("True score of the recommended policy (lower is better)", 250),
    margin: { l: 60, r: 20, t: 40, b: 48 },
    showlegend: false,
    xaxis: { title: { text: "expert calls (policies demonstrated)" }, gridcolor: GRID, rangemode: "tozero" },
    yaxis: { title: { text: "max of tumor, toxicity" }, gridcolor: GRID, rangemode: "tozero" },
  };
  el.setAttribute("role", "img");
  const last = points[points.length - 1];
  el.setAttribute("aria-label", last
    ? `Best score per expert call, ${points[0].score.toFixed(3)} at ${points[0].calls} calls to ` +
      `${last.score.toFixed(3)} at ${last.calls} calls`
    : "No answers yet");
  return draw(el, data, layout);
}
