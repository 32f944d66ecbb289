"""Rendered batch scripts against reference output in tests/batch_refs/.

A changed template shows up as a unified diff. After a deliberate change, regenerate the
references with ``GRANOPACK_UPDATE_REFS=1 .venv/bin/python -m pytest tests/test_scheduler_templates.py``
and review ``git diff tests/batch_refs``.
"""
from __future__ import annotations

import difflib
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from granopack.errors import InputError
from granopack.scheduling import BatchSettings, render_batch_script

REFS = Path(__file__).parent / "batch_refs"
UPDATE = os.environ.get("GRANOPACK_UPDATE_REFS") == "1"

FULL = {
    "partition": "compute",
    "account": "proj-42",
    "time": "36:00:00",
    "mem": "1.5G",
    "ntasks": 4,
    "points_per_task": 3,
    "modules": ["gcc/12.2.0", "openmpi/4.1.5", "lammps/2Aug2023"],
    "setup": ['export OMP_NUM_THREADS=1', 'source "$HOME/venvs/gp/env.sh"'],
}
PLACES = {
    "job_name": "ls_sweep",
    "campaign_dir": "/scratch/alice/results/ls_sweep",
    "python": "/home/alice/granopack/.venv/bin/python",
    "log_dir": "/scratch/alice/results/ls_sweep/logs",
}

CASES = {
    # name: (executor table, n_points)
    "slurm_full": ({"kind": "slurm", **FULL}, 10),
    "slurm_minimal": ({"kind": "slurm"}, 4),
    "slurm_single_point": ({"kind": "slurm", "launcher": "srun --mpi=pmix", "ntasks": 2}, 1),
    "pbs_full": ({"kind": "pbs", **FULL}, 10),
    "pbs_minimal": ({"kind": "pbs"}, 4),
    "pbs_single_task": ({"kind": "pbs", "points_per_task": 8}, 5),
}


def check_reference(name: str, text: str) -> None:
    """Compare with tests/batch_refs/<name>.sh (or rewrite it under GRANOPACK_UPDATE_REFS=1)."""
    ref = REFS / f"{name}.sh"
    if UPDATE:
        REFS.mkdir(exist_ok=True)
        ref.write_text(text)
        return
    assert ref.exists(), f"{ref} missing: run with GRANOPACK_UPDATE_REFS=1 to create it"
    expected = ref.read_text()
    if text != expected:
        diff = "".join(difflib.unified_diff(expected.splitlines(True), text.splitlines(True),
                                            f"batch_refs/{name}.sh", "rendered"))
        pytest.fail(f"rendered script differs from the reference "
                    f"(GRANOPACK_UPDATE_REFS=1 regenerates):\n{diff}")


@pytest.mark.parametrize("name", sorted(CASES))
def test_rendered_script_matches_reference(name):
    table, n_points = CASES[name]
    text = render_batch_script(BatchSettings.from_table(table), n_points=n_points, **PLACES)
    check_reference(name, text)


