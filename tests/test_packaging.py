"""The installed package carries its templates, runners and compiled extension."""
import subprocess
import sys
import zipfile
from importlib.resources import files
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_templates_and_runners_found_from_the_checkout():
    assert Path(str(files("granopack.templates"))).resolve() == ROOT / "templates"
    assert Path(str(files("granopack.runners"))).resolve() == ROOT / "runners"


@pytest.mark.slow
def test_wheel_contains_templates_runners_and_extension(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(ROOT)],
        check=True, capture_output=True, timeout=600,
    )
    (wheel,) = tmp_path.glob("granopack-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    on_disk = sorted(
        str(p.relative_to(ROOT)) for sub in ("templates", "runners") for p in (ROOT / sub).rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    )
    for rel in on_disk:
        assert f"granopack/{rel}" in names, f"{rel} missing from the wheel"
    assert any(n.startswith("granopack/_regular") and n.endswith(".so") for n in names)
    assert "granopack/cli/__init__.py" in names
    assert "granopack/io/registry.py" in names
    assert "granopack/scheduling/slurm.py" in names
