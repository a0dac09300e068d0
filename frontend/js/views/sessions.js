// Sessions: the list (open, delete), the creation form, and import of an export.

import { api } from "../api.js";
import { h, clear, uid } from "../dom.js";
import { showError, showNotice, clearAlerts } from "../notify.js";
import { CRITERION_NAMES, METHOD_NAMES, MODE_NAMES, NOISE_PARAMS, expertName } from "../names.js";

// Self-training rounds by method (the server's defaults for a new session), and offspring
// per round: ppl-ei searches longer for one patient than for a cohort, whose every
// offspring is simulated on each of its patients.
const DEFAULT_ROUNDS = { "ppl-ei": 400, ppl: 20, "ppl-parametric": 20, es: 20 };
const ONE_PATIENT_ROUNDS = { "ppl-ei": 3200 };
const DEFAULT_OFFSPRING = 11;

function defaultRounds(method, cohort) {
  return (!cohort && ONE_PATIENT_ROUNDS[method]) || DEFAULT_ROUNDS[method];
}

export async function mount(root, ctx) {
  const listCard = h("section", { class: "card", "aria-labelledby": "sessions-heading" },
    h("div", { class: "card-head" },
      h("h2", { id: "sessions-heading" }, "Your sessions"),
      importControl(ctx)),
    h("div", { class: "session-list" }, h("p", { class: "loading" }, "Loading sessions…")));
  const form = creationForm(ctx);
  root.append(h("section", { class: "view sessions-view" },
    h("div", { class: "view-head" },
      h("h1", { tabindex: "-1" }, "Sessions"),
      h("p", { class: "lead" },
        "Each session teaches one dosing policy, for one simulated patient or a virtual cohort, from an expert's answers.")),
    h("div", { class: "sessions-grid" }, listCard, form)));
  if (ctx.focusForm) form.querySelector("input").focus();
  await refreshList(listCard.querySelector(".session-list"), ctx);
}

async function refreshList(container, ctx) {
  let sessions;
  try {
    sessions = await api.sessions();
  } catch (error) {
    if (ctx.alive()) {
      clear(container).append(h("p", { class: "empty" }, "The sessions could not be loaded."));
      showError(error, { title: "Could not load the sessions" });
    }
    return;
  }
  if (!ctx.alive()) return;
  clear(container);
  if (sessions.length === 0) {
    container.append(h("p", { class: "empty" },
      "No session yet. Create one with the form, or import an exported session."));
    return;
  }
  const rows = sessions.map((s) => sessionRow(s, container, ctx));
  container.append(h("div", { class: "table-wrap" }, h("table", { class: "table" },
    h("caption", { class: "visually-hidden" }, "Your sessions, newest first"),
    h("thead", {}, h("tr", {},
      h("th", { scope: "col" }, "Name"), h("th", { scope: "col" }, "Setup"),
      h("th", { scope: "col", class: "num" }, "Answers"),
      h("th", { scope: "col", class: "num col-shown" }, "Shown"),
      h("th", { scope: "col", class: "col-created" }, "Created"),
      h("th", { scope: "col" }, h("span", { class: "visually-hidden" }, "Actions")))),
    h("tbody", {}, rows))));
}

