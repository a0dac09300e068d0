// The recommendation: the best treatment so far in plain words, beside the
// reference treatment, the session's progress, its course, and its dose over
// (tumor, toxicity).

import { api } from "../api.js";
import { h, append, fmt, saveBlob } from "../dom.js";
import { trajectoryChart, doseMapChart, describeTrajectory, progressChart, sizeRange,
  survivalRange } from "../charts.js";
import { showError, showNotice } from "../notify.js";
import { stopCallout } from "../captions.js";
import { cohortCourses, fanLabel, fanOptions, medianCaption, patientStrip, patientTableBox } from "../cohort.js";

export async function mount(root, ctx) {
  const section = h("section", { class: "view best-view", "aria-labelledby": "best-heading" },
    h("div", { class: "view-head" }, h("h2", { id: "best-heading", tabindex: "-1" }, "The recommendation")),
    h("p", { class: "loading" }, "Loading…"));
  root.append(section);
  let best;
  let history;
  try {
    [best, history] = await Promise.all([api.best(ctx.session.id), api.history(ctx.session.id)]);
  } catch (error) {
    if (ctx.alive()) {
      section.querySelector(".loading").textContent = "Not loaded.";
      showError(error, { title: "Could not load the recommendation", action: retry(ctx) });
    }
    return undefined;
  }
  if (!ctx.alive()) return undefined;
  section.querySelector(".loading").remove();
  const { outcome, progress, reference } = best;
  const horizon = best.trajectory.month.length - 1;
  const trajectory = h("div", { class: "chart" });
  const title = "The recommended treatment";
  const drawTreatment = (patient) => trajectoryChart(trajectory, best.trajectory, { title, height: 420,
    range: sizeRange(shown), survival: survivalRange(shown), survivalMonth: outcome.survival_month,
    reference: reference?.trajectory ?? null,
    fan: best.cohort ? fanOptions(best.cohort, best.trajectory.month, patient) : null,
    label: best.cohort ? fanLabel(title, best.cohort, best.outcome) : null });
  let strip = null;
  const renderStrip = (selected) => {
    const next = patientStrip(best.cohort.patients, { selected, worst: best.cohort.worst, onPick: (k) => {
      renderStrip(k);
      drawTreatment(k);
      strip.querySelector(".patient-chip.is-selected")?.focus();
    } });
    if (strip) strip.replaceWith(next);
    strip = next;
  };
  if (best.cohort) renderStrip(null);
  const doseMap = h("div", { class: "chart" });
  const progressEl = h("div", { class: "chart" });
  const { cohort } = best;
  // A cohort's cards are means over its patients, and say so: the chart's caption gives
  // the same figures read off the median lines.
  const term = (what) => (cohort ? `Mean ${what}` : capitalise(what));
  const shown = [best.trajectory, ...(reference ? [reference.trajectory] : []),
    ...(cohort ? cohortCourses(cohort) : [])];
  append(section, [
    progress.done ? h("div", { class: "callout callout-done", "data-done": "" },
      h("strong", {}, `Done: the ${progress.planned_answers} planned answers are given. `),
      "This is the recommendation; export the session (JSON or CSV) from the bar above to keep it. " +
      "Answering may go on.") : null,
    h("p", { class: "lead", "data-recommendation": "" },
      best.n_answers === 0
        ? `No answer yet: this is the first treatment shown (treatment #${best.id}). ` +
          "It becomes better as you answer. It gives "
        : `After ${best.n_answers} ${best.n_answers === 1 ? "answer" : "answers"} ` +
          `(of ${progress.planned_answers} planned), the treatment ranked best ` +
          `(treatment #${best.id}) gives `,
      h("strong", {}, outcome.summary), "."),
    best.comparison ? h("p", { class: "comparison", "data-comparison": "" }, capitalise(best.comparison), ".") : null,
    best.confidence_text ? h("p", { class: "confidence", "data-confidence": "" }, best.confidence_text) : null,
    best.stop?.can_stop ? stopCallout(best.stop) : null,
    progress.stale ? h("p", { class: "callout callout-info", "data-stale": "" },
      `No better treatment found in the last ${progress.answers_since_better} answers.`) : null,
    h("dl", { class: "facts" },
      fact(cohort ? "Mean peak of max(tumor, toxicity)" : "Peak of max(tumor, toxicity)", fmt(outcome.score, 2),
        reference ? `${fmt(reference.outcome.score, 2)} for the reference; lower is better.` : "Lower is better."),
      fact(term("tumor at the end"), fmt(outcome.final_tumor), forReference(reference, "final_tumor")),
      fact(term("peak toxicity"), fmt(outcome.peak_toxicity), forReference(reference, "peak_toxicity")),
      fact(term(`survival at month ${outcome.survival_month}`), fmt(outcome.survival),
        forReference(reference, "survival")),
      outcome.survival_month < horizon
        ? fact(term(`survival at month ${horizon}, the end`), fmt(outcome.survival_end),
          forReference(reference, "survival_end")) : null,
      fact("Months alive on average", `${fmt(outcome.rmst, 1)} of ${horizon}`,
        "Restricted mean survival time within the treatment" +
        (reference ? `; ${fmt(reference.outcome.rmst, 1)} for the reference.` : ".")),
      cohort ? fact("Worst fifth's mean peak", fmt(outcome.tail_score, 2),
        `The mean of the worst ${Math.ceil(cohort.size / 5)} of ${cohort.size} patients (CVaR 20%)` +
        (reference ? `; ${fmt(reference.outcome.tail_score, 2)} for the reference.` : ".")) : null,
      cohort ? fact("Worst patient's peak", fmt(outcome.worst_score, 2),
        `Patient ${cohort.worst + 1} of ${cohort.size}` +
        (reference ? `; ${fmt(reference.outcome.worst_score, 2)} for the reference.` : ".")) : null),
    cohort ? h("div", { class: "cohort-strip", "data-cohort": "" },
      h("p", { class: "hint" }, `The figures are means over the ${cohort.size} patients of the cohort. ` +
        "The line is their median, the band the middle 80%, the thin red line the worst patient."),
      strip) : null,
    h("div", { class: "best-grid" },
      h("figure", { class: "chart-card" }, trajectory,
        h("figcaption", { "data-course": "" },
          cohort ? medianCaption(best.trajectory, cohort.size, outcome.survival_month)
            : describeTrajectory(best.trajectory, outcome.survival_month),
          reference ? `; thin grey: the reference, ${reference.label}` : "")),
      h("figure", { class: "chart-card" }, doseMap,
        h("figcaption", {}, "The dose the policy gives in every state; " +
          (cohort ? "the thin lines are the paths of every patient, the bold one the worst patient's."
            : "the line is the path of this patient, month by month."),
          h("span", { class: "coverage-note", "data-coverage": "" },
            ` Shaded grey: the states no treatment of this session reached (${fmt(100 * (1 - best.dose_map.coverage.share), 0)}% ` +
            "of the map). The policy was learned only along these paths.")))),
    cohort ? patientTableBox(cohort) : null,
    h("figure", { class: "chart-card wide" }, progressEl,
      h("figcaption", {}, history.entries.length
        ? "The recommended treatment after each answer: its peaks and its survival figure" +
          (reference ? `, with the reference (${reference.label}) dashed.` : ".")
        : "Its course over the answers appears after the first answer.")),
    h("div", { class: "form-actions" }, exportButton(ctx, best.id),
      h("p", { class: "hint export-caveat", "data-caveat": "" }, best.dose_map.coverage.text)),
    h("details", { class: "params" },
      h("summary", {}, `Its ${best.params.length} parameters`),
      h("p", { class: "hint" }, "θ[0:30] hidden weights (10 rows of tumor, toxicity, bias), " +
        "θ[30:40] output weights, θ[40] output bias."),
      h("pre", { class: "code" }, JSON.stringify(best.params.map((x) => Number(x.toPrecision(6))))))]);
  drawTreatment(null);
  if (cohort) {
    doseMapChart(doseMap, best.dose_map, cohort.patients[cohort.worst].trajectory, { height: 420,
      paths: cohort.patients.map((p) => p.trajectory), pathName: `worst patient (${cohort.worst + 1})` });
  } else {
    doseMapChart(doseMap, best.dose_map, best.trajectory, { height: 420 });
  }
  // No answer yet: no chart of nothing (its caption says it appears after the first answer).
  if (history.entries.length) {
    progressChart(progressEl, history.entries.map((e) => ({ answers: e.seq + 1, ...e.recommended_outcome })),
      reference?.outcome ?? null);
  } else {
    progressEl.remove();
  }
  return undefined;
}

/** Download the policy as a self-contained file (its parameters and how to run them). */
function exportButton(ctx, pid) {
  const button = h("button", { type: "button", class: "btn btn-secondary", onclick: async () => {
    button.disabled = true;
    try {
      const { blob, filename } = await api.exportPolicy(ctx.session.id, pid);
      saveBlob(blob, filename);
      showNotice(`Exported ${filename}: run it with the ten lines in the README.`);
    } catch (error) {
      showError(error, { title: "Could not export the policy" });
    } finally {
      button.disabled = false;
    }
  } }, "Export this policy");
  return button;
}

/** "Try again" after a failure: the view is mounted anew. */
export function retry(ctx) {
  return { label: "Try again", run: () => ctx.navigate(location.hash) };
}

export function capitalise(text) {
  return text.charAt(0).toUpperCase() + text.slice(1);
}

/** "1.30 for the reference." beside a fact card, where the session has a reference. */
function forReference(reference, name) {
  return reference ? `${fmt(reference.outcome[name])} for the reference.` : null;
}

function fact(term, value, hint) {
  return h("div", { class: "fact" }, h("dt", {}, term), h("dd", {}, value),
    hint ? h("dd", { class: "fact-hint" }, hint) : null);
}
