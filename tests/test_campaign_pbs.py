"""A campaign on PBS through the real console script, against fake ``qsub`` / ``qstat`` programs
(no PBS server runs here: the one allowed mock). The array tasks are the rendered script itself,
run by bash with the variables PBS would set, so every point runs for real (LAMMPS)."""
from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

GRANOPACK = Path(sys.executable).with_name("granopack")

CAMPAIGN = """
[campaign]
name = "onpbs"
seed = 17
replicas = 2
output = "out"

[engine]
name = "lammps"
n = 300
growth_steps = 4000
timeout = 120

[sweep]
phi = [0.70, 0.76]
mu = [0.5]

[model]
samples = 2000

[executor]
kind = "pbs"
"""

FAKE_QSUB = """#!/bin/bash
# Stands in for PBS Pro's qsub: records its argv (one line) and prints a job id.
printf '%s\\n' "$*" >> "$FAKE_PBS_LOG"
n=$(wc -l < "$FAKE_PBS_LOG")
echo "${n}00[].pbs01"
"""
FAKE_QSTAT = """#!/bin/bash
echo "qstat: Unknown Job Id $4" >&2
exit 153
"""


def fake_pbs(tmp_path: Path) -> dict[str, str]:
    """An environment whose PATH finds the fake qsub and qstat first."""
    bin_dir = tmp_path / "fakebin"
    bin_dir.mkdir()
    for name, text in (("qsub", FAKE_QSUB), ("qstat", FAKE_QSTAT)):
        (bin_dir / name).write_text(text)
        (bin_dir / name).chmod((bin_dir / name).stat().st_mode | stat.S_IXUSR)
    return {**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}", "FAKE_PBS_LOG": str(tmp_path / "qsub.log")}


def granopack(*argv, env) -> subprocess.CompletedProcess:
    return subprocess.run([str(GRANOPACK), *map(str, argv)], capture_output=True, text=True, env=env, timeout=300)


def qsub_calls(tmp_path: Path) -> list[str]:
    return (tmp_path / "qsub.log").read_text().splitlines()


def run_array_task(script: Path, index: int, job: str, env) -> None:
    """What PBS does for subjob `index`: run the script with PBS_ARRAY_INDEX and PBS_JOBID."""
    jobnum = job.split("[")[0]
    proc = subprocess.run([shutil.which("bash"), str(script)], capture_output=True, text=True, timeout=300,
                          env={**env, "PBS_ARRAY_INDEX": str(index), "PBS_JOBID": f"{jobnum}[{index}].pbs01"})
    assert proc.returncode == 0, (proc.stdout, proc.stderr)


def test_a_rerun_on_pbs_submits_the_range_of_the_missing_tasks(tmp_path):
    # was: exit 2, "indices: PBS Pro's -J takes a range" (the CLI passed a list the scheduler refused)
    env = fake_pbs(tmp_path)
    path = tmp_path / "onpbs.toml"
    path.write_text(textwrap.dedent(CAMPAIGN))
    first = granopack("campaign", path, "--json", env=env)
    assert first.returncode == 0, first.stderr
    job = json.loads(first.stdout)
    script = Path(job["script"])
    assert job["tasks"] == 4 and qsub_calls(tmp_path) == [str(script)]  # the whole array: the script's own -J 0-3
    assert "#PBS -J 0-3\n" in script.read_text()

    for index in (0, 2):  # PBS ran subjobs 0 and 2 only (1 and 3 were lost, say)
        run_array_task(script, index, job["job_id"], env)
    status = json.loads(granopack("status", tmp_path / "out", "--json", env=env).stdout)
    assert (status["done"], status["pending"]) == (2, 2)

    rerun = granopack("campaign", path, "--json", env=env)
    assert rerun.returncode == 0, rerun.stderr
    again = json.loads(rerun.stdout)
    assert again["tasks"] == 2 and again["job_id"] == "200[].pbs01"
    assert qsub_calls(tmp_path)[-1] == f"-J 1-3 {script}"  # the smallest range covering tasks 1 and 3
    record = json.loads((tmp_path / "out" / "jobs.json").read_text())
    assert [r["tasks"] for r in record] == [[0, 1, 2, 3], [1, 3]]

    for index in (1, 2, 3):  # the subjobs of -J 1-3; task 2 finds its point stored
        run_array_task(script, index, again["job_id"], env)
    log_2 = tmp_path / "out" / "logs" / "onpbs_200_2.log"
    assert ": skipped" in log_2.read_text()
    collected = json.loads(granopack("collect", tmp_path / "out", "--json", env=env).stdout)
    assert (collected["done"], collected["failed"], collected["missing"]) == (4, 0, [])

    # one lost result: PBS refuses a one-element array, so its range is widened by a stored neighbour
    plan = json.loads(granopack("campaign", path, "--dry-run", "--json", env=env).stdout)["points"]
    lost = plan[3]
    (tmp_path / "out" / "runs" / lost["key"] / "result.h5").unlink()
    lone = json.loads(granopack("campaign", path, "--json", env=env).stdout)
    assert lone["tasks"] == 1
    assert qsub_calls(tmp_path)[-1] == f"-J 2-3 {script}"