function sessionRow(session, container, ctx) {
  const href = `#/sessions/${encodeURIComponent(session.id)}`;
  const actions = h("td", { class: "actions" });
  const showActions = () => {
    clear(actions).append(
      h("button", { type: "button", class: "btn btn-small btn-danger-ghost",
        "aria-label": `Delete ${session.name}`, onclick: confirmDelete }, "Delete"));
  };
  // An inline confirmation: a native confirm() would block the page and is
  // easy to accept by reflex.
  const confirmDelete = () => {
    const yes = h("button", { type: "button", class: "btn btn-small btn-danger",
      onclick: async () => {
        yes.disabled = true;
        try {
          await api.deleteSession(session.id);
          showNotice(`Deleted “${session.name}”.`);
          await refreshList(container, ctx);
        } catch (error) {
          showError(error, { title: "Could not delete the session" });
          showActions();
        }
      } }, "Delete for good");
    clear(actions).append(
      h("span", { class: "confirm-text" }, "Delete with its whole log?"), yes,
      h("button", { type: "button", class: "btn btn-small btn-ghost", onclick: showActions }, "Keep"));
    yes.focus();
  };
  showActions();
  const mode = session.query_mode === "ranking"
    ? `${MODE_NAMES.ranking} of ${session.ranking_size}` : MODE_NAMES[session.query_mode];
  return h("tr", { dataset: { sessionId: session.id } },
    h("th", { scope: "row" }, h("a", { href }, session.name)),
    h("td", {}, h("span", { class: "setup" }, `${METHOD_NAMES[session.method] || session.method} · ${mode}`),
      h("span", { class: "setup-expert" }, expertName(session.expert))),
    h("td", { class: "num" }, String(session.n_answers)),
    h("td", { class: "num col-shown" }, String(session.n_calls)),
    h("td", { class: "created col-created" }, h("time", { datetime: session.created_at }, shortWhen(session.created_at))),
    actions);
}

function shortWhen(iso) {
  const date = new Date(iso);
  if (Number.isNaN(date.getTime())) return String(iso);
  return date.toLocaleString(undefined, { day: "numeric", month: "short", hour: "2-digit", minute: "2-digit" });
}

function importControl(ctx) {
  const id = uid("import");
  const input = h("input", { id, type: "file", accept: "application/json,.json", class: "visually-hidden",
    onchange: async () => {
      const file = input.files[0];
      if (!file) return;
      clearAlerts();
      label.classList.add("is-busy");
      try {
        const text = await file.text();
        // A wrong file is the user's to read about, in words (and no error of the app's).
        const wrong = notAnExport(file.name, text);
        if (wrong) {
          showError(wrong, { title: `Could not import ${file.name}` });
          return;
        }
        const session = await api.importSession(text);
        showNotice(`Imported “${session.name}”: its log reproduces it (${session.n_answers} answers).`,
          { carry: true });
        ctx.navigate(`#/sessions/${encodeURIComponent(session.id)}/history`);
      } catch (error) {
        showError(error, { title: `Could not import ${file.name}` });
      } finally {
        label.classList.remove("is-busy");
        input.value = "";
      }
    } });
  const label = h("label", { for: id, class: "btn btn-secondary btn-small file-button" }, "Import JSON…");
  return h("div", { class: "import" }, input, label);
}

/** Why a file is not a session export, in words; null when it may be one. */
function notAnExport(name, text) {
  let data;
  try {
    data = JSON.parse(text);
  } catch {
    return `${name} is not JSON; choose a session exported as JSON (Export JSON on a session).`;
  }
  if (!data || typeof data !== "object" || Array.isArray(data) || data.format !== "prefpolicy-session") {
    return `${name} is JSON but not a prefpolicy session export: such a file says ` +
      "\"format\": \"prefpolicy-session\" (a policy file, say, cannot be imported as a session).";
  }
  const missing = ["version", "session", "policies", "queries", "answers"].filter((k) => !(k in data));
  if (missing.length) {
    return `${name} is a session export with parts missing: it has no ${missing.map((k) => `"${k}"`).join(", ")}. ` +
      "Export the session again, or restore the file as it was exported.";
  }
  return null;
}

function field(labelText, control, hint) {
  const id = control.id || uid("field");
  control.id = id;
  const hintId = hint ? `${id}-hint` : null;
  if (hintId) control.setAttribute("aria-describedby", hintId);
  return h("div", { class: "field" },
    h("label", { for: id }, labelText), control,
    hint ? h("p", { class: "field-hint", id: hintId }, hint) : null);
}

function number(name, value, { min, max, step, required = true, placeholder } = {}) {
  return h("input", { type: "number", name, value: value === undefined ? "" : String(value), min, max,
    step: step ?? "any", required, placeholder, inputmode: "decimal" });
}

function select(name, options, value) {
  return h("select", { name },
    options.map(([v, text]) => h("option", { value: v, selected: v === value }, text)));
}