@pytest.mark.parametrize("name", sorted(CASES))
def test_rendered_script_is_valid_bash(name, tmp_path):
    table, n_points = CASES[name]
    script = tmp_path / "job.sh"
    script.write_text(render_batch_script(BatchSettings.from_table(table), n_points=n_points, **PLACES))
    proc = subprocess.run([shutil.which("bash") or "/bin/bash", "-n", str(script)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("n_points, ppt, size", [(1, 1, 1), (7, 2, 4), (8, 2, 4), (9, 2, 5), (5, 8, 1)])
def test_array_has_one_task_per_chunk(n_points, ppt, size):
    text = render_batch_script(BatchSettings(kind="slurm", points_per_task=ppt), n_points=n_points, **PLACES)
    assert f"#SBATCH --array=0-{size - 1}\n" in text
    assert f'"$task_index" --points-per-task {ppt} ' in text


def test_values_reaching_the_shell_are_quoted():
    # Paths are from a safe alphabet, but the body still quotes them: shlex.quote is a no-op here,
    # so this pins that the command line is exactly the contract of docs/cluster.md.
    text = render_batch_script(BatchSettings(kind="slurm", points_per_task=2), n_points=3, **PLACES)
    assert "\npython=/home/alice/granopack/.venv/bin/python\n" in text
    assert ('"$python" -m granopack campaign-task '
            '/scratch/alice/results/ls_sweep "$task_index" --points-per-task 2 || status=$?') in text
    assert "export GRANOPACK_LAUNCHER=''\n" in text


def test_jobs_limits_the_running_array_tasks_in_the_script():
    text = render_batch_script(BatchSettings(kind="slurm", jobs=2), n_points=4, **PLACES)
    assert "#SBATCH --array=0-3%2\n" in text


def test_the_python_setting_replaces_the_submitting_interpreter():
    text = render_batch_script(BatchSettings(kind="slurm", python="python3"), n_points=2, **PLACES)
    assert "\npython=python3\n" in text and ".venv" not in text
    text = render_batch_script(BatchSettings(kind="slurm", python="/sw/python/3.11/bin/python3"), n_points=2,
                               **PLACES)
    assert "\npython=/sw/python/3.11/bin/python3\n" in text


def _run_task_script(tmp_path, python: str) -> subprocess.CompletedProcess:
    """The rendered SLURM script run by bash as SLURM would run array task 0 on a node."""
    places = {**PLACES, "campaign_dir": str(tmp_path), "log_dir": str(tmp_path), "python": python}
    script = tmp_path / "job.sh"
    script.write_text(render_batch_script(BatchSettings(kind="slurm"), n_points=2, **places))
    env = {"PATH": "/usr/bin:/bin", "SLURM_ARRAY_TASK_ID": "0", "HOME": str(tmp_path)}
    return subprocess.run(["/bin/bash", str(script)], capture_output=True, text=True, env=env, timeout=60)


def test_an_interpreter_missing_on_the_node_is_said_in_the_log(tmp_path):
    proc = _run_task_script(tmp_path, "/nonexistent/venv/bin/python")
    assert proc.returncode == 127
    assert "granopack: no interpreter /nonexistent/venv/bin/python on " in proc.stderr
    assert "a file system the compute nodes see" in proc.stderr


def test_an_interpreter_without_granopack_is_said_in_the_log(tmp_path):
    system_python = shutil.which("python3", path="/usr/bin")  # Debian's, without granopack
    proc = _run_task_script(tmp_path, system_python)
    assert proc.returncode == 1, proc.stderr
    assert (f"granopack: {system_python} on " in proc.stderr
            and "cannot import granopack (ModuleNotFoundError: No module named 'granopack')" in proc.stderr)


def test_user_template_overrides_one_block(tmp_path):
    (tmp_path / "slurm.sh.j2").write_text(
        '{% extends "granopack/slurm.sh.j2" %}\n'
        "{% block header %}\n{{ super() -}}\n#SBATCH --constraint=haswell\n{% endblock header %}\n"
        "{% block footer %}\necho \"task $task_index exited with $status\"\n{% endblock footer %}\n"
    )
    settings = BatchSettings.from_table({"kind": "slurm", "template_dir": tmp_path.name},
                                        base_dir=tmp_path.parent)
    assert settings.template_dir == tmp_path
    text = render_batch_script(settings, n_points=4, **PLACES)
    check_reference("slurm_user_override", text)
    lines = text.splitlines()
    assert lines.index("#SBATCH --constraint=haswell") < lines.index("set -eo pipefail")
    assert lines[-2:] == ['echo "task $task_index exited with $status"', 'exit "$status"']


def test_user_base_template_is_used_by_the_packaged_scheduler_template(tmp_path):
    (tmp_path / "base.sh.j2").write_text(
        '{% extends "granopack/base.sh.j2" %}\n'
        "{% block footer %}\necho site-footer\n{% endblock footer %}\n"
    )
    text = render_batch_script(BatchSettings(kind="pbs", template_dir=tmp_path), n_points=2, **PLACES)
    assert "#PBS -J 0-1\n" in text and "echo site-footer\n" in text


def test_misspelt_variable_in_a_user_template_is_an_error(tmp_path):
    (tmp_path / "slurm.sh.j2").write_text(
        '{% extends "granopack/slurm.sh.j2" %}\n'
        "{% block footer %}\necho {{ job_nmae }}\n{% endblock footer %}\n"
    )
    with pytest.raises(InputError, match=r"template slurm\.sh\.j2.*'job_nmae' is undefined"):
        render_batch_script(BatchSettings(kind="slurm", template_dir=tmp_path), n_points=2, **PLACES)
