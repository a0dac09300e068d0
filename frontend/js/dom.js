// Small DOM helpers: the app builds its views from plain elements, no framework.

/**
 * h("button", {class: "btn", onclick: f}, "Save") → <button class="btn">Save</button>.
 * Attributes named on… become listeners; `false`/`null` attributes are left out;
 * children may be strings, nodes, arrays or null.
 */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [name, value] of Object.entries(attrs || {})) {
    if (value === false || value === null || value === undefined) continue;
    if (name.startsWith("on") && typeof value === "function") {
      el.addEventListener(name.slice(2), value);
    } else if (name === "dataset") {
      Object.assign(el.dataset, value);
    } else if (name in PROPERTIES) {
      el[PROPERTIES[name]] = value;
    } else {
      el.setAttribute(name, value === true ? "" : String(value));
    }
  }
  append(el, children);
  return el;
}

// Set as properties: as attributes they would only give the initial state.
const PROPERTIES = { value: "value", checked: "checked", selected: "selected" };

export function append(parent, children) {
  for (const child of children.flat(Infinity)) {
    if (child === null || child === undefined || child === false) continue;
    parent.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return parent;
}

export function clear(el) {
  while (el.firstChild) el.firstChild.remove();
  return el;
}

export function fmt(x, digits = 2) {
  if (x === null || x === undefined || Number.isNaN(x)) return "–";
  if (!Number.isFinite(x)) return x > 0 ? "∞" : "−∞";
  return Number(x).toFixed(digits);
}

/** A number with a sensible amount of significant digits (σ and α shrink geometrically). */
export function sig(x, digits = 3) {
  if (x === null || x === undefined) return "–";
  return Number(x).toPrecision(digits).replace(/\.?0+(e|$)/, "$1");
}

export function when(iso) {
  const date = new Date(iso);
  return Number.isNaN(date.getTime()) ? String(iso) : date.toLocaleString();
}

let counter = 0;
/** A document-unique id, for label/aria references between elements. */
export function uid(prefix = "id") {
  counter += 1;
  return `${prefix}-${counter}`;
}

export function spinner(text) {
  return h("span", { class: "busy-indicator" },
    h("span", { class: "spinner", "aria-hidden": "true" }), text);
}

/** Hand a Blob to the browser as a download named `filename`. */
export function saveBlob(blob, filename) {
  const url = URL.createObjectURL(blob);
  const link = h("a", { href: url, download: filename, hidden: true });
  document.body.append(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}
