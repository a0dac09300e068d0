// Readable names of the API's settings, shared by the views.

export const METHOD_NAMES = { "ppl-ei": "PPL-EI", ppl: "PPL", "ppl-parametric": "PPL-Parametric", es: "Evolution strategy" };
export const MODE_NAMES = { pair: "pairs", ranking: "ranking", archive: "whole archive" };
export const NOISE_PARAMS = {
  stochastic: { key: "beta", symbol: "β", name: "Rationality β", default: 10, min: 0, step: 0.5 },
  mistake: { key: "epsilon", symbol: "ε", name: "Mistake probability ε", default: 0.1, min: 0, max: 1, step: 0.01 },
  equal: { key: "delta", symbol: "δ", name: "Tie threshold δ", default: 0.1, min: 0, step: 0.01 },
  myopic: { key: "gamma", symbol: "γ", name: "Weight per month from the end γ", default: 0.9, min: 0.01, max: 1, step: 0.01 },
  skip: { key: "threshold", symbol: "τ", name: "Declines when all score above", default: 3, min: 0, step: 0.1 },
};

export const CRITERION_NAMES = {
  mean: "mean peak", worst: "worst patient's peak", cvar20: "worst fifth's mean peak",
};

export function expertName(expert) {
  if (!expert || expert.kind === "human") return "human expert";
  return `emulated ${noiseName(expert.noise)}`;
}

export function noiseName(noise) {
  const spec = noise || { kind: "oracle" };
  const param = NOISE_PARAMS[spec.kind];
  const value = param ? spec[param.key] : undefined;
  const judged = spec.criterion && spec.criterion !== "mean" ? `, judging by the ${CRITERION_NAMES[spec.criterion]}` : "";
  return `${spec.kind}${value !== undefined && value !== null ? ` (${param.symbol} = ${value})` : ""}${judged}`;
}

export function startName(start) {
  if (!start || start.kind === "random") return "random start";
  if (start.kind === "constant") return `start: constant dose ${start.dose}`;
  return "start: given policy";
}

export function describeSession(session) {
  const mode = MODE_NAMES[session.query_mode] || session.query_mode;
  return [
    METHOD_NAMES[session.method] || session.method,
    session.query_mode === "ranking" ? `${mode} of ${session.ranking_size}` : mode,
    expertName(session.expert),
    session.cohort ? `cohort of ${session.cohort.size} patients`
      : `M₀ = ${session.patient.tumor0}, W₀ = ${session.patient.toxicity0}`,
    `${session.horizon} months`,
    startName(session.start),
    `seed ${session.seed}`,
  ];
}
