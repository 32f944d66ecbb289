"""Gaps drawn by species pair (`empirical-by-species`) against exact enumeration.

The oracle: when every measured gap of a species pair has one value (a lattice), the
conditioned model is a discrete process, and so is the pooled one (gaps drawn from the mixture
of those values at the measured pair frequencies). Both are enumerated exactly over the
multisets of accepted neighbours (pure Python; no NumPy sampler): a multiset M of neighbour
kinds accepted and a rejected kind x has probability multinomial(M) Π p_i^{k_i} p_x whenever
ΣΘ(M) ≤ 2π < ΣΘ(M) + Θ_x, since every ordering of M then fits.
"""
import itertools
import json
import math

import numpy as np
import pytest

from granopack.cli import main
from granopack.errors import InputError
from granopack.families import Empirical, EmpiricalBySpecies, pair_radii
from granopack.granocentric import ANGLE_TOL, simulate

TWO_PI = 2.0 * math.pi


def enumerate_model(radii, weights, kinds_of):
    """φ̄, σ², n̄ exactly: `kinds_of(rc)` lists the neighbour kinds (r_j, s, probability) around a
    centre of radius rc (paper redistribution, half-gap construction)."""
    w = [x / sum(weights) for x in weights]
    moments = np.zeros(4)  # probability, E φ, E φ², E n
    for rc, wc in zip(radii, w):
        kinds = kinds_of(rc)
        assert math.isclose(sum(p for _, _, p in kinds), 1.0, rel_tol=1e-12)
        theta = [2 * math.asin(rj / (rj + rc + s)) for rj, s, _ in kinds]
        most = int(TWO_PI / min(theta)) + 1
        for counts in itertools.product(range(most + 1), repeat=len(kinds)):
            total = sum(k * t for k, t in zip(counts, theta))
            if total > TWO_PI + ANGLE_TOL:
                continue
            n = sum(counts)
            multinomial = math.factorial(n) / math.prod(math.factorial(k) for k in counts)
            p_seq = wc * multinomial * math.prod(p ** k for (_, _, p), k in zip(kinds, counts))
            p_reject = sum(p for (_, _, p), t in zip(kinds, theta) if total + t > TWO_PI + ANGLE_TOL)
            if p_reject == 0:
                continue
            f = 1 + (TWO_PI - total) / TWO_PI
            area = sum(k * (rc + s / 2) ** 2 * math.tan(f * t / 2) for (_, s, _), k, t in zip(kinds, counts, theta))
            phi = math.pi * rc * rc / area
            moments += p_seq * p_reject * np.array([1.0, phi, phi * phi, n])
    assert moments[0] == pytest.approx(1.0, abs=1e-9)
    mean = moments[1]
    return {"phi_mean": mean, "phi_var": moments[2] - mean * mean, "n_mean": moments[3]}


RADII, WEIGHTS = (43.0, 29.0), (1.0, 2.0)
PAIR_GAP = {(43.0, 43.0): 0.0, (43.0, 29.0): 3.0, (29.0, 29.0): 12.0}  # mm: LL touching, SS apart
PAIR_COUNT = {(43.0, 43.0): 300, (43.0, 29.0): 500, (29.0, 29.0): 200}


def _gap(a, b):
    return PAIR_GAP[(max(a, b), min(a, b))]


def two_species_gaps():
    """Measured gaps: one value per species pair, with the pairs' radii."""
    gaps, pairs = [], []
    for (a, b), k in PAIR_COUNT.items():
        gaps += [PAIR_GAP[(a, b)]] * k
        pairs += [(a, b) if i % 2 else (b, a) for i in range(k)]  # either order in a row
    return np.array(gaps), np.array(pairs)


def conditioned_oracle():
    return enumerate_model(RADII, WEIGHTS, lambda rc: [(rj, _gap(rc, rj), w / 3.0) for rj, w in zip(RADII, WEIGHTS)])


def pooled_oracle():
    total = sum(PAIR_COUNT.values())
    values = [(PAIR_GAP[k], c / total) for k, c in PAIR_COUNT.items()]
    return enumerate_model(RADII, WEIGHTS, lambda rc: [(rj, s, w / 3.0 * p) for rj, w in zip(RADII, WEIGHTS)
                                                       for s, p in values])


def test_the_two_oracles_differ():
    a, b = conditioned_oracle(), pooled_oracle()
    assert abs(a["phi_mean"] - b["phi_mean"]) > 0.01 and abs(a["phi_var"] - b["phi_var"]) > 2e-4


