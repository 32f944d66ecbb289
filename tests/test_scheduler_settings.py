"""[executor] settings: parsing, ranges, and refusal of anything that could inject shell."""
from __future__ import annotations

import datetime
import tomllib

import pytest

from granopack.errors import InputError
from granopack.scheduling import (
    BatchSettings,
    batch_system,
    SchedulerError,
    array_size,
    cancel,
    queue_state,
    render_batch_script,
    submit,
    task_log,
)
from granopack.scheduling.base import index_ranges

PLACES = {
    "job_name": "ls_sweep",
    "campaign_dir": "/scratch/alice/ls_sweep",
    "python": "/opt/gp/bin/python",
    "log_dir": "/scratch/alice/ls_sweep/logs",
}

INJECTIONS = ["a\nb", "a$(id)", "a`id`", "a;id", "a'b", 'a"b', "a&b", "a|b", "a>b", "a b", "a$HOME"]


def test_from_toml_table_parses_and_normalises():
    table = tomllib.loads("""
        [executor]
        kind = "slurm"
        partition = "compute,debug"
        account = "proj-42"
        time = "1:30:00"
        mem = "2.5G"
        ntasks = 8
        points_per_task = 4
        modules = ["gcc/12.2.0", "lammps/2Aug2023"]
        setup = ["export OMP_NUM_THREADS=1"]
    """)["executor"]
    s = BatchSettings.from_table(table)
    assert (s.kind, s.partition, s.account) == ("slurm", "compute,debug", "proj-42")
    assert (s.time, s.time_seconds) == ("01:30:00", 5400)
    assert (s.mem, s.mem_mib) == ("2560M", 2560)
    assert (s.ntasks, s.points_per_task) == (8, 4)
    assert s.modules == ("gcc/12.2.0", "lammps/2Aug2023")
    assert s.setup == ("export OMP_NUM_THREADS=1",)
    assert s.launcher_prefix == "srun -n 8"
    assert BatchSettings(**vars(s)) == s  # normalisation is idempotent


def test_defaults():
    s = BatchSettings.from_table({"kind": "pbs"})
    assert (s.partition, s.account, s.time, s.mem, s.template_dir) == (None,) * 5
    assert (s.ntasks, s.points_per_task, s.modules, s.setup) == (1, 1, (), ())
    assert s.launcher_prefix == ""
    assert BatchSettings(kind="pbs", ntasks=3).launcher_prefix == "mpirun -n 3"


def test_toml_time_value_is_accepted():
    table = tomllib.loads('[executor]\nkind = "slurm"\ntime = 02:00:00\n')["executor"]
    assert isinstance(table["time"], datetime.time)
    assert BatchSettings.from_table(table).time == "02:00:00"


@pytest.mark.parametrize("text, mib", [("4G", 4096), ("500M", 500), ("4gb", 4096), ("2GiB", 2048),
                                       ("1T", 1048576), ("1536K", 2), ("0.5G", 512)])
def test_memory_units(text, mib):
    assert BatchSettings(kind="slurm", mem=text).mem_mib == mib


@pytest.mark.parametrize("key, value, match", [
    ("kind", "local", r"executor\.kind 'local' is not a valid option\. Please choose one of slurm, pbs"),
    ("time", "1:00", r'executor\.time: expected a wall time "HH:MM:SS"'),
    ("time", "01:60:00", r"executor\.time: .*minutes and seconds < 60"),
    ("time", "00:00:00", r"executor\.time: expected a wall time > 0"),
    ("time", 3600, r"executor\.time must be a string, got 3600 \(int\)"),
    ("mem", "4", r'executor\.mem: expected a memory size like "4G"'),
    ("mem", 4096, r"executor\.mem must be a string, got 4096 \(int\)"),
    ("mem", "0M", r"executor\.mem: expected a memory size > 0"),
    ("mem", "4G ", r"executor\.mem: expected a memory size like"),
    ("ntasks", 0, r"executor\.ntasks must be >= 1, got 0"),
    ("ntasks", 2.0, r"executor\.ntasks must be an integer, got 2\.0 \(float\)"),
    ("ntasks", True, r"executor\.ntasks must be an integer, got True \(bool\)"),
    ("points_per_task", -1, r"executor\.points_per_task must be >= 1, got -1"),
    ("modules", "lammps", r"executor\.modules must be a list of strings, got 'lammps' \(str\)"),
    ("modules", ["ok", 3], r"executor\.modules\[1\] must be a string, got 3 \(int\)"),
    ("setup", "export A=1", r"executor\.setup must be a list of strings"),
    ("template_dir", "no/such/folder", r"executor\.template_dir: no such folder"),
    ("launcher", "srun  --mpi=pmix", r"executor\.launcher: expected words separated by single spaces"),
])
def test_bad_values_name_the_key_and_the_expectation(key, value, match):
    table = {"kind": "slurm", key: value}
    with pytest.raises(InputError, match=match):
        BatchSettings.from_table(table)


