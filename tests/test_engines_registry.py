"""One record per engine: a new engine is one `register` call (and its template), nothing else.

The dummy engine here is Python itself: its template is a script that writes a square lattice
into final.dump. It runs through the same skeleton as LAMMPS and YADE (a real process, in its
own process group, its output searched for its failure lines, final.dump read back and checked
by granopack's KD-tree), and `granopack render` offers it, which shows that neither names an
engine.
"""
import dataclasses
import math
import re
import sys

import pytest

from granopack.cli import main
from granopack.engines import ENGINES, Engine, GrowthParameters, register, render
from granopack.errors import InputError
from granopack.runners import EngineFailedError, run

LATTICE = """\
# square lattice of {{ k }} x {{ k }} disks, rendered by granopack
import sys
K = {{ k }}
L = {{ box_length|num }}
R = {{ p.radii[0]|num }}
A = L / K
lines = ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", "%d" % (K * K), "ITEM: BOX BOUNDS pp pp pp",
         "0 %.17g" % L, "0 %.17g" % L, "-0.5 0.5", "ITEM: ATOMS id type x y z radius"]
for i in range(K):
    for j in range(K):
        lines.append("%d 1 %.17g %.17g 0 %.17g" % (i * K + j + 1, (i + 0.5) * A, (j + 0.5) * A, R))
{% block fail %}{% endblock %}
with open("final.dump", "w") as fh:
    fh.write("\\n".join(lines) + "\\n")
print("GRANOPACK done steps=0 n=%d" % (K * K))
"""


@pytest.fixture
def lattice_engine(tmp_path):
    """A registered engine `lattice` and a template folder holding its template."""
    templates = tmp_path / "templates"
    (templates / "lattice").mkdir(parents=True)
    (templates / "lattice" / "square.py.j2").write_text(LATTICE)
    record = register(Engine(
        name="lattice",
        template="lattice/square.py.j2",
        input_name="square.py",
        output_name="lattice.out",
        log_name="lattice.out",
        context=lambda p: {"k": math.isqrt(p.n)},
        launcher=lambda np, find: [find("python3")],
        arguments=lambda record: [record.input_name],
        binaries={"python3": "python3"},
        failure=re.compile(r"^((?:\w+Error|Exception)(?::.*)?)$", re.MULTILINE),
        serial_reason="the lattice is written by one process",
    ))
    try:
        yield record, templates
    finally:
        del ENGINES["lattice"]


def test_a_registered_engine_runs_through_the_skeleton(lattice_engine, tmp_path):
    record, templates = lattice_engine
    params = GrowthParameters(n=100, phi=0.5, radii=(1.0,), weights=(1.0,), seed=4)
    result = run("lattice", params, tmp_path / "run", template_dir=templates, timeout=60, python3=sys.executable)
    # oracle, by hand: 10 x 10 disks of radius 1 at spacing a = L / 10 with L² = 100 π / 0.5,
    # so φ = π r² / a² = 0.5 exactly, and the nearest centres are a = 2.5066 > 2 r apart
    spacing = math.sqrt(100 * math.pi / 0.5) / 10
    assert spacing > 2.0
    assert result.phi == pytest.approx(math.pi / spacing**2, rel=1e-13) and result.phi == pytest.approx(0.5, rel=1e-13)
    assert result.max_overlap_rs == 0.0
    assert result.engine == "lattice" and result.returncode == 0 and result.report == {"done": {"steps": 0, "n": 100}}
    assert result.command == (sys.executable, "square.py")
    assert sorted(p.name for p in result.run_dir.iterdir()) == [
        "final.dump", "lattice.out", "parameters.json", "square.py"]
    assert result.input_path.read_text() == render(params, "lattice", template_dir=templates)
    assert result.packing().n_particles == 100


def test_the_records_failure_lines_and_capabilities_are_the_skeletons(lattice_engine, tmp_path):
    record, templates = lattice_engine
    params = GrowthParameters(n=100, phi=0.5, radii=(1.0,), weights=(1.0,))
    (templates / "lattice" / "broken.py.j2").write_text(
        '{% extends "lattice/square.py.j2" %}{% block fail %}raise ValueError("no lattice today")\n{% endblock %}')
    ENGINES["lattice"] = dataclasses.replace(record, template="lattice/broken.py.j2")
    with pytest.raises(EngineFailedError, match=r"lattice failed: ValueError: no lattice today") as exc:
        run("lattice", params, tmp_path / "run", template_dir=templates, timeout=60)
    assert exc.value.returncode == 1 and "Traceback" in exc.value.log_tail
    with pytest.raises(InputError, match=r"np = 2: the lattice is written by one process"):
        run("lattice", params, tmp_path / "run2", np=2, template_dir=templates)
    assert not (tmp_path / "run2").exists()


def test_the_command_line_offers_a_registered_engine(lattice_engine, capsys):
    _, templates = lattice_engine
    argv = ["render", "--engine", "lattice", "--n", "100", "--phi", "0.5", "--radii", "1", "--template-dir",
            str(templates)]
    assert main(argv) == 0
    assert "K = 10\n" in capsys.readouterr().out


def test_an_unknown_engine_is_one_choice_error():
    params = GrowthParameters(n=100, phi=0.5)
    for call in (lambda: render(params, "gromacs"), lambda: run("gromacs", params, "/nonexistent")):
        with pytest.raises(InputError, match=r"^engine 'gromacs' is not a valid option. Please choose one of lammps, yade$"):
            call()
    with pytest.raises(ValueError, match="declared twice"):
        register(ENGINES["lammps"])