@pytest.mark.parametrize("jobs", [1, 2])  # the pool pickles the pair table
def test_by_species_and_pooled_against_exact_enumeration(jobs):
    gaps, pairs = two_species_gaps()
    measured = Empirical(gaps, pairs=pairs)
    by = simulate(EmpiricalBySpecies(measured), RADII, WEIGHTS, samples=100_000, seed=3, jobs=jobs)
    pooled = simulate(measured, RADII, WEIGHTS, samples=100_000, seed=3, jobs=jobs)
    for res, exact in ((by, conditioned_oracle()), (pooled, pooled_oracle())):
        for key in ("phi_mean", "phi_var", "n_mean"):
            se = getattr(res, key + "_se")
            assert abs(getattr(res, key) - exact[key]) < 4.5 * se, (key, getattr(res, key), exact[key], se)


def test_each_gap_comes_from_its_own_pair():
    # the table draws only the gaps of the pair asked for, each about equally often
    rng = np.random.default_rng(0)
    gaps = rng.random(600)
    pairs = np.array([(2.0, 2.0), (2.0, 1.0), (1.0, 1.0)])[np.arange(600) % 3]
    law = EmpiricalBySpecies(Empirical(gaps, pairs=pairs))
    assert law.counts.tolist() == [[200, 200], [200, 200]]
    table = law.table([1.0, 2.0])  # the model's radii in another order
    centre = np.array([0, 0, 1, 1] * 5000)
    neighbour = np.tile(np.array([0, 1, 0, 1] * 5000), (3, 1))
    drawn = table.sample(rng, centre, neighbour)
    pair_of = {float(g): tuple(sorted(p)) for g, p in zip(gaps, pairs)}
    for i, want in enumerate([(1.0, 1.0), (1.0, 2.0), (1.0, 2.0), (2.0, 2.0)]):
        got = drawn[:, i::4].ravel()
        assert {pair_of[float(g)] for g in got} == {want}
        _, counts = np.unique(got, return_counts=True)
        assert counts.size == 200 and counts.min() > 20  # 15000 draws of 200 values: ~75 each
    means = law.pair_means()
    for (i, a), (j, b) in itertools.product(enumerate(law.species), repeat=2):
        sel = [g for g, p in zip(gaps, pairs) if tuple(sorted(p)) == tuple(sorted((a, b)))]
        assert means[i, j] == pytest.approx(np.mean(sel), rel=1e-12)


def test_species_independent_gaps_give_the_pooled_model():
    # if a gap does not depend on the pair, conditioning changes nothing (statistically)
    rng = np.random.default_rng(5)
    gaps = rng.exponential(8.0, 30_000)
    pairs = np.array([(43.0, 43.0), (43.0, 29.0), (29.0, 29.0)])[rng.integers(0, 3, gaps.size)]
    measured = Empirical(gaps, pairs=pairs)
    by = simulate(EmpiricalBySpecies(measured), RADII, WEIGHTS, samples=100_000, seed=1)
    pooled = simulate(measured, RADII, WEIGHTS, samples=100_000, seed=2)
    for key in ("phi_mean", "phi_var", "n_mean"):
        se = math.hypot(getattr(by, key + "_se"), getattr(pooled, key + "_se"))
        assert abs(getattr(by, key) - getattr(pooled, key)) < 4.5 * se


def test_pair_radii_from_types():
    gap_types = np.array([[1, 2], [2, 2], [1, 1]])
    out = pair_radii(gap_types, [1, 2, 2, 1], [43.0, 29.0, 29.0, 43.0])
    assert out.tolist() == [[43.0, 29.0], [29.0, 29.0], [43.0, 43.0]]
    with pytest.raises(InputError, match=r"one radius per particle type; type 1 has 2 radii \(29, 43\)"):
        pair_radii(gap_types, [1, 1, 2], [43.0, 29.0, 29.0])
    with pytest.raises(InputError, match=r"a gap names particle type 2, which no counted particle has"):
        pair_radii(gap_types, [1, 1], [43.0, 43.0])


def test_bad_tables_are_input_errors():
    gaps, pairs = two_species_gaps()
    law = EmpiricalBySpecies(Empirical(gaps, pairs=pairs))
    with pytest.raises(InputError, match=r"measured for radii 43, 29; the model's radius 40 is none of them"):
        simulate(law, (43.0, 40.0), samples=10)
    only = np.array([PAIR_GAP[(43.0, 43.0)]] * 5 + [PAIR_GAP[(29.0, 29.0)]] * 5)
    no_mixed = EmpiricalBySpecies(Empirical(only, pairs=[(43.0, 43.0)] * 5 + [(29.0, 29.0)] * 5))
    with pytest.raises(InputError, match=r"no gap was measured between radii 43 and 29"):
        simulate(no_mixed, RADII, WEIGHTS, samples=10)
    with pytest.raises(InputError, match=r"need the species of each gap's two disks"):
        EmpiricalBySpecies(Empirical(gaps))
    with pytest.raises(InputError, match=r"one \(radius, radius\) row per gap"):
        Empirical(gaps, pairs=pairs[:-1])
    # dropping negative gaps and the cut keep the rows of their pairs
    kept = Empirical([-1.0, 2.0, 40.0], negative="drop", cut=29.0, pairs=[(1, 1), (1, 2), (2, 2)])
    assert kept.samples.tolist() == [2.0] and kept.pair_radii.tolist() == [[1.0, 2.0]]


