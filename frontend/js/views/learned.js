// What the system learned: J_t's weights over the visitation cells, one
// (tumor × toxicity) heatmap per dose range.

import { api } from "../api.js";
import { h } from "../dom.js";
import { utilityChart } from "../charts.js";
import { showError } from "../notify.js";

export async function mount(root, ctx) {
  const section = h("section", { class: "view learned-view", "aria-labelledby": "learned-heading" },
    h("div", { class: "view-head" }, h("h2", { id: "learned-heading", tabindex: "-1" }, "What the system learned")),
    h("p", { class: "loading" }, "Loading…"));
  root.append(section);
  let utility;
  try {
    utility = await api.utility(ctx.session.id);
  } catch (error) {
    if (ctx.alive()) showError(error, { title: "Could not load the learned utility" });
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
  const chart = h("div", { class: "chart" });
  const nonzero = utility.weights.filter((w) => Math.abs(w) > 1e-12).length;
  section.append(
    h("p", { class: "lead" },
      `The utility J(π) = ⟨w, μ(π)⟩ after ${utility.n_answers} ` +
      `${utility.n_answers === 1 ? "answer" : "answers"}: ` +
      "μ(π) is the fraction of months a treatment spends in each (tumor, toxicity, dose) cell, " +
      "and w is what the system learned from your answers."),
    h("ul", { class: "legend-list" },
      h("li", {}, h("span", { class: "swatch swatch-good", "aria-hidden": "true" }), "blue: cells the utility rewards"),
      h("li", {}, h("span", { class: "swatch swatch-bad", "aria-hidden": "true" }), "red: cells it penalises"),
      h("li", {}, h("span", { class: "swatch swatch-none", "aria-hidden": "true" }),
        `white: no preference (${utility.weights.length - nonzero} of ${utility.weights.length} ` +
        "cells, mostly never visited)")),
    h("figure", { class: "chart-card wide" }, chart,
      h("figcaption", {}, "Each panel is one dose range; rows are toxicity bins and columns tumor bins, " +
        "labelled with their ranges.")));
  utilityChart(chart, utility.weights, utility.layout);
  return undefined;
}

function capitalise(text) {
  return text.charAt(0).toUpperCase() + text.slice(1);
}
