"""The driven protocol without an engine run: parameters, schedule, start, rendering, the CLI's
options, the inner-region rule, and the run check on hand-written run folders.

Oracles: counting (every pair fires equally often, within binomial errors), geometry by hand
(mirrored back pairs, the lattice gap), the closed form of a linear spring-dashpot's
restitution, and run folders written here with known escapes and overlaps.
"""
import math

import numpy as np
import pytest

from granopack import Box, driven
from granopack.cli import main
from granopack.driven import DrivenParameters
from granopack.driven_frames import check, read_walls
from granopack.engines import PROTOCOLS, render
from granopack.errors import InputError
from granopack.io import Packing
from granopack.stats import Region, measure, parse_region

from factories import dump_frame, square_lattice


def test_pressure_belongs_to_cp_and_defaults_to_one():
    assert DrivenParameters(boundary="cp", n=186).pressure == 1.0
    assert DrivenParameters(boundary="cp", n=186, pressure=2.41).load == pytest.approx(2.41 * 0.0034 * 9.80665)
    assert DrivenParameters(boundary="cv", n=196).load == 0.0
    with pytest.raises(InputError, match="pressure is for boundary cp only") as exc:
        DrivenParameters(boundary="cv", n=196, pressure=1.0)
    assert exc.value.key == "pressure"


@pytest.mark.parametrize("kwargs, key, message", [
    ({"boundary": "cq"}, "boundary", r"boundary 'cq' is not a valid option. Please choose one of cp, cv"),
    ({"n": 1}, "n", r"n must be in \[2, 2000\]"),
    ({"pressure": 0.0}, "pressure", r"pressure must be in \(0, 100\]"),
    ({"frame_interval": 0.25}, "frame_interval", "multiple of fire_interval"),
    ({"bumper_duration": 0.2}, "bumper_duration", "at most fire_interval"),
    ({"bumpers_per_wall": 21}, "bumpers_per_wall", "must be even"),
    ({"timestep": 5e-4}, "timestep", "at most 1/10 of the shortest contact time"),
    ({"timestep": 3e-5}, "timestep", "must divide fire_interval"),
    ({"masses": (0.0084,)}, "masses", "one entry per radius"),
    ({"n": 1500, "boundary": "cv"}, "n", "cover"),
    ({"seed": "1"}, "seed", "must be an integer"),
])
def test_bad_parameters_name_their_key(kwargs, key, message):
    with pytest.raises(InputError, match=message) as exc:
        DrivenParameters(**({"boundary": "cp", "n": 186} | kwargs))
    assert exc.value.key == key


def test_restitution_is_the_small_small_one_and_heavier_contacts_are_more_damped():
    p = DrivenParameters(boundary="cv", n=196, restitution=0.8)
    # oracle: the damped oscillator m δ'' + γ m δ' + k δ = 0 over half a period
    m = 0.5 * p.m_small
    w0 = math.sqrt(p.stiffness / m)
    wd = math.sqrt(w0**2 - p.damping_rate**2 / 4)
    assert math.exp(-p.damping_rate / 2 * math.pi / wd) == pytest.approx(0.8, rel=1e-12)
    assert p.restitution_of(m) == pytest.approx(0.8, rel=1e-12)
    assert p.restitution_of(0.0084) < p.restitution_of(0.0034) < 0.8


def test_pairs_are_opposite_or_mirrored_and_fire_uniformly():
    p = DrivenParameters(boundary="cv", n=196, seed=3)
    b = p.bumpers_per_wall
    members = driven.pair_members(p)
    centres = driven.bumper_centres(p)
    assert members.shape == (p.n_pairs, 2) == (30, 2)
    side, back = members[:b], members[b:]
    np.testing.assert_array_equal(centres[side[:, 0]], centres[side[:, 1]])  # same height, opposite walls
    np.testing.assert_allclose(centres[back[:, 0]] + centres[back[:, 1]], p.width, rtol=1e-14)  # mirrored
    assert sorted(members.ravel().tolist()) == list(range(3 * b))  # every bumper in exactly one pair
    sched = driven.schedule(p, 6000)
    assert sched.shape == (6000, 2) and np.all(sched[:, 0] != sched[:, 1])
    counts = np.bincount(sched.ravel(), minlength=p.n_pairs)
    expected = 6000 * 2 / p.n_pairs
    assert np.all(np.abs(counts - expected) < 5 * math.sqrt(expected))  # binomial, 5 sigma
    np.testing.assert_array_equal(sched, driven.schedule(p, 6000))
    assert not np.array_equal(sched, driven.schedule(DrivenParameters(boundary="cv", n=196, seed=4), 6000))


def test_the_start_is_a_lattice_with_exact_counts_and_no_contact():
    p = DrivenParameters(boundary="cp", n=186, seed=7)
    pos, types = driven.initial_positions(p)
    assert np.bincount(types)[1:].tolist() == [62, 124]
    r = np.asarray(p.radii)[types - 1]
    d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert (d - r[:, None] - r[None, :]).min() >= 0.1 * p.r_small - 1e-12
    assert pos[:, 0].min() - p.r_large >= 0 and pos[:, 0].max() + p.r_large <= p.width
    t = driven.timeline(p)
    assert t.y_start > pos[:, 1].max() + p.r_large and t.compress > 0
    assert t.y_target - driven.piston_atoms(p)[1] == pytest.approx(p.disk_area / (p.width * driven.CP_START_PHI))


