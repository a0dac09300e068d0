// Sign-in: the form shown while no user is signed in. The server's answer to
// a refused sign-in (wrong name or password, too many attempts and how long
// to wait) is shown as it is, in the page's alert region above the form.

import { api } from "../api.js";
import { h, uid } from "../dom.js";
import { showError, clearAlerts } from "../notify.js";

/**
 * Show the form in `root`; `onSignedIn(user)` runs with the server's
 * {name, via} once a sign-in is accepted. Returns the cleanup.
 */
export function mount(root, { onSignedIn }) {
  const headingId = uid("signin-heading");
  const name = h("input", { id: uid("signin-name"), type: "text", name: "username", required: true,
    autocomplete: "username", autocapitalize: "none", spellcheck: "false", maxlength: 100 });
  const password = h("input", { id: uid("signin-password"), type: "password", name: "password",
    required: true, autocomplete: "current-password" });
  const submit = h("button", { type: "submit", class: "btn btn-primary" }, "Sign in");
  let alive = true;
  let busy = false;

  const form = h("form", { class: "signin-form", "aria-labelledby": headingId,
    onsubmit: async (event) => {
      event.preventDefault();
      if (busy) return;
      clearAlerts();
      busy = true;
      form.setAttribute("aria-busy", "true");
      submit.disabled = true;
      submit.textContent = "Signing in…";
      let user;
      try {
        user = await api.login(name.value.trim(), password.value);
      } catch (error) {
        if (!alive) return;
        password.value = "";
        showError(error, { title: title(error) });
        (name.value.trim() ? password : name).focus();
        return;
      } finally {
        busy = false;
        form.setAttribute("aria-busy", "false");
        submit.disabled = false;
        submit.textContent = "Sign in";
      }
      if (alive) onSignedIn(user);
    } },
    field("User name", name),
    field("Password", password),
    h("div", { class: "form-actions" }, submit));

  root.append(h("section", { class: "view signin-view" },
    h("div", { class: "card signin-card" },
      h("h1", { id: headingId }, "Sign in"),
      h("p", { class: "lead" }, "Sign in to see your sessions and go on teaching."),
      form,
      h("p", { class: "hint signin-help" },
        "No account yet, or forgot the password? Whoever runs this server can create an account " +
        "or give you a one-time sign-in link."))));
  name.focus();
  return () => { alive = false; };
}

function field(labelText, control) {
  return h("div", { class: "field" }, h("label", { for: control.id }, labelText), control);
}

function title(error) {
  if (error.status === 401) return "Could not sign in";
  if (error.status === 429) return "Too many failed sign-ins";
  return undefined; // notify's headline for the status
}
