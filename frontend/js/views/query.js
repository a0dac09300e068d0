// The query view: the open query's treatments as charts on shared axes, the
// expert's answer (pair buttons and keys, or the ranking editor), undo, and for
// emulated sessions a button that lets the emulated expert answer.
//
// The roles of the shown policies (new, current best) are not shown here:
// the expert judges treatments, not the learner's bookkeeping.

import { api } from "../api.js";
import { h, append, clear } from "../dom.js";
import { trajectoryChart, trajectoryLegend, sizeRange, survivalRange, purge } from "../charts.js";
import { cohortCourses, fanLabel, fanOptions, patientStrip } from "../cohort.js";
import { caption, sameCue, seenCue, seenText, shortCaption, stopCallout } from "../captions.js";
import { present } from "../presentation.js";
import { RankingEditor } from "../ranking.js";
import { showError, showNotice, clearAlerts, clearNotice, announce } from "../notify.js";
import { noiseName } from "../names.js";
import { membersPanel } from "../members.js";

const PAIR_KEYS = {
  ArrowLeft: "first", 1: "first", a: "first",
  ArrowRight: "second", 2: "second", b: "second",
  "=": "tie", 0: "tie",
};

export async function mount(root, ctx) {
  const view = new QueryView(root, ctx);
  await view.load();
  return () => view.destroy();
}

class QueryView {
  constructor(root, ctx) {
    this.ctx = ctx;
    this.session = ctx.session;
    this.query = null;
    this.busy = false;
    this.readOnly = false; // an observer's view: it reads, and answers nothing
    this.editor = null;
    this.stats = h("p", { class: "stats", "aria-live": "off" });
    this.progress = h("div", { class: "progress-slot" });
    this.firstRender = true;
    this.heading = h("h2", { id: "query-heading", tabindex: "-1" }, "Query");
    this.conflicts = h("div", { class: "conflicts-slot" });
    this.body = h("div", { class: "query-body" });
    this.busyIndicator = h("p", { class: "busy-indicator", "aria-live": "polite", hidden: true },
      h("span", { class: "spinner", "aria-hidden": "true" }), h("span", { class: "busy-text" }, "Retraining…"));
    this.undoButton = h("button", { type: "button", class: "btn btn-secondary", dataset: { focusKey: "undo" },
      onclick: () => this.undo() }, "↶ Undo last answer");
    this.controls = h("fieldset", { class: "bare" },
      h("legend", { class: "visually-hidden" }, "Answer the query"),
      this.session.expert.kind === "emulated" ? this.autoPanel() : null,
      this.conflicts,
      this.body,
      h("div", { class: "query-footer" }, this.undoButton, this.busyIndicator));
    this.readOnlyNote = h("div", { class: "callout callout-info read-only-note", hidden: true },
      h("strong", {}, "You observe this session."),
      " You can read it, but only its owner and its experts answer.");
    this.panelSlot = h("div", { class: "members-slot" });
    this.section = h("section", { class: "view query-view", "aria-labelledby": "query-heading", "aria-busy": "false" },
      h("div", { class: "view-head" },
        this.heading,
        this.stats),
      this.progress,
      this.readOnlyNote,
      this.controls,
      this.panelSlot);
    root.append(this.section);
    this.onKey = this.onKey.bind(this);
    document.addEventListener("keydown", this.onKey);
  }

  destroy() {
    document.removeEventListener("keydown", this.onKey);
    purge(this.section);
  }

  async load() {
    try {
      const [query, members] = await Promise.all([api.query(this.session.id), api.members(this.session.id)]);
      if (!this.ctx.alive()) return;
      this.showPanel(members);
      this.render(query);
    } catch (error) {
      if (!this.ctx.alive()) return;
      showError(error, { title: "Could not load the query", action: { label: "Try again", run: () => this.load() } });
    }
  }

  showPanel(listing) {
    this.readOnly = listing.role === "observer";
    this.readOnlyNote.hidden = !this.readOnly;
    this.section.dataset.role = listing.role;
    clear(this.panelSlot).append(membersPanel(this.session.id, listing, (fresh) => {
      this.section.dataset.role = fresh.role;
    }));
  }

