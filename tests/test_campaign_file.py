"""Campaign files: validation before anything runs, and the plan they expand to."""
import textwrap
from pathlib import Path

import pytest

from granopack.campaign import load
from granopack.errors import InputError

ROOT = Path(__file__).resolve().parents[1]

BASE = """
[campaign]
name = "t"
seed = 11
replicas = 2
output = "out"

[engine]
name = "lammps"
n = 300
growth_steps = 2000

[sweep]
phi = [0.70, 0.74, 0.78]
mu = [0.04, 0.5]
"""


def write(tmp_path, text: str) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(textwrap.dedent(text))
    return path


def test_plan_is_the_product_of_the_sweep_times_replicas(tmp_path):
    c = load(write(tmp_path, BASE))
    points = c.points
    assert len(points) == 3 * 2 * 2
    combos = {(p.params.phi, p.params.mu, p.replica) for p in points}
    assert len(combos) == 12
    assert all(p.params.n == 300 and p.params.growth_steps == 2000 for p in points)
    assert [p.index for p in points] == list(range(12))
    assert c.output == tmp_path / "out"
    assert c.model["gaps"] == ["empirical", "empirical-cut", "exponential", "delta"]
    assert c.executor == {"kind": "local", "jobs": None}


def test_seeds_and_keys_are_deterministic_distinct_and_content_addressed(tmp_path):
    a = load(write(tmp_path, BASE)).points
    b = load(write(tmp_path, BASE)).points
    assert [p.key for p in a] == [p.key for p in b]
    assert [p.params.seed for p in a] == [p.params.seed for p in b]
    assert len({p.params.seed for p in a}) == len(a) and len({p.key for p in a}) == len(a)
    other = load(write(tmp_path, BASE.replace("seed = 11", "seed = 12"))).points
    assert not {p.key for p in a} & {p.key for p in other}
    # the model settings are part of the key: a changed model reruns, a changed output does not
    model = load(write(tmp_path, BASE + "\n[model]\nsamples = 500\n")).points
    assert not {p.key for p in a} & {p.key for p in model}
    moved = load(write(tmp_path, BASE.replace('output = "out"', 'output = "elsewhere/out"'))).points
    assert [p.key for p in moved] == [p.key for p in a]


def test_shipped_campaign_is_valid_and_sized_for_a_laptop():
    c = load(ROOT / "campaigns" / "ls_sweep.toml")
    assert c.name == "ls_sweep" and c.engine == "lammps" and c.executor["kind"] == "local"
    phis = sorted({p.params.phi for p in c.points})
    assert phis[0] <= 0.70 and phis[-1] >= 0.80
    assert sorted({p.params.mu for p in c.points}) == [0.04, 0.5, 0.85]


@pytest.mark.parametrize(
    "edit, message",
    [
        (("replicas = 2", "replicas = 0"), r"campaign.replicas must be in \[1, 1000\], got 0"),
        (("replicas = 2", 'replicas = "2"'), r"campaign.replicas must be an integer"),
        (('name = "t"', 'name = "a b"'), r"campaign.name must match"),
        (('name = "t"', 'name = "x;rm"'), r"campaign.name must match"),
        (('name = "lammps"', 'name = "gromacs"'), r"engine.name 'gromacs' is not a valid option. Please choose one of lammps, yade"),
        (("n = 300", "n = 3.5"), r"engine.n: n must be an integer"),
        (("n = 300", "n = -1"), r"engine.n: n must be"),
        (("n = 300", 'n = "300\\nshell rm -rf /"'), r"engine.n: n must be an integer"),
        (("phi = [0.70, 0.74, 0.78]", "phi = [0.70, 0.74, 1.5]"), r"sweep.phi\[2\]: phi must be in \(0, 0.9"),
        (("phi = [0.70, 0.74, 0.78]", "phi = [1.5, 0.74]"), r"sweep.phi\[0\]: phi must be in \(0, 0.9"),
        (("phi = [0.70, 0.74, 0.78]", "phi = []"), r"sweep.phi must be a non-empty list"),
        (("phi = [0.70, 0.74, 0.78]", "phi = 0.7"), r"sweep.phi must be a non-empty list"),
        (("mu = [0.04, 0.5]", "mu = [0.04, 0.5]\ncolour = [1]"), r"unknown key 'sweep.colour'"),
        (("growth_steps = 2000", "growth_steps = 2000\nfoo = 1"), r"unknown key 'engine.foo'"),
        (("growth_steps = 2000", "growth_steps = 2000\nseed = 3"), r"unknown key 'engine.seed'"),
        (("growth_steps = 2000", "growth_steps = 2000\nmu = 0.3"), r"mu is set in both \[engine\] and \[sweep\]"),
        (("seed = 11", "seed = 1.5"), r"campaign.seed must be an integer"),
        (("[sweep]", f"[sweep]\ncheck_every = {list(range(1, 101))}\nrelax_steps = {list(range(1000, 1020))}"),
         r"the campaign has 24000 points; at most 10000"),
        (("n = 300", "n = 300\ntimeout = 0"), r"engine.timeout must be in \[1, 604800\], got 0"),
    ],
)
def test_bad_values_name_the_key_and_what_was_expected(tmp_path, edit, message):
    old, new = edit
    assert old in BASE
    with pytest.raises(InputError, match=message):
        load(write(tmp_path, BASE.replace(old, new, 1)))