def test_unknown_and_missing_keys():
    with pytest.raises(InputError, match=r"executor\.queue: unknown key; valid keys are kind, partition"):
        BatchSettings.from_table({"kind": "pbs", "queue": "short"})
    with pytest.raises(InputError, match=r"executor\.kind: missing"):
        BatchSettings.from_table({"partition": "x"})


def test_jobs_limits_running_tasks_where_the_system_can_and_is_refused_where_not():
    assert BatchSettings.from_table({"kind": "slurm", "jobs": 2}).jobs == 2
    assert batch_system("slurm").array_option([1, 2, 3, 7], max_running=2) == ["--array=1-3,7%2"]
    with pytest.raises(InputError, match=r"^executor\.jobs: pbs arrays take no limit of running tasks here"):
        BatchSettings.from_table({"kind": "pbs", "jobs": 2})
    with pytest.raises(InputError, match=r"^executor\.jobs must be in \[1, 1024\], got 0"):
        BatchSettings.from_table({"kind": "slurm", "jobs": 0})


@pytest.mark.parametrize("value, expected", [("python3", "python3"), ("/sw/py-3.11/bin/python3", "/sw/py-3.11/bin/python3")])
def test_python_is_an_absolute_path_or_a_command_name(value, expected):
    assert BatchSettings(kind="slurm", python=value).python == expected


@pytest.mark.parametrize("value, match", [("bin/python", "expected an absolute path"), ("py thon", "' ' is not allowed"),
                                          ("/a$(id)/python", "'\\$' is not allowed"), ("", "must be a non-empty string"),
                                          (3, "must be a string")])
def test_a_bad_python_is_refused(value, match):
    with pytest.raises(InputError, match=rf"^executor\.python:? .*{match}"):
        BatchSettings.from_table({"kind": "slurm", "python": value})


def test_the_resources_left_to_the_scheduler_are_named():
    assert BatchSettings(kind="slurm").scheduler_defaults == ("partition", "account", "time", "mem")
    assert BatchSettings(kind="slurm", time="1:00:00", account="p1").scheduler_defaults == ("partition", "mem")


@pytest.mark.parametrize("value", INJECTIONS)
@pytest.mark.parametrize("key", ["partition", "account", "launcher"])
def test_injection_in_a_value_is_refused(key, value):
    if key == "launcher" and value == "a b":
        assert BatchSettings(kind="slurm", launcher=value).launcher == "a b"  # words, by design
        return
    with pytest.raises(InputError, match=rf"^executor\.{key}: "):
        BatchSettings.from_table({"kind": "slurm", key: value})


@pytest.mark.parametrize("value", INJECTIONS)
def test_injection_in_a_module_is_refused(value):
    with pytest.raises(InputError, match=r"^executor\.modules\[1\]: "):
        BatchSettings.from_table({"kind": "slurm", "modules": ["gcc/12", value]})


@pytest.mark.parametrize("value", INJECTIONS + ["-x", "a/b", "x" * 65])
def test_injection_in_the_job_name_is_refused(value):
    with pytest.raises(InputError, match=r"^job_name: "):
        render_batch_script(BatchSettings(kind="slurm"), n_points=2, **{**PLACES, "job_name": value})


@pytest.mark.parametrize("key", ["campaign_dir", "python", "log_dir"])
@pytest.mark.parametrize("value", ["/a\nb", "/a$(id)", "/a`id`", "/a;b", "/a'b", "/a b", "/a%A", "relative/path"])
def test_unsafe_or_relative_paths_are_refused(key, value):
    with pytest.raises(InputError, match=rf"^{key}: "):
        render_batch_script(BatchSettings(kind="slurm"), n_points=2, **{**PLACES, key: value})


def test_the_message_names_the_offending_character():
    with pytest.raises(InputError, match=r"executor\.partition: ';' is not allowed \(expected letters"):
        BatchSettings(kind="slurm", partition="short;rm")
    with pytest.raises(InputError, match=r"executor\.account: '\\n' is not allowed"):
        BatchSettings(kind="slurm", account="proj\n#SBATCH --x")


@pytest.mark.parametrize("line", [
    "export OMP_NUM_THREADS=1",
    'export PATH="$HOME/bin:$PATH"',
    "source /opt/intel/oneapi/setvars.sh --force",
    "cd /scratch/${USER}",
    "ulimit -s unlimited",
    "echo setup >> /tmp/x.log  # a comment",
])
def test_setup_lines_may_be_shell(line):
    assert BatchSettings(kind="slurm", setup=[line]).setup == (line,)


