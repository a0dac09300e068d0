// The single-page app: sign-in, hash routes, the sidebar and the session bar;
// each view lives in js/views/ and exports mount(root, ctx) → cleanup.
//
//   #/                      sessions (list, creation, import)
//   #/new                   the same, with the creation form focused
//   #/sessions/ID[/VIEW]    VIEW = query (default), best, learned, history, panel
//
// Signed out, the app shows only the sign-in form, whatever the hash; the hash
// is kept, so that a user whose sign-in ended lands back where they were.
// /?signin=TOKEN is a one-time sign-in link (the server prints one on a first
// start); the token leaves the address bar as soon as it has been tried.

import { api, onConnection, onSignedOut } from "./api.js";
import { h, clear, saveBlob } from "./dom.js";
import { purge } from "./charts.js";
import { showError, showNotice, leaveView } from "./notify.js";
import { describeSession } from "./names.js";
import * as signInView from "./views/signin.js";
import * as sessionsView from "./views/sessions.js";
import * as queryView from "./views/query.js";
import * as bestView from "./views/best.js";
import * as learnedView from "./views/learned.js";
import * as historyView from "./views/history.js";
import * as panelView from "./views/panel.js";

const SESSION_VIEWS = {
  query: { module: queryView, title: "Query" },
  best: { module: bestView, title: "Best policy" },
  learned: { module: learnedView, title: "What it learned" },
  history: { module: historyView, title: "History & replay" },
  panel: { module: panelView, title: "Panel" },
};
let current = null; // {cleanup, generation}
let generation = 0;
let cachedSession = null;
let user = null; // the server's {name, via} while signed in

const LINK_PARAM = "signin";
const EXPIRED = "Your sign-in has expired; sign in again.";
const LINK_INVALID = "This sign-in link is not valid any more: it was used already, or it has " +
  "expired. Sign in with your user name and password, or ask for a new link.";

