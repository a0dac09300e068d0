// The ranking editor: every shown policy starts in the "not yet placed" pool;
// placing one puts it below those placed. Placed cards are ordered best first,
// with ties, by dragging a card or from the keyboard (↑/↓ move the focused card,
// = ties it with the next one). The ranking is complete, and can be sent, only
// when the pool is empty: one click can never send an order nobody chose.
//
// State: `order` (placed ids, best first), `tied[i]` (is order[i] equally good as
// order[i + 1]) and `pool` (ids not yet placed, in screen order). A moved card
// leaves its tie group; it joins a group only when dropped between two of its
// members.

import { h, clear, uid } from "./dom.js";

/** Move the card at `from` to index `to` of the resulting order (pure). */
export function move(state, from, to) {
  const order = [...state.order];
  const tied = [...state.tied];
  if (from === to) return { order, tied };
  const [id] = order.splice(from, 1);
  if (from === 0) tied.splice(0, 1);
  else if (from === order.length) tied.splice(from - 1, 1);
  else tied.splice(from - 1, 2, tied[from - 1] && tied[from]);
  order.splice(to, 0, id);
  if (to === 0) tied.splice(0, 0, false);
  else if (to === order.length - 1) tied.splice(to - 1, 0, false);
  else tied.splice(to - 1, 1, tied[to - 1], tied[to - 1]);
  return { order, tied };
}

/** [[best ids…], [next…], …]: the levels the API takes. */
export function levels({ order, tied }) {
  const out = [[order[0]]];
  for (let i = 1; i < order.length; i += 1) {
    if (tied[i - 1]) out[out.length - 1].push(order[i]);
    else out.push([order[i]]);
  }
  return out;
}

/** The card at `from` back in the pool (pure). */
export function unplace(state, from) {
  const { order, tied } = move(state, from, state.order.length - 1);
  const [id] = order.splice(order.length - 1, 1);
  tied.splice(tied.length - 1, 1);
  return { order, tied, pool: [...state.pool, id] };
}

/** `id` from the pool to the bottom of the ranking (pure). */
export function place(state, id) {
  return { order: [...state.order, id], tied: state.order.length ? [...state.tied, false] : [],
    pool: state.pool.filter((p) => p !== id) };
}

export function initialState(ids) {
  return { order: [], tied: [], pool: [...ids] };
}

/** An earlier state for the same ids (a draft, or what was sent), else null. */
function restored(state, ids) {
  if (!state || !Array.isArray(state.order) || !Array.isArray(state.tied)) return null;
  const pool = Array.isArray(state.pool) ? state.pool : [];
  const same = [...state.order, ...pool].map(String).sort().join() === ids.map(String).sort().join();
  if (!same || state.tied.length !== Math.max(0, state.order.length - 1)) return null;
  return { order: [...state.order], tied: [...state.tied], pool: [...pool] };
}

const DRAG_THRESHOLD = 4;

export class RankingEditor {
  /**
   * @param {object} options
   * @param {Array<{id:number,label:string,caption:string}>} options.items in screen order
   * @param {object} [options.state] an earlier {order, tied, pool} for the same items
   * @param {(state) => void} [options.onChange]
   * @param {(text:string) => void} [options.announce] for screen readers
   * @param {(label:string|null) => void} [options.onHighlight]
   */
  constructor({ items, state, onChange, announce, onHighlight }) {
    this.items = new Map(items.map((item) => [item.id, item]));
    const ids = items.map((item) => item.id);
    this.state = restored(state, ids) || initialState(ids);
    this.onChange = onChange || (() => {});
    this.announce = announce || (() => {});
    this.onHighlight = onHighlight || (() => {});
    this.disabled = false;
    this.helpId = uid("ranking-help");
    this.pool = h("ul", { class: "rank-pool", "aria-label": "Not yet placed" });
    this.list = h("ol", { class: "rank-list", "aria-label": "Your ranking, best first",
      "aria-describedby": this.helpId });
    this.element = h("div", { class: "ranking-editor" },
      h("h4", { class: "rank-heading" }, "Not yet placed"),
      this.pool,
      h("h4", { class: "rank-heading" }, "Your ranking, best first"),
      this.list,
      h("p", { id: this.helpId, class: "hint" },
        "Place the best first: each one placed goes below the others. Then drag a card, or " +
        "focus it and press ↑ / ↓ (Home / End for top / bottom). Press = or use the tie button " +
        "to mark a card and the one below as equally good: a tie tells the learner nothing about " +
        "those two."));
    this.render();
  }

