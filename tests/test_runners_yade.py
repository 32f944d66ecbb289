"""The YADE runner with Debian's real yade: acceptance at N = 2000, reproducibility, failures.

YADE runs its script on Debian's /usr/bin/python3; granopack reads final.dump back and checks
it with its own KD-tree, as for LAMMPS.
"""
import os
import time
from pathlib import Path

import numpy as np
import pytest

from granopack import laguerre
from granopack.contacts import max_overlap
from granopack.engines import GrowthParameters, render
from granopack.runners import (
    EngineFailedError, EngineNotFoundError, EngineTimeoutError, RelaxationError, run, run_yade,
)

pytestmark = pytest.mark.skipif(not Path("/usr/bin/yade").exists(), reason="Debian's yade is not installed")


def p_of_s_shape(packing, width=0.1, tail_width=0.2, min_count=5):
    """As in test_runners_lammps: argmax of P(s), log-linear fit of the tail s > r_S."""
    rs = packing.radii.min()
    s = laguerre(packing.positions, packing.radii, packing.box).gaps / rs
    counts, _ = np.histogram(s, bins=np.arange(min(0.0, s.min()), s.max() + width, width))
    tail, edges = np.histogram(s[s > 1.0], bins=np.arange(1.0, s.max() + tail_width, tail_width))
    keep = tail >= min_count
    x, y = 0.5 * (edges[1:] + edges[:-1])[keep], np.log(tail[keep])
    slope, icpt = np.polyfit(x, y, 1)
    r2 = 1.0 - np.sum((y - (slope * x + icpt)) ** 2) / np.sum((y - y.mean()) ** 2)
    return int(counts.argmax()), float(slope), float(r2), int(keep.sum())


def test_acceptance_n2000(tmp_path, monkeypatch):
    """The issue's YADE acceptance run: N = 2000, Φ = 0.742, μ = 0.5; nothing written outside the run folder."""
    home, cwd = tmp_path / "home", tmp_path / "cwd"
    home.mkdir(), cwd.mkdir()
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.chdir(cwd)
    params = GrowthParameters(n=2000, phi=0.742, mu=0.5, seed=1)
    result = run_yade(params, tmp_path / "run")
    packing = result.packing()
    assert packing.n_particles == 2000 and np.array_equal(np.bincount(packing.types)[1:], params.counts)
    phi = np.pi * np.sum(packing.radii**2) / packing.box.area
    assert abs(phi - 0.742) < 1e-6
    overlap = max_overlap(packing.positions, packing.radii, packing.box) / params.r_small
    assert 0 < overlap <= 1e-3
    assert result.phi == pytest.approx(phi, rel=1e-14) and result.max_overlap_rs == overlap  # Σ πr² vs π Σ r²
    assert result.report["relax"]["max_overlap_rs"] == pytest.approx(overlap, rel=1e-6)
    assert np.all(packing.positions >= 0) and np.all(packing.positions < packing.box.hi)
    argmax, slope, r2, bins = p_of_s_shape(packing)
    assert argmax == 0 and slope < 0 and r2 > 0.9 and bins >= 6, (argmax, slope, r2, bins)
    # the run folder is the only place written: YADE's IPython history went to a scratch home
    assert sorted(p.name for p in result.run_dir.iterdir()) == ["final.dump", "parameters.json", "script.py", "yade.log"]
    assert list(home.iterdir()) == [] and list(cwd.iterdir()) == []
    assert result.command[1:] == ("-j", "1", "-n", "-x", "script.py")
    assert result.input_path.read_text() == render(params, "yade")


SHORT = GrowthParameters(n=200, phi=0.742, seed=4, growth_steps=3000, dump_every=1000)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """A short growth with its trajectory (a frame every 1000 steps), by run_yade: the first run of
    the reproducibility check and the trajectory read back."""
    return run_yade(SHORT, tmp_path_factory.mktemp("yade_short") / "run")


