"""`granopack fit` of the same packing given twice: fitted once, with a warning, not as extra points."""
import json

import numpy as np
import pytest

from granopack.cli import main
from granopack.store import summary_of

from test_fit import PHIS, analysed, by_hand


def test_a_file_given_twice_is_one_point(tmp_path, capsys):
    files = [analysed(tmp_path, phi, 1) for phi in PHIS[:2]]
    again = tmp_path / "copy.h5"
    again.write_bytes(files[0].read_bytes())  # the same packing under another name
    capsys.readouterr()
    assert main(["fit", str(files[0]), str(files[1]), str(again), str(files[1]), "--json"]) == 0
    out, err = capsys.readouterr()
    got = json.loads(out)
    # Fitted as the two distinct points they are: a line through two points, with no error
    # (four points of which two pairs coincide would give residuals of 0 and an error of ~1e-12).
    assert got["points"] == 2 and got["duplicates"] == 2
    assert got["intercept_err"] is None and got["slope_err"] is None
    x = [summary_of(f)["phi_mean"] for f in files]
    y = [summary_of(f)["phi_var"] for f in files]
    slope = (y[1] - y[0]) / (x[1] - x[0])
    assert got["slope"] == pytest.approx(slope, rel=1e-12)
    assert [r["duplicate_of"] for r in got["runs"]] == [None, None, str(files[0]), str(files[1])]
    lines = err.splitlines()
    assert len(lines) == 2 and all(line.startswith("granopack fit: warning: ") for line in lines)
    assert str(again) in lines[0] and str(files[0]) in lines[0]


def test_distinct_points_are_all_fitted_without_a_warning(tmp_path, capsys):
    files = [analysed(tmp_path, phi, 1) for phi in PHIS] + [analysed(tmp_path, PHIS[0], 2)]
    capsys.readouterr()
    assert main(["fit", *map(str, files), "--json"]) == 0
    out, err = capsys.readouterr()
    got = json.loads(out)
    assert err == "" and got["points"] == 4 and got["duplicates"] == 0
    x = np.array([summary_of(f)["phi_mean"] for f in files])
    y = np.array([summary_of(f)["phi_var"] for f in files])
    assert got["intercept_err"] == pytest.approx(by_hand(x, y)[5], rel=1e-10)


def test_only_duplicates_of_one_point_is_refused(tmp_path, capsys):
    one = analysed(tmp_path, PHIS[0], 1)
    capsys.readouterr()
    assert main(["fit", str(one), str(one)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "1 distinct point" in err.splitlines()[-1]


def test_a_rising_line_warns_that_its_intercept_is_no_jamming_point(tmp_path, capsys):
    from granopack.fitting import fit_summaries
    from granopack.store import Summarised

    def record(name, phi, var):
        return Summarised(source=name, summary={"phi_mean": phi, "phi_var": var, "dim": 2}, parameters={}, point={})

    with pytest.warns(UserWarning, match=r"rises with phi_mean \(slope 0.006 >= 0\).*below the points"):
        got = fit_summaries([record("a", 0.74, 0.0090), record("b", 0.79, 0.0093)])
    assert got["slope"] == pytest.approx(0.0003 / 0.05) and got["intercept"] < 0.74
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a falling line: no warning
        fit_summaries([record("a", 0.74, 0.0093), record("b", 0.79, 0.0090)])