@pytest.mark.parametrize("line, match", [
    ("export A=1\nrm -rf /", "cannot contain a newline"),
    ("export A=1\r", "cannot contain a newline"),
    ("export A=$(id -u)", r"'\$\(' is not allowed"),
    ("export A=`id -u`", "'`' is not allowed"),
    ("export A=1; rm -rf /", "';' is not allowed"),
    ("make && install", "'&' is not allowed"),
    ("sleep 100 &", "'&' is not allowed"),
    ("cat x | sh", r"'\|' is not allowed"),
    ("cat <<EOF", "'<<' is not allowed"),
    ("diff <(a) b", "'<\\(' is not allowed"),
    ('export A="unclosed', "not a complete shell line"),
    ("export A=1 \\", "not a complete shell line"),
    ("echo \x1b[31m", "control character"),
])
def test_setup_lines_refuse_substitution_chaining_and_newlines(line, match):
    with pytest.raises(InputError, match=rf"^executor\.setup\[1\]: .*{match}"):
        BatchSettings.from_table({"kind": "slurm", "setup": ["module purge", line]})


def test_array_size():
    assert [array_size(n, 3) for n in (1, 2, 3, 4, 9, 10)] == [1, 1, 1, 2, 3, 4]
    with pytest.raises(InputError, match="n_points must be >= 1, got 0"):
        array_size(0, 1)


def test_missing_scheduler_command_says_what_to_install(tmp_path):
    script = tmp_path / "job.sh"
    script.write_text("#!/bin/bash\n")
    env = {"PATH": str(tmp_path)}
    with pytest.raises(SchedulerError, match=r"sbatch not found on PATH: install the SLURM client "
                                             r"\(Debian: apt-get install slurm-client"):
        submit(script, "slurm", env=env)
    with pytest.raises(SchedulerError, match="squeue not found"):
        queue_state("12", "slurm", env=env)
    with pytest.raises(SchedulerError, match="qdel not found on PATH: run on a PBS"):
        cancel("12[].pbs01", "pbs", env=env)
    assert issubclass(SchedulerError, InputError)


def test_scheduler_calls_validate_their_arguments(tmp_path):
    with pytest.raises(InputError, match="script_path: no such file"):
        submit(tmp_path / "none.sh", "slurm")
    with pytest.raises(InputError, match="kind 'sge' is not a valid option. Please choose one of slurm, pbs"):
        submit(tmp_path / "none.sh", "sge")
    with pytest.raises(InputError, match=r"job_id: not a slurm job id: '1; scancel -u root'"):
        cancel("1; scancel -u root", "slurm")


def test_resubmitted_indices_become_each_systems_array_option():
    slurm, pbs = batch_system("slurm"), batch_system("pbs")
    assert slurm.array_option([8, 0, 1, 2, 5, 7, 2]) == ["--array=0-2,5,7-8"]
    assert slurm.array_option([3]) == ["--array=3"]
    # PBS Pro's -J takes one range of at least two indices: the smallest covering one
    assert pbs.array_option([8, 0, 1, 2, 5, 7, 2]) == ["-J", "0-8"]
    assert pbs.array_option([3, 5]) == ["-J", "3-5"]
    assert pbs.array_option([3]) == ["-J", "2-3"]
    assert pbs.array_option([0]) == ["-J", "0-1"]
    assert index_ranges([8, 0, 1, 2, 5, 7, 2]) == [(0, 2), (5, 5), (7, 8)]
    with pytest.raises(InputError, match="indices must be a non-empty list"):
        index_ranges([])
    with pytest.raises(InputError, match="indices must be >= 0, got -1"):
        index_ranges([-1])


def test_task_log_picks_the_newest_submission(tmp_path):
    for name in ("ls_sweep_100_3.log", "ls_sweep_99_3.log", "ls_sweep_100_13.log", "other.txt"):
        (tmp_path / name).write_text(name)
    assert task_log(tmp_path, 3) == tmp_path / "ls_sweep_100_3.log"
    assert task_log(tmp_path, 13) == tmp_path / "ls_sweep_100_13.log"
    assert task_log(tmp_path, 4) is None
    assert task_log(tmp_path / "missing", 0) is None


def test_pbs_qstat_parsing():
    text = """Job Id: 123[].pbs01
    job_state = B
Job Id: 123[0].pbs01
    job_state = X
    Exit_status = 0
Job Id: 123[1].pbs01
    job_state = F
    Exit_status = 3
Job Id: 123[2].pbs01
    job_state = R
Job Id: 123[3].pbs01
    job_state = Q
"""
    assert batch_system("pbs").parse_query(text) == {0: "COMPLETED", 1: "FAILED", 2: "RUNNING", 3: "PENDING"}
