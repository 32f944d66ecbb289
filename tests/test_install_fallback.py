"""An install without the compiled extension: the qhull fallback of the tessellation, and doctor.

Fast: the fallback's triangulation (granopack/_triangulation_qhull.py) gives CGAL's cells on
the same input, in this process (both backends are here); its regularity check refuses a wrong
triangulation; `granopack doctor` finds what PATH holds.
Slow: a fresh virtual environment, ``pip install`` of a clean copy of the checkout with
``GRANOPACK_NO_EXTENSION=1`` (build isolation: setuptools and pybind11, and the dependencies,
from the configured package index); there the tessellation oracles of
tests/test_tessellation_{laguerre,lammps,triclinic}.py and tests/test_tessellation3d{,_triclinic}.py
pass, doctor says qhull, and `granopack run` (the real lmp) and `granopack analyze` work end to
end, with cell areas equal to the compiled path's to 1e-10.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tarfile
import warnings
from pathlib import Path

import numpy as np
import pytest

import granopack.tessellation as tessellation
from granopack import Box, laguerre
from granopack import _triangulation_qhull as qhull
from granopack.cli.doctor import report
from granopack.synthetic import bidisperse_disks

ROOT = Path(__file__).resolve().parents[1]
GRANOPACK = Path(sys.executable).with_name("granopack")

pytestmark = pytest.mark.skipif(tessellation.BACKEND != "cgal", reason="compares the fallback with the compiled backend")


@pytest.fixture
def fallback(monkeypatch):
    """This process's tessellation on the qhull fallback (its once-per-process notice silenced):
    qhull's triangulation and the NumPy strip, as without the compiled extension."""
    monkeypatch.setattr(tessellation, "regular_triangulation", qhull.regular_triangulation)
    monkeypatch.setattr(tessellation, "_compiled", None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", qhull.BackendNotice)
        yield


def _cells(pos, rad, box, workers=1):
    t = laguerre(pos, rad, box, workers=workers)
    return t.areas.copy(), t.pairs.copy(), t.empty.copy()


@pytest.mark.parametrize("periodic, phi, relax, workers", [
    (True, 0.74, 50, 1), (False, 0.74, 50, 2), (True, 0.85, 0, 1),  # the last overlaps: empty cells
])
def test_fallback_gives_the_compiled_cells(fallback, monkeypatch, periodic, phi, relax, workers):
    pos, rad, box = bidisperse_disks(3000, phi, seed=7, periodic=periodic, radii=(0.43, 0.29), relax_iterations=relax)
    ours = _cells(pos, rad, box, workers)
    monkeypatch.undo()  # CGAL again
    areas, pairs, empty = _cells(pos, rad, box, workers)
    assert tessellation.regular_triangulation is not qhull.regular_triangulation
    np.testing.assert_allclose(ours[0], areas, rtol=1e-10, atol=1e-12 * box.area / len(rad))
    np.testing.assert_array_equal(ours[1], pairs)
    np.testing.assert_array_equal(ours[2], empty)
    if relax == 0:
        assert empty.any()  # the case is the one it claims to be
    assert abs(ours[0].sum() / box.area - 1) < 1e-13


def test_regularity_check_refuses_the_wrong_diagonal():
    # four points of a convex quadrilateral that is not cocircular: of its two diagonals one is
    # regular; the triangulation with the other must be refused
    xy = np.array([(0.0, 0.0), (1.0, 0.0), (1.2, 1.0), (0.0, 0.8)])
    lifted = np.column_stack((xy, (xy * xy).sum(1)))
    faces, edges = qhull.regular_triangulation(xy, np.zeros(4), 4)
    good = {tuple(sorted(f)) for f in faces.tolist()}
    assert len(good) == 2
    bad = [(0, 1, 2), (0, 2, 3)] if (0, 1, 3) in good else [(0, 1, 3), (1, 2, 3)]
    faces = np.array(bad)
    normals = np.cross(lifted[faces[:, 1]] - lifted[faces[:, 0]], lifted[faces[:, 2]] - lifted[faces[:, 0]])
    normals *= -np.sign(normals[:, 2:3])  # outward normals of lower faces point down
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    equations = np.column_stack((normals, -(normals * lifted[faces[:, 0]]).sum(1)))
    # neighbour k of face f is the face opposite its corner k: the other face, across the diagonal
    shared = [set(faces[0]) & set(faces[1])]
    neighbours = np.full((2, 3), 2)  # 2: the "no face" row (not lower)
    for f in (0, 1):
        k = next(k for k in range(3) if faces[f, k] not in shared[0])
        neighbours[f, k] = 1 - f
    info = np.array([0, 1, -1])
    lower = np.array([True, True, False])
    with pytest.raises(RuntimeError, match="not regular"):
        qhull._check_regular(lifted, equations, faces, neighbours, info, lower)
    qhull._check_regular(lifted, equations, faces, neighbours, info, np.array([False, False, False]))  # nothing to check


def test_notice_is_said_once_per_process(monkeypatch):
    monkeypatch.setattr(qhull, "_noticed", False)
    pos, rad, box = bidisperse_disks(50, 0.7, seed=1)
    monkeypatch.setattr(tessellation, "regular_triangulation", qhull.regular_triangulation)
    monkeypatch.setattr(tessellation, "_compiled", None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        laguerre(pos, rad, box)
        laguerre(pos, rad, box)
    notices = [w for w in caught if issubclass(w.category, qhull.BackendNotice)]
    assert len(notices) == 1 and "qhull" in str(notices[0].message) and "CGAL" in str(notices[0].message)


def test_doctor_reports_what_path_holds(tmp_path):
    out = subprocess.run([str(GRANOPACK), "doctor", "--json"], capture_output=True, text=True, timeout=120, check=True)
    found = json.loads(out.stdout)
    assert found["backend"] == "cgal" and found["dump_parser"] == "compiled" and found["model_sampler"] == "compiled" and found["python"] == ".".join(map(str, sys.version_info[:3]))
    assert found["engines"]["lammps"]["lmp"] == shutil.which("lmp")
    assert found["batch_systems"]["slurm"] == {c: shutil.which(c) for c in ("sbatch", "squeue", "scancel")}
    assert found["libraries"]["numpy"] == np.__version__
    # a PATH holding only a fake sbatch: that one is found, nothing else
    (tmp_path / "sbatch").write_text("#!/bin/sh\n")
    (tmp_path / "sbatch").chmod(0o755)
    env = {**os.environ, "PATH": str(tmp_path)}
    out = subprocess.run([str(GRANOPACK), "doctor"], capture_output=True, text=True, timeout=120, env=env, check=True)
    assert f"batch system slurm: sbatch {tmp_path / 'sbatch'}, squeue not found, scancel not found" in out.stdout
    assert "engine lammps: lmp not found, mpirun not found" in out.stdout
    assert "tessellation backend: cgal" in out.stdout


def _clean_copy(dest: Path) -> Path:
    """The checkout's files as a clone has them (tracked, and new ones not ignored), no build output."""
    names = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                           capture_output=True, check=True, timeout=60).stdout.decode().split("\0")
    dest.mkdir()
    with tarfile.open(dest / "src.tar", "w") as tar:
        for name in filter(None, names):
            if (ROOT / name).is_file():
                tar.add(ROOT / name, arcname=name)
    with tarfile.open(dest / "src.tar") as tar:
        tar.extractall(dest / "src", filter="data")
    return dest / "src"


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("lmp") is None, reason="needs the real lmp")
def test_install_without_the_extension_passes_the_oracles_and_the_cli(tmp_path):
    src = _clean_copy(tmp_path / "clone")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    python, env = venv / "bin" / "python", {**os.environ, "GRANOPACK_NO_EXTENSION": "1"}
    env.pop("PYTHONPATH", None)
    pip = subprocess.run([str(python), "-m", "pip", "install", "-q", f"{src}[test]"], capture_output=True, text=True,
                         env=env, timeout=1800)
    assert pip.returncode == 0, pip.stderr[-3000:]
    probe = subprocess.run([str(python), "-c", "import granopack, granopack.tessellation as t; "
                            "print(granopack.__file__, t.BACKEND)"], capture_output=True, text=True, timeout=120,
                           cwd=tmp_path, check=True).stdout.split()
    assert probe[0].startswith(str(venv)) and probe[1] == "qhull"
    assert subprocess.run([str(python), "-c", "import granopack._regular"], capture_output=True, cwd=tmp_path,
                          timeout=120).returncode != 0
    doctor = json.loads(subprocess.run([str(venv / "bin" / "granopack"), "doctor", "--json"], capture_output=True,
                                       text=True, timeout=120, check=True, cwd=tmp_path).stdout)
    assert doctor["backend"] == "qhull" and "CGAL" in doctor["backend_note"] and doctor["dump_parser"] == "numpy" and doctor["model_sampler"] == "numpy"
    assert not doctor["backend_3d"] and doctor["backend_3d_note"].startswith("3D tessellation: qhull")

    # the tessellation oracles, under the installed fallback (pytest's script: the checkout's
    # granopack/ folder is not on its path, the installed package is); those of 3D cell bounds
    # and the workers' bitwise independence run on the same fallback in tests/test_tessellation3d_qhull.py
    oracles = subprocess.run([str(venv / "bin" / "pytest"), "-q", "-p", "no:cacheprovider",
                              "tests/test_tessellation_laguerre.py", "tests/test_tessellation_lammps.py",
                              "tests/test_tessellation_triclinic.py", "tests/test_tessellation3d.py",
                              "tests/test_tessellation3d_triclinic.py"],
                             capture_output=True, text=True, cwd=src, timeout=1800)
    assert oracles.returncode == 0, oracles.stdout[-3000:]
    assert " passed" in oracles.stdout and "failed" not in oracles.stdout and "skipped" not in oracles.stdout
    assert "site-packages/granopack/tessellation.py" in oracles.stdout  # the notice: the installed fallback ran

    # the CLI end to end: a real LS packing grown by lmp, then analysed
    cli = venv / "bin" / "granopack"
    run = subprocess.run([str(cli), "run", "--engine", "lammps", "--n", "1000", "--phi", "0.76", "--mu", "0.5",
                          "--seed", "3", "--growth-steps", "20000", "-o", str(tmp_path / "ls"), "--json"],
                         capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stderr.count("tessellation backend: qhull") == 1
    dump = tmp_path / "ls" / "final.dump"
    analysed = subprocess.run([str(cli), "analyze", str(dump), "-o", str(tmp_path / "fallback.h5"), "--json"],
                              capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert analysed.returncode == 0, analysed.stderr
    assert "granopack analyze: warning: tessellation backend: qhull" in analysed.stderr
    compiled = subprocess.run([str(GRANOPACK), "analyze", str(dump), "--json"], capture_output=True, text=True,
                              timeout=600, check=True)
    a, b = json.loads(analysed.stdout), json.loads(compiled.stdout)
    for key in ("phi_mean", "phi_var", "s_mean_rs", "n_mean", "n_particles", "n_empty"):
        assert a[key] == pytest.approx(b[key], rel=1e-10), key

    from granopack.io import read_packings
    from granopack.store import read_analysis

    (packing,) = read_packings(dump)
    cells = laguerre(packing.positions, packing.radii, packing.box)  # the compiled backend, here
    assert tessellation.BACKEND == "cgal"
    pooled = read_analysis(tmp_path / "fallback.h5").pooled
    by_id = dict(zip(packing.ids.tolist(), cells.areas.tolist()))
    expected = np.array([by_id[i] for i in pooled.phi_ids.tolist()])
    assert pooled.phi_ids.size == 1000
    np.testing.assert_allclose(pooled.cell_areas, expected, rtol=1e-10)
