"""``prefpolicy replay FILE``: an export verified offline, with no server and no database."""

import json
import math
import subprocess
import sys

import pytest

from factories import make_client, make_session

EMULATED = {"kind": "emulated", "noise": {"kind": "mistake", "epsilon": 0.1}}
KINDS = {
    "ppl-pair": {"method": "ppl", "query_mode": "pair"},
    "ppl-ei-ranking": {"query_mode": "ranking"},
    "cohort": {"cohort": {"size": 4}},
    "ppl-parametric-archive": {"method": "ppl-parametric", "query_mode": "archive"},
}


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    """One export file per kind of session, each of 6 answers (one undone and given again)."""
    folder = tmp_path_factory.mktemp("exports")
    with make_client(folder) as client:
        files = {}
        for name, body in KINDS.items():
            sid = make_session(client, **body, expert=EMULATED)["id"]
            query = client.post(f"/api/sessions/{sid}/auto", json={"n": 6}).json()
            client.post(f"/api/sessions/{sid}/undo", json={"query_id": query["last_query_id"]})
            client.post(f"/api/sessions/{sid}/auto", json={"n": 1})
            files[name] = folder / f"{name}.json"
            files[name].write_text(client.get(f"/api/sessions/{sid}/export").text)
    return files


def replay(path, *options):
    return subprocess.run([sys.executable, "-m", "prefpolicy.cli", "replay", str(path),
                           *options], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("kind", KINDS)
def test_an_export_replays_bit_for_bit_with_no_server(exports, kind):
    done = replay(exports[kind], "--json")
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads(done.stdout)
    assert result["identical"] and result["answers"] == 6
    assert result["first_divergence"] is None
    assert result["recorded_on"] == result["replayed_on"]


def test_the_verdict_in_words(exports, tmp_path):
    done = replay(exports["ppl-pair"])
    assert done.returncode == 0 and done.stdout.startswith("identical: all 6 answers re-run")
    doc = json.loads(exports["ppl-pair"].read_text())
    doc["answers"][2]["alpha"] = last_bit(doc["answers"][2]["alpha"])
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(doc))
    shown = replay(path)
    assert shown.returncode == 1
    assert shown.stdout.startswith("diverges at answer 2 (query 2): alpha after the answer")
    assert "recorded on numpy" in shown.stdout and "replayed on numpy" in shown.stdout


def tampered(exports, tmp_path, change, kind="ppl-pair"):
    doc = json.loads(exports[kind].read_text())
    change(doc)
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(doc))
    return replay(path, "--json")


def last_bit(value: float) -> float:
    """The next float up: the same number to 15 digits, other last bits."""
    return math.nextafter(value, math.inf)


@pytest.mark.parametrize("change, what, seq", [
    (lambda d: d["policies"][2]["params"].__setitem__(7, last_bit(d["policies"][2]["params"][7])),
     "parameters of policy 2", None),
    (lambda d: d["answers"][3].__setitem__("sigma", last_bit(d["answers"][3]["sigma"])),
     "sigma after the answer", 3),
    (lambda d: d["answers"][4]["utility"].__setitem__(5, last_bit(d["answers"][4]["utility"][5])),
     "J_t's weight 5 after the answer", 4),
    (lambda d: d["policies"][3]["trajectory"]["tumor"].__setitem__(
        2, last_bit(d["policies"][3]["trajectory"]["tumor"][2])),
     "the treatment of policy 3: tumor at month 2", None),
    (lambda d: d["policies"][1].__setitem__("score", last_bit(d["policies"][1]["score"])),
     "the score of policy 1", None),
])
def test_a_changed_last_bit_is_found_and_named(exports, tmp_path, change, what, seq):
    done = tampered(exports, tmp_path, change)
    result = json.loads(done.stdout)
    assert done.returncode == 1 and not result["identical"]
    found = result["first_divergence"]
    assert found["what"] == what, found
    if seq is not None:
        assert found["seq"] == seq
    assert found["recorded"] != found["replayed"]


@pytest.mark.parametrize("content, says", [
    ("not json at all", "is not JSON"),
    ("[1, 2]", "holds no JSON object"),
    ('{"format": "something-else"}', "is not a valid prefpolicy export"),
])
def test_a_file_that_is_no_export_is_exit_2_in_words(tmp_path, content, says):
    path = tmp_path / "bad.json"
    path.write_text(content)
    done = replay(path)
    assert done.returncode == 2 and says in done.stderr
    assert "Traceback" not in done.stderr


def test_a_missing_file_is_exit_2_and_said_in_json_too(tmp_path):
    done = replay(tmp_path / "missing.json", "--json")
    assert done.returncode == 2 and json.loads(done.stdout)["valid"] is False
    assert "cannot read" in json.loads(done.stdout)["error"]


def test_several_files_are_told_apart_and_the_worst_verdict_is_the_exit_code(exports, tmp_path):
    doc = json.loads(exports["cohort"].read_text())
    doc["answers"][1]["sigma"] = last_bit(doc["answers"][1]["sigma"])
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(doc))
    files = [exports["ppl-pair"], tampered]
    done = subprocess.run([sys.executable, "-m", "prefpolicy.cli", "replay", *map(str, files),
                           "--json"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stderr
    results = [json.loads(line) for line in done.stdout.splitlines()]
    assert [r["file"] for r in results] == list(map(str, files))
    assert [r["identical"] for r in results] == [True, False]
    assert results[1]["first_divergence"]["seq"] == 1 and results[1]["numerics"] == "portable"
    missing = subprocess.run([sys.executable, "-m", "prefpolicy.cli", "replay",
                              str(exports["ppl-pair"]), str(tmp_path / "missing.json")],
                             capture_output=True, text=True, timeout=300)
    assert missing.returncode == 2 and "cannot read" in missing.stderr
    assert missing.stdout.startswith(f"{exports['ppl-pair']}: identical")
