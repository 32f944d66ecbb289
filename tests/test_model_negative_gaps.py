"""`granopack model --gaps empirical:FILE` on a file with negative gaps (overlapping disks): the
model's s_mean is that of the gaps it draws from (clipped to 0 by default, or dropped), and one
warning line says how many were negative and what was done to them. The file is a real
`granopack analyze -o` of a jittered, partly overlapping hexagonal lattice; the oracle is the
file's own gaps, clipped or dropped here by hand."""
import json

import numpy as np
import pytest

from factories import dump_frame, hexagonal_lattice, write_text
from granopack.cli import main
from granopack.store import read_gaps


@pytest.fixture(scope="module")
def overlapping_file(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("negative")
    pos, rad, box = hexagonal_lattice(8, 8, radius=1.0, gap=0.05)
    pos = box.wrap(pos + np.random.default_rng(7).normal(0, 0.06, pos.shape))
    dump = write_text(tmp / "jittered.dump", dump_frame(pos, rad, box.lo, box.hi))
    out = tmp / "jittered.h5"
    assert main(["analyze", str(dump), "-o", str(out)]) == 0
    return out


@pytest.mark.parametrize("rule", ["clip", "drop", None])
def test_negative_gaps_are_counted_and_said(capsys, overlapping_file, rule):
    gaps = read_gaps(overlapping_file).gaps
    negative = int((gaps < 0).sum())
    assert 0 < negative < gaps.size
    flag = [] if rule is None else ["--negative-gaps", rule]
    capsys.readouterr()
    assert main(["model", "--gaps", f"empirical:{overlapping_file}", *flag, "--samples", "200", "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    rule = rule or "clip"  # the default
    drawn = np.maximum(gaps, 0) if rule == "clip" else gaps[gaps >= 0]
    assert out["s_mean"] == pytest.approx(drawn.mean(), rel=1e-12)
    assert out["negative_gaps"] == {"rule": rule, "count": negative}
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("granopack model: warning: ")
    done = "clipped to 0" if rule == "clip" else "dropped"
    assert f"{negative} of {gaps.size} measured gaps" in lines[0] and done in lines[0]
    deepest = -gaps.min() / read_gaps(overlapping_file).r_small  # the size of the overlaps, in r_S
    assert f"(overlaps, the deepest {deepest:.2g} r_S)" in lines[0]


def test_a_file_without_negative_gaps_says_nothing(capsys, tmp_path):
    pos, rad, box = hexagonal_lattice(6, 6, radius=1.0, gap=0.3)
    dump = write_text(tmp_path / "hex.dump", dump_frame(pos, rad, box.lo, box.hi))
    assert main(["analyze", str(dump), "-o", str(tmp_path / "hex.h5")]) == 0
    capsys.readouterr()
    assert main(["model", "--gaps", f"empirical:{tmp_path / 'hex.h5'}", "--samples", "100", "--json"]) == 0
    captured = capsys.readouterr()
    assert "negative_gaps" not in json.loads(captured.out) and captured.err == ""


def test_the_help_says_what_s_mean_is(capsys):
    with pytest.raises(SystemExit):
        main(["model", "--help"])
    assert "s_mean is that of the gaps the model draws from" in " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize("rule", ["clip", "drop"])
def test_compare_says_so_too(capsys, overlapping_file, rule):
    # was: compare clipped silently, though its --negative-gaps help promised the warning
    gaps = read_gaps(overlapping_file).gaps
    negative = int((gaps < 0).sum())
    capsys.readouterr()
    assert main(["compare", str(overlapping_file), "--negative-gaps", rule, "--samples", "200", "--json"]) == 0
    captured = capsys.readouterr()
    measured = json.loads(captured.out)["runs"][0]["measured"]
    assert measured["negative_gaps"] == negative and measured["n_gaps"] == gaps.size
    drawn = np.maximum(gaps, 0) if rule == "clip" else gaps[gaps >= 0]
    assert measured["s_mean"] == pytest.approx(drawn.mean(), rel=1e-12)
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("granopack compare: warning: ")
    assert f"{negative} of {gaps.size} measured gaps" in lines[0]
    assert measured["min_gap_rs"] == pytest.approx(gaps.min() / measured["r_small"], rel=1e-15)
    assert f"the deepest {-measured['min_gap_rs']:.2g} r_S" in lines[0]