function parse(hash) {
  const path = hash.replace(/^#/, "");
  if (path === "" || path === "/") return { view: "sessions" };
  if (path === "/new") return { view: "sessions", focusForm: true };
  const match = /^\/sessions\/([^/]+)(?:\/([a-z]+))?$/.exec(path);
  if (match && (!match[2] || match[2] in SESSION_VIEWS)) {
    return { view: match[2] || "query", sessionId: decodeURIComponent(match[1]) };
  }
  return null;
}

export function navigate(hash) {
  if (location.hash === hash) route();
  else location.hash = hash;
}

async function downloadExport(session, format, button) {
  button.disabled = true;
  try {
    const { blob, filename } = await api.exportSession(session.id, format);
    saveBlob(blob, filename);
    showNotice(`Exported ${filename}.`);
  } catch (error) {
    showError(error, { title: `Could not export ${format.toUpperCase()}` });
  } finally {
    button.disabled = false;
  }
}

function renderSessionBar(session) {
  const bar = document.getElementById("session-bar");
  clear(bar);
  if (!session) return;
  const exportButton = (format) => {
    const button = h("button", { type: "button", class: "btn btn-secondary btn-small",
      onclick: () => downloadExport(session, format, button) }, `Export ${format.toUpperCase()}`);
    return button;
  };
  bar.append(h("div", { class: "session-bar" },
    h("div", { class: "session-bar-text" },
      h("h1", { class: "session-title" }, session.name),
      h("ul", { class: "chips", "aria-label": "Session settings" },
        describeSession(session).map((text) => h("li", { class: "chip-meta" }, text)))),
    h("div", { class: "session-bar-actions", role: "group", "aria-label": "Export" },
      exportButton("json"), exportButton("csv"))));
}

function renderNav(routeInfo, session) {
  for (const link of document.querySelectorAll(".nav-link")) {
    const active = link.dataset.nav === (routeInfo.focusForm ? "new" : routeInfo.view);
    if (active) link.setAttribute("aria-current", "page");
    else link.removeAttribute("aria-current");
  }
  const group = document.getElementById("session-nav");
  group.hidden = !session;
  if (!session) return;
  document.getElementById("session-nav-title").textContent = session.name;
  for (const link of group.querySelectorAll(".nav-link")) {
    link.href = `#/sessions/${encodeURIComponent(session.id)}/${link.dataset.nav}`;
  }
}

/** End the current view: it is no longer alive, its listeners and charts are freed. */
function leaveCurrent() {
  generation += 1;
  if (current) {
    try { current.cleanup?.(); } catch (error) { console.error("cleanup failed", error); }
  }
  current = null;
  const root = document.getElementById("view");
  purge(root);
  return root;
}

async function route() {
  if (!user) return; // the sign-in form stays; the new hash is where signing in leads
  const info = parse(location.hash);
  if (info === null) {
    // "#main" from the skip link, or a mistyped address: not a route.
    if (!current) navigate("#/");
    return;
  }
  leaveCurrent();
  const mine = generation;
  current = { generation: mine };
  const root = document.getElementById("view");
  leaveView();
  const ctx = {
    navigate,
    alive: () => generation === mine,
    session: null,
    refreshSession: async () => {
      const fresh = await api.session(ctx.session.id);
      if (generation === mine) {
        ctx.session = fresh;
        cachedSession = fresh;
      }
      return fresh;
    },
  };
  let view;
  if (info.view === "sessions") {
    renderSessionBar(null);
    renderNav(info, null);
    cachedSession = null;
    view = { module: sessionsView, title: "Sessions" };
    document.title = "Sessions · prefpolicy";
    ctx.focusForm = Boolean(info.focusForm);
  } else {
    view = SESSION_VIEWS[info.view];
    try {
      ctx.session = cachedSession && cachedSession.id === info.sessionId
        ? cachedSession : await api.session(info.sessionId);
      cachedSession = ctx.session;
    } catch (error) {
      if (!ctx.alive()) return;
      renderSessionBar(null);
      renderNav({ view: "" }, null);
      clear(root).append(h("section", { class: "view" },
        h("h1", {}, "Session unavailable"),
        h("p", {}, h("a", { href: "#/" }, "Back to the sessions"))));
      showError(error, { title: "Could not open the session" });
      return;
    }
    if (!ctx.alive()) return;
    renderSessionBar(ctx.session);
    renderNav(info, ctx.session);
    document.title = `${view.title} · ${ctx.session.name} · prefpolicy`;
  }
  clear(root);
  try {
    const cleanup = await view.module.mount(root, ctx);
    if (ctx.alive()) current.cleanup = cleanup;
    else cleanup?.();
  } catch (error) {
    if (ctx.alive()) showError(error, { title: `Could not show ${view.title.toLowerCase()}` });
  }
}

// ------------------------------------------------------------------ signing in and out

function renderUser() {
  document.body.dataset.auth = user ? "in" : "out";
  document.getElementById("header-user").hidden = !user;
  document.getElementById("user-name").textContent = user ? user.name : "";
}

/** The sign-in form instead of the app; `problem` ({title, message}) is shown above it. */
function showSignIn(problem) {
  user = null;
  cachedSession = null;
  renderUser();
  const root = leaveCurrent();
  renderSessionBar(null);
  leaveView();
  clear(root);
  document.title = "Sign in · prefpolicy";
  current = { generation,
    cleanup: signInView.mount(root, { onSignedIn: (who) => enterApp(who, { fromForm: true }) }) };
  if (problem) showError(problem.message, { title: problem.title });
}

/** Signed in: the app, at the view the hash names. */
function enterApp(signedIn, { fromForm = false } = {}) {
  user = signedIn;
  renderUser();
  leaveCurrent();
  // The form that had the focus goes: reading goes on at the top of the view.
  if (fromForm) document.getElementById("main").focus({ preventScroll: true });
  route();
}

async function signOut(button) {
  button.disabled = true;
  try {
    await api.logout();
  } catch (error) {
    // 401: the sign-in had ended already, which is what was asked.
    if (error.status !== 401) {
      showError(error, { title: "Could not sign out" });
      return;
    }
  } finally {
    button.disabled = false;
  }
  forgetDrafts();
  // The next user starts at the sessions, not in the last one's session.
  history.replaceState(null, "", `${location.pathname}${location.search}#/`);
  showSignIn(null);
  showNotice("You are signed out.");
}

/** Unsent rankings kept for a reload are the signed-out user's: not for whoever signs in next. */
function forgetDrafts() {
  try {
    for (const key of Object.keys(sessionStorage)) {
      if (key.startsWith("prefpolicy:draft:")) sessionStorage.removeItem(key);
    }
  } catch {
    // Storage refused (a private window): there are no drafts either.
  }
}

/** The address without ?signin=…, keeping the rest of the query and the hash. */
function dropLinkToken() {
  const url = new URL(location.href);
  url.searchParams.delete(LINK_PARAM);
  history.replaceState(history.state, "", `${url.pathname}${url.search}${url.hash}`);
}

function linkProblem(error) {
  if ([401, 404, 410, 422].includes(error.status)) {
    return { title: "Sign-in link not valid", message: LINK_INVALID };
  }
  return { title: "Could not sign in with the link", message: error.message };
}

async function boot() {
  let signedIn = null;
  let problem = null;
  const token = new URLSearchParams(location.search).get(LINK_PARAM);
  if (token !== null) {
    try {
      signedIn = await api.signInWithLink(token);
    } catch (error) {
      problem = linkProblem(error);
    } finally {
      dropLinkToken();
    }
  }
  if (!signedIn) {
    try {
      signedIn = await api.me();
    } catch (error) {
      if (error.status !== 401) {
        renderUser();
        clear(document.getElementById("view")).append(h("section", { class: "view" },
          h("h1", {}, "Not connected")));
        showError(error, { title: "Could not reach the server",
          action: { label: "Try again", run: boot } });
        return;
      }
    }
  }
  if (!signedIn) {
    showSignIn(problem);
    return;
  }
  enterApp(signedIn);
  // A stale link while signed in already: say so over the view just opened
  // (route has cleared the last view's alerts before its first wait).
  if (problem) showError(problem.message, { title: problem.title });
}

// How often an offline page asks whether the server is back.
const RECONNECT_MS = 2000;

function start() {
  document.querySelector("[data-skip]").addEventListener("click", (event) => {
    event.preventDefault();
    document.getElementById("main").focus();
  });
  const signOutButton = document.getElementById("sign-out");
  signOutButton.addEventListener("click", () => signOut(signOutButton));
  onSignedOut(() => {
    if (user) showSignIn({ title: "Signed out", message: EXPIRED });
  });
  window.addEventListener("hashchange", route);
  const status = document.getElementById("server-status");
  let version = "";
  let polling = null;
  onConnection((yes) => {
    status.dataset.connection = yes ? "online" : "offline";
    status.textContent = yes ? `● connected${version ? ` · v${version}` : ""}`
      : "● no connection to the server: trying again every few seconds";
    if (!yes && polling === null) {
      // Offline: ask the server's health until it answers (a success says online).
      polling = setInterval(() => api.health().catch(() => {}), RECONNECT_MS);
    } else if (yes && polling !== null) {
      clearInterval(polling);
      polling = null;
      // A view that failed for want of the server loads again by itself.
      if (document.querySelector("#alerts [data-offline]")) route();
    }
  });
  boot();
  api.health().then((health) => {
    version = health.version;
    status.textContent = `● connected · v${version}`;
  }).catch(() => {});
}

start();