  autoPanel() {
    const input = h("input", { id: "auto-n", type: "number", min: 1, max: 200, step: 1, value: "10",
      required: true, inputmode: "numeric" });
    const button = h("button", { type: "submit", class: "btn btn-secondary" }, "Let it answer");
    return h("form", { class: "auto-panel", onsubmit: (event) => {
      event.preventDefault();
      if (input.reportValidity()) this.auto(Number(input.value));
    } },
    h("span", { class: "auto-who" }, `Emulated expert: ${noiseName(this.session.expert.noise)}`),
    h("label", { for: "auto-n" }, "Queries to answer"), input, button);
  }

  // ------------------------------------------------------------------ rendering
  render(query) {
    const focusKey = document.activeElement?.dataset?.focusKey;
    purge(this.body);
    clear(this.body);
    this.query = query;
    this.editor = null;
    this.pair = null;
    this.draftKey = null;
    this.section.dataset.queryId = String(query.id);
    this.section.dataset.kind = query.kind;
    this.heading.textContent = query.kind === "pair" ? "Which treatment is better?" : "Rank these treatments";
    const { progress } = query;
    clear(this.stats).append(answerCounter(progress),
      stat("treatments shown", treatmentsShown(query)), stat("comparisons", query.n_comparisons));
    this.renderProgress(progress, query.stop);
    this.renderConflicts(query);
    this.undoButton.disabled = query.n_answers === 0;
    const shown = present(this.session.id, query.n_answers, query.policies);
    const trajectories = shown.flatMap((p) => [p.trajectory, ...(p.cohort ? cohortCourses(p.cohort) : [])]);
    if (query.reference) trajectories.push(query.reference.trajectory);
    const range = { size: sizeRange(trajectories), survival: survivalRange(trajectories) };
    this.charts = [];
    if (query.kind === "pair" && shown.length === 2) this.renderPair(shown, range);
    else this.renderRanking(shown, range, query);
    if (shown[0]?.cohort) this.body.prepend(this.cohortStrip(shown[0].cohort));
    this.body.classList.remove("fresh");
    void this.body.offsetWidth; // restart the fade-in: the new query must look new
    this.body.classList.add("fresh");
    if (focusKey) this.section.querySelector(`[data-focus-key="${focusKey}"]`)?.focus();
    else if (this.firstRender && !this.section.contains(document.activeElement)) {
      // A view just opened: reading, and the Tab order, start at its heading.
      this.heading.focus({ preventScroll: true });
    }
    this.firstRender = false;
    if (this.readOnly) {
      this.controls.disabled = true;
      this.editor?.setDisabled(true);
    }
  }

  renderProgress(progress, stop) {
    clear(this.progress);
    const parts = [];
    if (stop?.can_stop) parts.push(stopCallout(stop));
    if (progress.done) {
      parts.push(h("div", { class: "callout callout-done", "data-done": "" },
        h("strong", {}, `The ${progress.planned_answers} planned answers are given.`),
        " ", h("a", { href: `#/sessions/${encodeURIComponent(this.session.id)}/best` },
          "See the recommendation"),
        " and export the session from the bar above; answering may go on."));
    }
    if (progress.stale) {
      parts.push(h("p", { class: "callout callout-info", "data-stale": "" },
        `No better treatment found in the last ${progress.answers_since_better} answers.`));
    }
    this.progress.append(...parts);
  }

  renderConflicts(query) {
    clear(this.conflicts);
    if (!query.conflicts.length) return;
    const onScreen = new Map(present(this.session.id, query.n_answers, query.policies).map((p) => [p.id, p.label]));
    const name = (pid) => (onScreen.has(pid) ? `${onScreen.get(pid)} (shown now)` : `policy #${pid}`);
    this.conflicts.append(h("div", { class: "callout callout-warning", "data-conflicts": "" },
      h("strong", {}, "The answers so far contradict each other."),
      h("ul", {}, query.conflicts.map((group) => h("li", {},
        `${group.map(name).join(", ")}: ordered in a circle, each above the next and the last above the first.`))),
      h("p", {}, "Those preferences are left out of what the system learns until the circle is broken: " +
        "undo the answer that caused it, or keep answering.")));
  }

