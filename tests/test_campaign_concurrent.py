"""Two campaigns on one output folder at once (two terminals; a local run beside a cluster array
task): every point is claimed before it runs, so each runs once (real LAMMPS, real processes)."""
from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

GRANOPACK = Path(sys.executable).with_name("granopack")

CAMPAIGN = """
[campaign]
name = "shared"
seed = 23
replicas = 2
output = "out"

[engine]
name = "lammps"
n = 300
growth_steps = 6000
timeout = 120

[sweep]
phi = [0.70, 0.73, 0.76]
mu = [0.5]

[model]
samples = 2000

[executor]
kind = "local"
jobs = 1
"""


def write(tmp_path: Path) -> Path:
    path = tmp_path / "shared.toml"
    path.write_text(textwrap.dedent(CAMPAIGN))
    return path


def start(*argv) -> subprocess.Popen:
    return subprocess.Popen([str(GRANOPACK), *map(str, argv)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def held(claim: Path) -> bool:
    """Whether another process holds the claim (the lock file of a point's run folder)."""
    try:
        fd = os.open(claim, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    finally:
        os.close(fd)


def test_two_campaigns_on_one_folder_run_every_point_once(tmp_path):
    # was: both ran every point in the same run folders, points ended with result.h5 and error.json,
    # and both said "failed 0"
    path = write(tmp_path)
    first, second = start("campaign", path, "--json"), start("campaign", path, "--json")
    outs = [proc.communicate(timeout=600) for proc in (first, second)]
    assert [first.returncode, second.returncode] == [0, 0], outs
    summaries = [json.loads(out) for out, _ in outs]
    assert all((s["done"], s["failed"], s["pending"]) == (6, 0, 0) for s in summaries), summaries
    assert sum(s["ran"] for s in summaries) == 6  # each point ran in exactly one of the two
    assert all(s["ran"] > 0 for s in summaries)  # and they shared the work
    pids = {first.pid, second.pid}
    waits = [line for _, err in outs for line in err.splitlines() if "is being run by pid" in line]
    assert waits and all(int(line.split("pid ")[1].split()[0]) in pids for line in waits)
    runs = tmp_path / "out" / "runs"
    assert len(list(runs.glob("*/result.h5"))) == 6
    assert list(runs.glob("*/error.json")) == []
    collect = json.loads(subprocess.run([str(GRANOPACK), "collect", tmp_path / "out", "--json"],
                                        capture_output=True, text=True).stdout)
    assert (collect["done"], collect["failed"]) == (6, 0)


def test_an_array_task_beside_a_local_run_leaves_it_the_point_it_runs(tmp_path):
    path = write(tmp_path)
    plan = json.loads(subprocess.run([str(GRANOPACK), "campaign", path, "--dry-run", "--json"],
                                     capture_output=True, text=True).stdout)["points"]
    local = start("campaign", path, "--json")
    claim = tmp_path / "out" / "runs" / plan[0]["key"] / ".claim"
    deadline = time.monotonic() + 60
    while not held(claim):
        assert time.monotonic() < deadline and local.poll() is None, local.stderr.read() if local.poll() else ""
        time.sleep(0.05)
    task = subprocess.run([str(GRANOPACK), "campaign-task", tmp_path / "out", "0"], capture_output=True,
                          text=True, timeout=300)
    assert task.returncode == 0, task.stderr
    assert task.stdout.startswith(f"point 0 ({plan[0]['key']}): busy: pid {local.pid} on host ")
    out, err = local.communicate(timeout=600)
    assert local.returncode == 0, err
    summary = json.loads(out)
    assert (summary["done"], summary["ran"]) == (6, 6)
    folder = tmp_path / "out" / "runs" / plan[0]["key"]
    assert (folder / "result.h5").is_file() and not (folder / "error.json").exists()
