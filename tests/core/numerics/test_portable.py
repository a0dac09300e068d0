"""The portable elementwise functions against numpy's and scipy's, and their bits."""

import contextlib
import io
import json
import math
import os
import re
import subprocess
import sys

import numba
import numpy as np
import pytest
from numpy.lib.introspect import opt_func_info
from scipy import special

import prefpolicy
from prefpolicy.core.numerics.arithmetic import portable

NAMES = ("exp", "log", "log1p", "ndtr", "normal_pdf", "logaddexp0", "expit")

_REFERENCE = {
    "exp": np.exp,
    "log": np.log,
    "log1p": np.log1p,
    "ndtr": special.ndtr,
    "normal_pdf": lambda x: np.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi),
    "logaddexp0": lambda x: np.logaddexp(0.0, x),
    "expit": special.expit,
}


def _spread(name, rng):
    """10⁶ values over the function's range, its hard parts included."""
    u, normal = rng.uniform, rng.standard_normal
    parts = {
        # subnormal results below −708.4, overflow from 709.78
        "exp": [u(-746, 710, 300_000), normal(300_000) * 3, u(-746, -700, 150_000),
                u(700, 709.8, 150_000), normal(100_000) * 1e-6],
        # subnormals, near 1, 1e-300 … 1e300
        "log": [u(0, 2.3e-308, 150_000), np.exp(u(-744, 709, 300_000)),
                1 + normal(200_000) * 1e-4, u(0.5, 2.0, 200_000), u(1e300, 1.7e308, 150_000)],
        "log1p": [u(-1, 1, 300_000), -np.exp(u(-700, 0, 200_000)), np.exp(u(-700, 700, 300_000)),
                  normal(200_000) * 1e-9],
        # 0 below −37.5 (subnormal from −37.4), 1 above 8.3; the erf part |x| < √2
        "ndtr": [u(-40, 10, 400_000), normal(400_000) * 3, u(-1.5, 1.5, 200_000)],
        "normal_pdf": [u(-40, 40, 400_000), normal(600_000) * 3],
        "logaddexp0": [u(-800, 800, 300_000), normal(400_000) * 5, normal(300_000) * 1e-3],
        "expit": [u(-800, 800, 300_000), normal(400_000) * 5, u(-40, -30, 300_000)],
    }[name]
    return np.concatenate(parts)


def _ulps(got, ref):
    """|got − ref| in units in the last place of ref (0 where both are the same, NaN too)."""
    same = (got == ref) | (np.isnan(got) & np.isnan(ref))
    with np.errstate(invalid="ignore"):
        return np.where(same, 0.0, np.abs(got - ref) / np.spacing(np.abs(ref)))


@pytest.mark.parametrize("name", NAMES)
def test_within_a_few_ulp_of_numpys_and_scipys_on_a_million_values(name):
    x = _spread(name, np.random.default_rng(0))
    with np.errstate(over="ignore"):
        ref = _REFERENCE[name](x)
    got = getattr(portable, name)(x)
    assert _ulps(got, ref).max() <= portable.MAX_ULPS[name]
    assert np.isfinite(got).sum() == np.isfinite(ref).sum()


_SPECIAL = [0.0, -0.0, np.inf, -np.inf, np.nan]
_EDGES = {  # besides 0, −0, ±inf and NaN: overflow, underflow, the ends of the range
    "exp": [709.782712893384, 709.7827128933841, 1e308, -745.1332191019411,
            -745.1332191019412, -1e308, 1e-320, -5e-324],
    "log": [1.0, -1.0, -5e-324, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308],
    "log1p": [-1.0, -1.0000000000000002, -2.0, 5e-324, -5e-324, 1e-300,
              1.7976931348623157e308],
    "ndtr": [-37.5, -38.5, 8.3, 9.0, 40.0, 1e300, -1e300],
    "normal_pdf": [38.6, -38.6, 1e200],
    "logaddexp0": [800.0, -800.0, 1e308, -1e308],
    "expit": [710.0, -710.0, 40.0, 1e308, -1e308],
}


