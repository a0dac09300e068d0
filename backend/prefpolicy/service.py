"""The bridge between the store and the core: load a session, call the learner, persist.

An answer is one write transaction: load the session, rebuild the learner
from its latest snapshot, tell it the answer, store answer, snapshot and new
policies.  Nothing is kept in memory between calls, so any server process can
serve any request.  (``auto`` is one such transaction per answer; ``import``
re-runs the whole log before it opens its one transaction, so neither holds
the write lock for long.)

A session is a pure function of its config, its seed and its answer log; the
learner snapshot stored with each answer is a cache of that log, and the
emulated expert's answer at log position k is drawn with
``default_rng([seed, 1, k])`` so that no random state needs storing either.

Errors are :class:`NotFound` (no such session or policy), :class:`Conflict`
(the request does not fit the session's current state) and :class:`Invalid`
(the request itself is wrong); each message names the problem.
"""

from __future__ import annotations

import csv
import io
import math
import secrets
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from datetime import datetime

import numpy as np
from scipy import special

from . import __version__, bounds
from .bounds import OutOfBounds, check_config, check_work
from .core.cancer import CancerTreatment
from .core.experts import expert_spec, make_expert
from .core.config import constant_dose_params
from .core.features import BinLayout
from .core.learner import Learner, LearnerConfig
from .core.policy import dose_map
from .core.preferences import AnswerError, normalize_ranking
from .store import Database, IntegrityError, Repository
from .store.models import LOCAL_USER, utcnow

EXPORT_FORMAT = "prefpolicy-session"
EXPORT_VERSION = 1
TOP_LEVEL_SETTINGS = ("method", "query_mode", "ranking_size", "patient")
DOSE_MAP_POINTS = 29
NO_UTILITY = {
    "es": "the (1+λ)-ES learns no utility: every offspring is shown to the expert",
    "ppl-parametric": "ppl-parametric learns J_t on the 41 policy parameters with a "
                      "Gaussian-kernel RankSVM, so it has no weights over the visitation features",
}


class ServiceError(Exception):
    """A request the service refuses; the message names the problem."""


class NotFound(ServiceError):
    pass


class Conflict(ServiceError):
    pass


class Invalid(ServiceError):
    pass


def new_session_id() -> str:
    return secrets.token_hex(8)


def labels(n: int) -> list[str]:
    """A, B, …, Z, AA, AB, …: neutral names, so that a label reveals nothing of a policy."""
    out = []
    for k in range(n):
        name, k = "", k + 1
        while k:
            k, r = divmod(k - 1, 26)
            name = chr(65 + r) + name
        out.append(name)
    return out