  figure(policy, range, height, extraClass = "") {
    const chart = h("div", { class: "chart" });
    const fig = h("figure", { class: `chart-card ${extraClass}`.trim(), dataset: { label: policy.label, policyId: String(policy.id) } },
      chart, h("figcaption", {}, caption(policy.outcome), seenCue(policy.seen),
        sameCue(policy.same_as, this.query.policies)));
    const draw = () => {
      const title = `Treatment ${policy.label}`;
      trajectoryChart(chart, policy.trajectory, { title, range: range.size,
        survival: range.survival, survivalMonth: policy.outcome.survival_month, height, legend: false,
        reference: this.query.reference?.trajectory ?? null,
        fan: policy.cohort ? fanOptions(policy.cohort, policy.trajectory.month, this.patient ?? null) : null,
        label: policy.cohort ? fanLabel(title, policy.cohort, policy.outcome) : null });
    };
    draw();
    this.charts.push(draw);
    return fig;
  }

  /** A cohort session's strip: pick a patient to draw their own course on every chart. */
  cohortStrip(cohort) {
    const holder = h("div", { class: "cohort-strip", "data-cohort": "" },
      h("p", { class: "hint" }, `Each treatment is given to the same ${cohort.size} virtual patients: ` +
        "the line is their median, the shaded band holds the middle 80% of them (10th to 90th " +
        "percentile), the thin red line is the worst patient."));
    const render = () => {
      holder.querySelector(".patient-strip")?.remove();
      holder.append(patientStrip(cohort.patients, { selected: this.patient ?? null, onPick: (k) => {
        this.patient = k;
        render();
        for (const draw of this.charts) draw();
        holder.querySelector(".patient-chip.is-selected")?.focus();
      } }));
    };
    render();
    return holder;
  }

  noteField() {
    this.note = h("textarea", { id: "answer-note", class: "note-input", maxlength: 1000, rows: 2,
      placeholder: "Why, in a few words (optional; kept with the answer and in the export)" });
    // A draft per query, as a ranking's order: kept through a reload, and through an undo
    // (the query reopened shows the note that was sent with it).
    const key = `prefpolicy:note:${this.session.id}:${this.query.id}`;
    this.note.value = readDraft(key) ?? "";
    this.note.addEventListener("input", () => writeDraft(key, this.note.value));
    return h("div", { class: "note-field" },
      h("label", { for: "answer-note" }, "Note with this answer"), this.note);
  }

  referenceLine() {
    const ref = this.query.reference;
    if (!ref) return null;
    return h("p", { class: "reference-line", "data-reference": "" },
      `Reference, drawn thin and grey on every chart: ${ref.label} — ${caption(ref.outcome)}.`);
  }

  renderPair([first, second], range) {
    this.pair = { first, second };
    const button = (which, text, keys, cls) => h("button", {
      type: "button", class: `btn btn-answer ${cls}`, dataset: { answer: which, focusKey: `answer-${which}` },
      onclick: () => this.answerPair(which) },
    h("span", { class: "btn-answer-text" }, text), h("span", { class: "keys", "aria-hidden": "true" }, keys));
    append(this.body, [
      h("p", { class: "hint" }, `Which treatment would you rather give ${first.cohort ? "these patients" : "this patient"}? ` +
        "Both charts share their axes. Keys: ← or 1 for A, → or 2 for B, = or 0 if you can't decide."),
      h("div", { class: "answer-bar", role: "group", "aria-label": "Your answer" },
        button("first", `${first.label} is better`, "← 1", "btn-primary"),
        button("tie", "Can't decide", "= 0", "btn-secondary"),
        button("second", `${second.label} is better`, "→ 2", "btn-primary")),
      h("p", { class: "hint hint-tie" }, "“Can't decide” ends this comparison and places the two " +
        "side by side; it teaches the learner no preference."),
      trajectoryLegend(this.query.reference),
      this.referenceLine(),
      h("div", { class: "pair-grid" }, this.figure(first, range, 400), this.figure(second, range, 400)),
      this.noteField()]);
  }

