"""A campaign as a SLURM job array on a real single-node SLURM, against the local executor."""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

from slurm_cluster import slurm_cluster  # noqa: F401

from granopack.store import read_campaign

GRANOPACK = Path(sys.executable).with_name("granopack")

CAMPAIGN = """
[campaign]
name = "array"
seed = 99
replicas = 2
output = "{output}"

[engine]
name = "lammps"
n = 300
growth_steps = 4000
timeout = 120

[sweep]
phi = [0.70, 0.75]
mu = [0.5]

[model]
samples = 2000

[executor]
kind = "{kind}"
{executor}
"""


def write(tmp_path: Path, name: str, *, kind: str, output: str, executor: str = "") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(textwrap.dedent(CAMPAIGN.format(kind=kind, output=output, executor=executor)))
    return path


def granopack(*argv, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([str(GRANOPACK), *map(str, argv)], capture_output=True, text=True, env=env, timeout=300)


def test_slurm_array_gives_the_numbers_of_the_local_executor(slurm_cluster, tmp_path):
    env = slurm_cluster.env
    partition = f'partition = "{slurm_cluster.partition}"'
    cluster_file = write(tmp_path, "cluster", kind="slurm", output="on_slurm", executor=partition)
    local_file = write(tmp_path, "local", kind="local", output="on_laptop")

    sub = granopack("campaign", cluster_file, "--json", env=env)
    assert sub.returncode == 0, sub.stderr
    job = json.loads(sub.stdout)
    assert job["tasks"] == 4 and job["job_id"].isdigit()
    status = json.loads(granopack("status", tmp_path / "on_slurm", "--json", env=env).stdout)
    assert status["total"] == 4 and status["done"] + status["pending"] == 4
    records = slurm_cluster.wait(job["job_id"], n_tasks=4, timeout=240)
    assert {r["JobState"] for r in records.values()} == {"COMPLETED"}, records
    logs = sorted((tmp_path / "on_slurm" / "logs").glob("*.log"))
    assert len(logs) == 4 and all("done" in log.read_text() for log in logs)

    collected = granopack("collect", tmp_path / "on_slurm", "--json", env=env)
    assert collected.returncode == 0, collected.stderr
    summary = json.loads(collected.stdout)
    assert (summary["done"], summary["failed"], summary["missing"]) == (4, 0, [])
    again = granopack("collect", tmp_path / "on_slurm", "--json", env=env)  # idempotent
    assert json.loads(again.stdout)["done"] == 4

    local = granopack("campaign", local_file, "--json")
    assert local.returncode == 0, local.stderr

    _, on_slurm, _ = read_campaign(tmp_path / "on_slurm" / "campaign.h5")
    _, on_laptop, _ = read_campaign(tmp_path / "on_laptop" / "campaign.h5")
    assert [p.key for p in on_slurm] == [p.key for p in on_laptop]
    for a, b in zip(on_slurm, on_laptop):
        assert a.meta["seed"] == b.meta["seed"]
        assert (a.analysis.pooled.phi == b.analysis.pooled.phi).all()
        assert (a.analysis.pooled.gaps == b.analysis.pooled.gaps).all()
        for family in a.models:
            assert (a.models[family]["phi"] == b.models[family]["phi"]).all()

    # nothing left to do: a second submission submits nothing
    resub = json.loads(granopack("campaign", cluster_file, "--json", env=env).stdout)
    assert resub["job_id"] is None and resub["tasks"] == 0


def test_failed_tasks_show_in_status_and_collect_and_resubmission_reruns_only_the_missing(slurm_cluster, tmp_path):
    env = slurm_cluster.env
    partition = f'partition = "{slurm_cluster.partition}"'
    # the tasks find no lmp on their PATH: every point fails, as a wrong engine path would
    broken = write(tmp_path, "broken", kind="slurm", output="camp",
                   executor=partition + '\nsetup = ["export PATH=/nonexistent"]')
    job = json.loads(granopack("campaign", broken, "--json", env=env).stdout)
    records = slurm_cluster.wait(job["job_id"], n_tasks=4, timeout=240)
    assert {r["JobState"] for r in records.values()} == {"FAILED"}

    status = granopack("status", tmp_path / "camp", env=env)
    assert status.returncode == 0 and "failed point" in status.stdout and "'lmp' was not found" in status.stdout
    counts = json.loads(granopack("status", tmp_path / "camp", "--json", env=env).stdout)
    assert (counts["done"], counts["failed"], counts["pending"]) == (0, 4, 0)
    collected = json.loads(granopack("collect", tmp_path / "camp", "--json", env=env).stdout)
    assert collected["failed"] == 4 and len(collected["failed_points"]) == 4
    assert all("lmp" in f["error"] for f in collected["failed_points"])

    # fix the set-up: the failed points run again, and all finish
    fixed = write(tmp_path, "broken", kind="slurm", output="camp", executor=partition)
    job2 = json.loads(granopack("campaign", fixed, "--json", env=env).stdout)
    assert job2["tasks"] == 4 and job2["job_id"] != job["job_id"]
    records = slurm_cluster.wait(job2["job_id"], n_tasks=4, timeout=240)
    assert {r["JobState"] for r in records.values()} == {"COMPLETED"}
    final = json.loads(granopack("collect", tmp_path / "camp", "--json", env=env).stdout)
    assert (final["done"], final["failed"]) == (4, 0)

    # a point whose result is lost: a new submission runs that one array task only
    lost = sorted((tmp_path / "camp" / "runs").glob("*/result.h5"))[0]
    lost.unlink()
    job3 = json.loads(granopack("campaign", fixed, "--json", env=env).stdout)
    assert job3["tasks"] == 1
    slurm_cluster.wait(job3["job_id"], n_tasks=1, timeout=240)
    assert lost.is_file()
    assert json.loads(granopack("collect", tmp_path / "camp", "--json", env=env).stdout)["done"] == 4


def test_a_task_that_dies_before_its_points_shows_its_log_in_status(slurm_cluster, tmp_path):
    env = slurm_cluster.env
    # there is no `module` command on this node: the task dies in its set-up, before granopack runs
    path = write(tmp_path, "nomodule", kind="slurm", output="camp",
                 executor=f'partition = "{slurm_cluster.partition}"\nmodules = ["lammps/2023"]\npoints_per_task = 2')
    job = json.loads(granopack("campaign", path, "--json", env=env).stdout)
    assert job["tasks"] == 2
    slurm_cluster.wait(job["job_id"], n_tasks=2, timeout=240)
    out = granopack("status", tmp_path / "camp", env=env)
    assert out.returncode == 0
    assert "array task 0 ended without a result for point(s) 0, 1" in out.stdout
    assert "module" in out.stdout  # the log's tail: 'module: command not found'
    counts = json.loads(granopack("status", tmp_path / "camp", "--json", env=env).stdout)
    assert counts["pending"] == 4 and [t["task"] for t in counts["failed_tasks"]] == [0, 1]


def _intervals(records: dict) -> list[tuple]:
    """(start, end) of each finished array task, from SLURM's job-completion log, by start."""
    from datetime import datetime

    return sorted((datetime.fromisoformat(r["StartTime"]), datetime.fromisoformat(r["EndTime"]))
                  for r in records.values())


def test_jobs_limits_the_running_array_tasks_and_dry_run_shows_each_submission(slurm_cluster, tmp_path):
    env = slurm_cluster.env
    executor = f'partition = "{slurm_cluster.partition}"\njobs = 1\ntime = "00:10:00"'
    path = write(tmp_path, "limited", kind="slurm", output="camp", executor=executor)
    script = tmp_path / "camp" / "array.slurm.sh"

    dry = granopack("campaign", path, "--dry-run", env=env)
    assert dry.returncode == 0, dry.stderr
    assert "#SBATCH --array=0-3%1\n" in script.read_text()
    assert f"to submit 4 array task(s): sbatch --parsable {script}" in dry.stdout
    # one line names the resources left to the scheduler's defaults
    assert dry.stderr.strip() == "note: slurm: no account, mem in [executor]: the scheduler's defaults apply (docs/cluster.md)"

    sub = granopack("campaign", path, env=env)
    assert sub.returncode == 0 and "submitted slurm job" in sub.stdout, sub.stderr
    assert "the scheduler's defaults apply" in sub.stderr
    job = sub.stdout.split("submitted slurm job ")[1].split(":")[0]
    spans = _intervals(slurm_cluster.wait(job, n_tasks=4, timeout=300))
    # 2 CPUs: without the limit two tasks run at once; with jobs = 1, one after the other
    assert all(nxt[0] >= prev[1] for prev, nxt in zip(spans, spans[1:])), spans

    # points 1 and 3 lost: the rerun submits those two tasks, still one at a time
    points = sorted((tmp_path / "camp" / "runs").glob("*/result.h5"))
    plan = json.loads(granopack("campaign", path, "--dry-run", "--json", env=env).stdout)
    lost = [row["key"] for row in plan["points"] if row["index"] in (1, 3)]
    for key in lost:
        (tmp_path / "camp" / "runs" / key / "result.h5").unlink()
    plan = json.loads(granopack("campaign", path, "--dry-run", "--json", env=env).stdout)
    assert plan["tasks"] == 2 and plan["submit"] == ["sbatch", "--parsable", "--array=1,3%1", str(script)]
    again = json.loads(granopack("campaign", path, "--json", env=env).stdout)
    assert again["tasks"] == 2
    spans = _intervals(slurm_cluster.wait(again["job_id"], n_tasks=2, timeout=300))
    assert spans[1][0] >= spans[0][1], spans
    assert len(sorted((tmp_path / "camp" / "runs").glob("*/result.h5"))) == len(points) == 4

    # every point stored: the dry run writes no script and says there is nothing to submit
    script.unlink()
    done = granopack("campaign", path, "--dry-run", env=env)
    assert done.returncode == 0 and "every point is stored; nothing to submit" in done.stdout
    assert not script.exists() and "--array" not in done.stdout
    as_json = json.loads(granopack("campaign", path, "--dry-run", "--json", env=env).stdout)
    assert (as_json["tasks"], as_json["script"], as_json["submit"]) == (0, None, [])


def test_an_interpreter_the_nodes_do_not_have_is_named_in_status(slurm_cluster, tmp_path):
    env = slurm_cluster.env
    executor = f'partition = "{slurm_cluster.partition}"\npoints_per_task = 2\npython = "/nonexistent/venv/bin/python"'
    path = write(tmp_path, "nopython", kind="slurm", output="camp", executor=executor)
    job = json.loads(granopack("campaign", path, "--json", env=env).stdout)
    records = slurm_cluster.wait(job["job_id"], n_tasks=2, timeout=120)
    assert {r["ExitCode"] for r in records.values()} == {"127:0"}, records
    out = granopack("status", tmp_path / "camp", env=env)
    assert "array task 0 ended without a result for point(s) 0, 1" in out.stdout
    assert "granopack: no interpreter /nonexistent/venv/bin/python on " in out.stdout
    assert "a file system the compute nodes see" in out.stdout
