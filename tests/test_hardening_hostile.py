"""Hostile values, through the real console script: attempts to inject into a LAMMPS input, a YADE
script or a batch script, and paths that would take granopack's writes (or reads) outside the
output folder. Each is refused (exit 2, one line, nothing written, the payload never runs) or,
for symlinks planted where granopack writes, not followed. The policy is in docs/reliability.md.
"""
import hashlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from datafiles import SQUARE4
from factories import needs_lmp
from granopack.campaign import load
from granopack.execute import _tail_of

GRANOPACK = Path(sys.executable).with_name("granopack")

CAMPAIGN = """
[campaign]
name = "hostile"
seed = 1
output = {output}

[engine]
name = "{engine}"
n = 300
growth_steps = 2000
{engine_extra}

[sweep]
phi = {phi}
mu = [0.5]

[model]
samples = 500

[executor]
kind = "{kind}"
{executor}
"""


def campaign(folder: Path, *, output='"out"', engine="lammps", engine_extra="", phi="[0.72]", kind="local",
             executor="") -> Path:
    path = folder / "hostile.toml"
    path.write_text(textwrap.dedent(CAMPAIGN.format(output=output, engine=engine, engine_extra=engine_extra, phi=phi,
                                                    kind=kind, executor=executor)))
    return path


