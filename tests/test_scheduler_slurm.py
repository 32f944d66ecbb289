"""Rendered scripts submitted to a real single-node SLURM (tests/slurm_cluster.py).

The interpreter the script calls is a small stand-in written into the test folder: it records
its argv, the array index, the working directory and the launcher variables, so the tests
check the task command-line contract without the campaign runner.
"""
from __future__ import annotations

import stat
import time
from pathlib import Path

import pytest
from slurm_cluster import slurm_cluster  # noqa: F401

from granopack.scheduling import (
    QUEUED_STATES,
    RUNNING_STATES,
    BatchSettings,
    SchedulerError,
    cancel,
    queue_state,
    render_batch_script,
    submit,
    task_log,
)

FAKE_PYTHON = r"""#!/bin/bash
# Stands in for the interpreter: $1=-m $2=granopack $3=campaign-task $4=DIR $5=INDEX $6=--points-per-task $7=K
{
  printf 'argv=%s\n' "$*"
  printf 'array_index=%s\n' "$SLURM_ARRAY_TASK_ID"
  printf 'cwd=%s\n' "$PWD"
  printf 'launcher=%s\n' "$GRANOPACK_LAUNCHER"
  printf 'ntasks=%s\n' "$GRANOPACK_NTASKS"
  printf 'from_setup=%s\n' "$FROM_SETUP"
} > "$4/out/task_$5.txt"
echo "task $5 running"
if [ -e "$4/sleep_$5" ]; then sleep 60; fi
if [ -e "$4/fail_$5" ]; then echo "task $5: boom" >&2; exit 3; fi
if [ "$GRANOPACK_NTASKS" -gt 1 ]; then $GRANOPACK_LAUNCHER /bin/echo rank; fi
"""


def make_campaign(tmp_path: Path, cluster, *, n_points: int, job_name: str = "gp_test",
                  marks: tuple[str, ...] = (), **executor) -> tuple[Path, Path]:
    """A campaign folder with the stand-in interpreter and the rendered script; -> (dir, script)."""
    campaign = tmp_path / "campaign"
    (campaign / "out").mkdir(parents=True)
    (campaign / "logs").mkdir()
    for mark in marks:
        (campaign / mark).touch()
    python = tmp_path / "bin" / "python"
    python.parent.mkdir()
    python.write_text(FAKE_PYTHON)
    python.chmod(python.stat().st_mode | stat.S_IXUSR)
    settings = BatchSettings.from_table({"kind": "slurm", "partition": cluster.partition, **executor})
    script = campaign / "slurm.sh"
    script.write_text(render_batch_script(settings, job_name=job_name, campaign_dir=campaign,
                                          n_points=n_points, python=python, log_dir=campaign / "logs"))
    return campaign, script


def read_record(path: Path) -> dict[str, str]:
    return dict(line.split("=", 1) for line in path.read_text().splitlines())


def test_array_of_four_tasks_runs_every_chunk(slurm_cluster, tmp_path):
    campaign, script = make_campaign(
        tmp_path, slurm_cluster, n_points=7, points_per_task=2, time="00:05:00", mem="64M",
        account="granopack", setup=["export FROM_SETUP=hello"],
    )
    t0 = time.monotonic()
    job_id = submit(script, "slurm", env=slurm_cluster.env)
    assert job_id.isdigit()
    states = queue_state(job_id, "slurm", env=slurm_cluster.env)
    assert set(states) == {0, 1, 2, 3}
    assert set(states.values()) <= QUEUED_STATES | RUNNING_STATES | {"COMPLETED"}

    records = slurm_cluster.wait(job_id, n_tasks=4)
    elapsed = time.monotonic() - t0
    assert {i: r["JobState"] for i, r in records.items()} == {i: "COMPLETED" for i in range(4)}
    for index in range(4):
        rec = read_record(campaign / "out" / f"task_{index}.txt")
        assert rec["argv"] == f"-m granopack campaign-task {campaign} {index} --points-per-task 2"
        assert rec["array_index"] == str(index)
        assert rec["cwd"] == str(campaign)
        assert (rec["launcher"], rec["ntasks"], rec["from_setup"]) == ("", "1", "hello")
        log = task_log(campaign / "logs", index)
        assert log is not None and log.name == f"gp_test_{job_id}_{index}.log"
        assert f"task {index} running" in log.read_text()
    assert elapsed < 30


