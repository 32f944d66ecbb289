"""The measurements through the HDF5 analysis file and the figures: round trip, old files, PNGs."""
import json
import math

import h5py
import numpy as np
import pytest

from granopack.stats import PAIRS, SUMMARY_KEYS, measure, pool
from granopack.stats_figures import FIGURES, write_figures
from granopack.store import read_analysis, summary_of, write_analysis
from granopack.synthetic import bidisperse_disks
from test_stats_local import packing


def same(a: dict, b: dict) -> bool:
    """Equal to the last bit, NaN equal to NaN."""
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


@pytest.fixture
def pooled():
    pos, rad, box = bidisperse_disks(600, 0.74, seed=2)
    return pool([measure(packing(pos, rad, box, types=np.where(rad > 30, 1, 2)))])


def test_measurements_round_trip(tmp_path, pooled):
    out = tmp_path / "a.h5"
    summary = pooled.summary(contact_threshold_rs=0.05, peak_bandwidth_rs=0.02)
    write_analysis(out, pooled, summary=summary)
    assert same(summary_of(out), {**summary, "r_small": 29.0, "length_unit": "unknown"})
    with h5py.File(out) as h5:
        assert h5["summary"].attrs["contact_threshold_rs"] == 0.05
        assert set(PAIRS) == {k.rsplit("_", 1)[1] for k in h5["summary"].attrs if k.startswith("s_max_rs_by_pair_")}
        assert h5["runs/0000/pairs/angle"].attrs["unit"] == "rad"
        assert h5["runs/0000/pairs/radius"].attrs["unit"] == "unknown"
    back = read_analysis(out).pooled
    np.testing.assert_array_equal(back.gap_radii, pooled.gap_radii)
    np.testing.assert_array_equal(back.gap_angles, pooled.gap_angles)
    assert same(back.summary(contact_threshold_rs=0.05, peak_bandwidth_rs=0.02), summary)


def test_a_file_without_the_measurements_is_still_read(tmp_path, pooled):
    out = tmp_path / "old.h5"
    write_analysis(out, pooled)
    with h5py.File(out, "a") as h5:  # as granopack wrote it before: no pair radii or angles, a short summary
        del h5["runs/0000/pairs/radius"], h5["runs/0000/pairs/angle"]
        for key in list(h5["summary"].attrs):
            if key not in ("phi_mean", "phi_var", "s_mean_rs", "s_std_rs", "n_mean", "n_particles", "n_empty",
                           "n_frames", "r_small", "length_unit"):
                del h5["summary"].attrs[key]
    back = read_analysis(out).pooled
    assert np.isnan(back.gap_radii).all() and np.isnan(back.gap_angles).all()
    old = summary_of(out)
    assert tuple(k for k in old if k in SUMMARY_KEYS) == SUMMARY_KEYS
    new = pooled.summary()
    for key in ("s_max_rs", "s_knee_rs", "p_z", "psi6", "psi6_local", "phi_mean"):  # from gaps and ψ6 alone
        assert old[key] == pytest.approx(new[key], rel=1e-12, nan_ok=True), key
    for key in ("theta_min_pi", "theta_max_pi", "q6", "isotropy_p"):  # need the pair radii or angles
        assert math.isnan(old[key]), key
    assert all(math.isnan(v) for v in old["s_max_rs_by_pair"].values())


def test_figures_are_pngs(tmp_path, pooled):
    paths = write_figures(pooled, tmp_path, pooled.summary())
    assert [p.rsplit("/", 1)[1] for p in paths] == [f"{name}.png" for name in FIGURES]
    for p in paths:
        data = open(p, "rb").read()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
