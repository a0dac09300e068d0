"""Treatments and utilities in words."""

import numpy as np

from prefpolicy.core.sim.features import BinLayout
from prefpolicy.service.describe import schedule, utility_regions
from prefpolicy.service.outcomes import outcome, progress, stop_advice


def test_a_schedule_in_the_phases_a_clinician_would_name():
    # The schedule: a full-dose phase, then a low one.
    doses = [0.82, 1.0, 1.0, 0.32, 0.35, 0.36, 0.38, 0.39, 0.37, 0.36, 0.35, 0.34, None]
    assert schedule(doses) == ("high dose, about 0.8, in month 0, then full dose in months "
                               "1–2, then low dose, about 0.3–0.4, in months 3–11")
    assert schedule([0.5] * 12) == "moderate dose, about 0.5, in months 0–11"
    assert schedule([0.95] * 3 + [0.02] * 9) == "full dose in months 0–2, then no dose in months 3–11"
    assert schedule([0.1, 0.3, 0.5, 0.7, 0.9]) == (
        "low dose, about 0.1–0.3, in months 0–1, then moderate dose, about 0.5, in month 2, "
        "then high dose, about 0.7, in month 3, then full dose in month 4")


def test_a_schedule_of_many_phases_as_a_trend():
    assert schedule([0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.3, 0.2, 0.1, 0.1, 0.0]) == (
        "about 0.9 in month 0, then tapering to 0.0 by month 11")
    assert schedule([0.9, 0.1, 0.9, 0.1, 0.5, 0.3]) == (
        "about 0.9 in month 0, then varying between 0.1 and 0.9, ending at 0.3 in month 5")


def test_outcome_figures_of_a_trajectory():
    traj = {"tumor": [1.0, 0.5, 0.0, 0.0], "toxicity": [0.0, 1.2, 0.8, 0.4],
            "dose": [0.7, 0.7, 0.2, None], "survival": [1.0, 0.9, 0.8, 0.75]}
    out = outcome(traj, 2)
    assert out["score"] == 1.2 and out["peak_tumor"] == 1.0 and out["tumor_free_month"] == 2
    assert out["survival"] == 0.8 and out["survival_month"] == 2
    assert out["rmst"] == (1.0 + 0.9) / 2 + (0.9 + 0.8) / 2 + (0.8 + 0.75) / 2
    assert outcome(traj, 50)["survival_month"] == 3


def test_progress_since_the_best_last_changed():
    assert progress([0, 0, 0], 30)["answers_since_better"] == 2
    p = progress([0, 0, 3, 3, 3, 3, 3, 3, 3], 8)
    assert p["answers_since_better"] == 6 and p["stale"] and p["done"]


def test_utility_regions_name_the_cells_with_the_largest_weights():
    layout = BinLayout()
    w = np.zeros(layout.n_features)
    w[layout.index(1, 2, 7)] = 2.0
    w[layout.index(0, 0, 3)] = 1.0
    w[layout.index(6, 6, 9)] = -3.0
    regions = utility_regions(w, layout)
    assert [(r["kind"], r["tumor"], r["toxicity"], r["dose"]) for r in regions] == [
        ("rewards", "1–2", "2–3", "0.7–0.8"), ("rewards", "0–1", "0–1", "0.3–0.4"),
        ("penalises", "≥ 6", "≥ 6", "0.9–1")]
    assert regions[0]["text"] == "J_t rewards a dose of 0.7–0.8 while tumor is 1–2 and toxicity 2–3"
    assert utility_regions(np.zeros(layout.n_features), layout) == []
    assert utility_regions(None, layout) == []


def test_the_stop_advice_waits_for_answers_that_agree_on_the_best():
    at_candidate = {"query": {"step": 0}, "improvement_chance": 0.002}
    sure = stop_advice({**at_candidate, "confidence": 0.8})
    assert sure["can_stop"] and sure["text"].startswith("You can stop: the chance that the "
                                                        "next 5 treatments include a better ")
    unsure = stop_advice({**at_candidate, "confidence": 0.41})
    assert not unsure["can_stop"] and unsure["chance"] == sure["chance"]
    assert unsure["text"] == ("The chance that the next 5 treatments include a better one is "
                              "about 1%, but your answers do not yet agree on the best: "
                              "answering on is advised.")
    # A session stored before the recommendation's probability: the chance alone.
    assert stop_advice(at_candidate)["can_stop"]
    assert stop_advice({**at_candidate, "query": {"step": 1}}) is None
