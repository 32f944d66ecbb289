"""The streamed summary (:class:`granopack.stats.StreamedStats`) against the in-memory pool:
every summary number bit for bit, on 2D and 3D analyses of several frames, read back in chunks
far smaller than the frames; its building blocks against NumPy itself (pairwise sums, exact
quantiles by radix selection)."""
import math

import numpy as np
import pytest

from granopack.io import from_arrays
from granopack.stats import (StreamedStats, _order_statistics, _pairwise_sum, _quantiles, measure, pool,
                             parse_region)
from granopack.synthetic import bidisperse_disks, jittered_spheres


def same_bits(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same_bits(a[k], b[k]) for k in a)
    return np.array(a).tobytes() == np.array(b).tobytes() and type(a) is type(b)


def streamed(pooled, chunk):
    """The streamed statistics of `pooled`'s frames, read from its arrays (no copy held)."""
    return StreamedStats(pooled.frames, lambda name, a, b: getattr(pooled, name)[a:b],
                         length_unit=pooled.length_unit, chunk=chunk)


def frames_2d(n_frames, *, n=800, region=None, seed=3):
    pos, rad, box = bidisperse_disks(n, 0.8, seed=seed, relax_iterations=20)
    rng = np.random.default_rng(seed)
    types = np.where(rad > rad.min(), 1, 2)
    out = []
    for k in range(n_frames):
        p = box.wrap(pos + rng.normal(scale=0.02, size=pos.shape))
        out.append(measure(from_arrays(p, rad, box, types), region=region))
    return out


@pytest.mark.parametrize("chunk", [8, 200, 1 << 20])
def test_summary_of_2d_frames_is_the_pooled_summary_bit_for_bit(chunk):
    pooled = pool(frames_2d(4))
    got = streamed(pooled, chunk).summary(contact_threshold_rs=0.05, peak_bandwidth_rs=0.02)
    want = pooled.summary(contact_threshold_rs=0.05, peak_bandwidth_rs=0.02)
    assert same_bits(got, want), {k: (got[k], want[k]) for k in want if not same_bits(got[k], want[k])}
    assert math.isfinite(want["s_knee_rs"]) or math.isnan(want["s_knee_rs"])


def test_summary_with_a_region_and_of_3d_frames_is_the_pooled_summary():
    pooled = pool(frames_2d(3, region=parse_region("inner=0.5")))
    assert same_bits(streamed(pooled, 64).summary(), pooled.summary())
    frames = []
    for seed in range(3):
        pos, rad, box = jittered_spheres(6, seed=seed)
        frames.append(measure(from_arrays(pos, rad, box)))
    pooled = pool(frames)
    got, want = streamed(pooled, 100).summary(), pooled.summary()
    assert want["dim"] == 3 and math.isfinite(want["q6_local"])
    assert same_bits(got, want), {k: (got[k], want[k]) for k in want if not same_bits(got[k], want[k])}


def test_frames_read_back_are_the_pooled_frames():
    pooled = pool(frames_2d(2))
    s = streamed(pooled, 50)
    for k in range(2):
        a, b = s.frame(k), pooled.frame(k)
        assert a.phi.tobytes() == b.phi.tobytes() and a.gap_ids.tobytes() == b.gap_ids.tobytes()
    assert same_bits(s.pooled().summary(), pooled.summary())


@pytest.mark.parametrize("n", [1, 7, 8, 9, 127, 128, 129, 1000, 4099, 100_003])
def test_pairwise_sums_in_parts_are_numpys_sum(n):
    x = np.random.default_rng(n).normal(size=n) * 10.0 ** np.random.default_rng(n + 1).integers(-8, 8, n)
    for chunk in (8, 129, 1000, 1 << 20):
        assert _pairwise_sum(lambda a, b: x[a:b], 0, n, chunk).tobytes() == np.add.reduce(x).tobytes()


@pytest.mark.parametrize("seed", range(6))
def test_quantiles_by_radix_selection_are_numpys(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 30_000))
    x = [rng.normal(size=n), np.round(rng.exponential(size=n) * 50), rng.integers(-3, 3, n).astype(float),
         np.full(n, 2.5), rng.normal(size=n) * 1e-300][seed % 5]
    qs = np.linspace(0, 1, 11)[1:-1] if seed % 2 else 0.99

    def chunks():
        for a in range(0, n, 1000):
            yield x[a:a + 1000]

    for limit in (10, 1 << 20):
        got = _quantiles(chunks, n, qs, limit)
        assert np.array_equal(np.asarray(got), np.asarray(np.quantile(x, qs)))
        ranks = rng.integers(0, n, 5)
        stats = _order_statistics(chunks, n, ranks, limit=limit)
        assert [stats[r] for r in ranks] == np.sort(x)[ranks].tolist()


def test_a_frames_phi_read_alone_is_the_frames():
    pooled = pool(frames_2d(3, region=parse_region("centres=0.5")))
    for stats in (pooled, streamed(pooled, 64)):
        for k in range(3):
            phi, mean, var = stats.frame_phi(k)
            f = pooled.frame(k)
            assert phi.tobytes() == f.phi.tobytes() and phi.size == f.n_counted > 0
            assert same_bits(mean, f.phi_mean) and same_bits(var, f.phi_var)
