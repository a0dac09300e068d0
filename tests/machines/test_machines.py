"""A session is a pure function of its config, seed and answers, on any machine.

``record.py`` records a session of every kind through the service and hashes each
export; here it runs once per emulated machine (:data:`MACHINES`: numpy's vector loops,
numba's target processor, OpenBLAS's kernel and threads, the compiled rollout's
threads), and every kind must hash the same on all of them.  The default machine's
exports must also verify with ``prefpolicy replay`` on another machine
(:data:`OTHER_MACHINE`), as an auditor's would.

Every kind is created as a client creates a session, so it has the settings a new session
gets; a session stored with settings of before (native numerics) keeps the bits of the
machine it was recorded on, and is not what this checks.  The subprocesses run at most
:data:`AT_ONCE` at a time (the tests' machine has 2 cores).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from numpy.lib.introspect import opt_func_info

import emulated
from record import comparable

RECORD = Path(__file__).with_name("record.py")
AT_ONCE = 2
TIMEOUT = 600

# The emulated machines (tests/emulated.py), and the compiled rollout on one thread (a
# one-core machine).
MACHINES = {**emulated.MACHINES, "rollout 1 thread": {"PREFPOLICY_KERNEL_THREADS": "1"}}
# The machine the default's exports are replayed on: as unlike this one as the others
# together.
OTHER_MACHINE = {"NPY_DISABLE_CPU_FEATURES": "X86_V3", "OPENBLAS_CORETYPE": "Prescott",
                 "OPENBLAS_NUM_THREADS": "1", "NUMBA_CPU_NAME": "generic",
                 "PREFPOLICY_KERNEL_THREADS": "1"}


def has_avx512_loops() -> bool:
    """Whether numpy runs its AVX-512 exp here (else "numpy AVX2" is the default's loops)."""
    loops = opt_func_info(func_name="^exp$", signature="^float64")["exp"]
    return next(iter(loops.values()))["current"] == "X86_V4"


def run_all(commands: dict) -> dict:
    """Run ``{label: (argv, env)}``, :data:`AT_ONCE` at a time; ``{label: (the completed
    process, its seconds)}``."""
    def timed(argv, env):
        start = time.perf_counter()
        done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=TIMEOUT)
        return done, time.perf_counter() - start

    with ThreadPoolExecutor(max_workers=AT_ONCE) as pool:
        futures = {label: pool.submit(timed, *command) for label, command in commands.items()}
        return {label: future.result() for label, future in futures.items()}


def record_on(machines: dict, folder: Path, numba_cache: Path) -> dict:
    """``record.py`` on each machine, into ``folder/<machine>``: ``{machine: {kind: hash}}``."""
    done = run_all({name: ([sys.executable, str(RECORD), str(folder / name)],
                           emulated.environment(extra, numba_cache))
                    for name, extra in machines.items()})
    hashes = {}
    for name, (process, seconds) in done.items():
        assert process.returncode == 0, f"record.py on {name}:\n{process.stderr}"
        hashes[name] = json.loads(process.stdout.splitlines()[-1])
        print(f"recorded on {name} in {seconds:.1f} s")
    return hashes


@pytest.fixture(scope="module")
def numba_cache(tmp_path_factory) -> Path:
    """The numba cache of the machines with another numba target (shared by them)."""
    return tmp_path_factory.mktemp("numba-generic")


@pytest.fixture(scope="module")
def default(tmp_path_factory, numba_cache) -> tuple[Path, dict]:
    """The default machine's exports (their folder) and hashes."""
    folder = tmp_path_factory.mktemp("machines")
    return folder / "default", record_on({"default": {}}, folder, numba_cache)["default"]


