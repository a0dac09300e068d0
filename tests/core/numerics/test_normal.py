"""The compiled normal draws against numpy's: the same values, the generator left in the
same state, whatever the seed, the size and the draws before and after."""

import numpy as np
import pytest

from prefpolicy.core.numerics.normal import MIN_VALUES, standard_normal

TAIL = 3.6541528853610088  # the ziggurat's base strip: values beyond take log1p's path


def _bits(x):
    return np.asarray(x, dtype=float).view(np.uint64)


@pytest.mark.parametrize("shape", [(35_200, 41), (4_400, 41), 123_457, (MIN_VALUES,), (7, 3)])
def test_the_values_and_the_state_are_numpys(shape):
    for seed in range(12):
        mine, ref = np.random.default_rng(seed), np.random.default_rng(seed)
        for rng in (mine, ref):  # 32 bits buffered by the generator before the draw
            rng.integers(0, 10, 3, dtype=np.int32)
        got, want = standard_normal(mine, shape), ref.standard_normal(shape)
        assert got.shape == want.shape and np.array_equal(_bits(got), _bits(want))
        assert np.array_equal(mine.random(4), ref.random(4))  # and the same state after
        # Every later draw follows: the buffered 32 bits first, then the stream.
        assert np.array_equal(mine.integers(0, 2**31, 5, dtype=np.int32),
                              ref.integers(0, 2**31, 5, dtype=np.int32))
        assert np.array_equal(_bits(mine.standard_normal(9)), _bits(ref.standard_normal(9)))


def test_the_tail_and_the_wedges_are_numpys():
    mine, ref = np.random.default_rng(2024), np.random.default_rng(2024)
    got, want = standard_normal(mine, 4_000_000), ref.standard_normal(4_000_000)
    assert (np.abs(want) > TAIL).sum() > 500  # the tail's rejection loop was taken
    assert np.array_equal(_bits(got), _bits(want))


@pytest.mark.parametrize("rows", [4_400, 3])
def test_scaled_and_shifted_as_numpys_two_passes(rows):
    mine, ref = np.random.default_rng(rows), np.random.default_rng(rows)
    scale = np.repeat([0.3, 1.0], [rows - rows // 2, rows // 2])
    shift = np.linspace(-2.0, 2.0, 41)
    got = standard_normal(mine, (rows, 41), scale=scale, shift=shift)
    want = ref.standard_normal((rows, 41))
    want *= scale[:, None]
    want += shift
    assert np.array_equal(_bits(got), _bits(want))
    assert mine.bit_generator.state == ref.bit_generator.state


def test_another_bit_generator_is_numpys_own_draw():
    mine, ref = (np.random.Generator(np.random.Philox(5)) for _ in range(2))
    assert np.array_equal(_bits(standard_normal(mine, (5000, 3))),
                          _bits(ref.standard_normal((5000, 3))))
    assert np.array_equal(mine.random(4), ref.random(4))  # and the same state after
