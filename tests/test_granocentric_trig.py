"""The model's arcsine and tangent (fdlibm's, `granopack._trig` and its compiled twin).

Against independent references: glibc's correctly-rounded-in-practice `math.asin`/`math.tan`
(within 1 ulp of them everywhere, since both are within 1 ulp of the truth and rarely 0.5 apart),
exact values (asin 0, 1/2, 1; tan 0, π/4 neighbourhood, identities), and, bit for bit, the
compiled kernel's own functions on the same points, including the branch points of fdlibm and
the doubles beside them.
"""
import math

import numpy as np
import pytest

from granopack import _trig

HALF_PI = float(np.float64(math.pi / 2))


def _around(marks, lo, hi):
    out = []
    for m in marks:
        near = [m]
        for _ in range(8):
            near = [math.nextafter(near[0], -math.inf)] + near + [math.nextafter(near[-1], math.inf)]
        out += near
    return np.clip(np.array(out), lo, hi)


RNG = np.random.default_rng(3)
ASIN_X = np.concatenate([RNG.uniform(0, 1, 100_000), RNG.uniform(0.4999, 0.5001, 5000), RNG.uniform(0.97, 0.98, 5000),
                         1 - RNG.uniform(0, 1e-6, 5000), RNG.uniform(0, 1e-6, 1000),
                         _around([0.0, 0.5, _trig.ASIN_NEAR, 1.0, 2.0 ** -28], 0.0, 1.0)])
TAN_Y = np.concatenate([RNG.uniform(0, HALF_PI, 100_000), RNG.uniform(0.67, 0.68, 5000), RNG.uniform(0.78, 0.79, 5000),
                        HALF_PI - RNG.uniform(0, 1e-5, 5000), RNG.uniform(0, 1e-6, 1000),
                        _around([0.0, _trig.TAN_BIG, _trig.TAN_REDUCE, math.pi / 4, HALF_PI, 2.0 ** -28], 0.0, HALF_PI)])


def ulps(ours, reference):
    reference = np.asarray(reference)
    return np.abs(ours - reference) / np.array([math.ulp(v) for v in reference])


def test_asin_is_within_one_ulp_of_libm_and_exact_where_the_value_is():
    ours = _trig.asin(ASIN_X)
    assert ulps(ours, [math.asin(v) for v in ASIN_X]).max() <= 1.0
    assert np.mean(ours == np.array([math.asin(v) for v in ASIN_X])) > 0.9  # mostly the same double
    exact = _trig.asin(np.array([0.0, 0.5, 1.0]))
    assert exact[0] == 0.0 and exact[2] == HALF_PI
    assert abs(exact[1] - math.pi / 6) <= math.ulp(math.pi / 6)
    assert np.all(np.diff(_trig.asin(np.sort(ASIN_X))) >= 0)  # monotonic, also across the branch points
    assert np.isnan(_trig.asin(np.array([np.nan]))[0])


def test_tan_is_within_one_ulp_of_libm_up_to_the_pole():
    ours = _trig.tan(TAN_Y)
    assert ulps(ours, [math.tan(v) for v in TAN_Y]).max() <= 1.0
    assert _trig.tan(np.array([0.0]))[0] == 0.0 and not np.signbit(_trig.tan(np.array([0.0]))[0])
    assert abs(_trig.tan(np.array([math.pi / 4]))[0] - 1.0) <= 2 ** -52
    assert _trig.tan(np.array([HALF_PI]))[0] == pytest.approx(1.633123935319537e16, rel=1e-15)
    assert np.all(np.diff(_trig.tan(np.sort(TAN_Y))) >= 0)
    # tan(x) tan(π/2 − x) = 1 on both sides of the reduction
    x = RNG.uniform(0.1, 0.7, 1000)
    np.testing.assert_allclose(_trig.tan(x) * _trig.tan(HALF_PI - x), 1.0, rtol=4e-16 * 8)


def test_the_compiled_functions_are_the_numpy_ones_bit_for_bit():
    kernel = pytest.importorskip("granopack._granocentric")
    for ours, compiled, x in ((_trig.asin, kernel.asin, ASIN_X), (_trig.tan, kernel.tan, TAN_Y)):
        a, b = ours(x), compiled(x)
        assert np.array_equal(a.view(np.uint64), b.view(np.uint64))


def test_out_and_shapes():
    x = RNG.uniform(0, 1, (3, 5))
    out = np.empty_like(x)
    assert _trig.asin(x, out=out) is out and out.shape == (3, 5)
    assert np.array_equal(out, _trig.asin(x.ravel()).reshape(3, 5))
    y = x.copy()
    assert _trig.tan(y, out=y) is y and np.array_equal(y, _trig.tan(x))
