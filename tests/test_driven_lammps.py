"""The driven protocol with Debian's real lmp: the apparatus does what the paper's does.

Oracles: the bumper geometry by hand (which disk a fired bumper can reach), the impulse theorem
for the piston (the mean contact force equals the load up to the piston's momentum change over
the run), the largest kinetic energy a bumper can give, counting (escapes, the inner 20 %), and
monotonic physics between runs. Every number is granopack's own reading of what LAMMPS wrote
(final.dump, walls.dat), never LAMMPS' word.
"""
import math
from pathlib import Path

import numpy as np
import pytest

from granopack import driven
from granopack.driven import DrivenParameters
from granopack.driven_frames import MAX_OVERLAP_RS, production, read_walls
from granopack.runners import run

pytestmark = pytest.mark.skipif(not Path("/usr/bin/lmp").exists(), reason="Debian's lammps is not installed")


def dump_velocities(path):
    """{timestep: (ids, x, y, vx, vy)} from a LAMMPS dump, parsed here (not by granopack.io)."""
    out, lines = {}, Path(path).read_text().split("\n")
    k = 0
    while k < len(lines) and lines[k]:
        step, n = int(lines[k + 1]), int(lines[k + 3])
        names = lines[k + 8].split()[2:]
        table = np.array([row.split() for row in lines[k + 9:k + 9 + n]], float)
        col = {name: table[:, i] for i, name in enumerate(names)}
        out[step] = (col["id"].astype(int), col["x"], col["y"], col["vx"], col["vy"])
        k += 9 + n
    return out


