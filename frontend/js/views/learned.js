// What the system learned, for a clinician first: the state–dose regions the
// utility J_t rewards and penalises most, in words; then, for those who want
// them, J_t's weights as one (tumor × toxicity) heatmap per dose range.

import { api } from "../api.js";
import { h, append } from "../dom.js";
import { utilityChart } from "../charts.js";
import { showError } from "../notify.js";
import { capitalise, retry } from "./best.js";

export async function mount(root, ctx) {
  const section = h("section", { class: "view learned-view", "aria-labelledby": "learned-heading" },
    h("div", { class: "view-head" }, h("h2", { id: "learned-heading", tabindex: "-1" }, "What the system learned")),
    h("p", { class: "loading" }, "Loading…"));
  root.append(section);
  let utility;
  try {
    utility = await api.utility(ctx.session.id);
  } catch (error) {
    if (ctx.alive()) {
      section.querySelector(".loading").textContent = "Not loaded.";
      showError(error, { title: "Could not load what the system learned", action: retry(ctx) });
    }
    return undefined;
  }
  if (!ctx.alive()) return undefined;
  section.querySelector(".loading").remove();
  if (!utility.weights) {
    section.append(h("div", { class: "callout callout-info", "data-no-weights": "" },
      h("strong", {}, "No weights to show for this method."),
      h("p", {}, capitalise(utility.reason || "this method learns no weights over the visitation cells") + ".")));
    return undefined;
  }
  if (!utility.regions.length) {
    section.append(h("div", { class: "callout callout-info", "data-nothing-learned": "" },
      h("strong", {}, utility.n_answers === 0 ? "Nothing learned yet." : "No preference learned yet."),
      h("p", {}, utility.n_answers === 0
        ? "The system learns from your answers: after the first, this page says which treatments in " +
          "which states it has come to prefer."
        : "The answers so far state no preference the utility can use (ties, or contradictions)."),
    ));
    return undefined;
  }
  const rewards = utility.regions.filter((r) => r.kind === "rewards");
  const penalties = utility.regions.filter((r) => r.kind === "penalises");
  const list = (items) => h("ul", { class: "regions" }, items.map((r) => h("li", {},
    `a dose of ${r.dose} while the tumor is ${r.tumor} and the toxicity ${r.toxicity}`)));
  const chart = h("div", { class: "chart" });
  const heatmaps = h("details", { class: "heatmaps" },
    h("summary", {}, "Show every weight as heatmaps"),
    h("p", { class: "hint", title: "The utility J(π) = ⟨w, μ(π)⟩: μ(π) is the fraction of months in each cell, w the weights learned." },
      "A treatment's score is the sum, over the (tumor, toxicity, dose) cells, of the share of its months " +
      "spent in the cell times the cell's weight. Blue cells are rewarded, red ones penalised, white ones " +
      "carry no preference (mostly never visited)."),
    h("figure", { class: "chart-card wide" }, chart,
      h("figcaption", {}, "Each panel is one dose range; rows are toxicity bins and columns tumor bins, " +
        "labelled with their ranges.")));
  let drawn = false;
  heatmaps.addEventListener("toggle", () => {
    if (heatmaps.open && !drawn) {
      drawn = true;
      utilityChart(chart, utility.weights, utility.layout);
    }
  });
  append(section, [
    h("p", { class: "lead" }, `From your ${utility.n_answers} ${utility.n_answers === 1 ? "answer" : "answers"}, ` +
      "the system has come to prefer treatments that spend their months in these states:"),
    h("div", { class: "regions-grid", "data-regions": "" },
      rewards.length ? h("div", { class: "card" }, h("h3", {}, "It rewards"), list(rewards)) : null,
      penalties.length ? h("div", { class: "card" }, h("h3", {}, "It penalises"), list(penalties)) : null),
    h("p", { class: "hint" }, "Each line is one (tumor, toxicity, dose) cell among those it weighs most; " +
      "a treatment scores higher the more months it spends in rewarded cells."),
    heatmaps]);
  return undefined;
}
