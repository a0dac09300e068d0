// A cohort's treatment: the fan of its patients (the median drawn as the line, the
// 10–90% band around it, the worst patient as a thin line), a strip to pick one
// patient and follow their own course, and their figures in a table.

import { h, fmt } from "./dom.js";
import { COLORS } from "./charts.js";

const BAND_FILL = {
  tumor: "rgba(192, 57, 43, 0.14)",
  toxicity: "rgba(142, 68, 173, 0.14)",
  survival: "rgba(39, 174, 96, 0.16)",
};
const PATIENT = "#111827";

function band(months, series, name, axes) {
  const edge = { type: "scatter", mode: "lines", x: months, line: { width: 0 }, showlegend: false,
    hoverinfo: "skip", ...axes };
  return [
    { ...edge, y: series.p10, name: `${name} 10th percentile` },
    { ...edge, y: series.p90, name: `${name} 10–90% of patients`, fill: "tonexty",
      fillcolor: BAND_FILL[name] },
  ];
}

function patientLines(months, traj, { name, color, width, dash }) {
  return [
    { type: "scatter", mode: "lines", x: months, y: traj.tumor, name: `${name} tumor`, yaxis: "y2",
      line: { color, width, dash }, hovertemplate: `${name} tumor %{y:.2f}<extra></extra>` },
    { type: "scatter", mode: "lines", x: months, y: traj.toxicity, name: `${name} toxicity`, yaxis: "y2",
      line: { color, width, dash: dash || "dot" }, hovertemplate: `${name} toxicity %{y:.2f}<extra></extra>` },
    { type: "scatter", mode: "lines", x: months, y: traj.survival, name: `${name} survival`,
      xaxis: "x2", yaxis: "y3", line: { color, width, dash },
      hovertemplate: `${name} survival %{y:.3f}<extra></extra>` },
  ];
}

/** The extra traces of a cohort's chart (trajectoryChart's `fan` option); `patient` is
 * the index of a patient to draw on its own, or null. */
export function fanOptions(cohort, months, patient = null) {
  const { band: b, worst, patients } = cohort;
  const horizon = months.length - 1;
  const median = b.dose.p50.slice(0, horizon);
  const bands = [
    ...band(months, b.tumor, "tumor", { yaxis: "y2" }),
    ...band(months, b.toxicity, "toxicity", { yaxis: "y2" }),
    ...band(months, b.survival, "survival", { xaxis: "x2", yaxis: "y3" }),
  ];
  const lines = patients ? patientLines(months, patients[worst].trajectory,
    { name: `worst patient (${worst + 1})`, color: COLORS.tumor, width: 1 }) : [];
  if (patient !== null && patients) {
    lines.push(...patientLines(months, patients[patient].trajectory,
      { name: `patient ${patient + 1}`, color: PATIENT, width: 1.8 }));
  }
  const doseError = { type: "data", symmetric: false, color: "rgba(41, 128, 185, 0.9)", thickness: 1,
    width: 3, array: b.dose.p90.slice(0, horizon).map((v, t) => v - median[t]),
    arrayminus: median.map((v, t) => v - b.dose.p10[t]) };
  return { bands, lines, doseError };
}

/** Every course a cohort's charts may draw, for one shared range (sizeRange). */
export function cohortCourses(cohort) {
  if (!cohort.patients) return [{ tumor: cohort.band.tumor.p90, toxicity: cohort.band.toxicity.p90,
    survival: cohort.band.survival.p10 }];
  return cohort.patients.map((p) => p.trajectory);
}

/**
 * The caption of a cohort's course: the figures read off its lines, each named as such.
 * The lines are each month's median over the patients (`central`, the API's trajectory),
 * no one patient's course; the cards beside it are means over the patients, in the same
 * words ("tumor at the end", "peak toxicity", "survival at month k").
 */
export function medianCaption(central, size, survivalMonth) {
  const last = central.month.length - 1;
  const month = Math.min(survivalMonth ?? last, last);
  const doses = central.dose.slice(0, last);
  const dose = doses.reduce((a, b) => a + b, 0) / Math.max(1, doses.length);
  return `The lines are each month's median over the ${size} patients, not one patient's course ` +
    `(the cards above are means): median tumor at the end ${fmt(central.tumor[last])} ` +
    `(${fmt(central.tumor[0])} at month 0, peak ${fmt(Math.max(...central.tumor))}) · ` +
    `peak of the median toxicity ${fmt(Math.max(...central.toxicity))} · ` +
    `median survival at month ${month} ${fmt(central.survival[month], 3)} · ` +
    `median dose ${fmt(dose)} on average`;
}

