"""A P(s) family is declared once: one `register(GapFamily(...))` call makes `granopack model
--gaps`, `--sweep`, the campaign file's `model.gaps`, a campaign point's models and `compare`
accept it. The family is registered in a subprocess, which then runs the real command line.

Oracle: with every gap 0 ("touching"), equal disks close up hexagonally: six neighbours of
angle 2 arcsin(1/2) = π/3 fill 2π exactly, and the half-gap cell is the hexagon of area
6 tan(π/6) r², so φ = π / (2√3) for every sample, σ² = 0 and n = 6 (Puckett et al., Eq. 1 and 4).
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import pytest

from granopack.families import GAP_FAMILIES

DRIVER = """
import sys
from granopack.families import Delta, GapFamily, register

register(GapFamily(
    "touching", "P^0(s)", "every gap 0, times S (S = 0 only)", ("S",),
    make=lambda s: Delta(0.0 * s), from_measured=lambda measured, r_small: Delta(0.0), sweepable=True))

if __name__ == "__main__":  # campaign workers are spawned: they re-import this file, registering it too
    from granopack.cli import main

    sys.exit(main(sys.argv[1:]))
"""


def granopack(tmp_path: Path, *argv: str) -> subprocess.CompletedProcess:
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER, encoding="utf-8")
    return subprocess.run([sys.executable, str(driver), *argv], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600, env={**os.environ, "PYTHONHASHSEED": "0"})


def test_the_registry_alone_makes_model_accept_a_new_family(tmp_path):
    assert "touching" not in GAP_FAMILIES  # registered in the subprocess only
    out = granopack(tmp_path, "model", "--gaps", "touching:1", "--radii", "1", "--weights", "1",
                    "--samples", "3000", "--json")
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["phi_mean"] == pytest.approx(math.pi / (2 * math.sqrt(3)), abs=1e-12)
    assert res["phi_var"] == pytest.approx(0.0, abs=1e-20) and res["n_mean"] == 6.0
    sweep = granopack(tmp_path, "model", "--sweep", "touching", "--from", "0", "--to", "1", "--steps", "2",
                      "--radii", "1", "--weights", "1", "--samples", "1000", "--json")
    assert sweep.returncode == 0, sweep.stderr
    assert json.loads(sweep.stdout)["n_mean"] == [6.0, 6.0]
    # without the registration, the same spec is refused with the family list
    plain = subprocess.run([sys.executable, "-m", "granopack", "model", "--gaps", "touching:1"],
                           capture_output=True, text=True, timeout=120)
    assert plain.returncode == 2 and "gap family 'touching' is not a valid option" in plain.stderr


def test_the_registry_alone_makes_a_campaign_accept_a_new_family(tmp_path):
    (tmp_path / "c.toml").write_text(textwrap.dedent("""
        [campaign]
        name = "touching"
        seed = 1
        output = "out"

        [engine]
        name = "lammps"
        n = 300
        phi = 0.7
        growth_steps = 4000
        timeout = 300

        [sweep]
        mu = [0.5]

        [model]
        gaps = ["touching", "delta"]
        samples = 2000
        """), encoding="utf-8")
    run = granopack(tmp_path, "campaign", "c.toml", "--json")
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["done"] == 1
    (result,) = (tmp_path / "out" / "runs").glob("*/result.h5")
    with h5py.File(result, "r") as h5:
        assert set(h5["model"]) == {"touching", "delta"}
        # every gap 0: each neighbour occupies at least as much angle as at the delta law's
        # mean measured gap, so no more neighbours fit, and the cells are denser
        assert h5["model/touching"].attrs["n_mean"] <= h5["model/delta"].attrs["n_mean"]
        assert h5["model/touching"].attrs["phi_mean"] > h5["model/delta"].attrs["phi_mean"]
    refused = subprocess.run([sys.executable, "-m", "granopack", "campaign", "c.toml", "--dry-run"],
                             cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and "model.gaps[0] 'touching' is not a valid option" in refused.stderr


SPECIES_DRIVER = """
import sys
from granopack.families import Delta, GapFamily, register

# a family that needs the species of each gap: every gap is the smallest measured gap between two
# disks of the smallest radius
register(GapFamily(
    "small-small-min", "P^SS(s)", "every gap the smallest small-small gap",
    from_measured=lambda m, r_small: Delta(m.samples[(m.pair_radii == m.pair_radii.min()).all(axis=1)].min()),
    by_species=True, default=False))

from granopack.cli import main

sys.exit(main(sys.argv[1:]))
"""


def test_a_family_declared_by_species_is_handed_the_pair_radii(tmp_path):
    # a triangular lattice with centres 1 apart, r = 0.5 (type 1) and r = 0.3 (type 2): every
    # small-small gap is 1 - 0.6 = 0.4, by geometry
    from factories import dump_frame, hexagonal_lattice, write_text
    from granopack.cli import main

    pos, _, box = hexagonal_lattice(6, 6, radius=0.5)
    small = __import__("numpy").arange(36) % 3 == 0
    rad = __import__("numpy").where(small, 0.3, 0.5)
    dump = write_text(tmp_path / "hex.dump", dump_frame(pos, rad, box.lo, box.hi, types=1 + small))
    assert main(["analyze", str(dump), "-o", str(tmp_path / "hex.h5")]) == 0
    driver = tmp_path / "driver.py"
    driver.write_text(SPECIES_DRIVER, encoding="utf-8")
    for argv in (["model", "--gaps", "small-small-min:hex.h5"], ["compare", "hex.h5", "--gaps", "small-small-min"]):
        out = subprocess.run([sys.executable, str(driver), *argv, "--samples", "200", "--json"], cwd=tmp_path,
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        res = json.loads(out.stdout)
        res = res["runs"][0]["models"]["small-small-min"] if argv[0] == "compare" else res
        assert res["s_mean"] == pytest.approx(0.4, abs=1e-9) and res["s_mean_rs"] == pytest.approx(0.4 / 0.3)
