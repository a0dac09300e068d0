// The REST API under /api (SPEC §6). Every failure becomes an ApiError whose
// message is the server's own `detail`, which names the problem.
//
// Every route but /api/health and the sign-in routes needs a signed-in user
// (the browser sends the session cookie). A 401 from any other route means
// the sign-in has ended: the handler set with onSignedOut is told once, and
// the error is marked `signedOut` so that views do not report it themselves.

export class ApiError extends Error {
  constructor(status, detail, { retryAfter = null } = {}) {
    super(detail);
    this.name = "ApiError";
    this.status = status;
    /** Seconds to wait before trying again (429), when the server said. */
    this.retryAfter = retryAfter;
    this.signedOut = false;
  }
}

let signedOutHandler = null;
let connectionHandler = null;
let connected = null;

/** `handler(true | false)` runs when requests start or stop reaching the server. */
export function onConnection(handler) {
  connectionHandler = handler;
}

function reached(yes) {
  if (yes !== connected) {
    connected = yes;
    connectionHandler?.(yes);
  }
}

/** `handler(error)` runs when a request answers 401 outside the sign-in routes. */
export function onSignedOut(handler) {
  signedOutHandler = handler;
}

async function request(method, path, { body, raw = false, signIn = false } = {}) {
  const init = { method, headers: { Accept: "application/json" } };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = typeof body === "string" ? body : JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(`/api${path}`, init);
  } catch {
    reached(false);
    throw new ApiError(0, "Cannot reach the server. Check the connection and try again; " +
      "nothing was changed.");
  }
  // A proxy's 502–504 means the server itself is not there.
  reached(![502, 503, 504].includes(response.status));
  if (!response.ok) {
    const error = new ApiError(response.status, await problem(response),
      { retryAfter: retryAfter(response) });
    if (response.status === 401 && !signIn) {
      error.signedOut = true;
      signedOutHandler?.(error);
    }
    throw error;
  }
  if (raw) return response;
  if (response.status === 204) return null;
  return response.json();
}

async function problem(response) {
  const text = await response.text();
  try {
    const { detail } = JSON.parse(text);
    if (typeof detail === "string" && detail) return detail;
    // FastAPI's own validation errors are a list of {loc, msg}.
    if (Array.isArray(detail)) {
      return detail.map((d) => `${(d.loc || []).slice(1).join(".")}: ${d.msg}`).join("; ");
    }
  } catch {
    // Not JSON: a proxy's error page, say.
  }
  return `The server answered ${response.status} ${response.statusText}`.trim() + ".";
}

function retryAfter(response) {
  const value = response.headers.get("Retry-After");
  if (!value) return null;
  const seconds = /^\d+$/.test(value.trim()) ? Number(value)
    : Math.ceil((Date.parse(value) - Date.now()) / 1000);
  return Number.isFinite(seconds) && seconds > 0 ? seconds : null;
}

const s = (id) => `/sessions/${encodeURIComponent(id)}`;
const JOB_POLL_MS = 1000;

/**
 * Work the server may run as a job: its answer at once, or, for a 202, the job at its
 * `Location` followed to its end. A done job gives its result (an import's session); a
 * failed one is an ApiError with the words a refusal would have (422).
 */
async function finished(method, path, options = {}) {
  const response = await request(method, path, { ...options, raw: true });
  const body = await response.json();
  if (response.status !== 202) return body;
  const location = (response.headers.get("Location") || `/api/jobs/${body.id}`).replace(/^\/api/, "");
  for (let job = body; ; job = await request("GET", location)) {
    if (job.state === "done") return job.kind === "import" ? job.result.session : job.result;
    if (job.state === "failed") throw new ApiError(422, job.error);
    await new Promise((resolve) => setTimeout(resolve, JOB_POLL_MS));
  }
}

/** A file the server sends: {blob, filename}, the name from its Content-Disposition. */
async function download(path, fallback) {
  const response = await request("GET", path, { raw: true });
  const disposition = response.headers.get("Content-Disposition") || "";
  const match = /filename="?([^";]+)"?/.exec(disposition);
  return { blob: await response.blob(), filename: match ? match[1] : fallback };
}

export const api = {
  sessions: () => request("GET", "/sessions"),
  createSession: (body) => request("POST", "/sessions", { body }),
  session: (id) => request("GET", s(id)),
  deleteSession: (id) => request("DELETE", s(id)),
  query: (id) => request("GET", `${s(id)}/query`),
  answer: (id, queryId, ranking, note = null) =>
    request("POST", `${s(id)}/answers`,
      { body: { query_id: queryId, ranking, source: "human", ...(note ? { note } : {}) } }),
  // Names the answer to drop (the last one), so that a retried undo drops nothing more.
  undo: (id, queryId) => request("POST", `${s(id)}/undo`, { body: { query_id: queryId } }),
  auto: (id, n) => request("POST", `${s(id)}/auto`, { body: { n } }),
  history: (id) => request("GET", `${s(id)}/history`),
  policy: (id, pid) => request("GET", `${s(id)}/policies/${pid}`),
  best: (id) => request("GET", `${s(id)}/best`),
  utility: (id) => request("GET", `${s(id)}/utility`),
  replay: (id) => finished("POST", `${s(id)}/replay`),
  // The session's panel: the owner, then its experts and observers.
  members: (id) => request("GET", `${s(id)}/members`),
  addMember: (id, username, role) => request("POST", `${s(id)}/members`, { body: { username, role } }),
  removeMember: (id, username) => request("DELETE", `${s(id)}/members/${encodeURIComponent(username)}`),
  // How the panel agrees: each member's rate of mistakes and agreement, alpha, the splits.
  panel: (id) => request("GET", `${s(id)}/panel`),
  /** The export as a Blob with the server's file name. */
  exportSession: (id, format) => download(`${s(id)}/export?format=${format}`, `prefpolicy-${id}.${format}`),
  /** One policy as a self-contained file. */
  exportPolicy: (id, pid) => download(`${s(id)}/policies/${pid}/export`, `prefpolicy-policy-${pid}.json`),
  importSession: (text) => finished("POST", "/sessions/import", { body: text }),
  health: () => request("GET", "/health"),
  // Sign-in: their 401 is an answer (wrong password, no cookie), not an ended sign-in.
  me: () => request("GET", "/auth/me", { signIn: true }),
  login: (name, password) => request("POST", "/auth/login", { body: { name, password }, signIn: true }),
  signInWithLink: (token) => request("POST", "/auth/link", { body: { token }, signIn: true }),
  logout: () => request("POST", "/auth/logout", { signIn: true }),
};
