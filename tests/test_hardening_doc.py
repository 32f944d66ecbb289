"""docs/reliability.md is kept current by the tests: its corpus table is generated from the very
list the corpus test runs, and it names every hostile-value, fault and fuzz test.

After changing tests/hardening_corpus.py:
GRANOPACK_UPDATE_DOCS=1 .venv/bin/python -m pytest tests/test_hardening_doc.py, then review the diff."""
import ast
import os
import re
from pathlib import Path

import pytest

from hardening_corpus import CORPUS, markdown_table

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "reliability.md"
BEGIN, END = "<!-- corpus:begin -->\n", "<!-- corpus:end -->\n"
#: Tests that check the test set-up itself, not a behaviour the page describes.
NOT_IN_DOC = {"test_the_seed_files_are_valid"}


def test_the_corpus_table_is_the_corpus():
    text = DOC.read_text(encoding="utf-8")
    head, rest = text.split(BEGIN)
    table, tail = rest.split(END)
    if os.environ.get("GRANOPACK_UPDATE_DOCS") and table != markdown_table():
        DOC.write_text(head + BEGIN + markdown_table() + END + tail, encoding="utf-8")
        pytest.skip("docs/reliability.md rewritten: review the diff")
    assert table == markdown_table(), "the corpus changed: regenerate the table (see this module's docstring)"
    assert f"{len(CORPUS)} bad inputs" in head
    for k, bad in enumerate(CORPUS, 1):
        assert f"| {k} | {bad.name} | {bad.kind} | " in table


@pytest.mark.parametrize("module", ["test_hardening_hostile", "test_hardening_faults", "test_hardening_fuzz"])
def test_the_page_names_every_hardening_test(module):
    tree = ast.parse((ROOT / "tests" / f"{module}.py").read_text())
    names = {f.name for f in tree.body if isinstance(f, ast.FunctionDef) and f.name.startswith("test_")} - NOT_IN_DOC
    text = DOC.read_text(encoding="utf-8")
    missing = sorted(n for n in names if not re.search(rf"`{n}(\[[^`]*\])?`", text))
    assert not missing, f"docs/reliability.md does not list {missing}"