class Service:
    """The operations of the REST API, over one database."""

    def __init__(self, db: Database):
        self.db = db

    # ================================================================ sessions
    def create_session(self, user: str, *, name: str, patient: Mapping, horizon: int,
                       method: str, query_mode: str, ranking_size: int = 4,
                       seed: int | None = None, expert: Mapping | None = None,
                       start: Mapping | None = None, settings: Mapping | None = None) -> dict:
        if "horizon" in patient:
            raise Invalid("patient.horizon: the horizon is the top-level field horizon")
        settings = start_settings(start or {"kind": "random"}, settings or {})
        config = learner_config(method=method, query_mode=query_mode, ranking_size=ranking_size,
                                patient={**patient, "horizon": horizon}, settings=settings)
        expert = check_expert(expert or {"kind": "human"})
        # Drawn here, then stored: the session is reproducible from what is saved.
        seed = secrets.randbelow(2**31) if seed is None else int(seed)
        with learner_errors():
            initial = _record(Learner(config, seed), 0)
        with self.db.write() as repo:
            row = repo.add_session(id=new_session_id(), owner_id=repo.ensure_user(user),
                                   name=name, config=config.to_dict(), expert=expert, seed=seed,
                                   created_at=utcnow())
            return session_view(row, _write(repo, row.id, initial))

    def sessions(self, user: str) -> list[dict]:
        with self.db.read() as repo:
            return [session_view(row, summary) for row, summary in repo.sessions(user)]

    def session(self, user: str, sid: str) -> dict:
        with self.db.read() as repo:
            row = _session(repo, user, sid)
            return session_view(row, _summary_at(repo, row, repo.n_answers(sid)))

    def delete_session(self, user: str, sid: str) -> None:
        with self.db.write() as repo:
            _session(repo, user, sid)
            repo.delete_session(sid)

    # ================================================================ queries
    def query(self, user: str, sid: str) -> dict:
        with self.db.read() as repo:
            row = _session(repo, user, sid)
            return query_view(repo, row, _summary_at(repo, row, repo.n_answers(sid)))

    def answer(self, user: str, sid: str, query_id: int, ranking, source: str = "human") -> dict:
        """Record an answer to the open query and return the next one.

        An answer to an already answered query returns that answer's response
        again when it is the same answer, and is a :class:`Conflict` otherwise.
        """
        try:
            with self.db.write() as repo:
                row = _session(repo, user, sid)
                n = repo.n_answers(sid)
                if query_id != n:
                    return _answered(repo, row, n, query_id, ranking)
                with learner_errors():
                    learner = _learner(repo, row, n)
                    summary = _tell(repo, row, learner, ranking, source=source)
                return query_view(repo, row, summary)
        except IntegrityError:
            # A writer that did not queue on the session's row (every writer
            # here does; see store.repository) stored answer n first: judge ours against it.
            with self.db.read() as repo:
                row = _session(repo, user, sid)
                return _answered(repo, row, repo.n_answers(sid), query_id, ranking)

    def undo(self, user: str, sid: str) -> dict:
        """Drop the last answer; the open query is again the one it answered."""
        with self.db.write() as repo:
            row = _session(repo, user, sid)
            n = repo.n_answers(sid)
            if n == 0:
                raise Conflict(f"session {sid} has no answer to undo")
            repo.delete_answer(sid, n - 1)
            repo.delete_snapshots_after(sid, n - 1)
            repo.delete_policies_after(sid, n - 1)
            return query_view(repo, row, _summary_at(repo, row, n - 1))

    def auto(self, user: str, sid: str, n: int, noise: Mapping | None = None) -> dict:
        """Let an emulated expert answer ``n`` queries; returns the open query after them.

        The expert is ``noise`` if given, else the session's emulated expert,
        else (human sessions) the oracle.  Each answer is its own transaction,
        so that a long run never holds the database's write lock for long;
        should it fail part-way, the answers given so far stay.
        """
        with self.db.read() as repo:
            row = _session(repo, user, sid)
        if noise is not None:
            spec = check_noise(noise)
        elif row.expert["kind"] == "emulated":
            spec = dict(row.expert["noise"])
        else:
            spec = {"kind": "oracle"}
        try:
            check_work(LearnerConfig.from_dict(row.config), n, "n")
        except OutOfBounds as exc:
            raise Invalid(f"{exc.field}: {exc}") from exc
        for _ in range(n):
            with self.db.write() as repo, learner_errors():
                # Reloaded every time: another client may have answered or undone in between.
                row = _session(repo, user, sid)
                learner = _learner(repo, row, repo.n_answers(sid))
                _tell(repo, row, learner, emulated_answer(spec, row.seed, learner),
                      source="auto", expert=spec)
        with self.db.read() as repo:
            row = _session(repo, user, sid)
            return query_view(repo, row, _summary_at(repo, row, repo.n_answers(sid)))

    # ================================================================ reading
    def history(self, user: str, sid: str) -> dict:
        with self.db.read() as repo:
            row = _session(repo, user, sid)
            answers = repo.answers(sid)
            summaries = repo.summaries(sid)
            emulated = row.expert["kind"] == "emulated"
            scores = repo.scores(sid) if emulated else {}
            entries = []
            for a in answers:
                before, after = summaries[a.seq], summaries[a.seq + 1]
                entries.append({
                    "seq": a.seq, "query_id": a.query_id, "kind": before["query"]["kind"],
                    "step": before["query"]["step"],
                    "shown": shown_view(a.shown, before["best"]), "ranking": a.ranking,
                    "source": a.source, "expert": a.expert, "answered_at": a.created_at,
                    "sigma": after["sigma"], "alpha": after["alpha"],
                    "n_calls": after["n_calls"], "n_comparisons": after["n_comparisons"],
                    "best": after["best"], "conflicts": after["conflicts"],
                    "best_score": scores[after["best"]] if emulated else None,
                })
            return {"session_id": sid, "emulated": emulated, "open_query_id": len(answers),
                    "entries": entries}

    def policy(self, user: str, sid: str, pid: int) -> dict:
        with self.db.read() as repo:
            _session(repo, user, sid)
            policy = repo.policy(sid, pid)
            if policy is None:
                raise NotFound(f"session {sid} has no policy {pid} "
                               f"(policies 0 … {repo.n_policies(sid) - 1})")
            return policy_view(policy)

    def best(self, user: str, sid: str) -> dict:
        """The recommended policy, its treatment, and its dose over a (tumor, toxicity) grid."""
        with self.db.read() as repo:
            row = _session(repo, user, sid)
            summary = _summary_at(repo, row, repo.n_answers(sid))
            policy = repo.policy(sid, summary["best"])
        layout = BinLayout(**row.config["bins"])
        tumor = np.linspace(0.0, layout.tumor_width * layout.tumor_bins, DOSE_MAP_POINTS)
        toxicity = np.linspace(0.0, layout.toxicity_width * layout.toxicity_bins,
                               DOSE_MAP_POINTS)
        doses = dose_map(np.asarray(policy.params, dtype=float), tumor, toxicity)
        return {**policy_view(policy), "n_answers": summary["n_answers"],
                "dose_map": {"tumor": tumor.tolist(), "toxicity": toxicity.tolist(),
                             "dose": doses.tolist()}}

    def utility(self, user: str, sid: str) -> dict:
        with self.db.read() as repo:
            row = _session(repo, user, sid)
            n = repo.n_answers(sid)
            snapshot = repo.snapshot(sid, n)
            weights = snapshot.utility if snapshot is not None else \
                _learner(repo, row, n).utility_weights()
        method = row.config["method"]
        if method not in ("ppl", "ppl-ei"):
            return {"method": method, "n_answers": n, "weights": None, "layout": None,
                    "reason": NO_UTILITY[method]}
        weights = np.asarray(weights, dtype=float).tolist()
        return {"method": method, "n_answers": n, "weights": weights,
                "layout": BinLayout(**row.config["bins"]).to_dict(), "reason": None}

    def health(self) -> dict:
        with self.db.read() as repo:
            repo.ping()
        return {"status": "ok", "version": __version__, "database": self.db.engine.dialect.name}

    # ================================================================ replay, export, import
    def replay(self, user: str, sid: str) -> dict:
        """Re-run the log from config and seed; compare every query with what was stored."""
        with self.db.read() as repo:
            row = _session(repo, user, sid)
            answers = repo.answers(sid)
            stored = {pid: p.params for pid, p in repo.policies(sid).items()}
            open_query = _summary_at(repo, row, len(answers))["query"]["policies"]
        shown = [a.shown for a in answers] + [open_query]
        divergence = rerun(LearnerConfig.from_dict(row.config), row.seed,
                           [_logged(a) for a in answers], shown, stored.get)
        return {"identical": divergence is None, "n_answers": len(answers),
                "divergence": divergence}

    def export(self, user: str, sid: str) -> dict:
        with self.db.read() as repo:
            row = _session(repo, user, sid)
            answers = repo.answers(sid)
            summaries = repo.summaries(sid)
            utilities = repo.utilities(sid)
            policies = repo.policies(sid)
        queries = [{"id": k, **{key: summaries[k]["query"][key]
                                for key in ("kind", "step", "candidate", "policies")}}
                   for k in range(len(answers) + 1)]
        return {
            "format": EXPORT_FORMAT, "version": EXPORT_VERSION, "exported_at": utcnow(),
            "session": {"id": row.id, "name": row.name, "created_at": row.created_at,
                        "seed": row.seed, "config": row.config, "expert": row.expert},
            "policies": [policy_view(p) for p in policies.values()],
            "queries": queries,
            "answers": [{
                "seq": a.seq, "query_id": a.query_id, "ranking": a.ranking,
                "source": a.source, "expert": a.expert, "answered_at": a.created_at,
                **{key: summaries[a.seq + 1][key]
                   for key in ("sigma", "alpha", "best", "n_calls", "n_comparisons")},
                "utility": utilities[a.seq + 1],
            } for a in answers],
        }

    def export_csv(self, user: str, sid: str) -> str:
        """One row per comparison pair an answer states (tied pairs in their given order)."""
        with self.db.read() as repo:
            _session(repo, user, sid)
            answers = repo.answers(sid)
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(["seq", "query_id", "better_id", "worse_id", "tie", "answered_at"])
        for a in answers:
            when = a.created_at.isoformat()
            for i, level in enumerate(a.ranking):
                for j, a_id in enumerate(level):
                    for b_id in level[j + 1:]:
                        writer.writerow([a.seq, a.query_id, a_id, b_id, 1, when])
                    for lower in a.ranking[i + 1:]:
                        for b_id in lower:
                            writer.writerow([a.seq, a.query_id, a_id, b_id, 0, when])
        return out.getvalue()

    def import_session(self, user: str, data: Mapping) -> dict:
        """Rebuild a session from :meth:`export` output, checking that its log reproduces it."""
        if data.get("format") != EXPORT_FORMAT or data.get("version") != EXPORT_VERSION:
            raise Invalid(f"not a {EXPORT_FORMAT} export of version {EXPORT_VERSION}")
        meta = data["session"]
        answers, queries = data["answers"], data["queries"]
        try:
            config = check_config(LearnerConfig.from_dict(meta["config"])).resolved()
            # The re-run is bounded before it starts: one request, one proposal per answer.
            check_work(config, len(answers) + 1, "answers")
        except OutOfBounds as exc:
            raise Invalid(f"session.config.{exc.field} {exc}" if exc.field != "answers" else
                          f"answers: {len(answers)} answers to re-run {exc}") from exc
        except (TypeError, ValueError) as exc:
            raise Invalid(f"session.config: {exc}") from exc
        try:
            expert = check_expert(meta["expert"])
        except Invalid as exc:
            raise Invalid(f"session.{exc}") from exc
        seed = int(meta["seed"])
        for k, a in enumerate(answers):
            if a["seq"] != k or a["query_id"] != k:
                raise Invalid(f"answers[{k}] has seq {a['seq']} and query_id {a['query_id']}; "
                              f"the log must be numbered 0, 1, … in order")
        if len(queries) != len(answers) + 1:
            raise Invalid(f"the export has {len(answers)} answers, so it needs "
                          f"{len(answers) + 1} queries (the last one open), not {len(queries)}")
        for k, a in enumerate(answers):
            if a.get("expert") is not None:
                try:
                    check_noise(a["expert"])
                except Invalid as exc:
                    raise Invalid(f"answers[{k}].{exc}") from exc
        exported = {p["id"]: p["params"] for p in data["policies"]}
        # The whole log is re-run before the database is touched, so that the
        # write lock is held only to store the result.
        with learner_errors():
            learner = Learner(config, seed)
            steps = [(None, _record(learner, 0))]

            def tell(_k: int, learner_now: Learner, answer: Mapping) -> None:
                steps.append(_step(learner_now, answer["ranking"], source=answer["source"],
                                   expert=answer.get("expert"),
                                   created_at=answer["answered_at"]))

            divergence = rerun(config, seed, answers, [q["policies"] for q in queries],
                               exported.get, learner=learner, on_answer=tell)
        if divergence is not None:
            raise Invalid(f"the export does not reproduce at query {divergence['seq']}: "
                          f"{divergence['what']}")
        with self.db.write() as repo:
            row = repo.add_session(id=new_session_id(), owner_id=repo.ensure_user(user),
                                   name=meta["name"], config=config.to_dict(), expert=expert,
                                   seed=seed, created_at=utcnow())
            for answer, record in steps:
                summary = _write(repo, row.id, record, answer)
            return session_view(row, summary)


