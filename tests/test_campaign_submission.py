"""What `granopack campaign` says before it submits to a batch system (console script, no
scheduler needed: --dry-run writes the script and prints the submission)."""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GRANOPACK = Path(sys.executable).with_name("granopack")


def granopack(*argv) -> subprocess.CompletedProcess:
    return subprocess.run([str(GRANOPACK), *map(str, argv)], capture_output=True, text=True, timeout=300)


def test_a_local_campaign_sent_to_slurm_says_what_does_not_apply(tmp_path):
    # ls_sweep.toml is local with jobs = 2: on SLURM that is not a limit, and nothing sets resources
    out = granopack("campaign", ROOT / "campaigns" / "ls_sweep.toml", "--backend", "slurm", "--dry-run",
                    "-o", tmp_path / "ls")
    assert out.returncode == 0, out.stderr
    assert out.stderr.splitlines() == [
        "note: slurm: no partition, account, time, mem in [executor]: the scheduler's defaults apply (docs/cluster.md)",
        "note: executor.jobs = 2 is the local executor's worker count; the slurm array runs as many tasks at once "
        "as the scheduler allows",
    ]
    script = tmp_path / "ls" / "ls_sweep.slurm.sh"
    assert f"to submit 45 array task(s): sbatch --parsable {script}" in out.stdout
    text = script.read_text()
    assert "#SBATCH --array=0-44\n" in text and f"\npython={sys.executable}\n" in text


def test_every_resource_given_no_note(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text((ROOT / "campaigns" / "ls_sweep.toml").read_text().replace(
        'kind = "local"\njobs = 2', 'kind = "pbs"\npartition = "q"\naccount = "a1"\ntime = "01:00:00"\nmem = "1G"\n'
        'python = "python3"\nmodules = ["python/3.11"]'))
    out = granopack("campaign", path, "--dry-run", "--json")
    assert out.returncode == 0 and out.stderr == "", out.stderr
    plan = json.loads(out.stdout)
    assert plan["notes"] == [] and plan["tasks"] == 45
    script = Path(plan["script"]).read_text()
    assert "module load python/3.11\n" in script and "\npython=python3\n" in script
