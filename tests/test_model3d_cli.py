"""`granopack model --dim 3`, `granopack compare --dim 3` and `compare_runs` on a 3D analysis.

Oracles: equal spheres with a δ gap have a closed form (written here with trigonometry); the
measured φ of an FCC lattice with gap g is (4/3)π r³ / V with V = (2r + g)³ / √2, the rhombic
dodecahedron of nearest-neighbour distance 2r + g, and its every gap is g. The 3D analysis is
the real one: the lattice written as a LAMMPS dump and read by `granopack analyze -o`.
"""
import json
import math
import os

import numpy as np
import pytest

from factories import dump_frame, hexagonal_lattice, write_text
from granopack.cli import main
from granopack.compare import compare_runs
from granopack.errors import InputError
from granopack.stats import Measured
from granopack.store import read_analysis

FOUR_PI = 4 * math.pi


def mono_3d(r, s, rule="paper"):
    """n and φ of equal spheres at gap s (cones closed at r + s/2)."""
    omega = 2 * math.pi * (1 - math.cos(math.asin(r / (2 * r + s))))
    n = math.floor(FOUR_PI / omega)
    f = {"paper": 1 + (FOUR_PI - n * omega) / FOUR_PI, "exact": FOUR_PI / (n * omega)}[rule]
    half = math.acos(1 - f * omega / (2 * math.pi))
    return n, 4 / 3 * math.pi * r ** 3 / (n * math.pi / 3 * (r + s / 2) ** 3 * math.tan(half) ** 2)


def fcc_phi(r, g):
    return 4 / 3 * math.pi * r ** 3 * math.sqrt(2) / (2 * r + g) ** 3