function creationForm(ctx) {
  const noiseSelect = select("noise", [
    ["oracle", "Oracle (exact)"], ["stochastic", "Stochastic (β)"],
    ["mistake", "Mistake (flips, ε)"], ["equal", "Equal (ties, δ)"],
    ["myopic", "Myopic (γ)"], ["skip", "Skip (declines)"],
  ], "oracle");
  const noiseValue = number("noise_value", "", { required: false });
  const noiseValueField = field("Noise parameter", noiseValue);
  const criterionSelect = select("criterion", Object.entries(CRITERION_NAMES), "mean");
  const criterionField = field("Judges a cohort by", criterionSelect,
    "The emulated expert ranks a cohort's treatments by this figure.");
  const emulatedFields = h("div", { class: "field-row", hidden: true },
    field("Emulated expert", noiseSelect, "Stochastic: Bradley–Terry answers; myopic: later months " +
      "weigh more; skip: declines when every treatment shown is bad."), noiseValueField, criterionField);
  const modeSelect = select("query_mode", [
    ["pair", "Pairs"], ["ranking", "Ranking of a few"], ["archive", "Whole archive"],
  ], "pair");
  const methodSelect = select("method", [
    ["ppl-ei", "PPL-EI"], ["ppl", "PPL (the paper)"],
    ["ppl-parametric", "PPL-Parametric"], ["es", "Evolution strategy"],
  ], "ppl-ei");
  const rounds = number("rounds", defaultRounds("ppl-ei", false), { min: 1, max: 4000, step: 1 });
  rounds.addEventListener("input", () => { rounds.dataset.edited = "1"; });
  // Keeps the default of the method and the patients in view, unless the user set one.
  const syncRounds = () => {
    if (!rounds.dataset.edited) {
      rounds.value = String(defaultRounds(methodSelect.value, patientsSelect.value === "cohort"));
    }
  };
  methodSelect.addEventListener("change", () => { delete rounds.dataset.edited; syncRounds(); });
  const startSelect = select("start", [
    ["random", "A random policy"], ["reference", "The reference treatment"], ["constant", "A constant dose"],
  ], "random");
  const referenceSelect = select("reference", [
    ["constant", "A constant dose"], ["none", "None"],
  ], "constant");
  const referenceDose = number("reference_dose", 0.5, { min: 0.001, max: 0.999, step: 0.001 });
  const referenceDoseField = field("Reference dose every month", referenceDose, "From 0.001 to 0.999.");
  referenceSelect.addEventListener("change", () => {
    referenceDoseField.hidden = referenceSelect.value !== "constant";
    referenceDose.disabled = referenceDoseField.hidden;
    const fromReference = startSelect.querySelector('option[value="reference"]');
    fromReference.disabled = referenceDoseField.hidden;
    if (fromReference.disabled && startSelect.value === "reference") startSelect.value = "random";
  });
  const startDose = number("start_dose", 0.5, { min: 0.001, max: 0.999, step: 0.001 });
  const startDoseField = field("Dose given every month", startDose, "From 0.001 to 0.999.");
  startDoseField.hidden = true;
  startDose.disabled = true;
  startSelect.addEventListener("change", () => {
    startDoseField.hidden = startSelect.value !== "constant";
    startDose.disabled = startDoseField.hidden;
  });
  const horizon = number("horizon", 12, { min: 1, max: 120, step: 1 });
  const survivalMonth = number("survival_month", 6, { min: 1, max: 12, step: 1 });
  horizon.addEventListener("input", () => {
    // The month must lie within the horizon; the default follows a shorter one.
    const months = Number(horizon.value);
    if (!Number.isInteger(months) || months < 1) return;
    survivalMonth.max = String(months);
    if (Number(survivalMonth.value) > months && !survivalMonth.dataset.edited) survivalMonth.value = String(months);
    else if (!survivalMonth.dataset.edited) survivalMonth.value = String(Math.min(6, months));
  });
  survivalMonth.addEventListener("input", () => { survivalMonth.dataset.edited = "1"; });
  const patientsSelect = select("patients", [
    ["one", "One patient"], ["cohort", "A virtual cohort"],
  ], "one");
  const cohortSize = number("cohort_size", 16, { min: 1, max: 64, step: 1 });
  const cohortField = field("Patients in the cohort", cohortSize,
    "From 1 to 64, with M₀ and W₀ drawn uniformly from 0 to 2 (seeded by the session).");
  cohortField.hidden = true;
  cohortSize.disabled = true;
  const initialFields = [number("tumor0", 1.3, { min: 0, step: 0.1 }), number("toxicity0", 0, { min: 0, step: 0.1 })];
  // One patient scores the same by every criterion; the myopic expert has its own.
  const syncCriterion = () => {
    criterionField.hidden = patientsSelect.value !== "cohort" || noiseSelect.value === "myopic";
    criterionSelect.disabled = criterionField.hidden;
  };
  patientsSelect.addEventListener("change", () => {
    cohortField.hidden = patientsSelect.value !== "cohort";
    cohortSize.disabled = cohortField.hidden;
    // A cohort draws its patients' initial states; the fields would say nothing.
    for (const input of initialFields) input.disabled = !cohortField.hidden;
    syncCriterion();
    syncRounds();
  });
  syncCriterion();
  const rankingSize = number("ranking_size", 4, { min: 2, max: 20, step: 1 });
  const rankingField = field("Policies per ranking", rankingSize, "The new one included.");
  rankingField.hidden = true;

  const syncNoise = () => {
    const param = NOISE_PARAMS[noiseSelect.value];
    noiseValueField.hidden = !param;
    noiseValue.disabled = !param;
    if (param) {
      noiseValueField.querySelector("label").textContent = param.name;
      Object.assign(noiseValue, { min: param.min, step: param.step });
      if (param.max !== undefined) noiseValue.max = param.max; else noiseValue.removeAttribute("max");
      noiseValue.value = String(param.default);
    }
  };
  noiseSelect.addEventListener("change", syncNoise);
  noiseSelect.addEventListener("change", syncCriterion);
  modeSelect.addEventListener("change", () => {
    rankingField.hidden = modeSelect.value !== "ranking";
    rankingSize.disabled = rankingField.hidden;
  });
  rankingSize.disabled = true;
  syncNoise();

  const expertRadios = h("div", { class: "radio-row" },
    [["human", "Me — I answer the queries"], ["emulated", "Emulated — a simulated expert answers"]].map(
      ([value, text]) => h("label", { class: "radio" },
        h("input", { type: "radio", name: "expert", value, checked: value === "human",
          onchange: () => {
            emulatedFields.hidden = value !== "emulated";
            for (const el of emulatedFields.querySelectorAll("input, select")) el.disabled = emulatedFields.hidden;
            if (!emulatedFields.hidden) syncNoise();
          } }), text)));
  for (const el of emulatedFields.querySelectorAll("input, select")) el.disabled = true;

  const submit = h("button", { type: "submit", class: "btn btn-primary" }, "Create session");
  const form = h("form", { class: "card new-session", "aria-labelledby": "new-heading", novalidate: false,
    onsubmit: async (event) => {
      event.preventDefault();
      clearAlerts();
      submit.disabled = true;
      submit.textContent = "Creating…";
      try {
        const session = await api.createSession(body(form));
        showNotice(`Created “${session.name}”.`, { carry: true });
        ctx.navigate(`#/sessions/${encodeURIComponent(session.id)}/query`);
      } catch (error) {
        showError(error, { title: "Could not create the session" });
        submit.disabled = false;
        submit.textContent = "Create session";
      }
    } },
    h("h2", { id: "new-heading" }, "New session"),
    field("Name", h("input", { type: "text", name: "name", required: true, maxlength: 200,
      autocomplete: "off", placeholder: "e.g. Ward 3, patient 12" })),
    h("fieldset", {}, h("legend", {}, "Patient"),
      h("div", { class: "field-row" },
        field("Treat", patientsSelect, "A cohort's treatments are judged over all its patients."),
        cohortField),
      h("div", { class: "field-row" },
        field("Initial tumor size M₀", initialFields[0]),
        field("Initial toxicity W₀", initialFields[1]),
        field("Horizon (months)", horizon))),
    h("fieldset", {}, h("legend", {}, "Learning"),
      h("div", { class: "field-row" },
        field("Method", methodSelect,
          "PPL-EI, recommended, learns what you prefer and shows the treatment most likely to improve on the best; " +
          "the ES learns nothing and shows you every offspring."),
        field("Query mode", modeSelect, "A ranking orders a few treatments at once."),
        rankingField),
      h("div", { class: "field-row" },
        field("Start from", startSelect, "The first treatment shown: the reference is one to improve on."),
        startDoseField)),
    h("fieldset", {}, h("legend", {}, "What the pages show"),
      h("div", { class: "field-row" },
        field("Reference treatment", referenceSelect, "Drawn thin and grey beside every treatment."),
        referenceDoseField,
        field("Survival shown at month", survivalMonth,
          "Within the horizon; at month 12 nearly every treatment shows 0."),
        field("Planned answers", number("planned_answers", 30, { min: 1, max: 1000, step: 1 }),
          "Progress is shown against it."))),
    h("fieldset", {}, h("legend", {}, "Expert"), expertRadios, emulatedFields),
    h("details", { class: "advanced" },
      h("summary", {}, "Advanced settings"),
      h("div", { class: "field-row" },
        field("Seed", number("seed", "", { min: 0, step: 1, required: false, placeholder: "random" }),
          "Same seed and answers, same session."),
        field("Search rounds per new treatment", rounds,
          "Self-training rounds: how long the learner searches, on what it has learned, for the next treatment to show."),
        field("Treatments tried per round", number("offspring", DEFAULT_OFFSPRING, { min: 1, step: 1 }),
          "Offspring per round: simulated, never shown to you."))),
    h("div", { class: "form-actions" }, submit));
  return form;
}

