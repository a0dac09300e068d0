// The ranking editor: order the shown policies best first, with ties, by
// dragging a card or from the keyboard (↑/↓ move the focused card, = ties it
// with the next one).
//
// State: `order` (ids, best first) and `tied[i]` (is order[i] equally good as
// order[i + 1]). A moved card leaves its tie group; it joins a group only
// when dropped between two of its members.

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

export function initialState(ids) {
  return { order: [...ids], tied: ids.slice(1).map(() => false) };
}

function valid(state, ids) {
  return state && Array.isArray(state.order) && Array.isArray(state.tied) &&
    state.order.length === ids.length && state.tied.length === ids.length - 1 &&
    [...state.order].sort().join() === [...ids].sort().join();
}

const DRAG_THRESHOLD = 4;

export class RankingEditor {
  /**
   * @param {object} options
   * @param {Array<{id:number,label:string,caption:string}>} options.items in screen order
   * @param {object} [options.state] an earlier {order, tied} for the same items
   * @param {(state) => void} [options.onChange]
   * @param {(text:string) => void} [options.announce] for screen readers
   * @param {(label:string|null) => void} [options.onHighlight]
   */
  constructor({ items, state, onChange, announce, onHighlight }) {
    this.items = new Map(items.map((item) => [item.id, item]));
    const ids = items.map((item) => item.id);
    this.state = valid(state, ids) ? state : initialState(ids);
    this.onChange = onChange || (() => {});
    this.announce = announce || (() => {});
    this.onHighlight = onHighlight || (() => {});
    this.disabled = false;
    this.helpId = uid("ranking-help");
    this.list = h("ol", { class: "rank-list", "aria-label": "Your ranking, best first",
      "aria-describedby": this.helpId });
    this.element = h("div", { class: "ranking-editor" },
      h("p", { id: this.helpId, class: "hint" },
        "Best at the top. Drag a card, or focus it and press ↑ / ↓ (Home / End for top / bottom). " +
        "Press = or use the tie button to mark a card and the one below as equally good."),
      this.list);
    this.render();
  }

  levels() {
    return levels(this.state);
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
    this.state = state;
    this.render();
    this.onChange(this.state);
    if (focusId !== undefined) this.list.querySelector(`[data-id="${focusId}"]`)?.focus();
    if (message) this.announce(message);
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

  render() {
    clear(this.list);
    const { order, tied } = this.state;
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
          onclick: () => this.moveTo(i, i + 1) }, "↓")),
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
