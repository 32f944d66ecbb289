"""./bootstrap ends by saying what is ready and what to run next: the README's two commands."""
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_bootstrap_ends_with_what_is_ready_and_the_readme_commands():
    # idempotent: here the venv exists (the tests run in it), so this is the one-second check
    proc = subprocess.run([str(ROOT / "bootstrap")], capture_output=True, text=True, timeout=600, cwd="/")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert re.fullmatch(r"bootstrap: ready: granopack \S+ in \.venv \(Python 3\.\d+\.\d+\), .*Next:", lines[-3])
    readme = [ln for ln in (ROOT / "README.md").read_text().splitlines() if ln.startswith("./bootstrap && ")][:2]
    assert len(readme) == 2
    assert [ln.strip() for ln in lines[-2:]] == [ln.removeprefix("./bootstrap && ") for ln in readme]