  renderRanking(shown, range, query) {
    const figures = shown.map((p) => this.figure(p, range, shown.length > 4 ? 280 : 320));
    const draftKey = `prefpolicy:draft:${this.session.id}:${query.id}`;
    const submit = h("button", { type: "button", class: "btn btn-primary", dataset: { focusKey: "submit-ranking" },
      onclick: () => this.submit(this.editor.levels()) }, "Submit ranking");
    const waiting = h("p", { class: "hint submit-hint" });
    const update = () => {
      const left = this.editor.state.pool.length;
      submit.disabled = left > 0;
      waiting.textContent = left ? `Place ${left === 1 ? "the last treatment" : `all ${left} treatments left`} to submit.` : "";
    };
    this.editor = new RankingEditor({
      items: shown.map((p) => ({ id: p.id, label: p.label,
        caption: shortCaption(p.outcome) + (p.seen ? ` · ${seenText(p.seen)}` : "") })),
      state: readDraft(draftKey),
      onChange: (state) => { writeDraft(draftKey, state); update(); },
      announce,
      onHighlight: (label) => {
        for (const fig of figures) fig.classList.toggle("is-linked", fig.dataset.label === label);
      },
    });
    this.draftKey = draftKey;
    update();
    append(this.body, [
      h("p", { class: "hint" }, `Order these ${shown.length} treatments from best to worst; ` +
        "all charts share their axes."),
      query.explain ? h("p", { class: "callout callout-info", "data-explain": "" }, query.explain) : null,
      h("div", { class: "ranking-layout" },
        h("div", {}, trajectoryLegend(this.query.reference), this.referenceLine(),
          h("div", { class: `ranking-charts n-${Math.min(shown.length, 6)}` }, figures)),
        h("aside", { class: "ranking-panel card", "aria-label": "Your ranking" },
          h("h3", {}, "Your ranking"), this.editor.element,
          h("div", { class: "form-actions" }, submit, waiting))),
      this.noteField()]);
  }

  // ------------------------------------------------------------------ answering
  onKey(event) {
    if (this.busy || this.readOnly || !this.query || !this.pair || this.query.kind !== "pair") return;
    if (event.altKey || event.ctrlKey || event.metaKey || event.repeat) return;
    // Keys typed in a field, on a ranking card or in the patient chips (whose arrows move
    // between them) are theirs, not answers.
    if (event.target.closest?.("input, select, textarea, [contenteditable], .rank-card, .patient-strip")) return;
    const which = PAIR_KEYS[event.key];
    if (!which) return;
    event.preventDefault();
    this.answerPair(which);
  }

  answerPair(which) {
    const { first, second } = this.pair;
    const ranking = which === "first" ? [[first.id], [second.id]]
      : which === "second" ? [[second.id], [first.id]] : [[first.id, second.id]];
    const said = which === "tie"
      ? `Recorded: can't decide between ${first.label} and ${second.label}. They are placed side ` +
        "by side, and the learner learns no preference from it." : null;
    return this.submit(ranking, said);
  }

  async submit(ranking, said = null) {
    if (this.busy) return;
    const note = this.note?.value.trim() || null;
    await this.whileBusy("Retraining…", async () => {
      const next = await api.answer(this.session.id, this.query.id, ranking, note);
      // The draft stays as what was sent: undo reopens the query with this order.
      if (!this.ctx.alive()) return;
      this.render(next);
      if (said) showNotice(said);
      announce(`Answer recorded. Next query: ${describeKind(next)}.`);
    }, "Your answer was not recorded");
  }

