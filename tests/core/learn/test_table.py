"""The settings' table: every field of LearnerConfig declared once, validated in one place,
and the service's ranges, the API's schema and the docstring derived from it."""

from dataclasses import fields

import pytest

from prefpolicy.api.ranges import settings_schema
from prefpolicy.core.learn import METHODS, LearnerConfig
from prefpolicy.core.learn.table import plain_text, specs, stored_values
from prefpolicy.service import bounds

TABLE = specs(LearnerConfig)


def test_every_field_is_a_setting_of_the_table_and_in_the_docstring():
    assert list(TABLE) == [f.name for f in fields(LearnerConfig)]
    for name, spec in TABLE.items():
        assert spec.doc.strip(), name
        assert f"\n{name} : " in LearnerConfig.__doc__, name
    default = LearnerConfig()
    assert all(getattr(default, n) == s.default for n, s in TABLE.items())


@pytest.mark.parametrize("name", [n for n, s in TABLE.items() if s.limit is not None])
def test_a_sessions_range_lies_inside_what_the_learner_accepts(name):
    spec = TABLE[name]
    low, high = spec.limit
    integer = spec.kind == "integer"
    edges = [high] + ([] if spec.limit_open_low else [low])
    if spec.limit_open_low:
        edges.append(low + 1e-9)
    for value in edges:
        LearnerConfig(**{name: int(value) if integer else value,
                         **({"method": spec.methods[0]} if spec.methods else {}),
                         **({"cohort": {"size": 2}} if name == "simulate" else {})})
    valid_low, valid_high = spec.valid
    outside = [valid_high + 1] if valid_high is not None else []
    if valid_low is not None:
        outside.append(valid_low if spec.open_low else valid_low - 1)
    for value in outside:
        with pytest.raises(ValueError, match=name):
            LearnerConfig(**{name: int(value) if integer else value})


def test_the_service_and_the_api_take_their_ranges_and_words_from_the_table():
    assert bounds.SETTINGS == {n: s.limit for n, s in TABLE.items() if s.limit is not None}
    props = settings_schema()["properties"]
    for name, spec in TABLE.items():
        if name in ("method", "query_mode", "ranking_size") or spec.kind == "structure":
            continue
        assert props[name]["description"].startswith(plain_text(spec.doc)), name
        if spec.kind == "choice":
            assert props[name]["enum"] == list(spec.choices)
        else:
            assert props[name]["maximum"] == spec.limit[1]


@pytest.mark.parametrize("name", [n for n, s in TABLE.items() if s.needs])
def test_a_setting_only_some_methods_read_is_refused_by_the_others(name):
    spec = TABLE[name]
    value = next(c for c in spec.choices if c != spec.default) if spec.choices else (
        spec.valid[0] + 1 if spec.kind == "integer" else 0.1)
    extra = {"cohort": {"size": 2}} if name == "simulate" else {}
    # What the setting needs besides, in the methods that read it.
    needs = {"recommend": "evidence"} if name == "reliability" else {}
    for method in METHODS:
        if method in spec.methods:
            LearnerConfig(method=method, **{name: value}, **extra, **needs)
        else:
            with pytest.raises(ValueError, match=f"{name}={value} needs"):
                LearnerConfig(method=method, **{name: value}, **extra)


def test_a_config_stored_without_a_later_setting_reads_as_it_computed():
    assert stored_values(LearnerConfig) == {"solver": "liblinear", "solver_revision": 1,
                                            "numerics": "native"}
    stored = LearnerConfig(method="ppl").to_dict()
    for name in stored_values(LearnerConfig):
        del stored[name]
    again = LearnerConfig.from_dict(stored)
    assert (again.solver, again.solver_revision, again.numerics) == ("liblinear", 1, "native")
