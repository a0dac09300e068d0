// How a query's policies are presented to the expert.
//
// The API lists the new policy first, so showing its order as is would tell
// the expert which treatment is new. The order is shuffled instead, as a pure
// function of (session, the query's position in the log): the same query always
// looks the same, here, in the history and when an undo reopens it (under a new
// id, at the same position), and the labels A, B, … follow the order on screen.

export function letters(k) {
  let name = "";
  for (let n = k + 1; n > 0; n = Math.floor((n - 1) / 26)) {
    name = String.fromCharCode(65 + ((n - 1) % 26)) + name;
  }
  return name;
}

function fnv1a(text) {
  let hash = 0x811c9dc5;
  for (let i = 0; i < text.length; i += 1) {
    hash ^= text.charCodeAt(i);
    hash = Math.imul(hash, 0x01000193) >>> 0;
  }
  return hash;
}

function mulberry32(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

/**
 * The shown policies in screen order, each with its screen label.
 * @param {string} sessionId
 * @param {number} position the answers before the query (its `n_answers`, an answer's `seq`)
 * @param {Array<{id:number}>} shown in the API's order
 */
export function present(sessionId, position, shown) {
  const random = mulberry32(fnv1a(`${sessionId}/${position}`));
  const order = shown.map((_, k) => k);
  for (let i = order.length - 1; i > 0; i -= 1) {
    const j = Math.floor(random() * (i + 1));
    [order[i], order[j]] = [order[j], order[i]];
  }
  return order.map((k, position) => ({ ...shown[k], label: letters(position) }));
}

export const ROLE_NAMES = { candidate: "the new treatment", best: "the best so far", archive: "shown before" };

/** "B, then A and C (tied)": an answer (levels of ids, best first) in screen labels and words. */
export function describeRanking(levels, labelOf) {
  const words = (level) => (level.length === 1 ? labelOf(level[0])
    : `${level.slice(0, -1).map(labelOf).join(", ")} and ${labelOf(level[level.length - 1])} (tied)`);
  return levels.map(words).join(", then ");
}
