// History and replay: the recommendation's course over the answers, every
// answered query (what was shown, with the roles revealed, what was answered and
// noted, the learner's state after it), and a check that the log reproduces the
// session.

import { api } from "../api.js";
import { h, append, clear, sig, when, fmt } from "../dom.js";
import { trajectoryChart, trajectoryLegend, sizeRange, progressChart, purge } from "../charts.js";
import { present, describeRanking, ROLE_NAMES } from "../presentation.js";
import { showError } from "../notify.js";
import { noiseName } from "../names.js";
import { retry } from "./best.js";

const KINDS = { pair: "Pair query", ranking: "Ranking query", archive: "Whole-archive query" };
const SOURCES = {
  human: "answered in the app", script: "answered by a script", auto: "answered by the emulated expert",
};

export async function mount(root, ctx) {
  const view = new HistoryView(root, ctx);
  await view.load();
  return () => purge(view.section);
}

class HistoryView {
  constructor(root, ctx) {
    this.ctx = ctx;
    this.session = ctx.session;
    this.policies = new Map();
    this.replayResult = h("div", { class: "replay-result", role: "status" });
    this.replayButton = h("button", { type: "button", class: "btn btn-secondary", onclick: () => this.checkReplay() },
      "Check replay");
    this.content = h("div", { class: "history-content" }, h("p", { class: "loading" }, "Loading…"));
    this.section = h("section", { class: "view history-view", "aria-labelledby": "history-heading" },
      h("div", { class: "view-head" },
        h("h2", { id: "history-heading", tabindex: "-1" }, "History & replay"),
        h("div", { class: "view-actions" }, this.replayButton)),
      h("p", { class: "lead" }, "Every answered query, in order. Replaying the log from the session's " +
        "seed must give back every treatment it showed, exactly."),
      this.replayResult,
      this.content);
    root.append(this.section);
  }

  async load() {
    let history;
    try {
      history = await api.history(this.session.id);
    } catch (error) {
      if (this.ctx.alive()) {
        clear(this.content).append(h("p", { class: "loading" }, "Not loaded."));
        showError(error, { title: "Could not load the history", action: retry(this.ctx) });
      }
      return;
    }
    if (!this.ctx.alive()) return;
    this.history = history;
    clear(this.content);
    if (history.entries.length) this.renderProgress(history);
    if (!history.entries.length) {
      this.content.append(h("p", { class: "empty" }, "No answer yet. Answered queries appear here."));
      return;
    }
    this.timeline = h("ol", { class: "timeline-list", "aria-label": "Answered queries" });
    this.detail = h("div", { class: "entry card", "aria-live": "off" });
    this.content.append(h("div", { class: "history-layout" },
      h("nav", { class: "timeline card", "aria-label": "Timeline" },
        h("h3", {}, "Timeline"),
        h("p", { class: "hint" }, "↑ / ↓ step through the answers."),
        this.timeline),
      this.detail));
    history.entries.forEach((entry, k) => this.timeline.append(h("li", {}, this.timelineButton(entry, k))));
    await this.select(history.entries.length - 1, false);
  }

  labelsOf(entry) {
    return new Map(present(this.session.id, entry.seq, entry.shown).map((p) => [p.id, p]));
  }

  timelineButton(entry, k) {
    const labels = this.labelsOf(entry);
    return h("button", { type: "button", class: "timeline-item", tabindex: "-1", dataset: { index: String(k) },
      onclick: () => this.select(k, true),
      onkeydown: (event) => this.onTimelineKey(event, k) },
    h("span", { class: "timeline-seq" }, `#${entry.seq + 1}`),
    h("span", { class: "timeline-answer" }, describeRanking(entry.ranking, (id) => labels.get(id)?.label ?? `#${id}`)),
    h("span", { class: `tag tag-${entry.source}` }, entry.source === "auto" ? "emulated" : entry.source));
  }

  onTimelineKey(event, k) {
    const n = this.history.entries.length;
    const target = { ArrowUp: k - 1, ArrowDown: k + 1, Home: 0, End: n - 1 }[event.key];
    if (target === undefined) return;
    event.preventDefault();
    this.select(Math.max(0, Math.min(n - 1, target)), true);
  }