# ==================================================================== validation
def learner_config(*, method: str, query_mode: str, ranking_size: int, patient: Mapping,
                   settings: Mapping) -> LearnerConfig:
    """The learner's config from the session body, with ``settings`` as advanced overrides."""
    clash = [key for key in TOP_LEVEL_SETTINGS if key in settings]
    if clash:
        raise Invalid(f"settings.{clash[0]} is set by the top-level field, not in settings")
    try:
        config = LearnerConfig.from_dict({**settings, "method": method, "query_mode": query_mode,
                                          "ranking_size": ranking_size, "patient": dict(patient)})
    except (TypeError, ValueError) as exc:
        raise Invalid(_named(str(exc))) from exc
    return check_settings(config)


def _named(message: str) -> str:
    """The core's message ("sigma0 must be …") with the field's place in the request."""
    name, _, rest = message.partition(" ")
    field = name.split("[")[0]
    if field in bounds.PATIENT:
        return f"{_request_field('patient.' + name)} {rest}"
    if field in bounds.SETTINGS or field in ("initial_params", "centre"):
        return f"{_request_field(name)} {rest}"
    return message


def _request_field(field: str) -> str:
    """Where a config field is set in a creation request."""
    if field == "patient.horizon":
        return "horizon"
    if field.startswith("patient.") or field == "ranking_size":
        return field
    return f"settings.{field}"