def test_render_holds_the_schedule_and_the_load():
    p = DrivenParameters(boundary="cp", n=186, pressure=2.41, frames=2, equilibrate=1.0, seed=5)
    text = render(p, "lammps")
    t = driven.timeline(p)
    sched = driven.schedule(p, t.total + 1)
    line = text[text.index("variable        pair1 index"):].split("\n")
    values = " ".join(line[: t.total // 25 + 2]).replace("&", " ").split()[3:3 + t.total + 1]
    assert [int(v) for v in values] == sched[:, 0].tolist()
    n_p = driven.piston_atoms(p)[0]
    assert f"addforce 0.0 {-p.load / n_p!r} 0.0" in text
    assert "fix             wall piston rigid single force * off on off" in text
    assert "freeze" not in text
    cv = render(DrivenParameters(boundary="cv", n=196), "lammps")
    assert "fix             wall piston freeze" in cv and "addforce" not in cv


def test_cli_options_belong_to_their_protocol(capsys):
    for argv, message in [
        (["render", "--protocol", "driven", "--phi", "0.7"], "--phi is not an option of --protocol driven"),
        (["render", "--protocol", "ls", "--engine", "lammps", "--boundary", "cp"],
         "--boundary is not an option of --protocol ls"),
        (["render", "--protocol", "driven", "--engine", "yade"],
         "--engine 'yade' is not a valid option for --protocol driven. Please choose one of lammps"),
        (["run", "--protocol", "driven", "--n", "186", "--mu", "0.5", "--seed", "1"],
         "the following arguments are required: --boundary"),
    ]:
        with pytest.raises(SystemExit) as exc:
            main(argv)
        err = capsys.readouterr().err
        assert exc.value.code == 2 and message in err and err.count("\n") == 1, err
    assert main(["render", "--protocol", "driven", "--boundary", "cv", "--n", "196"]) == 0
    assert "fixed at H = W (CV)" in capsys.readouterr().out
    assert main(["render", "--protocol", "driven", "--boundary", "cv", "--n", "196", "--pressure", "1"]) == 2
    assert "pressure is for boundary cp only" in capsys.readouterr().err


def test_protocol_records():
    assert list(PROTOCOLS) == ["ls", "driven"]
    assert PROTOCOLS["driven"].region == "centres=0.2" and set(PROTOCOLS["driven"].engines()) == {"lammps"}


def test_centres_rule_counts_centres_inside_and_cells_rule_whole_cells():
    pos, rad, _ = square_lattice(10, 10, radius=0.8, gap=0.4)
    box = Box((0, 0), (20, 20), (False, False))
    p = Packing(pos, rad, np.ones(100, int), np.arange(1, 101), box)
    bounds = Region.inner(0.3).bounds(box)  # [4.52, 15.48]²: centres 5, 7, ..., 15 on each axis
    centres = measure(p, region=Region.inner(0.3, "centres"))
    assert centres.n_counted == 36 == int(np.all((pos >= bounds[0]) & (pos <= bounds[1]), axis=1).sum())
    assert measure(p, region=Region.inner(0.3)).n_counted == 16
    assert parse_region("centres=0.2") == Region.inner(0.2, "centres") and str(Region.inner(0.2, "centres")) == \
        "centres=0.2"
    with pytest.raises(InputError, match="region rule 'middle' is not a valid option"):
        Region.inner(0.2, "middle")


def _run_folder(tmp_path, p, frames, faces, forces=None):
    """A driven run folder written by hand: final.dump frames at the production's tick ends."""
    t = driven.timeline(p)
    steps = t.production_start + t.steps_per_tick * p.frame_ticks * np.arange(1, len(frames) + 1)
    all_steps = np.arange(1, t.total + 1) * t.steps_per_tick
    face_of = dict(zip(steps.tolist(), faces))
    rows = ["# step time face vface force ke rot pair1 pair2"]
    for k, s in enumerate(all_steps):
        face = face_of.get(int(s), faces[0])
        force = p.load if forces is None else forces[k]
        rows.append(f"{s} {float(s * p.timestep)!r} {float(face)!r} 0 {float(force)!r} 1e-3 1e-5 3 7")
    (tmp_path / "walls.dat").write_text("\n".join(rows) + "\n")
    text = "".join(dump_frame(pos, rad, (-0.1, -0.1), (1.1, 2.0), timestep=int(s), flags="ff ff pp")
                   for (pos, rad), s in zip(frames, steps))
    (tmp_path / "final.dump").write_text(text)
    return t


def test_check_counts_escapes_and_overlaps_of_a_hand_written_run(tmp_path):
    p = DrivenParameters(boundary="cp", n=4, radii=(0.05,), weights=(1.0,), masses=(0.0034,), frames=2,
                         frame_interval=0.1, equilibrate=0.0, width=0.97)
    inside = (np.array([[0.2, 0.2], [0.3, 0.2], [0.5, 0.5], [0.06, 0.8]]), np.full(4, 0.05))
    # frame 2: disk 2 overlaps disk 1 by 0.002 m, disk 4 overlaps the left wall by 0.003 m, disk 3 is
    # above the face (escaped)
    moved = (np.array([[0.2, 0.2], [0.298, 0.2], [0.5, 0.95], [0.047, 0.8]]), np.full(4, 0.05))
    _run_folder(tmp_path, p, [inside, moved], faces=[0.9, 0.9], forces=None)
    c = check(tmp_path, p)
    assert c.n_frames == 2 and c.escaped == 1
    assert c.max_overlap_rs == pytest.approx(0.003 / 0.05, rel=1e-9)
    np.testing.assert_allclose(c.phi_global, 4 * math.pi * 0.05**2 / (0.97 * 0.9), rtol=1e-12)
    assert c.wall_force_ratio == pytest.approx(1.0, rel=1e-12) and c.wall_displacement is None
    walls = read_walls(tmp_path / "walls.dat")
    assert walls.pairs.shape == (walls.step.size, 2) and walls.pairs[0].tolist() == [3, 7]