def first_difference(a, b, path: str = "") -> str | None:
    """The first place, in document order, where two JSON values differ, with both
    values there (floats by their bits), or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in list(a) + [k for k in b if k not in a]:
            if key not in a or key not in b:
                return f"{path}.{key}: only in one"
            found = first_difference(a[key], b[key], f"{path}.{key}")
            if found:
                return found
        return None
    if isinstance(a, list) and isinstance(b, list):
        for k, (x, y) in enumerate(zip(a, b, strict=False)):
            found = first_difference(x, y, f"{path}[{k}]")
            if found:
                return found
        return None if len(a) == len(b) else f"{path}: {len(a)} items against {len(b)}"
    if type(a) is type(b) and repr(a) == repr(b):  # floats by their digits: -0.0 is not 0.0
        return None
    shown = [v.hex() if isinstance(v, float) else repr(v) for v in (a, b)]
    return f"{path}: {shown[0]} against {shown[1]}"


def differences(folder: Path, hashes: dict) -> dict[str, dict[str, list[str]]]:
    """``{kind: {machine: where}}`` of each kind whose hash on a machine is not the
    default's: the first place each part of its export there (``folder/<machine>``)
    differs, the policies' (their parameters, treatments, scores), the queries' and the
    answers' (the learner after each)."""
    found = {}
    for kind, expected in hashes["default"].items():
        other = [name for name in hashes if hashes[name][kind] != expected]
        if other:
            ours = _export(folder / "default", kind)
            found[kind] = {name: _parts_differing(ours, _export(folder / name, kind))
                           for name in other}
    return found


def _export(folder: Path, kind: str) -> dict:
    return comparable(json.loads((folder / f"{kind}.json").read_text()))


def _parts_differing(ours: dict, theirs: dict) -> list[str]:
    """The first difference of each top-level part of two exports that differs."""
    return [where for key in ours
            if (where := first_difference(ours[key], theirs.get(key), key)) is not None]


def test_every_kind_of_session_has_the_same_bits_on_every_machine(default, numba_cache):
    folder, ours = default
    others = {name: extra for name, extra in MACHINES.items() if name != "default"}
    hashes = {"default": ours, **record_on(others, folder.parent, numba_cache)}
    assert all(set(h) == set(ours) for h in hashes.values())
    if not has_avx512_loops():
        print("numpy has no AVX-512 loops here: 'numpy AVX2' runs the default's")
    found = differences(folder.parent, hashes)
    if found:
        pytest.fail(f"{len(found)} of {len(ours)} kinds differ between machines:\n"
                    + "\n".join(_report(kind, where) for kind, where in found.items()),
                    pytrace=False)


def _report(kind: str, where: dict[str, list[str]]) -> str:
    """A kind's lines of the failure: the machines it differs on, and where on each."""
    return "\n".join([f"{kind}: differs on {', '.join(where)}"] + [
        f"    {name}: first at {'; '.join(places)}" for name, places in where.items()])


def _brief(value, width: int = 60) -> str:
    """A value of a report cut to ``width`` characters (a policy's 41 parameters are long)."""
    text = json.dumps(value)
    return text if len(text) <= width else text[:width] + "…"


def test_the_default_machines_exports_replay_bit_for_bit_on_another(default, numba_cache):
    # One `prefpolicy replay` of every file: one process's start-up, not one a file.
    folder, ours = default
    kinds = sorted(ours)
    done = subprocess.run([sys.executable, "-m", "prefpolicy.cli", "replay",
                           *(str(folder / f"{kind}.json") for kind in kinds), "--json"],
                          env=emulated.environment(OTHER_MACHINE, numba_cache),
                          capture_output=True, text=True, timeout=TIMEOUT)
    assert done.returncode in (0, 1), done.stdout + done.stderr
    results = [json.loads(line) for line in done.stdout.splitlines()]
    assert [Path(r["file"]).stem for r in results] == kinds
    failed = []
    for kind, result in zip(kinds, results, strict=True):
        if result["identical"]:
            continue
        d = result["first_divergence"]
        failed.append(f"{kind}: answer {d['seq']}: {d['what']}: recorded "
                      f"{_brief(d['recorded'])}, replayed {_brief(d['replayed'])}")
    if failed:
        pytest.fail(f"{len(failed)} of {len(ours)} exports do not replay on {OTHER_MACHINE}:\n"
                    + "\n".join(failed), pytrace=False)