@contextmanager
def learner_errors() -> Iterator[None]:
    """Turn an arithmetic failure of the learner into a refusal (422) that names it.

    Every write runs in a transaction that an exception rolls back, so the
    session is left as it was.  An answer that does not fit its query is a
    refusal of its own, raised as it is.
    """
    try:
        yield
    except (ServiceError, AnswerError):
        raise
    except (ArithmeticError, ValueError, RuntimeWarning, np.linalg.LinAlgError) as exc:
        raise Invalid(f"the learner cannot go on with these settings: "
                      f"{type(exc).__name__}: {exc}") from exc


def start_settings(start: Mapping, settings: Mapping) -> dict:
    """``settings`` with the first policy that ``start`` asks for."""
    kind = start.get("kind")
    if kind == "random":
        return dict(settings)
    if kind != "constant":
        raise Invalid(f"start.kind must be random or constant, got {kind!r}")
    if settings.get("initial_params") is not None:
        raise Invalid("settings.initial_params and a constant start both give the first policy; "
                      "send one of them")
    try:
        theta = constant_dose_params(start.get("dose", 0.5))
    except ValueError as exc:
        raise Invalid(f"start.dose: {exc}") from exc
    return {**settings, "initial_params": theta.tolist()}


def start_view(config: Mapping) -> dict:
    """How the first policy was chosen, read back from the config."""
    theta = config.get("initial_params")
    if theta is None:
        return {"kind": "random"}
    if not any(theta[:-1]):
        return {"kind": "constant", "dose": round(float(special.expit(theta[-1])), 12)}
    return {"kind": "given"}


