// The REST API under /api (SPEC §6). Every failure becomes an ApiError whose
// message is the server's own `detail`, which names the problem.

export class ApiError extends Error {
  constructor(status, detail) {
    super(detail);
    this.name = "ApiError";
    this.status = status;
  }
}

async function request(method, path, { body, raw = false } = {}) {
  const init = { method, headers: { Accept: "application/json" } };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = typeof body === "string" ? body : JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(`/api${path}`, init);
  } catch {
    throw new ApiError(0, "Cannot reach the server. Check the connection and try again; " +
      "nothing was changed.");
  }
  if (!response.ok) throw new ApiError(response.status, await problem(response));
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

const s = (id) => `/sessions/${encodeURIComponent(id)}`;

export const api = {
  sessions: () => request("GET", "/sessions"),
  createSession: (body) => request("POST", "/sessions", { body }),
  session: (id) => request("GET", s(id)),
  deleteSession: (id) => request("DELETE", s(id)),
  query: (id) => request("GET", `${s(id)}/query`),
  answer: (id, queryId, ranking) =>
    request("POST", `${s(id)}/answers`, { body: { query_id: queryId, ranking, source: "human" } }),
  undo: (id) => request("POST", `${s(id)}/undo`),
  auto: (id, n) => request("POST", `${s(id)}/auto`, { body: { n } }),
  history: (id) => request("GET", `${s(id)}/history`),
  policy: (id, pid) => request("GET", `${s(id)}/policies/${pid}`),
  best: (id) => request("GET", `${s(id)}/best`),
  utility: (id) => request("GET", `${s(id)}/utility`),
  replay: (id) => request("GET", `${s(id)}/replay`),
  /** The export as a Blob with the server's file name. */
  async exportSession(id, format) {
    const response = await request("GET", `${s(id)}/export?format=${format}`, { raw: true });
    const disposition = response.headers.get("Content-Disposition") || "";
    const match = /filename="?([^";]+)"?/.exec(disposition);
    return { blob: await response.blob(), filename: match ? match[1] : `prefpolicy-${id}.${format}` };
  },
  importSession: (text) => request("POST", "/sessions/import", { body: text }),
  health: () => request("GET", "/health"),
};