  async undo() {
    const undone = this.query.last_query_id;
    if (undone === null || undone === undefined) return;
    await this.whileBusy("Undoing…", async () => {
      const reopened = await api.undo(this.session.id, undone);
      // The reopened query has a new id: its drafts (the order and the note sent) follow it.
      for (const kind of ["draft", "note"]) {
        const draft = readDraft(`prefpolicy:${kind}:${this.session.id}:${undone}`);
        if (draft !== null && draft !== undefined) {
          writeDraft(`prefpolicy:${kind}:${this.session.id}:${reopened.id}`, draft);
        }
      }
      if (!this.ctx.alive()) return;
      this.render(reopened);
      showNotice("The last answer was undone; its query is open again.");
    }, "Could not undo");
  }

  async auto(n) {
    await this.whileBusy(`The emulated expert is answering ${n} ${n === 1 ? "query" : "queries"}…`, async () => {
      const before = this.query.n_answers;
      const next = await api.auto(this.session.id, n);
      if (!this.ctx.alive()) return;
      this.render(next);
      // One request gives the answers that fit in its work: say how many it gave.
      const given = next.n_answers - before;
      showNotice(`The emulated expert answered ${given} ${given === 1 ? "query" : "queries"}` +
        (given < n ? ` of the ${n} asked (one request's work); ask again for more.` : "."));
    }, "The emulated expert could not answer");
  }

  /** Controls off and a spinner on while the server works; on failure nothing on screen changes. */
  async whileBusy(text, work, failure) {
    if (this.busy) return;
    // Disabling the controls drops the focus: it returns to the same control after.
    const focusKey = document.activeElement?.dataset?.focusKey;
    this.busy = true;
    clearAlerts();
    clearNotice();
    this.controls.disabled = true;
    this.editor?.setDisabled(true);
    this.section.setAttribute("aria-busy", "true");
    this.busyIndicator.querySelector(".busy-text").textContent = text;
    this.busyIndicator.hidden = false;
    try {
      await work();
    } catch (error) {
      if (this.ctx.alive()) {
        showError(error, {
          title: failure,
          action: error.status === 409 || error.status === 404
            ? { label: "Show the open query", run: () => this.load() } : undefined,
        });
      }
    } finally {
      this.busy = false;
      this.controls.disabled = this.readOnly;
      this.editor?.setDisabled(this.readOnly);
      this.section.setAttribute("aria-busy", "false");
      this.busyIndicator.hidden = true;
      if (focusKey && this.ctx.alive() && !this.section.contains(document.activeElement)) {
        // The same control, or (a ranking's Submit waits for the cards) the query's heading.
        const same = this.section.querySelector(`[data-focus-key="${focusKey}"]`);
        if (same && !same.disabled) same.focus();
        else this.heading.focus({ preventScroll: true });
      }
    }
  }
}

const SINGULAR = { "treatments shown": "treatment shown", comparisons: "comparison" };

/** "Answer 12 of 30 planned"; past the plan, "Answer 33: 3 beyond the 30 planned". */
function answerCounter(progress) {
  const next = progress.n_answers + 1;
  const planned = progress.planned_answers;
  const beyond = next - planned;
  return h("span", { class: "stat", dataset: { stat: "answers", value: String(progress.n_answers) } },
    h("strong", {}, `Answer ${next}`),
    beyond > 0 ? `: ${beyond} beyond the ${planned} planned` : ` of ${planned} planned`);
}

/** Distinct treatments the clinician has seen, this query's included (ids number them in
 * the order they were first demonstrated; the first query shows the start and a new one). */
function treatmentsShown(query) {
  return Math.max(query.n_calls, ...query.policies.map((p) => p.id + 1));
}

function stat(name, value) {
  const text = value === 1 ? SINGULAR[name] || name : name;
  return h("span", { class: "stat", dataset: { stat: name.replace(/ /g, "-"), value: String(value) } },
    h("strong", {}, String(value)), ` ${text}`);
}

function describeKind(query) {
  return query.kind === "pair" ? "compare two treatments" : `order ${query.policies.length} treatments`;
}

function readDraft(key) {
  try {
    return JSON.parse(sessionStorage.getItem(key) || "null");
  } catch {
    return null;
  }
}

function writeDraft(key, state) {
  try {
    sessionStorage.setItem(key, JSON.stringify(state));
  } catch {
    // Private windows may refuse storage; the draft then lives only on screen.
  }
}


