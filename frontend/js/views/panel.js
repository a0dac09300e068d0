// The panel: how the session's members agree. Per member the answers, the estimated
// rate of mistakes with its 90% interval, the agreement with the rest of the panel and,
// for one whose answers run against the panel's, a flag with its evidence; Krippendorff's
// α; the recommendation with its probability; and the pairs that split the panel, the two
// treatments side by side with who put which first. Every member reads it.

import { api } from "../api.js";
import { h, append, clear, fmt } from "../dom.js";
import { trajectoryChart, trajectoryLegend, sizeRange, survivalRange, purge } from "../charts.js";
import { showError } from "../notify.js";
import { retry, capitalise } from "./best.js";

// The splits drawn at first (the latest); "Show all" draws the rest.
const SHOWN_SPLITS = 5;
const ROLE_NAMES = { owner: "owner", expert: "expert", observer: "observer" };

export async function mount(root, ctx) {
  const view = new PanelView(root, ctx);
  await view.load();
  return () => purge(view.section);
}

class PanelView {
  constructor(root, ctx) {
    this.ctx = ctx;
    this.session = ctx.session;
    this.policies = new Map();
    this.content = h("div", { class: "panel-content" }, h("p", { class: "loading" }, "Loading…"));
    this.section = h("section", { class: "view panel-view", "aria-labelledby": "panel-heading" },
      h("div", { class: "view-head" }, h("h2", { id: "panel-heading", tabindex: "-1" }, "How the panel agrees")),
      h("p", { class: "lead" }, "Who answered, how often the recommendation takes each member to be " +
        "mistaken, how far the rest of the panel backs their answers, and the treatments members " +
        "ordered both ways."),
      this.content);
    root.append(this.section);
  }

  async load() {
    let panel;
    try {
      panel = await api.panel(this.session.id);
    } catch (error) {
      if (this.ctx.alive()) {
        clear(this.content).append(h("p", { class: "loading" }, "Not loaded."));
        showError(error, { title: "Could not load the panel", action: retry(this.ctx) });
      }
      return;
    }
    if (!this.ctx.alive()) return;
    this.panel = panel;
    clear(this.content);
    if (panel.reliability === null) {
      append(this.content, [
        h("p", { class: "callout callout-info", "data-reason": "" },
          `${capitalise(panel.reason)}. Here are the answers each member gave.`),
        answersTable(panel),
        recommendation(panel)]);
      return;
    }
    append(this.content, [
      panel.reliability === "fixed" ? h("p", { class: "hint", "data-fixed": "" },
        "This session takes every member's rate of mistakes to be the same, not estimated from " +
        "the answers (reliability fixed); the agreement is read from the answers all the same.") : null,
      membersTable(panel),
      flags(panel),
      h("dl", { class: "facts panel-facts" }, alphaFact(panel), recommendationFact(panel)),
      this.splitsBox(panel)]);
  }

  /** The pairs that split the panel, the latest first; the first SHOWN_SPLITS drawn. */
  splitsBox(panel) {
    const box = h("section", { class: "splits", "aria-labelledby": "splits-heading" },
      h("h3", { id: "splits-heading" }, "Where the panel splits"));
    if (!panel.splits.length) {
      box.append(h("p", { class: "empty", "data-no-splits": "" }, panel.shared_pairs
        ? `Every pair of treatments two members compared (${panel.shared_pairs}), they ordered alike.`
        : "No pair of treatments was compared by two members yet: the panel has not split."));
      return box;
    }
    // Treatments are numbered in the order they were first shown: the pair with the
    // newest treatment is the latest split.
    const splits = [...panel.splits].sort((x, y) =>
      Math.max(...y.policies) - Math.max(...x.policies) || Math.min(...y.policies) - Math.min(...x.policies));
    const list = h("div", { class: "split-list" });
    append(box, [
      h("p", { class: "hint" }, `${splits.length} ${splits.length === 1 ? "pair" : "pairs"} of treatments ` +
        "members ordered both ways, the latest first. The two charts of a pair share their axes."),
      trajectoryLegend(),
      list]);
    const more = splits.length - SHOWN_SPLITS;
    for (const split of splits.slice(0, SHOWN_SPLITS)) list.append(this.splitCard(split));
    if (more > 0) {
      const button = h("button", { type: "button", class: "btn btn-secondary", "data-show-all": "",
        onclick: () => {
          for (const split of splits.slice(SHOWN_SPLITS)) list.append(this.splitCard(split));
          button.remove();
        } }, `Show all ${splits.length} splits (${more} more)`);
      box.append(button);
    }
    return box;
  }

