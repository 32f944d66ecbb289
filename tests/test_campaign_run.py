"""Campaigns run for real (LAMMPS): results, resumption, failures, SIGKILL and Ctrl-C."""
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from granopack import Box, laguerre
from granopack.cli import main
from granopack.io import read_lammps_dump
from granopack.store import read_campaign

GRANOPACK = Path(sys.executable).with_name("granopack")

CAMPAIGN = """
[campaign]
name = "small"
seed = 5
replicas = {replicas}
output = "out"

[engine]
name = "lammps"
n = 300
growth_steps = 4000
timeout = 120

[sweep]
phi = {phis}
mu = [0.5]

[model]
samples = 2000

[executor]
kind = "local"
jobs = 2
"""


def campaign_file(tmp_path, phis=(0.70, 0.76), replicas=2, extra="") -> Path:
    path = tmp_path / "small.toml"
    path.write_text(textwrap.dedent(CAMPAIGN.format(phis=list(phis), replicas=replicas)) + extra)
    return path


def engines_running_in(folder: Path) -> list[int]:
    """PIDs of processes whose working directory is inside `folder` (engines left behind)."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            cwd = os.readlink(proc / "cwd")
            state = (proc / "status").read_text().split("State:")[1].split()[0]
        except (OSError, IndexError):
            continue
        if state != "Z" and cwd.startswith(str(folder)):
            found.append(int(proc.name))
    return found


def descendants(pid: int) -> set[int]:
    """Every living process below `pid` (workers, their engines, helper processes)."""
    parents = {}
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            stat = (proc / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if fields[0] != "Z":
            parents[int(proc.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def wait_until_gone(pids: set[int], timeout: float = 3.0) -> set[int]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        alive = {p for p in pids if Path(f"/proc/{p}").exists()
                 and Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"}
        if not alive:
            return alive
        time.sleep(0.1)
    return alive


def test_local_campaign_end_to_end(tmp_path, capsys):
    path = campaign_file(tmp_path)
    assert main(["campaign", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["done"] == out["total"] == 4 and out["failed"] == 0 and out["ran"] == 4
    attrs, points, failures = read_campaign(tmp_path / "out" / "campaign.h5")
    assert len(points) == 4 and not failures and attrs["n_points"] == 4
    for p in points:
        # granopack's own checks of each final.dump, stored with the point
        assert abs(p.meta["phi_global"] - p.meta["phi_target"]) < 1e-6
        assert p.meta["max_overlap_rs"] <= 1e-3
        assert set(p.models) == {"empirical", "empirical-cut", "exponential", "delta"}
        assert all(m["phi"].shape == (2000,) for m in p.models.values())
        # the stored local fractions are those of the stored configuration
        (packing,) = read_lammps_dump(tmp_path / "out" / "runs" / p.key / "final.dump")
        tess = laguerre(packing.positions, packing.radii, packing.box)
        stored = dict(zip(p.analysis.pooled.phi_ids.tolist(), p.analysis.pooled.phi.tolist()))
        direct = np.pi * packing.radii**2 / tess.areas
        np.testing.assert_allclose([stored[i] for i in packing.ids.tolist()], direct, rtol=1e-12)

    assert main(["report", str(tmp_path / "out"), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["points"] == 4 and len(rep["runs"]) == 4
    assert {"phi_target", "mu", "seed", "phi_mean", "phi_var", "s_mean_rs"} <= set(rep["runs"][0])
    x = [r["phi_mean"] for r in rep["runs"]]
    y = [r["phi_var"] for r in rep["runs"]]
    slope, offset = np.polyfit(x, y, 1)
    assert rep["slope"] == pytest.approx(slope, rel=1e-9)
    assert rep["intercept"] == pytest.approx(-offset / slope, rel=1e-9)
    assert rep["intercept_err"] > 0
    for figure in rep["figures"]:
        assert Path(figure).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "φ(σ² = 0)" in (tmp_path / "out" / "report.md").read_text()

    # a rerun skips everything and changes no result
    stamps = {f: f.stat().st_mtime_ns for f in (tmp_path / "out" / "runs").glob("*/result.h5")}
    assert main(["campaign", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ran"] == 0
    assert stamps == {f: f.stat().st_mtime_ns for f in stamps}
    assert main(["status", str(tmp_path / "out"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"done": 4, "failed": 0, "pending": 0, "total": 4}


def test_a_failed_point_is_recorded_with_its_log_and_the_others_finish(tmp_path, capsys):
    # relax_steps = 10 cannot bring the overlaps below 1e-3 r_S: that point must fail
    path = campaign_file(tmp_path, phis=(0.72,), replicas=1,
                         extra="").read_text().replace("mu = [0.5]", "mu = [0.5]\nrelax_steps = [10, 100000]")
    (tmp_path / "small.toml").write_text(path)
    assert main(["campaign", str(tmp_path / "small.toml"), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert (out["done"], out["failed"], out["pending"]) == (1, 1, 0)
    assert main(["status", str(tmp_path / "out")]) == 0
    text = capsys.readouterr().out
    assert "failed point" in text and "relaxation did not reach" in text and "GRANOPACK" in text
    _, points, failures = read_campaign(tmp_path / "out" / "campaign.h5")
    assert len(points) == 1 and len(failures) == 1
    assert "relaxation" in failures[0]["error"] and failures[0]["log_tail"]


def test_output_folder_from_the_command_line(tmp_path, capsys):
    path = campaign_file(tmp_path, phis=(0.72,), replicas=1)
    elsewhere = tmp_path / "scratch" / "mine"
    assert main(["campaign", str(path), "-o", str(elsewhere), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["output"] == str(elsewhere)
    assert len(list(elsewhere.glob("runs/*/result.h5"))) == 1 and not (tmp_path / "out").exists()
    assert main(["status", str(elsewhere), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["done"] == 1


def test_dry_run_renders_and_runs_nothing(tmp_path, capsys):
    path = campaign_file(tmp_path)
    assert main(["campaign", str(path), "--dry-run", "--json"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert len(plan["points"]) == 4 and not any(p["done"] for p in plan["points"])
    assert not (tmp_path / "out" / "runs").exists()


def test_bad_campaign_file_exits_2_with_one_line(tmp_path):
    path = campaign_file(tmp_path).read_text().replace("replicas = 2", "replicas = -1")
    (tmp_path / "bad.toml").write_text(path)
    out = subprocess.run([str(GRANOPACK), "campaign", str(tmp_path / "bad.toml")], capture_output=True, text=True)
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert "campaign.replicas must be in [1, 1000], got -1" in out.stderr and "Traceback" not in out.stderr


def _start(path: Path) -> subprocess.Popen:
    # Ctrl-C reaches a campaign started from a terminal, whose SIGINT is at its default; a test
    # run started in the background (`cmd &` ignores SIGINT in its children) must not pass that on.
    return subprocess.Popen([str(GRANOPACK), "campaign", str(path), "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for_results(folder: Path, count: int, proc: subprocess.Popen, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while len(list(folder.glob("runs/*/result.h5"))) < count:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no result in time"
        time.sleep(0.05)


@pytest.mark.parametrize("how", ["SIGKILL", "SIGINT"])
def test_killed_campaign_loses_nothing_and_the_rerun_completes(tmp_path, how):
    # slow growth (seconds per point) so that an engine is running when the campaign dies; three
    # points on two jobs: one finished, one running at the kill, one or two for the rerun
    path = campaign_file(tmp_path, phis=(0.70, 0.72, 0.74), replicas=1)
    path.write_text(path.read_text().replace("growth_steps = 4000", "growth_steps = 80000").replace("n = 300", "n = 1000"))
    out = tmp_path / "out"
    proc = _start(path)
    _wait_for_results(out, 1, proc)
    deadline = time.monotonic() + 60
    while not engines_running_in(out / "runs"):
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.02)
    below = descendants(proc.pid)  # workers and their engines
    if how == "SIGKILL":
        os.kill(proc.pid, signal.SIGKILL)  # the campaign process alone, as the OOM killer would
        proc.wait(timeout=30)
    else:
        started = {p.name for p in (out / "runs").iterdir()}
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the terminal signals the whole group
        proc.wait(timeout=30)
        assert proc.returncode == 130, proc.communicate()
        assert {p.name for p in (out / "runs").iterdir()} == started, "a point started after Ctrl-C"
        _, merged, _ = read_campaign(out / "campaign.h5")  # and what finished was merged
        assert {p.key for p in merged} == {p.parent.name for p in out.glob("runs/*/result.h5")}
    assert not wait_until_gone(below), "workers or engines survived the campaign process"
    assert not engines_running_in(out / "runs")
    finished = {p.parent.name for p in out.glob("runs/*/result.h5")}
    assert finished
    if (out / "campaign.h5").exists():
        with h5py.File(out / "campaign.h5", "r") as h5:  # whatever is there is a complete file
            assert h5.attrs["complete"]
    rerun = subprocess.run([str(GRANOPACK), "campaign", str(path), "--json"], capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr
    summary = json.loads(rerun.stdout)
    assert summary["done"] == summary["total"] == 3
    assert summary["ran"] == 3 - len(finished)
    _, points, failures = read_campaign(out / "campaign.h5")
    keys = [p.key for p in points]
    assert len(keys) == len(set(keys)) == 3 and not failures


def test_dry_run_renders_with_the_campaigns_own_templates(tmp_path):
    # was: --dry-run rendered the packaged templates, so a broken user template passed the dry run
    broken = Path(__file__).parent / "bad_inputs" / "templates_broken"
    shutil.copytree(broken, tmp_path / "mine")
    path = campaign_file(tmp_path)
    path.write_text(path.read_text().replace("timeout = 120", 'timeout = 120\ntemplate_dir = "mine"'))
    dry = subprocess.run([str(GRANOPACK), "campaign", str(path), "--dry-run"], capture_output=True, text=True)
    assert dry.returncode == 2 and dry.stderr.count("\n") == 1, dry.stderr
    assert "'wall_lo' is undefined" in dry.stderr and dry.stdout == ""
    render = subprocess.run([str(GRANOPACK), "render", "--engine", "lammps", "--n", "300", "--phi", "0.7",
                             "--template-dir", str(tmp_path / "mine")],
                            capture_output=True, text=True)
    assert render.returncode == 2 and "'wall_lo' is undefined" in render.stderr
    assert not (tmp_path / "out").exists()