def bumper_distance(p, bumper, x, y):
    """Distance from a disk centre (x, y) to bumper `bumper`'s block at full stroke (m), and the
    direction it pushes: left wall +x, right wall -x, back wall +y."""
    b = p.bumpers_per_wall
    c = driven.bumper_centres(p)[bumper]
    hw = 0.5 * p.bumper_width * p.r_small
    face = p.bumper_stroke - driven.BUMPER_RETRACT
    wall, across, along = [(0, x, y), (1, p.width - x, y), (2, y, x)][bumper // b]
    dx = max(0.0, across - face)
    dy = max(0.0, abs(along - c) - hw)
    return math.hypot(dx, dy), [(1, 0), (-1, 0), (0, 1)][wall]


def test_bumpers_fire_on_their_ticks_and_push_only_what_they_reach(tmp_path):
    # two heavy disks at rest in the back-left corner, 4.3 mm from the walls; no drag, so a disk
    # moves only when something pushes it; one frame per tick
    p = DrivenParameters(boundary="cv", n=2, radii=(0.043,), weights=(1.0,), masses=(0.0084,), air_drag=0.0,
                         bumper_stroke=0.01, frames=30, frame_interval=0.1, equilibrate=0.0, seed=22)
    result = run("lammps", p, tmp_path / "run", timeout=600)
    walls = read_walls(tmp_path / "run" / "walls.dat")
    t = driven.timeline(p)
    sched = driven.schedule(p, t.total)
    assert walls.pairs.shape == (t.total, p.pairs_per_fire)
    np.testing.assert_array_equal(walls.pairs, sched)  # LAMMPS fired what was scheduled, tick by tick
    np.testing.assert_allclose(np.diff(walls.time), p.fire_interval, rtol=1e-9)  # at the set rate
    frames = dump_velocities(result.dump_path)
    members = driven.pair_members(p)
    x, y = driven.initial_positions(p)[0].T
    quiet = 0
    for tick in range(t.total):
        step = (tick + 1) * t.steps_per_tick
        ids, fx, fy, vx, vy = frames[step]
        reach = [min((bumper_distance(p, b, x[i], y[i]) for b in members[sched[tick]].ravel()), key=lambda d: d[0])
                 for i in range(p.n)]
        near = [i for i, (d, _) in enumerate(reach) if d < p.r_large - 1e-3]
        if not near:
            assert all(d > p.r_large + 1e-3 for d, _ in reach), "a bumper grazes a disk: choose another seed"
            np.testing.assert_array_equal(np.hypot(vx, vy), 0.0)  # nothing fired near them: still at rest
            quiet += 1
            continue
        for i in near:  # the first kick: the disks in reach move, in the direction the bumper pushes
            direction = np.array(reach[i][1], float)
            v = np.array([vx[i], vy[i]])
            assert np.linalg.norm(v) > 0.05 and v @ direction > 0.9 * np.linalg.norm(v)
        far = [i for i in range(p.n) if i not in near]
        assert far and reach[near[0]][1] == (0, 1)  # pushed along +y, away from the other disk
        np.testing.assert_array_equal(np.hypot(vx[far], vy[far]), 0.0)
        break
    else:
        pytest.fail("no bumper reached a disk in 30 ticks")
    assert quiet >= 2


def _tick_series(run_dir, p):
    walls = read_walls(Path(run_dir) / "walls.dat")
    keep = production(walls, p)
    return walls, keep


@pytest.fixture(scope="module")
def cp_run(tmp_path_factory):
    p = DrivenParameters(boundary="cp", n=186, pressure=1.0, mu=0.5, frames=15, frame_interval=2.0,
                         equilibrate=15.0, seed=1)
    return p, run("lammps", p, tmp_path_factory.mktemp("cp") / "run", timeout=3600)


def _kinetic_bound(p):
    """Every disk at twice a bumper's top speed: the most a moving wall can give an elastic disk."""
    v = 2 * math.pi * p.bumper_stroke / p.bumper_duration
    return 0.5 * sum(k * m for k, m in zip(p.counts, p.masses)) * v * v


@pytest.mark.slow
def test_cp_piston_is_stationary_and_balances_the_load(cp_run):
    p, result = cp_run
    c = result.checked
    assert c.n_frames == 15 and c.escaped == 0 and c.max_overlap_rs < MAX_OVERLAP_RS
    walls, keep = _tick_series(result.run_dir, p)
    face = walls.face[keep]
    half = face.size // 2
    # no drift beyond the piston's own fluctuation, which is a few % of its height (docs/driven.md)
    assert abs(face[half:].mean() - face[:half].mean()) < 2 * face.std() and face.std() < 0.05 * face.mean()
    # impulse theorem over the production: <F_contact> - F_load = M dv / T (the load is constant)
    mass = p.piston_mass * p.m_small
    duration = walls.time[keep][-1] - walls.time[keep][0] + p.fire_interval
    inertia = mass * (walls.vface[keep][-1] - walls.vface[~keep][-1]) / duration / p.load
    assert abs(c.wall_force_ratio - 1 - inertia) < 0.02  # the force is sampled every 10 steps
    assert abs(c.wall_force_ratio - 1) < 0.05
    ke = walls.ke[keep] + walls.rot[keep]
    assert 0 < ke.max() < _kinetic_bound(p) and ke.min() > 0  # driven all along, never runaway


@pytest.mark.slow
def test_cp_inner_region_holds_about_a_fifth_of_the_disks(cp_run):
    p, result = cp_run
    pooled = result.stats()
    per_frame = pooled.n_particles / result.checked.n_frames
    assert 0.15 * p.n < per_frame < 0.28 * p.n  # centres in the central 20 % of the area
    assert 0.6 < pooled.summary()["phi_mean"] < 0.9 and pooled.summary()["phi_var"] > 0


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """`short_run(p)`: the RunResult of the driven protocol with `p`, run once in this module
    however many tests read it (the CV wall's checks and the high side of φ's rise with N)."""
    done = {}

    def get(p: DrivenParameters):
        if p not in done:
            done[p] = run("lammps", p, tmp_path_factory.mktemp(p.boundary) / "run", timeout=3600)
        return done[p]
    return get


def _short(**extra) -> DrivenParameters:
    """Five frames a second apart after 10 s of equilibration, μ = 0.5, seed 1."""
    return DrivenParameters(**({"n": 186, "mu": 0.5, "frames": 5, "frame_interval": 1.0, "equilibrate": 10.0,
                                "seed": 1} | extra))


@pytest.mark.slow
def test_cv_wall_does_not_move_and_nothing_escapes(short_run):
    p = _short(boundary="cv", n=196)
    result = short_run(p)
    c = result.checked
    assert c.wall_displacement == 0.0 and c.wall_force_ratio is None
    assert c.escaped == 0 and c.max_overlap_rs < MAX_OVERLAP_RS
    assert c.phi_global_mean == pytest.approx(p.disk_area / p.width**2, rel=1e-12)
    walls, keep = _tick_series(result.run_dir, p)
    assert np.all(walls.vface[keep] == 0.0) and np.all(walls.force[keep] >= 0.0)
    ke = walls.ke[keep] + walls.rot[keep]
    assert 0 < ke.max() < _kinetic_bound(p)


@pytest.mark.slow
@pytest.mark.parametrize("boundary, low, high", [("cp", {"pressure": 0.17}, {"pressure": 2.41}),
                                                 ("cv", {"n": 160}, {"n": 196})])
def test_phi_rises_with_pressure_and_with_n(boundary, low, high, short_run):
    means = []
    for extra in (low, high):
        result = short_run(_short(boundary=boundary, **extra))
        means.append((result.phi, result.stats().summary()["phi_mean"]))
    (global_low, inner_low), (global_high, inner_high) = means
    assert global_high > global_low and inner_high > inner_low