def check_settings(config: LearnerConfig) -> LearnerConfig:
    """``config`` with its method defaults written out, if every number is in its range."""
    try:
        check_config(config)
    except OutOfBounds as exc:
        raise Invalid(f"{_request_field(exc.field)} {exc}") from exc
    return config.resolved()


def check_noise(noise: Mapping) -> dict:
    """An emulated expert spec core accepts, e.g. ``{"kind": "mistake", "epsilon": 0.1}``."""
    if not isinstance(noise, Mapping):
        raise Invalid(f"expert noise must be an object such as {{\"kind\": \"oracle\"}}, "
                      f"got {noise!r}")
    spec = {k: v for k, v in noise.items() if v is not None}
    try:
        spec = expert_spec(spec)
        make_expert(dict(spec), np.random.default_rng(0))
    except (TypeError, ValueError) as exc:
        raise Invalid(f"expert noise: {exc}") from exc
    return spec


def check_expert(expert: Mapping) -> dict:
    if not isinstance(expert, Mapping):
        raise Invalid(f"expert must be an object such as {{\"kind\": \"human\"}}, "
                      f"got {expert!r}")
    kind = expert.get("kind")
    if kind == "human":
        return {"kind": "human"}
    if kind == "emulated":
        return {"kind": "emulated", "noise": check_noise(expert.get("noise") or {"kind": "oracle"})}
    raise Invalid(f"expert kind must be human or emulated, got {kind!r}")


def emulated_answer(spec: Mapping, seed: int, learner: Learner):
    """The emulated expert's answer to the open query: a pure function of the session."""
    position = len(learner.answers)
    return make_expert(dict(spec), np.random.default_rng([seed, 1, position])).answer(learner.ask())