  levels() {
    return levels(this.state);
  }

  /** Every card placed: the ranking can be sent. */
  complete() {
    return this.state.pool.length === 0;
  }

  /** While busy the editor ignores drags and keys (its buttons sit in a disabled fieldset). */
  setDisabled(disabled) {
    this.disabled = disabled;
    this.element.classList.toggle("is-disabled", disabled);
    for (const card of this.list.querySelectorAll(".rank-card")) {
      card.setAttribute("aria-disabled", String(disabled));
    }
  }

  label(id) {
    return this.items.get(id).label;
  }

  commit(state, focusId, message) {
    this.state = { pool: this.state.pool, ...state }; // a move or a tie leaves the pool as it is
    this.render();
    this.onChange(this.state);
    if (focusId !== undefined) this.element.querySelector(`[data-id="${focusId}"]`)?.focus();
    if (message) this.announce(message);
  }

  place(id) {
    const next = this.state.pool.find((p) => p !== id);
    const state = place(this.state, id);
    const n = state.order.length;
    this.commit(state, next ?? id, `${this.label(id)} placed ${n === 1 ? "first" : `at position ${n}`}` +
      (state.pool.length ? `; ${state.pool.length} left to place.` : "; every treatment is placed."));
  }

  unplace(i) {
    const id = this.state.order[i];
    this.commit(unplace(this.state, i), id, `${this.label(id)} is back among those not yet placed.`);
  }

  moveTo(from, to, how = "") {
    const n = this.state.order.length;
    to = Math.max(0, Math.min(n - 1, to));
    if (to === from) return;
    const id = this.state.order[from];
    this.commit(move(this.state, from, to), id,
      `${this.label(id)} moved${how} to position ${to + 1} of ${n}.`);
  }

  toggleTie(i) {
    if (i < 0 || i >= this.state.tied.length) return;
    const tied = [...this.state.tied];
    tied[i] = !tied[i];
    const [a, b] = [this.label(this.state.order[i]), this.label(this.state.order[i + 1])];
    this.commit({ order: [...this.state.order], tied }, this.state.order[i],
      tied[i] ? `${a} and ${b} are equally good.` : `${a} and ${b} are no longer tied.`);
  }

  /** Places 1, 2, 2, 4 (competition ranking): a tie shares its place. */
  places() {
    const out = [];
    this.state.order.forEach((_, i) => {
      out.push(i > 0 && this.state.tied[i - 1] ? out[i - 1] : i + 1);
    });
    return out;
  }

  renderPool() {
    clear(this.pool);
    if (!this.state.pool.length) {
      this.pool.append(h("li", { class: "rank-pool-empty" }, "All placed."));
      return;
    }
    for (const id of this.state.pool) {
      const item = this.items.get(id);
      this.pool.append(h("li", { class: "rank-pool-item" },
        h("button", { type: "button", class: "btn btn-secondary btn-place", dataset: { id: String(id) },
          onclick: () => { if (!this.disabled) this.place(id); },
          "aria-label": `Place ${item.label} ${this.state.order.length ? "next" : "first"}` },
        h("span", { class: "chip", "aria-hidden": "true" }, item.label),
        h("span", { "aria-hidden": "true" }, this.state.order.length ? "place next" : "place first")),
        h("span", { class: "rank-caption" }, item.caption || "")));
    }
  }

