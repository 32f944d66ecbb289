"""The paper's protocol with the real engines: growth to a mean local fraction, the damping modes,
the user's engine command.

The oracle of phi-bar is granopack's own analysis of final.dump (the CGAL Laguerre tessellation of
granopack.stats), independent of the engines' own measurements (LAMMPS's voro++ through
compute voronoi/atom, the YADE script's Qhull power diagram).
"""
import dataclasses
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from granopack._templating import environment, render as render_template
from granopack.contacts import max_overlap
from granopack.engines import GrowthParameters
from granopack.errors import InputError
from granopack.parameters import PHI_LOCAL_TOLERANCE
from granopack.runners import run

LMP, YADE = Path("/usr/bin/lmp"), Path("/usr/bin/yade")
needs_lmp = pytest.mark.skipif(not LMP.exists(), reason="Debian's lammps is not installed")
needs_yade = pytest.mark.skipif(not YADE.exists(), reason="Debian's yade is not installed")


def check_phi_local(result, params):
    """The analysed phi-bar of final.dump is the target within the tolerance; radii are the given ones."""
    packing = result.packing()
    phi_mean = result.stats().phi_mean
    assert abs(phi_mean - params.phi_local) <= PHI_LOCAL_TOLERANCE, phi_mean
    # the engine's own measurement of the same packing agrees with granopack's tessellation
    assert result.report["relax"]["phi_mean"] == pytest.approx(phi_mean, abs=1e-9)
    assert result.report["relax"]["converged"] == 1
    assert set(np.unique(packing.radii)) == set(params.radii)  # rescaled back to the given radii
    phi = math.pi * np.sum(packing.radii**2) / packing.box.area
    assert result.phi == pytest.approx(phi, rel=1e-12) and result.phi != pytest.approx(params.box_phi, abs=1e-3)
    overlap = max_overlap(packing.positions, packing.radii, packing.box) / params.r_small
    assert overlap <= params.tolerance and result.max_overlap_rs == overlap
    # the growth stopped when the engine's phi-bar reached the target, before the box's phi
    assert result.report["growth"]["phi_mean"] >= params.phi_local
    assert result.report["growth"]["steps"] < params.growth_steps
    return phi_mean


@needs_lmp
def test_lammps_grows_to_the_mean_local_fraction(tmp_path):
    params = GrowthParameters(n=1000, phi_local=0.742, mu=0.5, seed=3)
    result = run("lammps", params, tmp_path / "run")
    check_phi_local(result, params)
    assert result.params.damping == "viscous"


@pytest.fixture(scope="module")
def yade_local(tmp_path_factory):
    """YADE grows the paper's packing with its default damping, the paper's local one: the one run
    of the target's check and of the local side of the damping comparison. (params, RunResult)."""
    params = GrowthParameters(n=1000, phi_local=0.742, mu=0.5, seed=7)
    return params, run("yade", params, tmp_path_factory.mktemp("yade_local") / "run")


@needs_yade
def test_yade_grows_to_the_mean_local_fraction_with_the_papers_damping(yade_local):
    params, result = yade_local
    check_phi_local(result, params)
    assert result.params.damping == "local" and "NewtonIntegrator(damping=0.3," in result.input_path.read_text()


@needs_lmp
def test_a_loose_target_is_reached_too(tmp_path):
    params = GrowthParameters(n=500, phi_local=0.35, mu=0.5, seed=5, damping="local")
    result = run("lammps", params, tmp_path / "run")
    check_phi_local(result, params)