def test_failing_task_shows_in_its_log_state_and_exit_code(slurm_cluster, tmp_path):
    campaign, script = make_campaign(tmp_path, slurm_cluster, n_points=2, marks=("fail_1",))
    job_id = submit(script, "slurm", env=slurm_cluster.env)
    records = slurm_cluster.wait(job_id, n_tasks=2)
    assert (records[0]["JobState"], records[0]["ExitCode"]) == ("COMPLETED", "0:0")
    assert (records[1]["JobState"], records[1]["ExitCode"]) == ("FAILED", "3:0")
    # Finished tasks stay in the controller for MinJobAge (4 s here, 300 s by default).
    assert queue_state(job_id, "slurm", env=slurm_cluster.env) == {0: "COMPLETED", 1: "FAILED"}
    first_log = task_log(campaign / "logs", 1)
    assert first_log.read_text().splitlines()[-1] == "task 1: boom"

    # Resubmitting only the failed task: a new job whose log becomes task 1's newest.
    (campaign / "fail_1").unlink()
    (campaign / "out" / "task_0.txt").unlink()
    retry = submit(script, "slurm", indices=[1], env=slurm_cluster.env)
    assert int(retry) > int(job_id)
    records = slurm_cluster.wait(retry, n_tasks=1)
    assert set(records) == {1} and records[1]["JobState"] == "COMPLETED"
    assert not (campaign / "out" / "task_0.txt").exists()
    assert task_log(campaign / "logs", 1) == campaign / "logs" / f"gp_test_{retry}_1.log"
    assert first_log.exists()


def test_mpi_ranks_run_through_the_launcher(slurm_cluster, tmp_path):
    ranks = min(2, slurm_cluster.cpus)
    campaign, script = make_campaign(tmp_path, slurm_cluster, n_points=1, ntasks=ranks)
    job_id = submit(script, "slurm", env=slurm_cluster.env)
    records = slurm_cluster.wait(job_id, n_tasks=1)
    assert records[0]["JobState"] == "COMPLETED", records[0]
    rec = read_record(campaign / "out" / "task_0.txt")
    assert (rec["launcher"], rec["ntasks"]) == (f"srun -n {ranks}", str(ranks))
    log = task_log(campaign / "logs", 0).read_text().splitlines()
    assert log.count("rank") == ranks


def test_cancel_stops_a_running_array(slurm_cluster, tmp_path):
    campaign, script = make_campaign(tmp_path, slurm_cluster, n_points=1, marks=("sleep_0",))
    job_id = submit(script, "slurm", env=slurm_cluster.env)
    deadline = time.monotonic() + 30
    while not (campaign / "out" / "task_0.txt").exists():  # the task has started
        assert time.monotonic() < deadline, slurm_cluster.logs()
        time.sleep(0.1)
    assert queue_state(job_id, "slurm", env=slurm_cluster.env) == {0: "RUNNING"}
    cancel(job_id, "slurm", env=slurm_cluster.env)
    records = slurm_cluster.wait(job_id, n_tasks=1)
    assert records[0]["JobState"] == "CANCELLED"
    cancel(job_id, "slurm", env=slurm_cluster.env)  # a second cancel is harmless


def test_refused_submission_and_unknown_job(slurm_cluster, tmp_path):
    campaign, script = make_campaign(tmp_path, slurm_cluster, n_points=1)
    script.write_text(script.read_text().replace(f"--partition={slurm_cluster.partition}",
                                                 "--partition=nosuch"))
    with pytest.raises(SchedulerError, match=r"sbatch refused .*slurm\.sh: Batch job submission failed: Invalid partition"):
        submit(script, "slurm", env=slurm_cluster.env)
    assert queue_state("999999", "slurm", env=slurm_cluster.env) == {}
