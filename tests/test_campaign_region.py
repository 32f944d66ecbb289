"""`[analysis] region` in campaign files: parsed like `analyze --region`, part of the point key
only when set, and applied to every point's measurement."""
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from granopack.campaign import load, region
from granopack.errors import InputError
from granopack.stats import Region
from granopack.store import read_point

ROOT = Path(__file__).resolve().parents[1]
GRANOPACK = Path(sys.executable).with_name("granopack")

BASE = """
[campaign]
name = "r"
seed = 3
output = "out"

[engine]
name = "lammps"
n = 300
growth_steps = 3000
timeout = 120

[sweep]
phi = [0.74]

[model]
gaps = ["exponential"]
samples = 500
"""

#: The point keys of campaigns/ls_sweep.toml as granopack computed them before `region` existed
#: (main at a734ef1): the names of the run folders of every stored ls_sweep campaign.
LS_SWEEP_KEYS = ["a84511effd8908c5", "d949f2e10c2b4932", "c399e9cd464fb90e", "cb92b0932f03c643", "73a27b88b877917b"]


def write(tmp_path, extra: str = "") -> Path:
    path = tmp_path / "c.toml"
    path.write_text(textwrap.dedent(BASE) + textwrap.dedent(extra))
    return path


def test_point_keys_of_existing_campaigns_do_not_change():
    points = load(ROOT / "campaigns" / "ls_sweep.toml").points
    assert len(points) == 45
    assert [p.key for p in points[:5]] == LS_SWEEP_KEYS


def test_region_is_in_the_point_key_only_when_set(tmp_path):
    plain = load(write(tmp_path)).points
    assert load(write(tmp_path, "[analysis]\nphi_bins = 60\n")).points[0].key == plain[0].key
    inner = load(write(tmp_path, '[analysis]\nregion = "inner=0.5"\n'))
    assert inner.analysis["region"] == "inner=0.5" and inner.points[0].key != plain[0].key
    assert inner.points[0].params == plain[0].params  # same run, another analysis
    assert region(inner.analysis) == Region.inner(0.5)
    other = load(write(tmp_path, '[analysis]\nregion = "inner=0.25"\n')).points[0].key
    assert other not in (plain[0].key, inner.points[0].key)


def test_a_rectangle_region(tmp_path):
    c = load(write(tmp_path, "[analysis]\nregion = {lo = [10, 20.5], hi = [300, 400]}\n"))
    assert c.analysis["region"] == {"lo": [10.0, 20.5], "hi": [300.0, 400.0]}
    assert region(c.analysis) == Region.rectangle((10, 20.5), (300, 400))
    assert region(load(write(tmp_path)).analysis) is None


@pytest.mark.parametrize("value, message", [
    ('"outer=0.2"', r"analysis\.region: region 'outer=0\.2'; expected inner=FRACTION"),
    ('"inner=1.5"', r"analysis\.region: region 'inner=1\.5': the fraction must be in \(0, 1\]"),
    ("0.2", r'analysis\.region must be "inner=FRACTION" or a table'),
    ("{lo = [0, 0]}", r"analysis\.region as a table must have exactly the keys lo and hi"),
    ("{lo = [0, 0, 0], hi = [1, 1]}", r"analysis\.region\.lo must hold 1 to 2 numbers"),
    ("{lo = [0], hi = [1, 1]}", r"analysis\.region\.lo and analysis\.region\.hi must be \[x, y\] pairs"),
    ('{lo = [0, "a"], hi = [1, 1]}', r"analysis\.region\.lo\[1\] must be a number"),
    ("{lo = [5, 0], hi = [1, 1]}", r"analysis\.region: Box hi must exceed lo"),
])
def test_bad_regions_name_the_key(tmp_path, value, message):
    with pytest.raises(InputError, match=message):
        load(write(tmp_path, f"[analysis]\nregion = {value}\n"))


def test_a_campaign_point_measures_the_cells_of_its_region_as_analyze_does(tmp_path):
    # the campaign's stored statistics of a point against `granopack analyze --region` of the
    # point's own final.dump: the same region reaches the same measurement
    path = write(tmp_path, '[analysis]\nregion = "inner=0.5"\n')
    run = subprocess.run([str(GRANOPACK), "campaign", str(path), "--json"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    point = load(path).points[0]
    folder = tmp_path / "out" / "runs" / point.key
    analyzed = subprocess.run([str(GRANOPACK), "analyze", str(folder / "final.dump"), "--region", "inner=0.5",
                               "--allow-overlaps", "--json"], capture_output=True, text=True, timeout=300)
    assert analyzed.returncode == 0, analyzed.stderr
    expected = json.loads(analyzed.stdout)
    whole = json.loads(subprocess.run([str(GRANOPACK), "analyze", str(folder / "final.dump"), "--allow-overlaps",
                                       "--json"], capture_output=True, text=True, timeout=300).stdout)
    stored = read_point(folder / "result.h5").analysis
    assert 0 < stored.pooled.phi.size == expected["n_particles"] < whole["n_particles"]
    assert stored.pooled.phi_mean == pytest.approx(expected["phi_mean"], rel=1e-12)
    parameters = stored.parameters
    assert parameters["analysis"]["region"] == "inner=0.5"


def test_a_region_holding_no_cell_fails_the_point_with_its_reason(tmp_path):
    path = write(tmp_path, "[analysis]\nregion = {lo = [-100, -100], hi = [-50, -50]}\n")
    run = subprocess.run([str(GRANOPACK), "campaign", str(path), "--json"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 1 and json.loads(run.stdout)["failed"] == 1
    error = json.loads(next((tmp_path / "out" / "runs").glob("*/error.json")).read_text())
    assert error["error"].startswith("no cell lies wholly inside analysis.region {'lo': [-100.0, -100.0]")