/** What a cohort's chart says to a screen reader. */
export function fanLabel(title, cohort, outcome) {
  return `${title}: over ${cohort.size} patients, median and 10–90% band of tumor, toxicity, ` +
    `dose and survival; mean peak ${fmt(outcome.score)}, worst fifth's mean peak ` +
    `${fmt(outcome.tail_score)}, worst patient ${fmt(outcome.worst_score)} ` +
    `(patient ${cohort.worst + 1})`;
}

/**
 * Buttons, one per patient, to draw that patient's own course on every chart of the
 * view (`onPick(index or null)`); the worst patient of `worstOf` is marked.
 */
export function patientStrip(patients, { selected = null, worst = null, onPick }) {
  const button = (index, text, title) => h("button", {
    type: "button", class: `patient-chip${index === selected ? " is-selected" : ""}`,
    "aria-pressed": String(index === selected), title, dataset: { patient: String(index ?? "none") },
    onclick: () => onPick(index) }, text);
  const chips = [button(null, "none", "Show the cohort only"),
    ...patients.map((p, k) => button(k, `${k + 1}${k === worst ? " ▲" : ""}`,
      `Patient ${k + 1}: M₀ ${fmt(p.tumor0)}, W₀ ${fmt(p.toxicity0)}${k === worst ? " (worst)" : ""}`))];
  // One Tab stop for the group (the chip selected); the arrow keys, Home and End move within it.
  const current = selected === null ? 0 : selected + 1;
  chips.forEach((chip, k) => { chip.tabIndex = k === current ? 0 : -1; });
  const onKey = (event) => {
    const at = chips.indexOf(document.activeElement);
    if (at < 0) return;
    const next = { ArrowRight: at + 1, ArrowDown: at + 1, ArrowLeft: at - 1, ArrowUp: at - 1,
      Home: 0, End: chips.length - 1 }[event.key];
    if (next === undefined) return;
    event.preventDefault();
    const target = chips[Math.max(0, Math.min(chips.length - 1, next))];
    chips.forEach((chip) => { chip.tabIndex = chip === target ? 0 : -1; });
    target.focus();
  };
  return h("div", { class: "patient-strip", role: "group", "aria-label": "Follow one patient",
    onkeydown: onKey },
  h("span", { class: "patient-strip-label" }, "Follow a patient (arrow keys move between them):"),
  chips);
}

/** The treatment's figures for every patient, the worst first. */
export function patientTable(cohort) {
  const rows = [...cohort.patients].sort((a, b) => b.outcome.score - a.outcome.score);
  return h("table", { class: "table patient-table", "data-patients": "" },
    h("caption", {}, `Each of the ${cohort.size} patients under this policy, the worst first`),
    h("thead", {}, h("tr", {}, ["Patient", "M₀", "W₀", "Peak", "Tumor at the end",
      `Survival at month ${rows[0].outcome.survival_month}`, "Months alive"].map((t) => h("th", { scope: "col" }, t)))),
    h("tbody", {}, rows.map((p) => h("tr", { dataset: { patient: String(p.index) } },
      h("th", { scope: "row" }, `${p.index + 1}${p.index === cohort.worst ? " (worst)" : ""}`),
      h("td", {}, fmt(p.tumor0)), h("td", {}, fmt(p.toxicity0)), h("td", {}, fmt(p.outcome.score)),
      h("td", {}, fmt(p.outcome.final_tumor)), h("td", {}, fmt(p.outcome.survival)),
      h("td", {}, fmt(p.outcome.rmst, 1))))));
}

/** The patient table, whole up to a dozen patients, else in a box of its own height:
 * when it scrolls, a cue under it says so and how many rows are in view (the header row
 * stays put). */
export function patientTableBox(cohort) {
  const table = patientTable(cohort);
  const box = h("div", { class: `patient-table-wrap${cohort.size > 12 ? " scrolls" : ""}`, tabindex: "0", role: "region",
    "aria-label": `The ${cohort.size} patients' figures` }, table);
  const cue = h("p", { class: "hint scroll-cue", "data-scroll-cue": "", hidden: true });
  const update = () => {
    const scrolls = box.scrollHeight > box.clientHeight + 1;
    cue.hidden = !scrolls;
    if (!scrolls) return;
    const bottom = box.scrollTop + box.clientHeight;
    const rows = [...table.tBodies[0].rows];
    const seen = rows.filter((r) => r.offsetTop + r.offsetHeight <= bottom + 1 && r.offsetTop >= box.scrollTop).length;
    cue.textContent = bottom >= box.scrollHeight - 1
      ? `The end of the table: scroll up for the others (${cohort.size} patients).`
      : `Scroll within the table for every patient: ${seen} of ${cohort.size} rows in view.`;
  };
  box.addEventListener("scroll", update, { passive: true });
  // Removed from the page, the box's size drops to 0: the observer lets go of it then.
  const observer = new ResizeObserver(() => (box.isConnected ? update() : observer.disconnect()));
  observer.observe(box);
  return h("div", { class: "patient-table-box" }, box, cue);
}
