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