@needs_lmp
def test_lammps_local_damping_is_cundalls_closed_form(tmp_path):
    """One disk of mass m under a constant force F: Cundall's damping makes the acceleration
    (1 − η) F/m while F pushes along the motion, (1 + η) F/m once it opposes it."""
    eta, dt, force, steps = 0.3, 0.01, 0.02, 2000
    damping = render_template(environment(None), "lammps/local_damping.j2",
                              {"p": {"eta": eta, "timestep": dt}, "inertia": 0.5})  # a disc's m r² / 2
    (tmp_path / "in.test").write_text(f"""
units lj
dimension 2
atom_style sphere 1
atom_modify map array
boundary p p p
region box block 0 1000 0 1000 -0.5 0.5
create_box 1 box
create_atoms 1 single 500 500 0
set type 1 diameter 2.0
set type 1 density/disc 1.0
comm_modify vel yes
pair_style gran/hooke/history 1.0 NULL 0.0 NULL 0.5 0
pair_coeff * *
fix integrate all nve/sphere disc
variable push equal {force}
fix push all addforce v_push 0.0 0.0
{damping}
fix plane all enforce2d
timestep {dt}
variable vx equal vx[1]
thermo_style custom step v_vx
thermo_modify format float %.15g
thermo {steps}
run {steps}
variable push equal -{force}
run {steps // 2}
""")
    out = subprocess.run([str(LMP), "-in", "in.test", "-log", "none", "-nocite"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=60, check=True).stdout
    rows = [line.split() for line in out.splitlines() if len(line.split()) == 2 and line.split()[0].isdigit()]
    v = {int(step): float(value) for step, value in rows}
    m = math.pi * 1.0**2 * 1.0  # density/disc 1, r = 1
    a = force / m
    # the very first half step sees v = 0 (sign 0: undamped), a correction of eta * a * dt / 2
    assert v[steps] == pytest.approx((1 - eta) * a * steps * dt + eta * a * dt / 2, rel=1e-9)
    # a run's setup computes the forces without post_force fixes: its first half step is undamped
    # (LAMMPS's fix python/invoke has no setup hook), again eta * a * dt / 2
    assert v[steps + steps // 2] == pytest.approx(v[steps] - (1 + eta) * a * (steps // 2) * dt + eta * a * dt / 2,
                                                  rel=1e-9)
    undamped = a * steps * dt
    assert abs(v[steps] - undamped) > 0.29 * undamped  # it is damped, by η


@needs_lmp
def test_an_engine_command_replaces_the_binary(tmp_path):
    params = GrowthParameters(n=300, phi=0.742, seed=2, growth_steps=3000)
    result = run("lammps", params, tmp_path / "run", command="env OMP_PROC_BIND=false lmp")
    assert result.command == (shutil.which("env"), "OMP_PROC_BIND=false", "lmp", "-in", "in.ls", "-log", "log.lammps",
                              "-nocite")
    plain = run("lammps", params, tmp_path / "plain")
    assert result.dump_path.read_bytes() == plain.dump_path.read_bytes()  # the same lmp ran


@pytest.mark.parametrize("command, np, message", [
    ("lmp; touch pwned", 1, r"engine command: ';' is not allowed"),
    ("$(touch pwned)", 1, r"engine command: '\$' is not allowed"),
    ("mpirun -np 2 lmp", 2, r"np = 2 and an engine command: give the ranks in the command"),
])
def test_a_bad_engine_command_writes_nothing(tmp_path, command, np, message, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match=message):
        run("lammps", GrowthParameters(n=300, phi=0.742), tmp_path / "run", command=command, np=np)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def near_contact_fraction(result, below=0.01):
    """The fraction of Laguerre neighbour pairs with a gap s < `below` r_S: P(s) at s ≈ 0."""
    from granopack import laguerre

    packing = result.packing()
    gaps = laguerre(packing.positions, packing.radii, packing.box).gaps / packing.radii.min()
    return float(np.mean(gaps < below))


@needs_yade
@pytest.mark.slow
def test_the_damping_modes_give_different_p_of_s_near_contact(yade_local, tmp_path):
    """Same seed, same growth: YADE's local damping leaves far fewer pairs at s ≈ 0 than the viscous drag
    (numbers in docs/engines.md)."""
    params, local = yade_local
    assert local.params.damping == "local"
    viscous = run("yade", dataclasses.replace(params, damping="viscous"), tmp_path / "viscous")
    f_local, f_viscous = near_contact_fraction(local), near_contact_fraction(viscous)
    assert f_viscous > 0.3 and f_local < 0.5 * f_viscous, (f_local, f_viscous)
