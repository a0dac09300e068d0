"""Property-based tests of every input a session takes: generated settings, patients and
tampered import documents, extreme floats, huge integers and wrong nested types.

The properties: never a 500; a refused request changes nothing; an accepted session
can be answered 10 times, by the oracle and by a random legal ranking, without a 500;
and an accepted request is within the bound on the work of one request (the work is
counted — policy-months simulated — not timed).
"""

from __future__ import annotations

import copy
import random
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from factories import make_client, oracle_ranking
from prefpolicy.core.learn.learner import LearnerConfig
from prefpolicy.service import bounds

EXAMPLES = 30
_client = make_client(Path(tempfile.mkdtemp(prefix="prefpolicy-props-")))

# Values of every kind a JSON body can hold, the extremes included.
floats = st.one_of(st.floats(allow_nan=False, allow_infinity=False),
                   st.sampled_from([0.0, -0.0, 5e-324, 1e-300, 1e300, 1.7976931348623157e308,
                                    -1e308, 0.25, 1.0, 1.5, 3.0, 100.0]))
integers = st.one_of(st.integers(-3, 12), st.sampled_from([0, 2**31, 2**63, 10**30, -10**30]))
scalars = st.one_of(floats, integers, st.booleans(), st.none(), st.text(max_size=5))
anything = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=4), inner, max_size=3)),
    max_leaves=6)


def inside(low, high, integer=False):
    """Values inside a range, its edges included (small budgets, to keep answering quick)."""
    if integer:
        return st.integers(low, min(high, 6))
    return st.one_of(st.sampled_from([low, high]), st.floats(low, high))


SETTINGS_INSIDE = {name: inside(low, high, name in ("rounds", "offspring", "ranking_size"))
                   for name, (low, high) in bounds.SETTINGS.items()}
SETTINGS_INSIDE["increase"] = st.floats(1.0, 10.0, exclude_min=True)
BINS_INSIDE = {name: inside(low, min(high, 12) if name.endswith("bins") else high,
                            name.endswith("bins")) for name, (low, high) in bounds.BINS.items()}
PATIENT_INSIDE = {name: inside(low, high) for name, (low, high) in bounds.PATIENT.items()
                  if name != "horizon"}


@st.composite
def bodies(draw):
    """A creation body inside every range, then, half the time, one field set to anything."""
    settings_ = draw(st.fixed_dictionaries(
        {"rounds": SETTINGS_INSIDE["rounds"], "offspring": SETTINGS_INSIDE["offspring"]},
        optional={k: v for k, v in SETTINGS_INSIDE.items()
                  if k not in ("rounds", "offspring", "ranking_size")}))
    if draw(st.booleans()):
        settings_["bins"] = draw(st.fixed_dictionaries({}, optional=BINS_INSIDE))
    if draw(st.booleans()):
        settings_["initial_params"] = draw(st.lists(inside(-1e3, 1e3), min_size=41,
                                                    max_size=41))
    body = {"name": "property", "settings": settings_,
            "patient": draw(st.fixed_dictionaries({}, optional=PATIENT_INSIDE)),
            "horizon": draw(st.integers(1, 120)),
            "method": draw(st.sampled_from(["ppl-ei", "ppl", "ppl-parametric", "es"])),
            "query_mode": draw(st.sampled_from(["pair", "ranking", "archive"])),
            "ranking_size": draw(st.integers(2, 6)),
            "start": draw(st.one_of(st.just({"kind": "random"}), st.fixed_dictionaries(
                {"kind": st.just("constant"), "dose": inside(*bounds.DOSE)})))}
    if draw(st.booleans()):  # tamper with one field, at any depth
        where = draw(st.sampled_from(["settings", "patient", "bins", "top", "start"]))
        value = draw(st.one_of(floats, integers, anything))
        if where == "top":
            body[draw(st.sampled_from(["horizon", "ranking_size", "method"]))] = value
        elif where == "bins" and "bins" in settings_:
            settings_["bins"][draw(st.sampled_from(sorted(bounds.BINS)))] = value
        elif where == "start":
            body["start"] = {"kind": "constant", "dose": value}
        elif where == "patient":
            body["patient"][draw(st.sampled_from(sorted(bounds.PATIENT)))] = value
        else:
            settings_[draw(st.sampled_from(sorted(bounds.SETTINGS) + ["initial_params"]))] = value
    return body


CHECK = settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def n_sessions() -> int:
    return len(_client.get("/api/sessions").json())


def random_ranking(query, rng):
    ids = [p["id"] for p in query["policies"]]
    rng.shuffle(ids)
    levels, k = [], 0
    while k < len(ids):
        size = rng.randint(1, len(ids) - k)
        levels.append(ids[k:k + size])
        k += size
    return levels


def answer_ten_times(sid, rng):
    for k in range(10):
        query = _client.get(f"/api/sessions/{sid}/query").json()
        ranking = oracle_ranking(query) if k % 2 == 0 else random_ranking(query, rng)
        response = _client.post(f"/api/sessions/{sid}/answers",
                                json={"query_id": query["id"], "ranking": ranking})
        assert response.status_code in (200, 422), response.text


def within_work_bound(config: dict) -> bool:
    return bounds.proposal_ns(LearnerConfig.from_dict(config)) <= bounds.MAX_REQUEST_NS


@CHECK
@given(body=bodies(), seed=st.integers(0, 2**16))
def test_generated_sessions_are_refused_cleanly_or_answerable(body, seed):
    before = n_sessions()
    response = _client.post("/api/sessions", json={**body, "seed": seed},
                            headers={"Content-Type": "application/json"})
    assert response.status_code in (201, 422), response.text
    if response.status_code == 422:
        assert response.json()["detail"]  # a message naming the problem
        assert n_sessions() == before
        return
    created = response.json()
    assert within_work_bound(created["config"])
    answer_ten_times(created["id"], random.Random(seed))
    assert _client.get(f"/api/sessions/{created['id']}/replay").json()["identical"]


def _export():
    body = {"name": "to tamper", "seed": 3, "query_mode": "ranking",
            "settings": {"rounds": 3, "offspring": 4}}
    sid = _client.post("/api/sessions", json=body).json()["id"]
    _client.post(f"/api/sessions/{sid}/auto", json={"n": 3})
    return _client.get(f"/api/sessions/{sid}/export").json()


EXPORT = _export()


def _paths(value, prefix=()):
    """Every path into a JSON document, leaves and containers alike."""
    yield prefix
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _paths(item, prefix + (key,))
    elif isinstance(value, list):
        for k, item in enumerate(value[:3]):
            yield from _paths(item, prefix + (k,))


PATHS = [p for p in _paths(EXPORT) if p]


@CHECK
@given(path=st.sampled_from(PATHS), value=anything)
def test_an_export_tampered_one_field_at_a_time_never_breaks_the_server(path, value):
    doc = copy.deepcopy(EXPORT)
    target = doc
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    before = n_sessions()
    response = _client.post("/api/sessions/import", json=doc)
    assert response.status_code in (201, 422), response.text
    if response.status_code == 422:
        assert n_sessions() == before
    else:
        assert within_work_bound(response.json()["config"])