  render() {
    this.renderPool();
    clear(this.list);
    const { order, tied } = this.state;
    if (!order.length) {
      this.list.append(h("li", { class: "rank-empty" }, "Nothing placed yet."));
    }
    const n = order.length;
    const places = this.places();
    order.forEach((id, i) => {
      const item = this.items.get(id);
      const tiedAbove = i > 0 && tied[i - 1];
      const tiedBelow = i < n - 1 && tied[i];
      const group = tiedAbove && tiedBelow ? "tie-mid" : tiedAbove ? "tie-end" : tiedBelow ? "tie-start" : "";
      const partners = [];
      for (let k = i - 1; k >= 0 && tied[k]; k -= 1) partners.push(this.label(order[k]));
      for (let k = i; k < n - 1 && tied[k]; k += 1) partners.push(this.label(order[k + 1]));
      const next = i < n - 1 ? this.label(order[i + 1]) : null;
      const card = h("li", {
        class: `rank-card ${group}`.trim(), tabindex: "0", dataset: { id: String(id), label: item.label },
        "aria-label": `${item.label}: place ${places[i]} of ${n}` +
          (partners.length ? `, equally good as ${partners.join(" and ")}` : ""),
        "aria-disabled": String(this.disabled),
        onkeydown: (event) => this.onKey(event, i),
        onpointerdown: (event) => this.onPointerDown(event, card),
        onfocus: () => this.onHighlight(item.label),
        onblur: () => this.onHighlight(null),
        onmouseenter: () => this.onHighlight(item.label),
        onmouseleave: () => this.onHighlight(null),
      },
      h("span", { class: "grip", "aria-hidden": "true" }),
      h("span", { class: "rank-place", "aria-hidden": "true" },
        tiedAbove || tiedBelow ? `${places[i]}=` : String(places[i])),
      h("span", { class: "chip", "aria-hidden": "true" }, item.label),
      h("span", { class: "rank-caption", "aria-hidden": "true" }, item.caption || ""),
      h("span", { class: "rank-actions" },
        h("button", { type: "button", class: "icon-btn", "aria-label": `Move ${item.label} up`,
          title: "Move up (↑)", disabled: i === 0,
          onclick: () => this.moveTo(i, i - 1) }, "↑"),
        h("button", { type: "button", class: "icon-btn", "aria-label": `Move ${item.label} down`,
          title: "Move down (↓)", disabled: i === n - 1,
          onclick: () => this.moveTo(i, i + 1) }, "↓"),
        h("button", { type: "button", class: "icon-btn", "aria-label": `Take ${item.label} out of the ranking`,
          title: "Back to those not yet placed", onclick: () => this.unplace(i) }, "×")),
      next === null ? null : h("button", {
        type: "button", class: "tie-toggle", "aria-pressed": String(tied[i]),
        "aria-label": tied[i] ? `${item.label} and ${next} are equally good; untie them`
          : `Mark ${item.label} and ${next} as equally good`,
        onclick: () => this.toggleTie(i),
      }, tied[i] ? `${item.label} = ${next} · untie` : `tie ${item.label} = ${next}`));
      this.list.append(card);
    });
  }

  onKey(event, i) {
    if (event.target !== event.currentTarget || this.disabled) return;
    if (event.altKey || event.ctrlKey || event.metaKey) return;
    const n = this.state.order.length;
    const actions = {
      ArrowUp: () => this.moveTo(i, i - 1),
      ArrowDown: () => this.moveTo(i, i + 1),
      Home: () => this.moveTo(i, 0, " to the top"),
      End: () => this.moveTo(i, n - 1, " to the bottom"),
      "=": () => this.toggleTie(i),
    };
    const action = actions[event.key];
    if (action) {
      event.preventDefault();
      event.stopPropagation();
      action();
    }
  }

  onPointerDown(event, card) {
    if (this.disabled || event.button !== 0 || event.target.closest("button")) return;
    const from = [...this.list.children].indexOf(card);
    const startY = event.clientY;
    let dragging = false;
    const onMove = (e) => {
      if (!dragging) {
        if (Math.abs(e.clientY - startY) < DRAG_THRESHOLD) return;
        dragging = true;
        card.classList.add("dragging");
        this.list.classList.add("sorting");
      }
      e.preventDefault();
      const others = [...this.list.children].filter((el) => el !== card);
      const before = others.find((el) => {
        const box = el.getBoundingClientRect();
        return e.clientY < box.top + box.height / 2;
      });
      if (before) {
        if (card.nextElementSibling !== before) this.list.insertBefore(card, before);
      } else if (this.list.lastElementChild !== card) {
        this.list.append(card);
      }
    };
    const finish = (commit) => {
      window.removeEventListener("pointermove", onMove);
      window.removeEventListener("pointerup", onUp);
      window.removeEventListener("pointercancel", onCancel);
      window.removeEventListener("keydown", onEscape, true);
      if (!dragging) return;
      card.classList.remove("dragging");
      this.list.classList.remove("sorting");
      const to = [...this.list.children].indexOf(card);
      if (commit && to !== from) this.moveTo(from, to);
      else this.render();
    };
    const onUp = () => finish(true);
    const onCancel = () => finish(false);
    const onEscape = (e) => {
      if (e.key === "Escape") {
        e.preventDefault();
        finish(false);
      }
    };
    window.addEventListener("pointermove", onMove);
    window.addEventListener("pointerup", onUp);
    window.addEventListener("pointercancel", onCancel);
    window.addEventListener("keydown", onEscape, true);
  }
}
