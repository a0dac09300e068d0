// The single-page app: hash routes, the sidebar and the session bar; each view
// lives in js/views/ and exports mount(root, ctx) → cleanup.
//
//   #/                      sessions (list, creation, import)
//   #/new                   the same, with the creation form focused
//   #/sessions/ID[/VIEW]    VIEW = query (default), best, learned, history

import { api } from "./api.js";
import { h, clear } from "./dom.js";
import { purge } from "./charts.js";
import { showError, showNotice, leaveView } from "./notify.js";
import { describeSession } from "./names.js";
import * as sessionsView from "./views/sessions.js";
import * as queryView from "./views/query.js";
import * as bestView from "./views/best.js";
import * as learnedView from "./views/learned.js";
import * as historyView from "./views/history.js";

const SESSION_VIEWS = {
  query: { module: queryView, title: "Query" },
  best: { module: bestView, title: "Best policy" },
  learned: { module: learnedView, title: "What it learned" },
  history: { module: historyView, title: "History & replay" },
};
let current = null; // {cleanup, generation}
let generation = 0;
let cachedSession = null;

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
    const url = URL.createObjectURL(blob);
    const link = h("a", { href: url, download: filename, hidden: true });
    document.body.append(link);
    link.click();
    link.remove();
    setTimeout(() => URL.revokeObjectURL(url), 10_000);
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

async function route() {
  const info = parse(location.hash);
  if (info === null) {
    // "#main" from the skip link, or a mistyped address: not a route.
    if (!current) navigate("#/");
    return;
  }
  generation += 1;
  const mine = generation;
  if (current) {
    try { current.cleanup?.(); } catch (error) { console.error("cleanup failed", error); }
  }
  current = { generation: mine };
  const root = document.getElementById("view");
  purge(root);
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

function start() {
  document.querySelector("[data-skip]").addEventListener("click", (event) => {
    event.preventDefault();
    document.getElementById("main").focus();
  });
  window.addEventListener("hashchange", route);
  route();
  api.health().then((health) => {
    document.getElementById("server-status").textContent = `v${health.version}`;
  }).catch(() => {
    document.getElementById("server-status").textContent = "server unreachable";
  });
}

start();