@pytest.mark.parametrize(
    "extra, message",
    [
        ('[model]\ngaps = ["empirical", "gaussian"]', r"model.gaps\[1\] 'gaussian' is not a valid option. Please choose one of empirical, empirical-cut"),
        ("[model]\nsamples = 5", r"model.samples must be in \[100, 100000000\], got 5"),
        ('[model]\nredistribute = "some"', r"model.redistribute 'some' is not a valid option. Please choose one of paper, exact, none"),
        ("[analysis]\nphi_bins = 1", r"analysis.phi_bins must be in \[5, 1000\], got 1"),
        ('[executor]\nkind = "cloud"', r"executor.kind 'cloud' is not a valid option. Please choose one of local, slurm, pbs"),
        ("[executor]\njobs = 0", r"executor.jobs must be in \[1, 1024\], got 0"),
        ('[executor]\nkind = "local"\npartition = "x"', r"unknown key 'executor.partition'"),
        ('[executor]\nkind = "slurm"\npartition = "a;b"', r"executor.partition"),
        ('[executor]\nkind = "slurm"\naccount = "$(whoami)"', r"executor.account"),
        ('[executor]\nkind = "slurm"\nsetup = ["echo `id`"]', r"executor.setup"),
        ("[extra]\nx = 1", r"unknown key 'extra' in the top level"),
    ],
)
def test_bad_sections(tmp_path, extra, message):
    with pytest.raises(InputError, match=message):
        load(write(tmp_path, BASE + "\n" + extra + "\n"))


def test_several_sweep_tables_make_the_union_of_their_products(tmp_path):
    text = BASE.replace("[sweep]\nphi = [0.70, 0.74, 0.78]\nmu = [0.04, 0.5]\n",
                        "[[sweep]]\nmu = [0.04]\nphi = [0.70, 0.80]\n[[sweep]]\nmu = [0.85]\nphi = [0.70]\n")
    points = load(write(tmp_path, text)).points
    assert [(p.params.mu, p.params.phi) for p in points] == [(0.04, 0.70)] * 2 + [(0.04, 0.80)] * 2 + [(0.85, 0.70)] * 2
    with pytest.raises(InputError, match=r"sweep\[1\].phi\[0\]: phi must be in"):
        load(write(tmp_path, text.replace("mu = [0.85]\nphi = [0.70]", "mu = [0.85]\nphi = [7.0]")))


def test_engine_template_folder_is_relative_to_the_campaign_file(tmp_path):
    (tmp_path / "mine" / "lammps").mkdir(parents=True)
    c = load(write(tmp_path, BASE.replace("growth_steps = 2000", 'growth_steps = 2000\ntemplate_dir = "mine"')))
    assert c.template_dir == tmp_path / "mine"
    with pytest.raises(InputError, match=r"engine.template_dir: .*nowhere is not a folder"):
        load(write(tmp_path, BASE.replace("growth_steps = 2000", 'growth_steps = 2000\ntemplate_dir = "nowhere"')))


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(InputError, match=r"no such campaign file"):
        load(tmp_path / "missing.toml")
    with pytest.raises(InputError, match=r"not valid TOML"):
        load(write(tmp_path, "[campaign\nname="))
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError, match=r"cannot read the campaign file"):
        load(tmp_path / "bin.toml")
    with pytest.raises(InputError, match=r"missing key campaign.seed"):
        load(write(tmp_path, '[campaign]\nname = "x"\n[engine]\nname = "lammps"\nn = 300\nphi = 0.7\n'))
    with pytest.raises(InputError, match=r"engine.n and engine.phi .* are required"):
        load(write(tmp_path, '[campaign]\nname = "x"\nseed = 1\n[engine]\nname = "lammps"\nn = 300\n'))
