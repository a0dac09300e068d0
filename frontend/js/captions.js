// A treatment's figures and its "seen before" cue in one line, for charts and cards.

import { h, fmt } from "./dom.js";

/** A treatment's figures in one line: the peaks, survival at the session's month, months alive. */
export function caption(outcome) {
  const text = `peak tumor ${fmt(outcome.peak_tumor)} · peak toxicity ${fmt(outcome.peak_toxicity)} · ` +
    `survival at month ${outcome.survival_month} ${fmt(outcome.survival)} · ` +
    `${fmt(outcome.rmst, 1)} months alive`;
  if (!(outcome.patients > 1)) return text;
  return `mean of ${outcome.patients} patients: ${text} · worst fifth's mean peak ` +
    `${fmt(outcome.tail_score)} · worst patient's peak ${fmt(outcome.worst_score)}`;
}

export function shortCaption(outcome) {
  const text = `peaks: tumor ${fmt(outcome.peak_tumor)}, toxicity ${fmt(outcome.peak_toxicity)}; ` +
    `survival ${fmt(outcome.survival)} at month ${outcome.survival_month}`;
  if (!(outcome.patients > 1)) return text;
  // A cohort's three figures, as its expert may rank by any of them.
  return `means of ${outcome.patients} patients: ${text}; peak: mean ${fmt(outcome.score)}, ` +
    `worst fifth ${fmt(outcome.tail_score)}, worst ${fmt(outcome.worst_score)}`;
}

const ORDINAL = ["", "1st", "2nd", "3rd"];

export function seenText(seen) {
  return `seen before: ranked ${ORDINAL[seen.rank] || `${seen.rank}th`} of ${seen.of} in query #${seen.seq + 1}`;
}

export function seenCue(seen) {
  return seen ? h("span", { class: "seen-cue", "data-seen": "" }, ` · ${seenText(seen)}`) : null;
}

/** "practically the same as treatment B (#4)": a shown treatment no one could tell from another. */
export function sameCue(sameAs, shown) {
  if (sameAs === null || sameAs === undefined) return null;
  const other = shown.find((p) => p.id === sameAs);
  const name = other ? `treatment ${other.label} (#${sameAs})` : `treatment #${sameAs}`;
  return h("span", { class: "same-cue", "data-same": String(sameAs) }, ` · practically the same as ${name}`);
}

/** "You can stop: …", from the posterior's chance that the next answers find a better treatment. */
export function stopCallout(stop) {
  return h("p", { class: "callout callout-done", "data-stop": "" }, stop.text);
}