# ------------------------------------------------------------------ through the CLI, real HDF5 files

def _bidisperse_lattice(tmp_path, types=True):
    """A touching-spacing triangular lattice (centres 1 apart): r = 0.5 (type 1) with every third
    disk r = 0.3 (type 2), so every large–large gap is 0, large–small 0.2 and small–small 0.4."""
    from factories import dump_frame, hexagonal_lattice, write_text

    pos, rad, box = hexagonal_lattice(6, 6, radius=0.5)
    small = np.arange(36) % 3 == 0
    rad = np.where(small, 0.3, 0.5)
    dump = write_text(tmp_path / "hex.dump", dump_frame(pos, rad, box.lo, box.hi,
                                                        types=np.where(small, 2, 1) if types else None))
    out = tmp_path / "hex.h5"
    assert main(["analyze", str(dump), "-o", str(out), "--json"]) == 0
    return out


def test_cli_by_species_on_a_lattice_matches_enumeration(tmp_path, capsys):
    from granopack.store import read_gaps

    h5 = _bidisperse_lattice(tmp_path)
    capsys.readouterr()
    m = read_gaps(h5)
    pr = pair_radii(m.gap_types, m.phi_types, m.phi_radii)
    lo, hi = pr.min(axis=1), pr.max(axis=1)
    np.testing.assert_allclose(m.gaps, 1.0 - lo - hi, atol=1e-9)  # the lattice's gaps, by geometry
    freq = {k: float(np.mean((hi == k[0]) & (lo == k[1]))) for k in ((0.5, 0.5), (0.5, 0.3), (0.3, 0.3))}
    radii, weights = (0.5, 0.3), (24.0, 12.0)

    def gap(a, b):
        return 1.0 - a - b

    exact_by = enumerate_model(radii, weights, lambda rc: [(rj, gap(rc, rj), w / 36.0) for rj, w in zip(radii, weights)])
    exact_pooled = enumerate_model(radii, weights, lambda rc: [(rj, gap(*k), w / 36.0 * p) for rj, w in zip(radii, weights)
                                                             for k, p in freq.items()])
    for spec, exact in ((f"empirical:{h5}:by-species", exact_by), (f"empirical-by-species:{h5}", exact_by),
                        (f"empirical:{h5}", exact_pooled)):
        assert main(["model", "--gaps", spec, "--samples", "100000", "--seed", "2", "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["radii"] == [0.5, 0.3]
        for key in ("phi_mean", "phi_var", "n_mean"):
            assert abs(out[key] - exact[key]) < 4.5 * out[key + "_se"], (spec, key, out[key], exact[key])
    assert abs(exact_by["phi_mean"] - exact_pooled["phi_mean"]) > 10 * out["phi_mean_se"]
    # compare: the run's own gaps by species, beside the paper's four
    assert main(["compare", str(h5), "--gaps", "empirical", "--gaps", "empirical-by-species", "--gaps", "delta:0.5",
                 "--samples", "100000", "--seed", "2", "--json"]) == 0
    run = json.loads(capsys.readouterr().out)["runs"][0]
    assert set(run["models"]) == {"empirical", "empirical-by-species", "delta:0.5"}
    by = run["models"]["empirical-by-species"]
    assert abs(by["phi_mean"] - exact_by["phi_mean"]) < 4.5 * by["phi_mean_se"]
    assert run["models"]["delta:0.5"]["s_mean"] == pytest.approx(0.15)  # 0.5 r_S of r_S = 0.3
    assert run["measured"]["s_mean_rs"] == pytest.approx(run["measured"]["s_mean"] / 0.3)


def test_cli_by_species_needs_types_that_name_the_radii(tmp_path, capsys):
    h5 = _bidisperse_lattice(tmp_path, types=False)
    capsys.readouterr()
    assert main(["model", "--gaps", f"empirical:{h5}:by-species"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "by-species': gaps by species need one radius per particle type; type 1 has 2 radii (0.3, 0.5)" in err
    assert main(["compare", str(h5), "--gaps", "empirical-by-species"]) == 2
    assert "type 1 has 2 radii" in capsys.readouterr().err
    assert main(["model", "--gaps", f"empirical:{h5}", "--samples", "100"]) == 0  # pooled needs no species