def test_same_seed_gives_identical_output(short_run, tmp_path):
    a = short_run
    b = run("yade", SHORT, tmp_path / "b")
    assert a.dump_path.read_bytes() == b.dump_path.read_bytes()
    assert (a.run_dir / "traj.dump").read_bytes() == (b.run_dir / "traj.dump").read_bytes()
    frames = (a.run_dir / "traj.dump").read_text().count("ITEM: TIMESTEP")
    assert frames == 4


def test_growth_trajectory_is_read_back_and_radii_grow_linearly(short_run):
    from granopack.io import read_lammps_dump

    result = short_run
    frames = list(read_lammps_dump(result.run_dir / "traj.dump", radius_column="radius"))
    assert [f.timestep for f in frames] == [0, 1000, 2000, 3000]
    final = result.packing()
    for f in frames:
        scale = 1e-3 + (1 - 1e-3) * f.timestep / 3000
        np.testing.assert_allclose(f.radii, final.radii * scale, rtol=1e-9)


def test_a_python_error_in_the_script_fails_the_run(tmp_path):
    mine = tmp_path / "templates" / "yade"
    mine.mkdir(parents=True)
    (mine / "script.py.j2").write_text(
        '{% extends "granopack/yade/script.py.j2" %}{% block growth %}\nraise RuntimeError("boom")\n{% endblock %}')
    with pytest.raises(EngineFailedError, match=r"yade failed: RuntimeError: boom") as exc:
        run_yade(GrowthParameters(n=200, phi=0.742), tmp_path / "run", template_dir=tmp_path / "templates")
    assert exc.value.returncode == 1 and "Traceback" in exc.value.log_tail


def test_a_numerical_explosion_is_caught_before_yade_hangs(tmp_path):
    mine = tmp_path / "templates" / "yade"
    mine.mkdir(parents=True)
    (mine / "script.py.j2").write_text(
        '{% extends "granopack/yade/script.py.j2" %}{% block particles %}{{ super() }}O.dt = 50.0\n{% endblock %}')
    with pytest.raises(EngineFailedError, match=r"yade failed: ERROR: kinetic energy .*numerical explosion at step"):
        # viscous: the drag makes this explosion reach the kinetic-energy check early; with local
        # damping it hangs inside the collider first, and the timeout is what stops it
        run_yade(GrowthParameters(n=200, phi=0.742, growth_steps=3000, damping="viscous"), tmp_path / "run",
                 template_dir=tmp_path / "templates", timeout=60)


def test_relaxation_short_of_the_tolerance(tmp_path):
    params = GrowthParameters(n=200, phi=0.742, growth_steps=1000, relax_steps=10)
    with pytest.raises(RelaxationError, match=r"yade: the relaxation did not reach the overlap tolerance") as exc:
        run_yade(params, tmp_path)
    assert "converged=0" in exc.value.log_tail


def test_timeout_kills_yade(tmp_path):
    start = time.perf_counter()
    with pytest.raises(EngineTimeoutError, match=r"yade exceeded the timeout of 3 s"):
        run_yade(GrowthParameters(n=200, phi=0.742, growth_steps=10**8), tmp_path, timeout=3)
    assert time.perf_counter() - start < 12
    for proc in Path("/proc").iterdir():
        try:
            assert not (proc.name.isdigit() and Path(os.readlink(proc / "cwd")) == tmp_path.resolve())
        except OSError:
            continue
    assert not (tmp_path / ".yade-home").exists()


def test_missing_yade_names_the_debian_package(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(EngineNotFoundError, match=r"'yade' was not found on PATH; install Debian's package: apt-get install -y yade"):
        run_yade(GrowthParameters(n=200, phi=0.742), tmp_path / "run")


def test_yade_takes_one_thread_only(tmp_path):
    with pytest.raises(ValueError, match=r"YADE runs one thread only"):
        run("yade", GrowthParameters(n=200, phi=0.742), tmp_path, np=2)
