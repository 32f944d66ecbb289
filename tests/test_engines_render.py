"""Rendering engine inputs: reference outputs, StrictUndefined, the user's template folder first.

The reference files in tests/engine_refs/ are the inputs exactly as granopack writes them. When a
template changes on purpose, regenerate them with

    GRANOPACK_UPDATE_REFS=1 .venv/bin/python -m pytest tests/test_engines_render.py

and read the diff in review: it is the change of every engine input.
"""
import ast
import difflib
import os
from pathlib import Path

import jinja2
import pytest

from granopack._templating import environment
from granopack.engines import ENGINES, GrowthParameters, render, render_context
from granopack.errors import InputError

REFS = Path(__file__).with_name("engine_refs")

CASES = {
    # what `granopack render --engine ...` prints with no parameters: the acceptance run
    "lammps_default.in": ("lammps", dict(n=10_000, phi=0.742, mu=0.5, seed=0)),
    "yade_default.py": ("yade", dict(n=10_000, phi=0.742, mu=0.5, seed=0)),
    # three species, one of them empty at this N, and a growth trajectory
    "lammps_three_species.in": ("lammps", dict(n=400, phi=0.8, mu=0.0, eta=1.5, seed=12, radii=(1.0, 1.4, 0.7),
                                               weights=(1.0, 1.0, 0.001), growth_steps=5000, timestep=0.05,
                                               tolerance=1e-4, dump_every=250, thermo_every=500)),
    "yade_three_species.py": ("yade", dict(n=400, phi=0.8, mu=0.0, eta=1.5, seed=12, radii=(1.0, 1.4, 0.7),
                                           weights=(1.0, 1.0, 0.001), growth_steps=5000, timestep=0.05,
                                           tolerance=1e-4, dump_every=250, thermo_every=500, damping="viscous")),
    # the paper's protocol: growth to a mean local fraction, local damping (YADE's default)
    "lammps_phi_local.in": ("lammps", dict(n=10_000, phi_local=0.742, mu=0.5, seed=0, damping="local")),
    "yade_phi_local.py": ("yade", dict(n=10_000, phi_local=0.742, mu=0.5, seed=0)),
    # spheres in a periodic cube (issue 15): both targets in LAMMPS (local damping: a sphere's inertia)
    "lammps_3d.in": ("lammps", dict(n=1000, phi=0.6, mu=0.5, seed=0, dimension=3)),
    "lammps_3d_phi_local.in": ("lammps", dict(n=1000, phi_local=0.58, mu=0.5, seed=0, dimension=3, damping="local")),
    "yade_3d.py": ("yade", dict(n=1000, phi=0.6, mu=0.5, seed=0, dimension=3)),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_rendered_input_matches_reference(name):
    engine, kwargs = CASES[name]
    text = render(GrowthParameters(**kwargs), engine)
    ref = REFS / name
    if os.environ.get("GRANOPACK_UPDATE_REFS"):
        ref.write_text(text, encoding="utf-8")
    expected = ref.read_text(encoding="utf-8")
    if text != expected:
        diff = "".join(difflib.unified_diff(expected.splitlines(True), text.splitlines(True),
                                            f"{ref} (reference)", "rendered now"))
        pytest.fail(f"rendered {engine} input differs from {ref.name}:\n{diff}")


def test_lammps_input_carries_every_number_at_full_precision():
    p = GrowthParameters(n=1000, phi=0.742, seed=5)
    text = render(p, "lammps")
    assert f"region          box block 0 {p.box_length!r} 0 {p.box_length!r} -0.5 0.5" in text
    assert "create_atoms    1 random 333 6 NULL" in text and "create_atoms    2 random 667 7 NULL" in text
    assert "format float %.17g" in text
    assert "run             20000\n" in text


def test_empty_species_is_not_inserted():
    p = GrowthParameters(**CASES["lammps_three_species.in"][1])
    assert p.counts[2] == 0
    assert "create_atoms    3" not in render(p, "lammps")


@pytest.mark.parametrize("target, extra", [({"phi": 0.742}, set()), ({"phi_local": 0.742}, {"numpy", "scipy"})])
def test_yade_script_is_python_that_imports_only_the_standard_library_and_yade(target, extra):
    """Debian's python3 runs it: the standard library, yade, and for phi_local Debian's numpy and scipy."""
    text = render(GrowthParameters(n=1000, seed=5, **target), "yade")
    tree = ast.parse(text)  # a SyntaxError here would be exit 1 inside YADE
    modules = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            modules |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            modules.add(node.module.split(".")[0])
    assert modules == {"atexit", "math", "os", "random", "shutil", "sys", "yade"} | extra
    assert "granopack" not in "".join(line.split("#")[0] for line in text.splitlines() if "import" in line)


def test_the_damping_modes_render_as_documented():
    yade_local = render(GrowthParameters(n=1000, phi=0.742, eta=0.3), "yade")  # YADE's default: the paper's
    assert "NewtonIntegrator(damping=0.3, gravity=(0, 0, 0))" in yade_local and "drags = []" in yade_local
    yade_viscous = render(GrowthParameters(n=1000, phi=0.742, damping="viscous"), "yade")
    assert "NewtonIntegrator(damping=0.0," in yade_viscous and "LinearDragEngine(ids=" in yade_viscous
    lammps_viscous = render(GrowthParameters(n=1000, phi=0.742), "lammps")  # LAMMPS's default
    assert "fix             drag all viscous" in lammps_viscous and "python/invoke" not in lammps_viscous
    lammps_local = render(GrowthParameters(n=1000, phi=0.742, damping="local", eta=0.25), "lammps")
    assert "fix             cundall all python/invoke 1 post_force cundall" in lammps_local
    assert "ETA = 0.25\n" in lammps_local and "fix             drag" not in lammps_local


def test_names_of_templates_and_inputs():
    assert ENGINES["lammps"].template == "lammps/in.ls.j2" and ENGINES["lammps"].input_name == "in.ls"
    assert ENGINES["yade"].template == "yade/script.py.j2" and ENGINES["yade"].input_name == "script.py"
    with pytest.raises(InputError, match=r"engine 'gromacs' is not a valid option. Please choose one of lammps, yade"):
        render(GrowthParameters(n=1000, phi=0.7), "gromacs")


def test_context_holds_numbers_only():
    for engine in ("lammps", "yade"):
        ctx = render_context(GrowthParameters(n=1000, phi=0.742), engine)

        def leaves(v):
            if isinstance(v, dict):
                for x in v.values():
                    yield from leaves(x)
            elif isinstance(v, (list, tuple)):
                for x in v:
                    yield from leaves(x)
            else:
                yield v

        assert all(v is None or isinstance(v, (int, float)) for v in leaves(ctx))


def test_num_filter_refuses_text():
    env = environment()
    assert env.from_string("{{ x|num }}").render(x=0.1 + 0.2) == "0.30000000000000004"
    with pytest.raises(TypeError, match="num filter takes a number"):
        env.from_string("{{ x|num }}").render(x="1\nshell rm -rf /")
    assert env.from_string("{{ x|shquote }}").render(x="a b; rm") == "'a b; rm'"


def test_strict_undefined_makes_a_misspelt_variable_an_error(tmp_path):
    (tmp_path / "lammps").mkdir()
    (tmp_path / "lammps" / "in.ls.j2").write_text("region box block 0 {{ box_lenght }}\n")
    with pytest.raises(InputError, match=r"'box_lenght' is undefined"):
        render(GrowthParameters(n=1000, phi=0.742), "lammps", template_dir=tmp_path)


def test_user_folder_is_searched_first_and_can_extend_the_packaged_template(tmp_path):
    (tmp_path / "lammps").mkdir()
    (tmp_path / "lammps" / "in.ls.j2").write_text(
        '{% extends "granopack/lammps/in.ls.j2" %}\n'
        "{% block setup %}{{ super() }}processors      * * 1\n{% endblock %}\n"
    )
    p = GrowthParameters(n=1000, phi=0.742)
    mine, stock = render(p, "lammps", template_dir=tmp_path), render(p, "lammps")
    assert mine.replace("processors      * * 1\n", "") == stock
    assert "timestep        0.1\nprocessors      * * 1\n" in mine


def test_user_folder_can_replace_the_shared_base(tmp_path):
    (tmp_path / "base_engine.j2").write_text(
        '{% extends "granopack/base_engine.j2" %}{% block header %}# site header\n{% endblock %}'
    )
    text = render(GrowthParameters(n=1000, phi=0.742), "yade", template_dir=tmp_path)
    assert text.startswith("# site header\n\nimport atexit\nimport math\n")


def test_template_folder_must_exist(tmp_path):
    with pytest.raises(InputError, match=r"template folder .*nowhere.* is not a directory"):
        render(GrowthParameters(n=1000, phi=0.742), "lammps", template_dir=tmp_path / "nowhere")


def test_template_syntax_error_names_template_and_line(tmp_path):
    (tmp_path / "yade").mkdir()
    (tmp_path / "yade" / "script.py.j2").write_text("ok\n{% if %}\n")
    with pytest.raises(InputError, match=r"template .*script.py.j2, line 2:"):
        render(GrowthParameters(n=1000, phi=0.742), "yade", template_dir=tmp_path)


def test_package_loader_refuses_paths_out_of_the_package():
    env = environment()
    with pytest.raises(jinja2.TemplateNotFound):
        env.get_template("../engines.py")
    assert {"base_engine.j2", "lammps/in.ls.j2", "yade/script.py.j2"} <= set(env.list_templates())
