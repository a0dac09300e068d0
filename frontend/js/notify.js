// The page's two live regions: #alerts (role="alert") for problems, which stay
// until dismissed or until the next view, and #status (role="status") for
// quiet confirmations that screen readers read when idle.

import { h, clear } from "./dom.js";

const alerts = () => document.getElementById("alerts");
const status = () => document.getElementById("status");

/**
 * Show a problem. `error` is an ApiError (its message is the API's `detail`),
 * another Error, or a string; `action` ({label, run}) adds a button.
 */
export function showError(error, { title, action } = {}) {
  // An ended sign-in is the app's to handle: it shows the sign-in form instead.
  if (error && error.signedOut) return;
  // A failed request is the user's to read; anything else is a bug in the app
  // and belongs in the console too.
  if (error instanceof Error && error.name !== "ApiError") console.error(error);
  const region = alerts();
  clear(region);
  const message = typeof error === "string" ? error : error.message || String(error);
  const heading = title || (error && error.status ? headline(error.status) : "Something went wrong");
  // A request that could not reach the server: the page retries by itself once it is back.
  const offline = error && error.status === 0 ? { "data-offline": "" } : {};
  const box = h("div", { class: "alert alert-error", ...offline },
    h("div", { class: "alert-body" },
      h("strong", { class: "alert-title" }, heading),
      h("p", { class: "alert-detail" }, message)),
    h("div", { class: "alert-actions" },
      action ? h("button", { type: "button", class: "btn btn-small",
        onclick: () => { clearAlerts(); action.run(); } }, action.label) : null,
      h("button", { type: "button", class: "btn btn-small btn-ghost", "aria-label": "Dismiss this message",
        onclick: clearAlerts }, "Dismiss")));
  region.append(box);
}

function headline(status) {
  if (status === 401) return "Not signed in";
  if (status === 403) return "Not allowed";
  if (status === 404) return "Not found";
  if (status === 409) return "That no longer fits the session";
  if (status === 413) return "Too large";
  if (status === 415 || status === 422) return "The server refused the request";
  if (status === 429) return "Too many attempts";
  if (status >= 500) return "The server failed";
  return "Request failed";
}

export function clearAlerts() {
  clear(alerts());
}

let carried = false;

/**
 * A visible confirmation, also read by screen readers. With `carry` it stays
 * through the next change of view (for a step that ends by opening another view).
 */
export function showNotice(text, { carry = false } = {}) {
  const region = status();
  clear(region);
  region.append(h("div", { class: "notice" }, text));
  carried = carry;
  clearTimeout(showNotice.timer);
  showNotice.timer = setTimeout(() => clear(region), 6000);
}

/** A new view starts without the last view's confirmations, unless one was carried. */
export function leaveView() {
  clearAlerts();
  if (carried) carried = false;
  else clearNotice();
}

export function clearNotice() {
  clearTimeout(showNotice.timer);
  clear(status());
}

/** Read to screen readers only (the change is already visible). */
export function announce(text) {
  const region = document.getElementById("announcer");
  region.textContent = "";
  // A change of text after a tick is read even when the text repeats.
  setTimeout(() => { region.textContent = text; }, 30);
}
