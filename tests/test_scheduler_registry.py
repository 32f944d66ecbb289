"""A batch system is declared once: registering one class makes the campaign file, the CLI's
--backend, rendering and submission accept it (the class is registered in a subprocess, which
then runs the real command line; its submit command is a small program on PATH)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from granopack.scheduling import BATCH_SYSTEMS, executor_kinds

DRIVER = """
import sys
from granopack.scheduling import BatchSystem, register


@register
class Dummy(BatchSystem):
    name = "dummy"
    submit_command = "dummysub"
    cancel_command = "dummydel"
    template = "base.sh.j2"  # no directives of its own: the task index is $GRANOPACK_TASK_INDEX

    def array_option(self, indices):
        return ["--only=" + ",".join(map(str, indices))]

    def query_argv(self, job_id):
        return ["dummystat", job_id]

    def parse_query(self, stdout):
        return {int(i): "RUNNING" for i in stdout.split()}


from granopack.cli import main
sys.exit(main(sys.argv[1:]))
"""

CAMPAIGN = """
[campaign]
name = "viadummy"
seed = 3
output = "out"

[engine]
name = "lammps"
n = 300
growth_steps = 4000
timeout = 120

[sweep]
phi = [0.70, 0.74]
mu = [0.5]

[model]
samples = 2000

[executor]
kind = "dummy"
"""

FAKE = """#!/bin/bash
printf '%s\\n' "$*" >> "$DUMMY_LOG"
echo 42
"""


def test_packaged_systems_are_registered_in_order():
    assert list(BATCH_SYSTEMS) == ["slurm", "pbs"] and executor_kinds() == ("local", "slurm", "pbs")


def test_a_batch_system_registered_in_one_place_is_accepted_and_submits(tmp_path):
    (tmp_path / "viadummy.toml").write_text(textwrap.dedent(CAMPAIGN))
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for name in ("dummysub", "dummystat"):
        (bin_dir / name).write_text(FAKE if name == "dummysub" else "#!/bin/bash\necho 1\n")
        (bin_dir / name).chmod(0o755)
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER)
    env = {**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}", "DUMMY_LOG": str(tmp_path / "dummy.log")}

    def granopack(*argv):
        return subprocess.run([sys.executable, str(driver), *map(str, argv)], capture_output=True, text=True,
                              env=env, timeout=300)

    sub = granopack("campaign", tmp_path / "viadummy.toml", "--json")
    assert sub.returncode == 0, sub.stderr
    job = json.loads(sub.stdout)
    script = tmp_path / "out" / "viadummy.dummy.sh"
    assert (job["backend"], job["job_id"], job["tasks"], job["script"]) == ("dummy", "42", 2, str(script))
    assert (tmp_path / "dummy.log").read_text() == f"{script}\n"
    assert "# 2 point(s), 1 per array task, 2 array task(s) (0-1).\n" in script.read_text()
    assert json.loads((tmp_path / "out" / "jobs.json").read_text())[0]["kind"] == "dummy"
    status = json.loads(granopack("status", tmp_path / "out", "--json").stdout)
    assert (status["job_id"], status["running"], status["pending"]) == ("42", 1, 2)

    # array task 1 runs (in a process that knows the dummy, as the packaged systems are known to every
    # process); the rerun asks for the other task only
    ran = granopack("campaign-task", tmp_path / "out", "1")
    assert ran.returncode == 0 and ": done" in ran.stdout, ran.stdout + ran.stderr
    again = granopack("campaign", tmp_path / "viadummy.toml", "--backend", "dummy", "--json")
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "dummy.log").read_text().splitlines()[-1] == f"--only=0 {script}"

    # without the registration the same file is refused, naming the registered kinds
    plain = subprocess.run([str(Path(sys.executable).with_name("granopack")), "campaign",
                            tmp_path / "viadummy.toml"], capture_output=True, text=True, env=env)
    assert plain.returncode == 2
    assert "executor.kind 'dummy' is not a valid option. Please choose one of local, slurm, pbs" in plain.stderr