  splitCard(split) {
    const [a, b] = split.policies;
    const charts = [a, b].map(() => h("div", { class: "chart" }));
    const who = (names) => names.join(", ");
    const card = h("article", { class: "split card", dataset: { policies: `${a},${b}` } },
      h("h4", { class: "split-title" }, `Treatment #${a} or treatment #${b}`),
      h("p", { class: "split-who" },
        h("span", { "data-for": "first" }, `#${a} first: ${who(split.for_first)}`), " · ",
        h("span", { "data-for": "second" }, `#${b} first: ${who(split.for_second)}`)),
      h("div", { class: "pair-grid" },
        h("figure", { class: "chart-card", dataset: { policyId: String(a) } }, charts[0],
          h("figcaption", {}, `Put first by ${who(split.for_first)}.`)),
        h("figure", { class: "chart-card", dataset: { policyId: String(b) } }, charts[1],
          h("figcaption", {}, `Put first by ${who(split.for_second)}.`))));
    this.drawSplit(split, charts);
    return card;
  }

  async drawSplit(split, charts) {
    let policies;
    try {
      policies = await Promise.all(split.policies.map((pid) => this.policy(pid)));
    } catch (error) {
      if (this.ctx.alive()) showError(error, { title: "Could not load the treatments of a split" });
      return;
    }
    if (!this.ctx.alive()) return;
    const trajectories = policies.map((p) => p.trajectory);
    const range = sizeRange(trajectories);
    const survival = survivalRange(trajectories);
    policies.forEach((policy, k) => trajectoryChart(charts[k], policy.trajectory,
      { title: `Treatment #${policy.id}`, range, survival, height: 340, legend: false }));
  }

  async policy(pid) {
    if (!this.policies.has(pid)) {
      this.policies.set(pid, api.policy(this.session.id, pid).catch((error) => {
        this.policies.delete(pid);
        throw error;
      }));
    }
    return this.policies.get(pid);
  }
}

function roleChip(member) {
  return h("span", { class: "chip-meta member-role" },
    member.role === null ? "removed" : ROLE_NAMES[member.role] || member.role);
}

function memberCell(member) {
  return h("th", { scope: "row" }, h("span", { class: "member-name" }, member.username), " ", roleChip(member));
}

/** "0.12 (0.04–0.31)": a rate of mistakes with its 90% interval. */
function rate(member) {
  if (member.mistake_rate === null) return "–";
  const [low, high] = member.mistake_interval || [null, null];
  return low === null ? fmt(member.mistake_rate) : `${fmt(member.mistake_rate)} (${fmt(low)}–${fmt(high)})`;
}

function percent(x) {
  return `${fmt(100 * x, 0)}%`;
}

/** The agreement as a bar and its percentage (½: the others say nothing of their answers). */
function agreementCell(member) {
  if (member.agreement === null) return h("td", { class: "agreement" }, "–");
  const fill = h("span", { class: "agreement-fill" });
  fill.style.width = `${Math.max(0, Math.min(1, member.agreement)) * 100}%`;
  return h("td", { class: "agreement" },
    h("span", { class: `agreement-bar${member.agreement < 0.5 ? " is-low" : ""}`, "aria-hidden": "true" }, fill),
    h("span", { class: "agreement-value" }, percent(member.agreement)));
}