/** The POST /api/sessions body; empty optional fields are left to the server's defaults. */
function body(form) {
  const data = new FormData(form);
  const num = (name) => {
    const raw = data.get(name);
    return raw === null || raw === "" ? undefined : Number(raw);
  };
  const out = {
    name: String(data.get("name") || ""),
    patient: data.get("patients") === "cohort" ? {} : { tumor0: num("tumor0"), toxicity0: num("toxicity0") },
    horizon: num("horizon"),
    method: data.get("method"),
    query_mode: data.get("query_mode"),
  };
  if (out.query_mode === "ranking") out.ranking_size = num("ranking_size");
  if (data.get("patients") === "cohort") out.cohort = { size: num("cohort_size") };
  const seed = num("seed");
  if (seed !== undefined) out.seed = seed;
  if (data.get("expert") === "emulated") {
    const kind = data.get("noise");
    const noise = { kind };
    const param = NOISE_PARAMS[kind];
    if (param && num("noise_value") !== undefined) noise[param.key] = num("noise_value");
    const criterion = data.get("criterion");
    if (criterion && criterion !== "mean") noise.criterion = criterion;
    out.expert = { kind: "emulated", noise };
  } else {
    out.expert = { kind: "human" };
  }
  if (data.get("start") === "constant") out.start = { kind: "constant", dose: num("start_dose") };
  if (data.get("start") === "reference") out.start = { kind: "reference" };
  out.reference = data.get("reference") === "none" ? { kind: "none" }
    : { kind: "constant", dose: num("reference_dose") };
  const month = num("survival_month");
  if (month !== undefined) out.survival_month = month;
  const planned = num("planned_answers");
  if (planned !== undefined) out.planned_answers = planned;
  const settings = {};
  const defaults = { rounds: defaultRounds(out.method, Boolean(out.cohort)), offspring: DEFAULT_OFFSPRING };
  for (const key of ["rounds", "offspring"]) {
    const value = num(key);
    if (value !== undefined && value !== defaults[key]) settings[key] = value;
  }
  if (Object.keys(settings).length) out.settings = settings;
  return out;
}