def granopack(*argv, cwd, env=None, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run([str(GRANOPACK), *map(str, argv)], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=env)


def refused(out: subprocess.CompletedProcess, command: str, expect: str) -> None:
    assert out.returncode == 2, (out.returncode, out.stdout, out.stderr)
    assert out.stderr.count("\n") == 1 and out.stderr.startswith(f"granopack {command}: error: "), out.stderr
    assert expect in out.stderr, out.stderr
    assert "Traceback" not in out.stderr and out.stdout == ""


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


PWNED = "PWNED"  # what every payload would create in the folder it ran in


def assert_payload_never_ran(*folders: Path) -> None:
    for folder in folders:
        assert not list(folder.rglob(PWNED + "*")), f"the payload ran in {folder}"


# ------------------------------------------------------------------------------------------------
# injection into a LAMMPS input


@pytest.mark.parametrize("where", ["engine", "sweep"])
def test_lammps_input_injection_from_a_campaign_is_refused(tmp_path, where):
    payload = '"0.72\\nshell touch PWNED"'  # a TOML string: a newline, then a LAMMPS command
    if where == "engine":
        path = campaign(tmp_path, engine_extra=f"eta = {payload}")
        expect = "engine.eta: eta must be a number, got '0.72\\nshell touch PWNED' (str)"
    else:
        path = campaign(tmp_path, phi=f"[0.72, {payload}]")
        expect = "sweep.phi[1]: phi must be a number, got '0.72\\nshell touch PWNED' (str)"
    refused(granopack("campaign", path, cwd=tmp_path), "campaign", expect)
    assert not (tmp_path / "out").exists()
    assert_payload_never_ran(tmp_path)


@pytest.mark.parametrize("flag", ["--seed", "--phi", "--growth-steps"])
def test_lammps_input_injection_from_the_command_line_is_refused(tmp_path, flag):
    options = {"--engine": "lammps", "--n": "300", "--phi": "0.7", "--mu": "0.5", "--seed": "1"}
    options[flag] = "1\nshell touch PWNED"  # a newline, then a LAMMPS command
    argv = [x for option in options.items() for x in option]
    refused(granopack("render", *argv, cwd=tmp_path), "render", "expected")
    refused(granopack("run", *argv, "-o", "run", cwd=tmp_path), "run", "expected")
    assert not (tmp_path / "run").exists()
    assert_payload_never_ran(tmp_path)


# ------------------------------------------------------------------------------------------------
# injection into a YADE script (Python)


def test_yade_script_injection_is_refused(tmp_path):
    code = "0.5); __import__('os').system('touch PWNED'"
    path = campaign(tmp_path, engine="yade", engine_extra=f"mu = {json.dumps(code)}", phi="[0.72]")
    text = path.read_text().replace("mu = [0.5]\n", "")  # mu given in [engine], not swept
    path.write_text(text.replace("[sweep]\nphi = [0.72]", "[sweep]\nphi = [0.72]\neta = [0.3]"))
    refused(granopack("campaign", path, "--dry-run", cwd=tmp_path), "campaign", "engine.mu: mu must be a number")
    refused(granopack("render", "--engine", "yade", "--mu", code, cwd=tmp_path), "render", "--mu: expected a number")
    refused(granopack("render", "--engine", "yade", "--radii", "43,29)\nimport os; os.system('touch PWNED')#",
                      cwd=tmp_path), "render", "--radii")
    assert not (tmp_path / "out").exists()
    assert_payload_never_ran(tmp_path)


# ------------------------------------------------------------------------------------------------
# injection into a batch script ($(...), backticks, ;, newlines)


@pytest.mark.parametrize("key, value, expect", [
    ("partition", '"debug$(touch PWNED)"', "executor.partition"),
    ("account", '"`touch PWNED`"', "executor.account"),
    ("partition", '"debug;touch PWNED"', "executor.partition"),
    ("modules", '["gcc/12; touch PWNED"]', "executor.modules[0]"),
    ("setup", '["echo $(touch PWNED)"]', "executor.setup[0]"),
    ("setup", '["echo ok; touch PWNED"]', "executor.setup[0]"),
    ("setup", '["echo `touch PWNED`"]', "executor.setup[0]"),
    ("setup", '["echo ok\\ntouch PWNED"]', "executor.setup[0]"),
    ("launcher", '"srun;touch PWNED"', "executor.launcher"),
    ("time", '"01:00:00\\ntouch PWNED"', "executor.time"),
    ("template_dir", '"$(touch PWNED)"', "executor.template_dir"),
])
def test_batch_script_injection_is_refused(tmp_path, key, value, expect):
    path = campaign(tmp_path, kind="slurm", executor=f"{key} = {value}")
    refused(granopack("campaign", path, "--dry-run", cwd=tmp_path), "campaign", expect)  # --dry-run writes the script
    assert not (tmp_path / "out").exists()  # no script, no folder
    assert_payload_never_ran(tmp_path)


def test_a_value_of_the_right_kind_renders_quoted(tmp_path):
    """The other half of the batch policy: what is allowed reaches the script quoted or checked,
    and the script is a valid shell script (bash -n)."""
    path = campaign(tmp_path, kind="slurm",
                    executor='partition = "debug"\nsetup = ["export GP_NOTE=\\"a b\\""]')
    out = granopack("campaign", path, "--dry-run", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    script = tmp_path / "out" / "hostile.slurm.sh"
    assert subprocess.run(["bash", "-n", str(script)]).returncode == 0
    assert 'export GP_NOTE="a b"' in script.read_text()


# ------------------------------------------------------------------------------------------------
# paths that escape the output folder


@pytest.mark.parametrize("output, expect", [
    ('"../escape"', "campaign.output must be a relative path inside the campaign file's folder"),
    ('"out/../../escape"', "campaign.output must be a relative path inside the campaign file's folder"),
])
def test_a_campaign_output_with_dotdot_is_refused(tmp_path, output, expect):
    folder = tmp_path / "campaigns"
    folder.mkdir()
    path = campaign(folder, output=output)
    refused(granopack("campaign", path, cwd=folder), "campaign", expect)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["campaigns", "hostile.toml"]


def test_an_absolute_campaign_output_is_refused(tmp_path):
    target = tmp_path / "elsewhere"
    path = campaign(tmp_path, output=json.dumps(str(target)))
    refused(granopack("campaign", path, cwd=tmp_path), "campaign",
            f"campaign.output must be a relative path inside the campaign file's folder (not absolute, no '..'), "
            f"got '{target}'")
    assert not target.exists()


def test_a_campaign_name_cannot_name_a_path(tmp_path):
    """The batch script is written to <output>/<name>.slurm.sh: the name is a word, never a path."""
    for name in ("../../escape", "/tmp/escape", "a/b"):
        path = campaign(tmp_path, kind="slurm")
        path.write_text(path.read_text().replace('name = "hostile"', f"name = {json.dumps(name)}"))
        refused(granopack("campaign", path, "--dry-run", cwd=tmp_path), "campaign", "campaign.name must match")
    assert not (tmp_path / "out").exists() and not Path("/tmp/escape.slurm.sh").exists()


def test_a_run_folder_that_is_a_symlink_is_refused(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    path = campaign(tmp_path)
    (point,) = load(path).points
    runs = tmp_path / "out" / "runs"
    runs.mkdir(parents=True)
    (runs / point.key).symlink_to(outside)
    out = granopack("campaign", path, cwd=tmp_path)
    refused(out, "campaign", f"run folder {runs / point.key} is a symlink (to {outside})")
    assert not list(outside.iterdir()), "the engine wrote through the link"
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["runs"]  # nothing else made either


@needs_lmp
def test_symlinks_planted_in_a_campaign_folder_are_replaced_never_written_through(tmp_path):
    """final.dump, log.lammps, lammps.out, in.ls, parameters.json, result.h5 in a run folder, and
    campaign.h5, report.md and the report's PNGs in the campaign folder, each planted as a link to a
    file outside: the campaign and its report replace the links by their own files; the files
    outside are unchanged; a planted result.h5 is not taken for a finished point."""
    outside = tmp_path / "outside"
    outside.mkdir()
    path = campaign(tmp_path, phi="[0.70, 0.72]")
    points = load(path).points
    planted = {}
    for k, p in enumerate(points):
        folder = tmp_path / "out" / "runs" / p.key
        folder.mkdir(parents=True)
        for name in ("final.dump", "log.lammps", "lammps.out", "in.ls", "parameters.json", "result.h5"):
            victim = outside / f"{k}-{name}"
            victim.write_text(f"precious {name}\n")
            (folder / name).symlink_to(victim)
            planted[folder / name] = (victim, digest(victim))
    for name in ("campaign.h5", "report.md", "variance_plane.png", "p_phi.png"):
        victim = outside / name
        victim.write_text(f"precious {name}\n")
        (tmp_path / "out" / name).symlink_to(victim)
        planted[tmp_path / "out" / name] = (victim, digest(victim))
    out = granopack("campaign", path, "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["done"] == summary["ran"] == 2  # the planted result.h5 links were not taken as done
    report = granopack("report", tmp_path / "out", cwd=tmp_path)
    assert report.returncode == 0, report.stderr
    for link, (victim, before) in planted.items():
        assert digest(victim) == before, f"{victim} was written through {link}"
        assert link.is_file() and not link.is_symlink(), f"{link} is still a link"


def test_a_planted_log_link_is_never_read_into_an_error_record(tmp_path):
    """A point that fails before its engine starts (here: no lmp on PATH) records the tail of the
    run folder's log; a log that is a link to a file elsewhere is not read."""
    secret = tmp_path / "secret.txt"
    secret.write_text("SECRET-TOKEN\n")
    path = campaign(tmp_path)
    (point,) = load(path).points
    folder = tmp_path / "out" / "runs" / point.key
    folder.mkdir(parents=True)
    (folder / "log.lammps").symlink_to(secret)
    (folder / "yade.log").symlink_to(secret)
    empty_path = tmp_path / "bin"
    empty_path.mkdir()
    out = granopack("campaign", path, cwd=tmp_path, env=dict(os.environ, PATH=str(empty_path)))
    assert out.returncode == 1, out.stderr
    record = json.loads((folder / "error.json").read_text())
    assert "'lmp' was not found on PATH" in record["error"]
    assert "SECRET" not in json.dumps(record)
    assert _tail_of(folder) == ""


def test_the_output_folder_itself_may_be_a_link(tmp_path):
    """Allowed, on purpose: where the campaign folder lives (a link to scratch) is the user's own
    set-up, made on their machine; granopack follows it."""
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    (tmp_path / "out").symlink_to(scratch)
    path = campaign(tmp_path, kind="slurm")
    out = granopack("campaign", path, "--dry-run", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert (scratch / "hostile.slurm.sh").is_file() and (scratch / "campaign.toml").is_file()


@pytest.mark.parametrize("what", ["-o", "--plot"])
def test_analyze_outputs_replace_a_planted_link(tmp_path, what):
    """-o OUT.h5 and --plot DIR are the user's own paths (absolute or with '..' as they like), but a
    link found where the file goes is replaced, not written through."""
    victim = tmp_path / "victim"
    victim.write_text("precious\n")
    if what == "-o":
        link, argv = tmp_path / "out.h5", ["-o", "out.h5"]
    else:
        (tmp_path / "plots").mkdir()
        link, argv = tmp_path / "plots" / "p_phi.png", ["--plot", "plots", "--force"]  # without: refused (exists)
    link.symlink_to(victim)
    out = granopack("analyze", SQUARE4, *argv, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert victim.read_text() == "precious\n"
    assert link.is_file() and not link.is_symlink()