function membersTable(panel) {
  const rows = panel.members.map((m) => h("tr", {
    dataset: { member: m.username, role: m.role ?? "removed", flagged: String(m.flagged) },
    class: m.flagged ? "is-flagged" : false },
  memberCell(m),
  h("td", { class: "num" }, String(m.answers)),
  h("td", { class: "num" }, m.comparisons === null ? "–" : String(m.comparisons)),
  h("td", { class: "num", "data-rate": "" }, rate(m)),
  agreementCell(m),
  h("td", { class: "num" }, m.contradicted === null ? "–" : String(m.contradicted)),
  h("td", { class: "flag-cell" }, m.flagged
    ? h("span", { class: "tag tag-flag", "data-flag": "" }, "⚑ against the panel") : null)));
  return h("div", { class: "table-wrap" }, h("table", { class: "table panel-table" },
    h("caption", { class: "visually-hidden" }, "The panel's members and how far the others back their answers"),
    h("thead", {}, h("tr", {},
      h("th", { scope: "col" }, "Member"),
      h("th", { scope: "col", class: "num" }, "Answers"),
      h("th", { scope: "col", class: "num" }, "Comparisons"),
      h("th", { scope: "col", class: "num", title: "The share of their comparisons the recommendation " +
        "takes to be mistaken, with its 90% interval" }, "Rate of mistakes (90%)"),
      h("th", { scope: "col", title: "For each comparison they stated, the probability the other answers " +
        "give it, averaged: 100% all backed, 50% the others say nothing of them, 0% all contradicted" },
      "Agreement with the rest"),
      h("th", { scope: "col", class: "num" }, "Contradicted"),
      h("th", { scope: "col" }, h("span", { class: "visually-hidden" }, "Flag")))),
    h("tbody", {}, rows)),
  h("p", { class: "hint" }, "Agreement: for each comparison a member stated, how likely the other " +
    "answers make it, averaged; 50% means the others say nothing of them. Contradicted: their " +
    "comparisons the others make more likely wrong than right."));
}

/** A flagged member's evidence, in words. */
function flags(panel) {
  const flagged = panel.members.filter((m) => m.flagged);
  if (!flagged.length) return null;
  return h("div", { class: "callout callout-warning", "data-flags": "" },
    h("ul", {}, flagged.map((m) => h("li", { dataset: { member: m.username } },
      h("strong", {}, `${m.username}: `),
      `answers run against the panel's: agreement ${percent(m.agreement)}, ${m.contradicted} of ` +
      `${m.comparisons} ${m.comparisons === 1 ? "comparison" : "comparisons"} contradicted, ` +
      `${panel.reliability === "estimated" ? "estimated " : ""}mistake rate ${rate(m)}.`))));
}

function alphaFact(panel) {
  const known = panel.alpha !== null;
  return h("div", { class: "fact", "data-alpha": known ? String(panel.alpha) : "" },
    h("dt", {}, "Krippendorff's α"),
    h("dd", {}, known ? fmt(panel.alpha) : "–"),
    h("dd", { class: "fact-hint" }, known
      ? `Over the ${panel.shared_pairs} ${panel.shared_pairs === 1 ? "pair" : "pairs"} of treatments two ` +
        "members or more compared: 1 when they always agree, 0 when they agree as often as chance " +
        "would, below 0 less."
      : "No pair compared by two members yet."));
}

function recommendationFact(panel) {
  return h("div", { class: "fact", "data-recommended": String(panel.recommended) },
    h("dt", {}, "Recommended"),
    h("dd", {}, `treatment #${panel.recommended}`),
    h("dd", { class: "fact-hint" }, panel.probability === null
      ? "The winner of the comparisons."
      : `${percent(panel.probability)} likely the best of those shown, weighing each answer by who gave it.`));
}

/** A session without an estimate: the recommendation in one line. */
function recommendation(panel) {
  return h("p", { "data-recommended": String(panel.recommended) },
    `Recommended: treatment #${panel.recommended}` +
    (panel.probability === null ? ", the winner of the comparisons." : `, ${percent(panel.probability)} likely ` +
      "the best of those shown."));
}

function answersTable(panel) {
  return h("div", { class: "table-wrap" }, h("table", { class: "table panel-table" },
    h("caption", { class: "visually-hidden" }, "The answers each member gave"),
    h("thead", {}, h("tr", {},
      h("th", { scope: "col" }, "Member"),
      h("th", { scope: "col", class: "num" }, "Answers"))),
    h("tbody", {}, panel.members.map((m) => h("tr", {
      dataset: { member: m.username, role: m.role ?? "removed", flagged: "false" } },
    memberCell(m), h("td", { class: "num" }, String(m.answers)))))));
}