# ==================================================================== re-running a log
def rerun(config: LearnerConfig, seed: int, answers: Sequence[Mapping],
          shown: Sequence[Sequence[int]], stored_params: Callable[[int], list | None], *,
          learner: Learner | None = None,
          on_answer: Callable[[int, Learner, Mapping], None] | None = None) -> dict | None:
    """Tell ``answers`` to a new learner; return the first divergence from what was stored.

    At every position k the learner's query must show ``shown[k]``, each policy
    with exactly (bit for bit) ``stored_params(pid)``; an automatic answer must
    be what its emulated expert answers again.  ``on_answer`` (if given) tells
    the answer itself, else it is told here.
    """
    learner = learner or Learner(config, seed)
    checked: set[int] = set()
    for k in range(len(answers) + 1):
        query = learner.ask()
        got = [int(p) for p in query.policies]
        if k < len(shown) and got != [int(p) for p in shown[k]]:
            return _divergence(k, "shown policies", shown[k], got)
        for pid in got:
            if pid in checked:
                continue
            stored = stored_params(pid)
            params = learner.params(pid)
            if stored is None:
                return _divergence(k, f"policy {pid} is not stored", None, params.tolist())
            stored = np.asarray(stored, dtype=float)
            if stored.shape != params.shape or stored.tobytes() != params.tobytes():
                return _divergence(k, f"parameters of policy {pid}", stored.tolist(),
                                   params.tolist())
            checked.add(pid)
        if k == len(answers):
            return None
        answer = answers[k]
        if answer.get("source") == "auto" and answer.get("expert"):
            again = [list(level) for level in emulated_answer(answer["expert"], seed, learner)]
            if again != [list(level) for level in answer["ranking"]]:
                return _divergence(k, "the emulated expert's answer", answer["ranking"], again)
        try:
            if on_answer is not None:
                on_answer(k, learner, answer)
            else:
                learner.tell(answer["ranking"])
        except (AnswerError, Invalid) as exc:
            return _divergence(k, f"the answer no longer fits its query: {exc}",
                               answer["ranking"], None)
    return None


def _divergence(seq: int, what: str, expected, got) -> dict:
    return {"seq": seq, "query_id": seq, "what": what, "expected": expected, "got": got}


def _logged(answer) -> dict:
    return {"ranking": answer.ranking, "source": answer.source, "expert": answer.expert}


# ==================================================================== persistence steps
def _session(repo: Repository, user: str, sid: str):
    # An id no session can have (too long, a NUL) is no session, not a database error.
    row = repo.session(user, sid) if len(sid) <= 32 and "\x00" not in sid else None
    if row is None:
        raise NotFound(f"no session {sid!r}")
    return row


def _learner(repo: Repository, row, n: int) -> Learner:
    """The learner after ``n`` answers: the latest snapshot, plus any answers it lacks."""
    snapshot = repo.latest_snapshot(row.id, at_most=n)
    if snapshot is None:
        learner, start = Learner(LearnerConfig.from_dict(row.config), row.seed), 0
    else:
        learner, start = Learner.from_state(snapshot.state), snapshot.seq
    for answer in repo.answers(row.id)[start:n] if start < n else ():
        learner.tell(answer.ranking)
    return learner


def summarize(learner: Learner) -> dict:
    query = learner.ask()
    return {
        "query": {"id": query.index, "kind": query.kind, "step": query.step,
                  "candidate": int(query.candidate), "policies": [int(p) for p in query.policies]},
        "n_answers": len(learner.answers), "n_calls": learner.n_calls,
        "n_comparisons": learner.n_comparisons, "best": int(learner.best),
        "sigma": float(learner.sigma), "alpha": float(learner.alpha),
        "conflicts": [[int(p) for p in group] for group in learner.conflicts],
    }


def _summary_at(repo: Repository, row, seq: int) -> dict:
    summary = repo.summary(row.id, seq)
    return summary if summary is not None else summarize(_learner(repo, row, seq))


def _record(learner: Learner, first_pid: int) -> dict:
    """What to store of the learner after its latest answer, and the policies it proposed since."""
    summary = summarize(learner)
    weights = learner.utility_weights()
    return {"summary": summary, "state": learner.state_dict(),
            "utility": None if weights is None else weights.tolist(),
            "policies": [_policy_row(learner, pid, summary["n_answers"])
                         for pid in range(first_pid, summary["query"]["candidate"] + 1)]}


def _step(learner: Learner, ranking, *, source: str, expert: Mapping | None = None,
          created_at: datetime | None = None) -> tuple[dict, dict]:
    """Tell the learner an answer: the answer's log row and the record of the learner after it."""
    query = learner.ask()
    try:
        learner.tell(ranking)
    except AnswerError as exc:
        raise Invalid(f"ranking: {exc}") from exc
    answer = {"seq": query.index, "query_id": query.index,
              "shown": [int(p) for p in query.policies],
              "ranking": [list(level) for level in learner.answers[-1]], "source": source,
              "expert": None if expert is None else dict(expert),
              "created_at": created_at or utcnow()}
    return answer, _record(learner, int(query.candidate) + 1)