@pytest.mark.parametrize("name", NAMES)
def test_the_edges_exactly(name):
    x = np.array(_SPECIAL + _EDGES[name])
    with np.errstate(all="ignore"):
        ref = _REFERENCE[name](x)
    got = getattr(portable, name)(x)
    np.testing.assert_array_equal(got, ref)  # NaN == NaN here
    number = ~np.isnan(ref)
    np.testing.assert_array_equal(np.signbit(got[number]), np.signbit(ref[number]))  # −0


def test_exp_rounds_into_the_subnormals_and_log_reads_them():
    x = np.linspace(-745.2, -708.3, 100_001)
    got = portable.exp(x)
    assert (_ulps(got, np.exp(x)) <= portable.MAX_ULPS["exp"]).all()
    assert got[0] == 0.0 and got[-1] > 2.2250738585072014e-308 > got[50_000] > 0.0
    tiny = np.geomspace(5e-324, 2.3e-308, 100_001)
    assert (_ulps(portable.log(tiny), np.log(tiny)) <= portable.MAX_ULPS["log"]).all()


def _values(n):
    """Values every function is asked about, the edges included."""
    rng = np.random.default_rng(5)
    edges = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, -1.0, 5e-324, 709.78, -745.0])
    body = np.concatenate([rng.standard_normal(n // 2) * 5, rng.uniform(-750, 750, n // 2)])
    return np.concatenate([edges, body])[:n]


@pytest.mark.parametrize("name", NAMES)
def test_the_array_form_and_the_scalar_form_give_the_same_bits(name):
    x = _values(3000)
    scalar = getattr(portable, f"{name}_scalar")
    one_by_one = np.array([scalar(v) for v in x])
    out = np.empty_like(x)
    getattr(portable, f"{name}_array")(x, out)
    np.testing.assert_array_equal(out.view(np.int64), one_by_one.view(np.int64))


@pytest.mark.parametrize("name", NAMES)
def test_a_value_gives_the_same_bits_alone_and_inside_an_array(name):
    # The compiled loop takes vectors of 2, 4 or 8 values and the rest one by one.
    x = _values(1037)
    whole = getattr(portable, name)(x)
    for start in (0, 1, 3, 517, 1030):
        for length in (1, 2, 3, 7, 8, 9, 17):
            part = getattr(portable, name)(x[start:start + length])
            np.testing.assert_array_equal(part.view(np.int64),
                                          whole[start:start + length].view(np.int64))


@pytest.mark.parametrize("name", NAMES)
def test_the_compiled_loop_is_vectorised_and_fuses_no_multiply_add(name):
    # Compiled here, not read from numba's cache (whose code cannot be inspected).
    loop = numba.njit(nogil=True, error_model="numpy")(getattr(portable, f"{name}_array").py_func)
    loop(np.ones(8), np.empty(8))
    asm = "\n".join(loop.inspect_asm().values()).lower()
    assert not re.search(r"\bv?f(n)?m(add|sub)", asm)  # would round once where we round twice
    assert re.search(r"\b(v)?(mul|add)pd\b", asm)  # packed: the compiler took vectors


def test_the_forms_of_any_array_and_in_place():
    x = np.random.default_rng(3).standard_normal((4, 5, 6))
    got = portable.exp(x)
    assert got.shape == x.shape and got is not x and got.dtype == np.float64
    np.testing.assert_array_equal(got, portable.exp(x.ravel()).reshape(x.shape))
    np.testing.assert_array_equal(portable.log(x.T), portable.log(x).T)  # not contiguous
    assert portable.expit(0.0).shape == () and portable.expit(0.0) == 0.5
    assert portable.log1p([0.0, 1.0]).tolist() == [0.0, np.log1p(1.0)]
    assert portable.exp(np.arange(3)).dtype == np.float64  # integers converted
    y = x.ravel().copy()
    portable.ndtr_array(y, y)
    np.testing.assert_array_equal(y, portable.ndtr(x).ravel())
    assert portable.exp(np.empty(0)).shape == (0,)


_HASHES = """
import hashlib, json
import numpy as np
from prefpolicy.core.numerics import portable
rng = np.random.default_rng(5)
edges = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, -1.0, 5e-324, 709.78, -745.0])
x = np.concatenate([edges, rng.standard_normal(50_000) * 5, rng.uniform(-750, 750, 50_000)])
x = x[:100_000]
ours = b"".join(getattr(portable, name)(x).tobytes() for name in portable.MAX_ULPS)
with np.errstate(all="ignore"):
    numpys = np.exp(x).tobytes() + np.log(np.abs(x)).tobytes()
print(json.dumps({"portable": hashlib.sha256(ours).hexdigest(),
                  "numpy": hashlib.sha256(numpys).hexdigest()}))
"""

_HASWELL = ("+64bit,+avx,+avx2,+bmi,+bmi2,+cmov,+cx16,+f16c,+fma,+fxsr,+lzcnt,+mmx,+movbe,"
            "+popcnt,+sse,+sse2,+sse3,+sse4.1,+sse4.2,+ssse3,+xsave")

# Other machines, emulated: numpy's loops for 256-bit vectors and for none, and numba's
# code for a processor with 256-bit vectors and fused multiply-add (haswell: numba takes
# the host's features unless told) and for any x86-64 (generic: 128-bit vectors).
_MACHINES = {
    "default": {},
    "numpy AVX2": {"NPY_DISABLE_CPU_FEATURES": "X86_V4"},
    "numpy baseline": {"NPY_DISABLE_CPU_FEATURES": "X86_V3"},
    "numba haswell": {"NUMBA_CPU_NAME": "haswell", "NUMBA_CPU_FEATURES": _HASWELL},
    "numba generic": {"NUMBA_CPU_NAME": "generic"},
    "numba generic, no features": {"NUMBA_CPU_NAME": "generic", "NUMBA_CPU_FEATURES": ""},
}


def _hashes(tmp_path, label, extra):
    env = {key: value for key, value in os.environ.items()
           if key not in ("NPY_DISABLE_CPU_FEATURES", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES")}
    backend = os.path.dirname(os.path.dirname(prefpolicy.__file__))
    env.update(extra, PYTHONPATH=backend, NUMBA_CACHE_DIR=str(tmp_path / label))
    return subprocess.Popen([sys.executable, "-c", _HASHES], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def test_the_same_bits_on_emulated_machines(tmp_path):
    procs = {label: _hashes(tmp_path, label.replace(" ", "_").replace(",", ""), extra)
             for label, extra in _MACHINES.items()}
    hashes = {}
    for label, proc in procs.items():
        out, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, err
        hashes[label] = json.loads(out)
    assert len({h["portable"] for h in hashes.values()}) == 1, hashes
    here = io.StringIO()
    with contextlib.redirect_stdout(here):
        exec(_HASHES, {})
    assert json.loads(here.getvalue())["portable"] == hashes["default"]["portable"]
    # The default process compiled into its cache; another one only reads it.
    written = {p: p.stat().st_mtime_ns for p in (tmp_path / "default").rglob("*.nbc")}
    assert len(written) >= 7
    again = _hashes(tmp_path, "default", {})
    out, err = again.communicate(timeout=600)
    assert json.loads(out) == hashes["default"], err
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "default").rglob("*.nbc")} == written
    # The test can fail: numpy's own exp and log differ between its loops here.
    loops = opt_func_info(func_name="^exp$", signature="^float64")["exp"]
    if next(iter(loops.values()))["current"] != "X86_V4":
        pytest.skip("numpy has no AVX-512 exp on this machine to tell apart from AVX2's")
    assert hashes["default"]["numpy"] != hashes["numpy AVX2"]["numpy"]