def model_json(capsys, *argv):
    assert main(["model", *map(str, argv), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def one_line_error(capsys, argv, pattern):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and __import__("re").search(pattern, err), err


# ------------------------------------------------------------------ model --dim 3

@pytest.mark.parametrize("rule", ["paper", "exact"])
def test_touching_spheres_closed_form(capsys, rule):
    out = model_json(capsys, "--dim", 3, "--gaps", "delta:0", "--radii", 1, "--redistribute", rule, "--samples", 500)
    n, phi = mono_3d(1.0, 0.0, rule)
    assert n == 14 and out["n_mean"] == 14 and out["dim"] == 3
    assert out["phi_mean"] == pytest.approx(phi, rel=1e-12) and out["phi_var"] < 1e-24
    if rule == "exact":
        assert out["phi_mean"] == pytest.approx(72 / 91, rel=1e-12)


def test_gap_in_r_s_and_in_length_are_the_same_model(capsys):
    # s = 1.0 around spheres of r = 2: 0.5 r_S or 1.0 in length
    rs = model_json(capsys, "--dim", 3, "--gaps", "delta:0.5", "--radii", 2, "--samples", 300)
    length = model_json(capsys, "--dim", 3, "--gaps", "delta:1.0", "--gap-unit", "length", "--radii", 2,
                        "--samples", 300)
    n, phi = mono_3d(2.0, 1.0)
    for out in (rs, length):
        assert out["n_mean"] == n and out["phi_mean"] == pytest.approx(phi, rel=1e-12) and out["s_mean"] == 1.0


def test_sweep_in_3d(capsys):
    out = model_json(capsys, "--dim", 3, "--sweep", "delta", "--from", 0, "--to", 1, "--steps", 3, "--radii", 1,
                     "--samples", 200)
    assert out["dim"] == 3 and out["n_mean"][0] == 14
    for k, s in enumerate((0.0, 0.5, 1.0)):
        n, phi = mono_3d(1.0, s)
        assert out["n_mean"][k] == n and out["phi_mean"][k] == pytest.approx(phi, rel=1e-12)


def test_the_table_says_3d_and_the_2d_table_does_not(capsys):
    assert main(["model", "--dim", "3", "--gaps", "exponential:0.28", "--samples", "2000"]) == 0
    text = capsys.readouterr().out
    assert "dim       3 (spheres" in text
    assert main(["model", "--gaps", "exponential:0.28", "--samples", "2000"]) == 0
    assert "dim" not in capsys.readouterr().out
    assert "dim" not in model_json(capsys, "--gaps", "exponential:0.28", "--samples", 200)


def test_plot_in_3d(capsys, tmp_path):
    out = model_json(capsys, "--dim", 3, "--gaps", "exponential:0.28", "--samples", 2000, "--plot", tmp_path)
    (path,) = out["plots"]
    assert os.path.basename(path) == "model_exponential_0.28.png" and os.path.getsize(path) > 10_000


@pytest.mark.parametrize("argv, pattern", [
    (["--dim", "4"], r"--dim 4 is not a valid option\. Please choose one of 2, 3"),
    (["--dim", "x"], r"--dim"),
])
def test_bad_dimension_is_one_line(capsys, argv, pattern):
    one_line_error(capsys, ["model", "--gaps", "delta:0", *argv], pattern)


# ------------------------------------------------------------------ a 2D file, a 3D model

@pytest.fixture(scope="module")
def hex_file(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hex3d")
    pos, rad, box = hexagonal_lattice(6, 6, radius=1.0, gap=0.3)
    dump = write_text(tmp / "hex.dump", dump_frame(pos, rad, box.lo, box.hi))
    out = tmp / "hex.h5"
    assert main(["analyze", str(dump), "-o", str(out), "--json"]) == 0
    return out


def test_a_3d_model_refuses_a_2d_analysis(capsys, hex_file):
    pattern = r"is a 2D analysis and the model is 3D; use --dim 2"
    one_line_error(capsys, ["compare", str(hex_file), "--dim", "3", "--samples", "100"], pattern)
    one_line_error(capsys, ["model", "--dim", "3", "--gaps", f"empirical:{hex_file}", "--samples", "100"], pattern)
    assert main(["compare", str(hex_file), "--samples", "100", "--json"]) == 0  # the 2D model is fine
    assert "dim" not in json.loads(capsys.readouterr().out)


# ------------------------------------------------------------------ a 3D analysis, end to end

R, GAP = 1.0, 0.2


@pytest.fixture(scope="module")
def fcc_file(tmp_path_factory):
    """`granopack analyze -o` of a periodic FCC lattice of spheres r = 1 with every gap 0.2."""
    tmp = tmp_path_factory.mktemp("fcc3d")
    a = math.sqrt(2) * (2 * R + GAP)  # cubic cell edge: nearest neighbours 2r + g apart
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    cells = np.array([(i, j, k) for i in range(3) for j in range(3) for k in range(3)], float)
    pos = ((cells[:, None, :] + basis[None, :, :]).reshape(-1, 3) + 0.25) * a
    lines = ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", str(len(pos)), "ITEM: BOX BOUNDS pp pp pp"]
    lines += [f"0 {3 * a!r}"] * 3 + ["ITEM: ATOMS id type x y z radius"]
    lines += [f"{k + 1} 1 {x!r} {y!r} {z!r} {R!r}" for k, (x, y, z) in enumerate(pos.tolist())]
    (tmp / "fcc.dump").write_text("\n".join(lines) + "\n")
    out = tmp / "fcc.h5"
    assert main(["analyze", str(tmp / "fcc.dump"), "-o", str(out), "--length-unit", "mm"]) == 0
    return out


def test_compare_a_3d_lattice_against_the_3d_closed_forms(capsys, fcc_file, tmp_path):
    assert main(["compare", str(fcc_file), "--dim", "3", "--samples", "1000", "--json", "--plot", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["dim"] == 3
    (run,) = out["runs"]
    measured = fcc_phi(R, GAP)
    assert run["measured"]["phi_mean"] == pytest.approx(measured, rel=1e-9) and run["measured"]["n_mean"] == 12
    assert run["measured"]["s_mean"] == pytest.approx(GAP, rel=1e-9)
    n, phi = mono_3d(R, GAP)
    for key in ("empirical", "empirical-cut", "delta"):  # all three are δ(s − 0.2) here
        m = run["models"][key]
        assert m["n_mean"] == n and m["phi_mean"] == pytest.approx(phi, rel=1e-9) and m["dim"] == 3
        assert m["d_phi_mean"] == pytest.approx(phi - measured, rel=1e-6)
    assert n > 12  # the model's neighbours are not the lattice's 12 (docs/model.md: the kissing number)
    assert len(out["plots"]) == 3 and all(os.path.getsize(p) > 10_000 for p in out["plots"])


@pytest.mark.parametrize("dim", [["--dim", 3], []])  # without --dim: the file's own dimension
def test_model_of_a_3d_file(capsys, fcc_file, dim):
    out = model_json(capsys, *dim, "--gaps", f"empirical:{fcc_file}", "--samples", 500)
    n, phi = mono_3d(R, GAP)
    assert out["n_mean"] == n and out["phi_mean"] == pytest.approx(phi, rel=1e-9) and out["length_unit"] == "mm"
    assert out["dim"] == 3


def test_compare_takes_the_dimension_of_its_file(capsys, fcc_file, hex_file):
    assert main(["compare", str(fcc_file), "--samples", "300", "--gaps", "delta", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["dim"] == 3 and out["runs"][0]["models"]["delta"]["n_mean"] == mono_3d(R, GAP)[0]
    assert main(["compare", str(hex_file), "--samples", "300", "--gaps", "delta", "--json"]) == 0
    assert "dim" not in json.loads(capsys.readouterr().out)  # a 2D file: the 2D model
    assert model_json(capsys, "--gaps", "delta:0.3", "--samples", 100).get("dim", 2) == 2  # no file: 2D


def test_a_2d_model_refuses_a_3d_analysis(capsys, fcc_file):
    pattern = r"is a 3D analysis and the model is 2D; use --dim 3"
    one_line_error(capsys, ["compare", str(fcc_file), "--dim", "2", "--samples", "100"], pattern)
    one_line_error(capsys, ["model", "--dim", "2", "--gaps", f"empirical:{fcc_file}", "--samples", "100"], pattern)
    with pytest.raises(InputError, match=r"fcc.h5: run 0 \(.*fcc.dump\) is a 3D analysis and the model is 2D; "
                                         r"use --dim 3"):
        compare_runs(read_analysis(fcc_file).pooled, "fcc.h5", samples=100)


def test_a_file_spec_must_have_the_model_dimension(fcc_file):
    def load(path):
        dim = 3 if "3d" in str(path) else 2
        return Measured(gaps=np.full(50, GAP), r_small=R, radii=np.array([R]), weights=np.array([50]),
                        length_unit="mm", dim=dim)

    pooled = read_analysis(fcc_file).pooled
    ok = compare_runs(pooled, "fcc.h5", specs=["empirical:other3d.h5"], load=load, samples=200, dim=3)
    assert ok["runs"][0]["models"]["empirical:other3d.h5"]["n_mean"] == mono_3d(R, GAP)[0]
    with pytest.raises(InputError, match=r"other2d.h5 is a 2D analysis and the model is 3D; use --dim 2"):
        compare_runs(pooled, "fcc.h5", specs=["empirical:other2d.h5"], load=load, samples=200, dim=3)


@pytest.mark.parametrize("dim", [1, 4, "3"])
def test_compare_runs_checks_the_dimension(fcc_file, dim):
    with pytest.raises(InputError, match="dim"):
        compare_runs(read_analysis(fcc_file).pooled, "fcc.h5", samples=100, dim=dim)


def test_analyze_table_names_the_solid_angles_of_spheres(capsys, fcc_file):
    assert main(["analyze", str(fcc_file.parent / "fcc.dump")]) == 0
    table = capsys.readouterr().out
    beta = math.asin(R / (2 * R + GAP))  # every neighbour's cap: sin β = r_j / (r_j + r_c + s_j)
    rows = dict(line.rsplit("  ", 1) for line in table.splitlines() if "  " in line)
    for which in ("min", "max"):
        value = float(rows[f"Ω_j {which} / π (solid angle, sr)"].strip())
        assert value == pytest.approx(2 * (1 - math.cos(beta)), rel=1e-5)  # Ω_j = 2π (1 − cos β_j), over π
    assert "Θ_j" not in table
