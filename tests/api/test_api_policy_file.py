"""A learned policy as a self-contained file, and the README's ten lines that run it."""

import re
from pathlib import Path

import numpy as np
import pytest

from factories import make_session
from prefpolicy.core.sim.cancer import CancerTreatment

README = Path(__file__).resolve().parents[2] / "README.md"


def readme_dose():
    text = README.read_text()
    block = re.search(r"<!-- policy-function[^>]*-->\s*```python\n(.*?)```", text, re.S)
    assert block, "the README's policy function is missing"
    scope: dict = {}
    exec(block.group(1), scope)  # noqa: S102 - our own README
    return scope["dose"]


def test_a_policy_file_carries_what_running_it_needs(client):
    sid = make_session(client, horizon=8, patient={"tumor0": 1.1, "toxicity0": 0.2})["id"]
    client.post(f"/api/sessions/{sid}/auto", json={"n": 3})
    best = client.get(f"/api/sessions/{sid}/best").json()
    response = client.get(f"/api/sessions/{sid}/policies/{best['id']}/export")
    assert response.status_code == 200
    assert response.headers["content-disposition"] == (
        f'attachment; filename="prefpolicy-{sid}-policy-{best["id"]}.json"')
    doc = response.json()
    assert doc["format"] == "prefpolicy-policy" and doc["version"] == 1
    assert doc["params"] == best["params"] and doc["horizon"] == 8
    assert doc["patient"] == {"tumor0": 1.1, "toxicity0": 0.2}
    assert doc["trajectory"] == best["trajectory"]
    assert doc["layout"]["hidden"] == {"params": [0, 30], "shape": [10, 3],
                                       "order": "row-major", "activation": "tanh"}


def test_the_readmes_ten_lines_give_the_policys_treatment(client):
    dose = readme_dose()
    sid = make_session(client)["id"]
    client.post(f"/api/sessions/{sid}/auto", json={"n": 4})
    pid = client.get(f"/api/sessions/{sid}/best").json()["id"]
    doc = client.get(f"/api/sessions/{sid}/policies/{pid}/export").json()
    sim = CancerTreatment(horizon=doc["horizon"], **doc["patient"])
    m, w = np.float64(sim.tumor0), np.float64(sim.toxicity0)
    tumor = [m]
    for month in range(doc["horizon"]):
        d = dose(doc, m, w)
        assert d == pytest.approx(doc["trajectory"]["dose"][month], abs=1e-12)
        m, w = sim.step(m, w, d)
        tumor.append(float(m))
    assert tumor == pytest.approx(doc["trajectory"]["tumor"], abs=1e-9)


def test_an_unknown_policy_is_a_404(client):
    sid = make_session(client)["id"]
    response = client.get(f"/api/sessions/{sid}/policies/99/export")
    assert response.status_code == 404 and "has no policy 99" in response.json()["detail"]
