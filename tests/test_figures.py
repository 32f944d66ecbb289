"""Figures fit for a paper, through the console script: ``--plot-format png|pdf|svg`` on every
command that plots, every file written listed in ``--json``, PNGs of 960 × 720 pixels, titles
and axis labels with units (read back from the SVG's own text), species named large/small,
no silent overwrite by ``model --plot``.

The packings are seeded bidisperse disks (no engine needed), analysed by the real
``granopack analyze``; the campaign is real HDF5 written by ``store.write_point``.
"""
import json
import os
import re
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from factories import dump_frame, write_text
from granopack._constants import PAPER_RADII
from granopack._figures import FORMATS
from granopack.synthetic import bidisperse_disks
from test_report_paper import _campaign

GRANOPACK = Path(sys.executable).with_name("granopack")
MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "pdf": b"%PDF-", "svg": b"<?xml"}


def granopack(*argv, cwd=None):
    return subprocess.run([str(GRANOPACK), *map(str, argv)], capture_output=True, text=True, timeout=300, cwd=cwd)


def json_of(*argv, cwd=None) -> dict:
    res = granopack(*argv, "--json", cwd=cwd)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def svg_text(path) -> str:
    """Every <text> of an SVG (matplotlib writes text as text: svg.fonttype none), joined by newlines."""
    body = re.sub(r">\s+<", "><", Path(path).read_text())  # mathtext: one <tspan> per character
    texts = re.findall(r"<text\b.*?</text>", body, flags=re.S)
    return "\n".join(re.sub(r"<[^>]+>", "", t).replace("\xa0", " ") for t in texts)


def png_size(path) -> tuple[int, int]:
    data = Path(path).read_bytes()
    assert data[:8] == MAGIC["png"] and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def written(folder, plots) -> None:
    """`plots` (a --json list) names exactly the files in `folder`, each of the right format."""
    assert sorted(os.path.basename(p) for p in plots) == sorted(os.listdir(folder))
    for p in plots:
        fmt = p.rsplit(".", 1)[1]
        assert Path(p).read_bytes()[:len(MAGIC[fmt])] == MAGIC[fmt], p


@pytest.fixture(scope="module")
def analysed(tmp_path_factory):
    """A two-frame dump of 400 bidisperse disks (types 1 large, 2 small) and its analysis file."""
    folder = tmp_path_factory.mktemp("figures")
    text = ""
    for k in range(2):
        pos, rad, box = bidisperse_disks(400, 0.78, seed=10 + k)
        text += dump_frame(pos, rad, box.lo, box.hi, timestep=k, types=np.where(rad == PAPER_RADII[0], 1, 2))
    dump = write_text(folder / "packing.dump", text)
    assert granopack("analyze", dump, "-o", folder / "a.h5").returncode == 0
    return dump, folder / "a.h5"


@pytest.mark.parametrize("fmt", FORMATS)
def test_analyze_plot_lists_every_file_in_the_chosen_format(tmp_path, analysed, fmt):
    out = json_of("analyze", analysed[0], "--plot", tmp_path / "plots", "--plot-format", fmt)
    assert [os.path.basename(p) for p in out["plots"]] == [
        f"{name}.{fmt}" for name in ("p_phi", "p_s", "p_s_pairs", "p_s_sectors")]
    written(tmp_path / "plots", out["plots"])
    if fmt == "png":
        for p in out["plots"]:
            width, height = png_size(p)
            assert width >= 960 and height >= 720, (p, width, height)


def test_analyze_plot_never_silently_overwrites(tmp_path, analysed):
    out = json_of("analyze", analysed[0], "--plot", tmp_path, "--plot-format", "pdf")
    stamps = [os.stat(p).st_mtime_ns for p in out["plots"]]
    again = granopack("analyze", analysed[0], "--plot", tmp_path, "--plot-format", "pdf")
    assert again.returncode == 2 and again.stdout == "" and again.stderr.count("\n") == 1
    assert "p_phi.pdf already exists; give --force" in again.stderr
    assert [os.stat(p).st_mtime_ns for p in out["plots"]] == stamps
    assert json_of("analyze", analysed[0], "--plot", tmp_path, "--plot-format", "pdf", "--force")["plots"] == out["plots"]


def test_analyze_svg_labels_carry_units_and_species_names(tmp_path, analysed):
    out = json_of("analyze", analysed[0], "--plot", tmp_path, "--plot-format", "svg")
    p_phi, p_s = (svg_text(p) for p in out["plots"][:2])
    assert "local area fraction φ (1)" in p_phi and "P(φ) (probability density, 1)" in p_phi
    assert "large disks" in p_phi and "small disks" in p_phi
    assert "edge-to-edge gap s / r_S (1)" in p_s
    for pair in ("large–large", "large–small", "small–small"):
        assert pair in p_s
    assert "types" not in p_s and str(tmp_path) not in p_phi + p_s


