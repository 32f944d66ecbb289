"""`granopack model --gaps empirical:FILE.h5[:cut]` and `granopack compare FILE.h5` on files
written by `granopack analyze -o` from generated packings.

Oracles: a hexagonal lattice with gap g has every gap = g, so P^exp = δ(s − g) and the model has
the monodisperse closed form; the measured φ of the lattice is π r² / ((√3/2)(2r+g)²). For the
random bidisperse packing the gaps and radii are read back with h5py directly (not through
granopack.store).
"""
import json
import math

import h5py
import numpy as np
import pytest

from factories import dump_frame, hexagonal_lattice, write_text
from granopack.cli import main
from granopack.synthetic import bidisperse_disks

TWO_PI = 2 * math.pi


def analysed(tmp_path, name, frames_by_file):
    """Write one dump per entry of `frames_by_file` and run `granopack analyze -o`."""
    dumps = []
    for k, frames in enumerate(frames_by_file):
        text = "".join(dump_frame(pos, rad, box.lo, box.hi, timestep=t, types=np.where(rad > rad.min(), 2, 1))
                       for t, (pos, rad, box) in enumerate(frames))
        dumps.append(str(write_text(tmp_path / f"{name}{k}.dump", text)))
    out = tmp_path / f"{name}.h5"
    assert main(["analyze", *dumps, "-o", str(out), "--json"]) == 0
    return out