def _write(repo: Repository, sid: str, record: dict, answer: dict | None = None) -> dict:
    _check_finite(record["policies"])
    if answer is not None:
        repo.add_answer(session_id=sid, **answer)
    repo.add_policies(sid, record["policies"])
    repo.add_snapshot(sid, record["summary"]["n_answers"], state=record["state"],
                      summary=record["summary"], utility=record["utility"])
    return record["summary"]


def _check_finite(policies: Sequence[Mapping]) -> None:
    """Refuse a patient whose model leaves the floating-point range under some policy."""
    for policy in policies:
        traj = policy["trajectory"]
        values = [policy["score"], *traj["tumor"], *traj["toxicity"], *traj["survival"]]
        if not all(math.isfinite(v) for v in values):
            raise Invalid(f"the patient's model diverges under policy {policy['pid']}: "
                          "tumor, toxicity or survival leave the range of numbers within the "
                          "horizon; choose smaller model parameters, initial state or horizon")


def _tell(repo: Repository, row, learner: Learner, ranking, **how) -> dict:
    answer, record = _step(learner, ranking, **how)
    return _write(repo, row.id, record, answer)


def _policy_row(learner: Learner, pid: int, first_seq: int) -> dict:
    trajectory = learner.trajectory(pid)
    return {"pid": pid, "first_seq": first_seq, "params": learner.params(pid).tolist(),
            "trajectory": trajectory.to_dict(), "score": float(trajectory.score())}


def _answered(repo: Repository, row, n: int, query_id: int, ranking) -> dict:
    """The response to an answer for a query other than the open one."""
    if query_id > n:
        raise Conflict(f"query {query_id} is not open; the open query is {n}")
    stored = repo.answer(row.id, query_id)
    try:
        given = [list(level) for level in normalize_ranking(ranking, stored.shown)]
    except AnswerError:
        given = None
    if given != stored.ranking:
        raise Conflict(f"query {query_id} was already answered with {stored.ranking}; "
                       f"the open query is {n}")
    return query_view(repo, row, _summary_at(repo, row, query_id + 1))


# ==================================================================== views
def session_view(row, summary: Mapping) -> dict:
    config = row.config
    env = CancerTreatment(**config["patient"])
    # The initial state always, the model's parameters where the session changed them.
    patient = {"tumor0": env.tumor0, "toxicity0": env.toxicity0,
               **{k: v for k, v in config["patient"].items() if k != "horizon"}}
    return {
        "id": row.id, "name": row.name, "created_at": row.created_at, "seed": row.seed,
        "method": config["method"], "query_mode": config["query_mode"],
        "ranking_size": config["ranking_size"],
        "patient": patient, "horizon": env.horizon, "expert": row.expert,
        "start": start_view(config), "config": config,
        "n_answers": summary["n_answers"], "n_calls": summary["n_calls"],
        "n_comparisons": summary["n_comparisons"], "best": summary["best"],
        "open_query_id": summary["query"]["id"],
    }


def shown_view(pids: Sequence[int], best: int) -> list[dict]:
    roles = ["candidate" if k == 0 else "best" if pid == best else "archive"
             for k, pid in enumerate(pids)]
    return [{"id": pid, "label": label, "role": role}
            for pid, label, role in zip(pids, labels(len(pids)), roles)]


def query_view(repo: Repository, row, summary: Mapping) -> dict:
    """The open query as shown: trajectories come from the store, as first demonstrated."""
    query = summary["query"]
    stored = repo.policies(row.id, query["policies"])
    return {
        "session_id": row.id, "id": query["id"], "kind": query["kind"], "step": query["step"],
        "candidate": query["candidate"], "best": summary["best"],
        "n_answers": summary["n_answers"], "n_calls": summary["n_calls"],
        "n_comparisons": summary["n_comparisons"], "conflicts": summary["conflicts"],
        "policies": [{**shown, "trajectory": stored[shown["id"]].trajectory}
                     for shown in shown_view(query["policies"], summary["best"])],
    }


def policy_view(policy) -> dict:
    return {"id": policy.pid, "first_query": policy.first_seq, "params": policy.params,
            "trajectory": policy.trajectory, "score": policy.score}


__all__ = ["Conflict", "Invalid", "LOCAL_USER", "NotFound", "Service", "ServiceError"]