def test_model_plot_is_named_by_its_gap_spec_and_never_silently_overwritten(tmp_path):
    first = json_of("model", "--gaps", "delta:0.3", "--samples", 2000, "--plot", tmp_path)
    assert [os.path.basename(p) for p in first["plots"]] == ["model_delta_0.3.png"]
    before = Path(first["plots"][0]).read_bytes()
    again = granopack("model", "--gaps", "delta:0.3", "--samples", 2000, "--seed", 5, "--plot", tmp_path)
    assert again.returncode == 2 and again.stdout == "" and again.stderr.count("\n") == 1
    assert "model_delta_0.3.png already exists; give --force" in again.stderr
    assert Path(first["plots"][0]).read_bytes() == before
    other = json_of("model", "--gaps", "exponential:0.3", "--samples", 2000, "--plot", tmp_path, "--plot-format", "svg")
    assert os.path.basename(other["plots"][0]) == "model_exponential_0.3.svg"
    title = svg_text(other["plots"][0])
    assert "Granocentric model, exponential P(s), s̄ = 0.3 r_S = 8.7 mm" in title
    assert "Exponential(" not in title
    forced = json_of("model", "--gaps", "delta:0.3", "--samples", 2000, "--seed", 5, "--plot", tmp_path, "--force")
    assert forced["plots"] == first["plots"] and Path(forced["plots"][0]).read_bytes() != before
    written(tmp_path, first["plots"] + other["plots"])


def test_model_sweep_plots_in_pdf_and_refuses_a_second_run(tmp_path):
    argv = ("model", "--sweep", "delta", "--from", 0.05, "--to", 0.5, "--steps", 3, "--samples", 1000,
            "--plot", tmp_path, "--plot-format", "pdf")
    out = json_of(*argv)
    assert [os.path.basename(p) for p in out["plots"]] == ["sweep_delta_variance.pdf", "sweep_delta_neighbours.pdf"]
    written(tmp_path, out["plots"])
    assert granopack(*argv).returncode == 2


def test_compare_lists_every_figure_and_keeps_the_measured_curve_on_scale(tmp_path, analysed):
    out = json_of("compare", analysed[1], "--samples", 2000, "--plot", tmp_path, "--plot-format", "svg")
    assert [os.path.basename(p) for p in out["plots"]] == [
        "compare_run0000_pdf.svg", "compare_variance.svg", "compare_neighbours.svg"]
    written(tmp_path, out["plots"])
    stamps = [os.stat(p).st_mtime_ns for p in out["plots"]]
    again = granopack("compare", analysed[1], "--samples", 2000, "--plot", tmp_path, "--plot-format", "svg")
    assert again.returncode == 2 and again.stdout == "" and again.stderr.count("\n") == 1
    assert "compare_run0000_pdf.svg already exists; give --force" in again.stderr
    assert [os.stat(p).st_mtime_ns for p in out["plots"]] == stamps  # nothing overwritten
    forced = json_of("compare", analysed[1], "--samples", 2000, "--plot", tmp_path, "--plot-format", "svg", "--force")
    assert forced["plots"] == out["plots"]
    pdf, variance, neighbours = (svg_text(p) for p in out["plots"])
    # the δ law's spikes are far above 1.5 × the measured peak: the axis stops there and says so
    assert "offscale:upto" in re.sub(r"\s", "", pdf)  # a mathtext legend: its characters in their own order
    assert "measured (800 cells)" in pdf
    assert "mean local area fraction φ̄ (1)" in variance and "variance σ² of φ (1)" in variance
    assert "mean number of neighbours n̄ (1)" in neighbours
    assert "measured (± standard error)" in variance
    for text in (pdf, variance, neighbours):
        assert str(tmp_path) not in text and str(analysed[1]) not in text


def test_report_writes_every_figure_in_the_chosen_format(tmp_path):
    folder = _campaign(tmp_path, [(0.70, 0.5, 1), (0.74, 0.5, 2), (0.78, 0.0, 123456789)], samples=1000)
    before = set(os.listdir(folder))
    out = json_of("report", folder, "--plot-format", "svg")
    names = [os.path.basename(p) for p in out["figures"]]
    assert names == [f"{n}.svg" for n in ("variance_plane", "model_plane", "p_phi", "p_s", "gap_moments",
                                          "fig4_p_phi", "fig4_p_s")]
    assert set(os.listdir(folder)) - before == set(names) | {"report.md"}
    report = (folder / "report.md").read_text()
    assert all(f"![{n}]({n})" in report for n in names)
    texts = {n: svg_text(folder / n) for n in names}
    assert "123456789" not in "".join(texts.values())  # a seed is not a title
    assert "replica 0" in texts["p_phi.svg"]
    assert "edge-to-edge gap / r_S (1)" in texts["gap_moments.svg"]
    for pair in ("large–large", "large–small", "small–small"):
        assert pair in texts["fig4_p_s.svg"]
    assert "thin lines join a packing to its predictions" in texts["model_plane.svg"]


def test_fit_plot_format(tmp_path):
    folder = _campaign(tmp_path, [(0.70, 0.5, 1), (0.78, 0.5, 2)], samples=500)
    out = json_of("fit", folder / "campaign.h5", "--plot", tmp_path / "f", "--plot-format", "pdf")
    assert out["plots"] == [out["figure"]] and out["figure"].endswith("fit.pdf")
    written(tmp_path / "f", out["plots"])
    again = granopack("fit", folder / "campaign.h5", "--plot", tmp_path / "f", "--plot-format", "pdf")
    assert again.returncode == 2 and "fit.pdf already exists; give --force" in again.stderr
    assert json_of("fit", folder / "campaign.h5", "--plot", tmp_path / "f", "--plot-format", "pdf",
                   "--force")["figure"] == out["figure"]


@pytest.mark.parametrize("command", [("analyze", "x.dump"), ("model", "--gaps", "delta:0.3"), ("compare", "a.h5"),
                                     ("report", "."), ("fit", "a.h5")])
def test_every_plotting_command_offers_the_same_formats(command):
    res = granopack(*command, "--help")
    assert res.returncode == 0
    assert "--plot-format {png,pdf,svg}" in res.stdout
    bad = granopack(*command, "--plot-format", "jpg")
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "jpg" in bad.stderr