  async select(k, focus) {
    const entries = this.history.entries;
    this.selected = k;
    for (const button of this.timeline.querySelectorAll(".timeline-item")) {
      const on = Number(button.dataset.index) === k;
      button.tabIndex = on ? 0 : -1;
      if (on) button.setAttribute("aria-current", "step");
      else button.removeAttribute("aria-current");
      if (on && focus) button.focus();
      if (on) scrollWithin(this.timeline, button);
    }
    const entry = entries[k];
    const labels = this.labelsOf(entry);
    const shown = [...labels.values()];
    let policies;
    try {
      policies = await Promise.all(shown.map((p) => this.policy(p.id)));
    } catch (error) {
      if (this.ctx.alive()) showError(error, { title: "Could not load the shown policies" });
      return;
    }
    if (!this.ctx.alive() || this.selected !== k) return;
    purge(this.detail);
    clear(this.detail);
    const name = (id) => labels.get(id)?.label ?? `#${id}`;
    const range = sizeRange(policies.map((p) => p.trajectory));
    const charts = shown.map((p, i) => {
      const chart = h("div", { class: "chart" });
      const fig = h("figure", { class: "chart-card", dataset: { label: p.label, policyId: String(p.id) } }, chart,
        h("figcaption", {},
          `${p.label}: treatment #${p.id}, ${ROLE_NAMES[p.role]} · peak ${fmt(policies[i].score, 2)}`));
      return { fig, chart, policy: policies[i], label: p };
    });
    append(this.detail, [
      h("div", { class: "entry-nav" },
        h("button", { type: "button", class: "btn btn-small btn-secondary", disabled: k === 0,
          onclick: () => this.select(k - 1, false) }, "← Previous"),
        h("span", { class: "entry-position" }, `Answer ${k + 1} of ${entries.length}`),
        h("button", { type: "button", class: "btn btn-small btn-secondary", disabled: k === entries.length - 1,
          onclick: () => this.select(k + 1, false) }, "Next →")),
      h("h3", { class: "entry-title" }, `${KINDS[entry.kind] || entry.kind}` +
        (entry.kind === "pair" && entry.step > 0 ? ` · comparison ${entry.step + 1} for the same new treatment` : ""),
      h("span", { class: "entry-id" }, ` query id ${entry.query_id}`)),
      h("p", { class: "entry-answer" }, h("span", { class: "entry-answer-label" }, "Answer: "),
        h("strong", { "data-answer": "" }, describeRanking(entry.ranking, name)),
        h("span", { class: "entry-source" }, ` — ${SOURCES[entry.source] || entry.source}` +
          (entry.expert ? ` (${noiseName(entry.expert)})` : "") + ", ",
        h("time", { datetime: entry.answered_at, title: when(entry.answered_at) }, shortWhen(entry.answered_at)))),
      entry.note ? h("p", { class: "entry-note", "data-note": "" },
        h("span", { class: "entry-answer-label" }, "Note: "), entry.note) : null,
      h("dl", { class: "facts compact" },
        fact("best after", `treatment #${entry.best}`),
        fact("its peak", fmt(entry.recommended_outcome.score)),
        fact(`its survival at month ${entry.recommended_outcome.survival_month}`, fmt(entry.recommended_outcome.survival)),
        fact("treatments shown", String(entry.n_calls)), fact("comparisons", String(entry.n_comparisons))),
      h("details", { class: "internals" }, h("summary", {}, "The learner's state after it"),
        h("dl", { class: "facts compact" },
          fact("how far it searches from the best", sig(entry.sigma),
            "σ, the step of the search for the next treatment"),
          fact("how much it favours the unknown", sig(entry.alpha),
            "α, the weight of exploration (PPL); PPL-EI weighs it by its uncertainty instead"))),
      entry.conflicts.length
        ? h("p", { class: "callout callout-warning" }, "Contradictions after this answer: " +
          entry.conflicts.map((g) => g.map((id) => `#${id}`).join(" → ")).join("; "))
        : null,
      trajectoryLegend(),
      h("div", { class: shown.length === 2 ? "pair-grid" : "ranking-charts n-" + Math.min(shown.length, 6) },
        charts.map((c) => c.fig))]);
    for (const c of charts) {
      trajectoryChart(c.chart, c.policy.trajectory, { title: `${c.label.label} — ${ROLE_NAMES[c.label.role]}`, range,
        height: shown.length > 2 ? 300 : 340, legend: false });
    }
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

  renderProgress(history) {
    const chart = h("div", { class: "chart" });
    this.content.append(h("figure", { class: "chart-card scores" }, chart,
      h("figcaption", {}, "The treatment ranked best after each answer: its peaks and its survival figure" +
        (history.emulated ? "; the emulated expert judges by the higher of the two peaks." : "."))));
    progressChart(chart, history.entries.map((e) => ({ answers: e.seq + 1, ...e.recommended_outcome })));
  }

  async checkReplay() {
    this.replayButton.disabled = true;
    clear(this.replayResult).append(h("p", { class: "busy-indicator" },
      h("span", { class: "spinner", "aria-hidden": "true" }), "Replaying the log…"));
    try {
      const result = await api.replay(this.session.id);
      if (!this.ctx.alive()) return;
      clear(this.replayResult);
      if (result.identical) {
        this.replayResult.append(h("div", { class: "callout callout-success", "data-replay": "identical" },
          h("strong", {}, "The log reproduces the session. "),
          `Replaying ${result.n_answers} ${result.n_answers === 1 ? "answer" : "answers"} from the seed ` +
          "gives every treatment shown back, exactly."));
      } else {
        const d = result.divergence;
        this.replayResult.append(h("div", { class: "callout callout-warning", "data-replay": "diverges" },
          h("strong", {}, `The log diverges at answer ${d.seq + 1} (query id ${d.query_id}): `), d.what + ".",
          h("details", {}, h("summary", {}, "Expected and replayed values"),
            h("pre", { class: "code" }, `expected: ${short(d.expected)}\nreplayed: ${short(d.got)}`))));
      }
    } catch (error) {
      clear(this.replayResult);
      if (this.ctx.alive()) showError(error, { title: "Could not check the replay" });
    } finally {
      this.replayButton.disabled = false;
    }
  }
}

/** Bring `item` into view inside the scrolling `list` without scrolling the page. */
function scrollWithin(list, item) {
  const top = item.offsetTop - list.offsetTop;
  if (top < list.scrollTop) list.scrollTop = top;
  else if (top + item.offsetHeight > list.scrollTop + list.clientHeight) {
    list.scrollTop = top + item.offsetHeight - list.clientHeight;
  }
}

function shortWhen(iso) {
  const date = new Date(iso);
  return Number.isNaN(date.getTime()) ? String(iso)
    : date.toLocaleString(undefined,
      { day: "numeric", month: "short", hour: "2-digit", minute: "2-digit", second: "2-digit" });
}

function fact(term, value, technical = null) {
  return h("div", { class: "fact" }, h("dt", technical ? { title: technical } : {}, term), h("dd", {}, value));
}

function short(value) {
  const text = JSON.stringify(value);
  return text && text.length > 400 ? `${text.slice(0, 400)}…` : String(text);
}