@pytest.fixture(scope="module")
def hex_file(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hex")
    return analysed(tmp, "hex", [[hexagonal_lattice(6, 6, radius=1.0, gap=0.3)]])


@pytest.fixture(scope="module")
def wide_hex_file(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("widehex")
    return analysed(tmp, "wide", [[hexagonal_lattice(6, 6, radius=1.0, gap=1.2)]])


@pytest.fixture(scope="module")
def random_file(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("random")
    a = [bidisperse_disks(150, 0.74, seed=k) for k in range(2)]
    b = [bidisperse_disks(150, 0.78, seed=7)]
    return analysed(tmp, "rand", [a, b])


def mono_phi(r, s, redistribute="paper"):
    theta = 2 * math.asin(r / (2 * r + s))
    n = math.floor(TWO_PI / theta)
    ex = TWO_PI - n * theta
    tilde = {"paper": theta * (1 + ex / TWO_PI), "exact": TWO_PI / n}[redistribute]
    return n, math.pi * r * r / (n * (r + s / 2) ** 2 * math.tan(tilde / 2))


def file_gaps(path):
    with h5py.File(path, "r") as h5:
        gaps = np.concatenate([h5["runs"][r]["pairs"]["gap"][()] for r in sorted(h5["runs"])])
        radii = np.concatenate([h5["runs"][r]["particles"]["radius"][()] for r in sorted(h5["runs"])])
    return gaps, radii


def model_json(capsys, *argv):
    assert main(["model", *map(str, argv), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


# ------------------------------------------------------------------ model --gaps empirical:

@pytest.mark.parametrize("suffix", ["", ":cut"])
@pytest.mark.parametrize("redistribute", ["paper", "exact"])
def test_empirical_gaps_of_a_lattice_give_the_closed_form(capsys, hex_file, suffix, redistribute):
    out = model_json(capsys, "--gaps", f"empirical:{hex_file}{suffix}", "--radii", "1", "--samples", "2000",
                     "--redistribute", redistribute)
    n, phi = mono_phi(1.0, 0.3, redistribute)
    assert out["n_mean"] == n and out["phi_mean"] == pytest.approx(phi, rel=1e-12)
    assert out["s_mean"] == pytest.approx(0.3, rel=1e-12) and out["phi_var"] < 1e-20


def test_cut_keeps_gaps_below_r_small(capsys, wide_hex_file):
    # every gap is 1.2 > r_S = 1: the full law works, the cut one has nothing left
    out = model_json(capsys, "--gaps", f"empirical:{wide_hex_file}", "--radii", "1", "--samples", "200")
    assert out["n_mean"] == mono_phi(1.0, 1.2)[0]
    assert main(["model", "--gaps", f"empirical:{wide_hex_file}:cut", "--radii", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "none of the 108 gaps is below the cut 1" in err and str(wide_hex_file) in err


def test_negative_gaps_of_overlapping_disks(capsys, random_file):
    gaps, radii = file_gaps(random_file)
    assert (gaps < 0).any()  # the synthetic packings keep some overlaps
    assert main(["model", "--gaps", f"empirical:{random_file}", "--negative-gaps", "error"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{(gaps < 0).sum()} of {gaps.size} are negative" in err
    assert "--negative-gaps" in err
    drop = model_json(capsys, "--gaps", f"empirical:{random_file}", "--negative-gaps", "drop", "--samples", "500")
    assert drop["s_mean"] == pytest.approx(gaps[gaps >= 0].mean(), rel=1e-12)
    clip = model_json(capsys, "--gaps", f"empirical:{random_file}", "--negative-gaps", "clip", "--samples", "500")
    assert clip["s_mean"] == pytest.approx(np.maximum(gaps, 0).mean(), rel=1e-12)
    default = model_json(capsys, "--gaps", f"empirical:{random_file}", "--samples", "500")
    assert default == clip  # overlaps count as contacts unless told otherwise
    cut = model_json(capsys, "--gaps", f"empirical:{random_file}:cut", "--negative-gaps", "clip", "--samples", "500")
    g = np.maximum(gaps, 0)
    assert cut["s_mean"] == pytest.approx(g[g < radii.min()].mean(), rel=1e-12)


@pytest.mark.parametrize("make, match", [
    (lambda tmp: tmp / "missing.h5", r"missing.h5: no such file"),
    (lambda tmp: write_text(tmp / "text.h5", "not hdf5\n"), r"text.h5 is not a readable HDF5 file"),
])
def test_bad_files_are_one_line_and_exit_2(capsys, tmp_path, make, match):
    path = make(tmp_path)
    for argv in (["model", "--gaps", f"empirical:{path}"], ["compare", str(path)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and __import__("re").search(match, err), err


# ------------------------------------------------------------------ compare

def test_compare_a_lattice_against_the_closed_forms(capsys, hex_file):
    assert main(["compare", str(hex_file), "--radii", "1", "--samples", "2000", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    (run,) = out["runs"]
    measured = math.pi / (math.sqrt(3) / 2 * 2.3**2)
    assert run["measured"]["phi_mean"] == pytest.approx(measured, rel=1e-12)
    assert run["measured"]["s_mean"] == pytest.approx(0.3, rel=1e-12) and run["measured"]["r_small"] == 1.0
    n, phi = mono_phi(1.0, 0.3)
    for key in ("empirical", "empirical-cut", "delta"):  # all three are δ(s − 0.3) here
        m = run["models"][key]
        assert m["n_mean"] == n and m["phi_mean"] == pytest.approx(phi, rel=1e-12)
        assert m["d_phi_mean"] == pytest.approx(phi - measured, rel=1e-9)
        assert m["ks"] == 1.0 and m["wasserstein"] == pytest.approx(abs(phi - measured), rel=1e-9)
    assert run["models"]["exponential"]["phi_var"] > 1e-4


def test_compare_runs_use_their_own_radii(capsys, random_file, tmp_path):
    gaps, radii = file_gaps(random_file)
    assert main(["compare", str(random_file), "--negative-gaps", "clip", "--samples", "3000",
                 "--plot", str(tmp_path / "plots"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["n_frames"] for r in out["runs"]] == [2, 1]
    with h5py.File(random_file, "r") as h5:
        first = h5["runs"]["0000"]["particles"]["radius"][()]
    values, counts = np.unique(first, return_counts=True)
    run0 = out["runs"][0]
    assert run0["radii"] == values[::-1].tolist()
    assert run0["weights"] == pytest.approx((counts[::-1] / counts.sum()).tolist())
    for run in out["runs"]:
        assert set(run["models"]) == {"empirical", "empirical-cut", "exponential", "delta"}
        for m in run["models"].values():
            assert {"phi_mean", "phi_var", "n_mean", "d_phi_mean", "d_phi_var", "ks", "wasserstein"} <= set(m)
        # δ gaps are the narrowest law
        assert run["models"]["delta"]["phi_var"] < run["models"]["exponential"]["phi_var"]
    for path in out["plots"] + [r["plot"] for r in out["runs"]]:
        with open(path, "rb") as fh:
            assert fh.read(4) == b"\x89PNG"
    assert main(["compare", str(random_file), "--negative-gaps", "clip", "--samples", "500"]) == 0
    table = capsys.readouterr().out
    assert table.count("P^exp,cut(s)") == 2 and "run 1:" in table


def test_compare_refuses_negative_gaps_when_told(capsys, random_file):
    assert main(["compare", str(random_file), "--negative-gaps", "error"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "run 0" in err and "--negative-gaps" in err


def test_empirical_from_an_analysed_packing():
    from granopack.granocentric import Empirical, simulate
    from granopack.io import Packing
    from granopack.stats import analyze

    pos, rad, box = hexagonal_lattice(6, 6, radius=1.0, gap=0.3)
    pooled = analyze([Packing(positions=pos, radii=rad, types=np.ones(36, int), ids=np.arange(1, 37), box=box)])
    for cut in (False, True):
        emp = Empirical.from_stats(pooled, cut=cut)
        assert emp.samples.size == 108 and emp.mean == pytest.approx(0.3, rel=1e-12)
        assert emp.cut == (1.0 if cut else None)
        res = simulate(emp, radii=[1.0], samples=300, seed=0)
        assert np.allclose(res.phi, mono_phi(1.0, 0.3)[1], rtol=1e-12)
    with pytest.raises(Exception, match=r"needs an object with gaps and r_small"):
        Empirical.from_stats(object())


def test_compare_pooled_takes_every_frame_of_every_file_as_one_run(capsys, random_file):
    gaps, radii = file_gaps(random_file)
    with h5py.File(random_file, "r") as h5:
        phi = np.concatenate([h5["runs"][r]["particles"]["phi"][()] for r in sorted(h5["runs"])])
    assert main(["compare", str(random_file), "--pooled", "--negative-gaps", "clip", "--samples", "2000",
                 "--gaps", "exponential", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    (run,) = out["runs"]
    m = run["measured"]
    assert run["n_frames"] == 3 and run["source"].endswith("rand0.dump and 1 more files")
    assert m["n_particles"] == phi.size and m["n_gaps"] == gaps.size
    assert m["phi_mean"] == pytest.approx(phi.mean(), rel=1e-14) and m["phi_var"] == pytest.approx(phi.var(), rel=1e-12)
    assert m["s_mean"] == pytest.approx(np.clip(gaps, 0, None).mean(), rel=1e-12)
    assert m["r_small"] == radii.min()
    values, counts = np.unique(radii, return_counts=True)
    assert run["weights"] == pytest.approx((counts[::-1] / counts.sum()).tolist())
