"""How a panel's members agree: with the rest of the panel, with each other, the splits
and who is flagged."""

import numpy as np
import pytest

from prefpolicy.core.model import evidence
from prefpolicy.core.model.agreement import krippendorff_alpha, panel_agreement


def test_krippendorffs_alpha_of_known_cases():
    assert krippendorff_alpha([[0, 0], [1, 1]]) == 1.0
    # Two coders, one unit of three split: 1 − (n − 1)·D / (2·n0·n1) = 1 − 5·2 / 18.
    assert krippendorff_alpha([[0, 0], [1, 1], [0, 1]]) == pytest.approx(1 - 10 / 18)
    # Always disagreeing: below chance.
    assert krippendorff_alpha([[0, 1], [1, 0], [0, 1]]) < 0
    assert krippendorff_alpha([[0], [1]]) is None  # nothing pairable
    assert krippendorff_alpha([[1, 1], [1, 1]]) is None  # one value: no chance to beat


def _panel():
    # Five policies in a line, 0 best; "a" and "b" state it, "c" states it upside down.
    features = np.eye(5)
    answers, experts = [], []
    for i in range(5):
        for j in range(i + 1, 5):
            for name in ("a", "b"):
                answers.append(((i,), (j,)))
                experts.append(name)
            answers.append(((j,), (i,)))
            experts.append("c")
    return evidence.assess(features, answers, 3.0, seed=0, experts=experts,
                           reliability="estimated")


def test_a_member_whose_answers_run_against_the_panels_is_flagged_with_the_evidence():
    found = panel_agreement(_panel())
    by = {m.expert: m for m in found.members}
    assert by["a"].agreement > 0.5 and by["b"].agreement > 0.5 > by["c"].agreement
    assert by["c"].flagged and not by["a"].flagged and not by["b"].flagged
    assert by["c"].contradicted == by["c"].comparisons == 10
    # Every answer of "c" the others contradict: their rate of mistakes is read as the
    # most a lapse may be, and its interval lies above a coin's.
    assert by["c"].lapse == evidence.MAX_LAPSE and 0.5 < by["c"].lapse_low < by["c"].lapse_high
    assert by["a"].lapse_high < by["c"].lapse_low
    # Every pair was compared by all three, and "c" said the other thing each time.
    assert found.units == 10 and len(found.splits) == 10
    split = found.splits[0]
    assert (split.first, split.second) == (0, 1)
    assert split.for_first == ("a", "b") and split.for_second == ("c",)
    assert found.alpha is not None and found.alpha < 0.2


def test_members_who_agree_have_a_high_alpha_and_no_split():
    features = np.eye(4)
    order = [2, 0, 3, 1]  # best first: a pair's better is now the lower id, now the higher
    answers = [((order[i],), (order[j],)) for i in range(4) for j in range(i + 1, 4)] * 2
    experts = ["a"] * 6 + ["b"] * 6
    found = panel_agreement(evidence.assess(features, answers, 3.0, seed=0, experts=experts,
                                            reliability="estimated"))
    assert found.alpha == 1.0 and found.units == 6 and found.splits == ()
    assert all(not m.flagged and m.agreement > 0.5 for m in found.members)
