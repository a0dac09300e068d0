// The current best policy: its treatment, and its dose over (tumor, toxicity).

import { api } from "../api.js";
import { h, fmt } from "../dom.js";
import { trajectoryChart, doseMapChart, describeTrajectory } from "../charts.js";
import { showError } from "../notify.js";

export async function mount(root, ctx) {
  const section = h("section", { class: "view best-view", "aria-labelledby": "best-heading" },
    h("div", { class: "view-head" }, h("h2", { id: "best-heading", tabindex: "-1" }, "Current best policy")),
    h("p", { class: "loading" }, "Loading…"));
  root.append(section);
  let best;
  try {
    best = await api.best(ctx.session.id);
  } catch (error) {
    if (ctx.alive()) showError(error, { title: "Could not load the best policy" });
    return undefined;
  }
  if (!ctx.alive()) return undefined;
  section.querySelector(".loading").remove();
  const trajectory = h("div", { class: "chart" });
  const doseMap = h("div", { class: "chart" });
  const last = best.trajectory.month.length - 1;
  section.append(
    h("p", { class: "lead" },
      best.n_answers === 0
        ? "No answer yet: this is the first random policy. It becomes better as you answer queries."
        : `After ${best.n_answers} ${best.n_answers === 1 ? "answer" : "answers"}, the policy ranked best is ` +
          `policy #${best.id}, first shown in query ${best.first_query}.`),
    h("dl", { class: "facts" },
      fact("Peak of max(tumor, toxicity)", fmt(best.score, 3), "The emulated experts' criterion; lower is better."),
      fact("Tumor at the end", fmt(best.trajectory.tumor[last])),
      fact("Peak toxicity", fmt(Math.max(...best.trajectory.toxicity))),
      fact(`Survival at month ${last}`, fmt(best.trajectory.survival[last], 3))),
    h("div", { class: "best-grid" },
      h("figure", { class: "chart-card" }, trajectory,
        h("figcaption", {}, describeTrajectory(best.trajectory))),
      h("figure", { class: "chart-card" }, doseMap,
        h("figcaption", {}, "The dose the policy gives in every state; " +
          "the line is the path of this patient, month by month."))),
    h("details", { class: "params" },
      h("summary", {}, `Its ${best.params.length} parameters`),
      h("p", { class: "hint" }, "θ[0:30] hidden weights (10 rows of tumor, toxicity, bias), " +
        "θ[30:40] output weights, θ[40] output bias."),
      h("pre", { class: "code" }, JSON.stringify(best.params.map((x) => Number(x.toPrecision(6)))))));
  trajectoryChart(trajectory, best.trajectory, { title: `Treatment by policy #${best.id}`, height: 420 });
  doseMapChart(doseMap, best.dose_map, best.trajectory, { height: 420 });
  return undefined;
}

function fact(term, value, hint) {
  return h("div", { class: "fact" }, h("dt", {}, term), h("dd", {}, value),
    hint ? h("dd", { class: "fact-hint" }, hint) : null);
}
