"""Every bad input of the corpus (tests/hardening_corpus.py) through the real console script: exit
code 2, one line on stderr naming the problem, nothing on stdout, no traceback, and nothing left
behind: the folder the command ran in holds exactly what was put there, and $TMPDIR is empty.

The commands are independent, so they run three at a time (a module fixture); each entry is then
checked by its own test."""
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from hardening_corpus import BAD_INPUTS, CORPUS, Bad, by_name

GRANOPACK = Path(sys.executable).with_name("granopack")


def tree(folder: Path) -> dict[str, int]:
    """Every path below `folder` with its size (folders: -1)."""
    return {str(p.relative_to(folder)): (-1 if p.is_dir() and not p.is_symlink() else p.lstat().st_size)
            for p in folder.rglob("*")}


@dataclass
class Ran:
    out: subprocess.CompletedProcess
    work: Path
    tmpdir: Path
    before: dict


def run_one(bad: Bad, root: Path) -> Ran:
    work, tmpdir = root / bad.name / "work", root / bad.name / "tmpdir"
    work.mkdir(parents=True)
    tmpdir.mkdir()
    for name in bad.files:
        source = BAD_INPUTS / name
        (shutil.copytree if source.is_dir() else shutil.copy)(source, work / name)
    for name in bad.make:
        (work / name).write_text("")
    before = tree(work)
    env = dict(os.environ, TMPDIR=str(tmpdir))
    out = subprocess.run([str(GRANOPACK), *bad.command()], cwd=work, env=env, capture_output=True, text=True,
                         timeout=120)
    return Ran(out, work, tmpdir, before)


@pytest.fixture(scope="module")
def ran(tmp_path_factory) -> dict[str, Ran]:
    root = tmp_path_factory.mktemp("corpus")
    with ThreadPoolExecutor(max_workers=3) as pool:
        return dict(zip((b.name for b in CORPUS), pool.map(lambda b: run_one(b, root), CORPUS)))


def test_the_corpus_is_large_and_uses_every_file():
    assert len(by_name()) >= 40
    used = {f for b in CORPUS for f in b.files}
    assert used == {p.name for p in BAD_INPUTS.iterdir()}, "a file of tests/bad_inputs is not in the corpus (or missing)"


@pytest.mark.parametrize("bad", CORPUS, ids=[b.name for b in CORPUS])
def test_bad_input_exits_2_with_one_line_and_leaves_nothing(bad, ran):
    r = ran[bad.name]
    assert r.out.returncode == 2, (r.out.returncode, r.out.stderr)
    assert r.out.stdout == ""
    assert r.out.stderr.endswith("\n") and r.out.stderr.count("\n") == 1, r.out.stderr
    assert "Traceback" not in r.out.stderr
    command = bad.argv[0] if bad.argv else ""
    assert r.out.stderr.startswith(f"granopack {command}".rstrip() + ": error: "), r.out.stderr
    assert bad.expect in r.out.stderr, r.out.stderr
    assert tree(r.work) == r.before, "something was left behind"
    assert not list(r.tmpdir.iterdir()), "a temporary file was left in $TMPDIR"
