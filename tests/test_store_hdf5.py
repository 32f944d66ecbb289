"""The HDF5 analysis store: round trips, provenance, schema, and atomic writes."""
import hashlib
import math
import os
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest

from datafiles import ANALYSIS_V1, SQUARE4
from factories import hexagonal_lattice, square_lattice
from granopack import Box, InputError, __version__
from granopack.io import Packing, Provenance, read_lammps_dump
from granopack.stats import analyze, measure, pool
from granopack.store import FORMAT, read_analysis, read_gaps, summary_of, write_analysis


def lattice_frames():
    """Two runs (source files) of lattices: exact φ and gaps known."""
    frames = []
    for k, gap in enumerate((0.2, 0.4)):
        pos, rad, box = hexagonal_lattice(4, 4, radius=1.0, gap=gap)
        frames.append(measure(Packing(pos, rad, np.ones(16, int), np.arange(16), box, timestep=10 * k,
                                      source=Provenance(file="a.dump", frame=k, length_unit="mm", format="lammps"))))
    pos, rad, box = square_lattice(3, 3, radius=0.5, gap=1.0)
    frames.append(measure(Packing(pos, rad, np.full(9, 2), np.arange(9), box, timestep=None,
                                  source=Provenance(file="b.txt", frame=0, length_unit="mm", format="plain"))))
    return pool(frames)


def test_round_trip_keeps_every_sample_and_frame(tmp_path):
    pooled = lattice_frames()
    out = tmp_path / "a.h5"
    write_analysis(out, pooled, parameters={"region": None, "frames": "::"})
    back = read_analysis(out)
    p = back.pooled
    for attr in ("phi", "phi_ids", "phi_types", "phi_radii", "positions", "cell_areas", "neighbours", "psi6", "gaps",
                 "gap_ids", "gap_types"):
        np.testing.assert_array_equal(getattr(p, attr), getattr(pooled, attr), err_msg=attr)
    assert p.frames == pooled.frames or [f.particles for f in p.frames] == [f.particles for f in pooled.frames]
    for a, b in zip(p.frames, pooled.frames, strict=True):
        assert (a.timestep, a.box, a.n_atoms, a.particles, a.pairs, a.phi_global) == (
            b.timestep, b.box, b.n_atoms, b.particles, b.pairs, b.phi_global)
        assert a.source.file == b.source.file and a.source.frame == b.source.frame
    assert p.summary() == pooled.summary()
    assert back.summary["r_small"] == 0.5
    assert back.parameters == {"region": None, "frames": "::"}
    assert back.granopack_version == __version__
    assert [r.file for r in back.runs] == ["a.dump", "b.txt"]
    assert p.length_unit == "mm"


def test_read_gaps_returns_the_pooled_gaps_and_r_small(tmp_path):
    out = tmp_path / "g.h5"
    write_analysis(out, lattice_frames())
    m = read_gaps(out)
    gaps, r_small = m.gaps, m.r_small
    assert r_small == 0.5
    expected = np.concatenate([np.full(48, 0.2), np.full(48, 0.4), np.full(18, 1.0)])
    np.testing.assert_allclose(np.sort(gaps), np.sort(expected), rtol=1e-12)


def test_schema_units_and_provenance(tmp_path):
    frames = list(read_lammps_dump(SQUARE4, length_unit="mm"))
    out = tmp_path / "s.h5"
    write_analysis(out, analyze(frames))
    with h5py.File(out) as h5:
        assert h5.attrs["format"] == FORMAT and h5.attrs["schema_version"] == 2 and h5.attrs["complete"]
        run = h5["runs/0000"]
        assert run.attrs["source_sha256"] == hashlib.sha256(SQUARE4.read_bytes()).hexdigest()
        assert run.attrs["source_bytes"] == SQUARE4.stat().st_size
        assert run.attrs["source_file"] == str(SQUARE4)
        assert run["particles/phi"].attrs["unit"] == "1"
        assert run["particles/radius"].attrs["unit"] == "mm"
        assert run["pairs/gap"].attrs["unit"] == "mm"
        assert run["pairs/id"].shape[1] == 2
        assert sorted(run["frames"]) == ["000000", "000001", "000002"]
        f2 = run["frames/000002"].attrs
        assert f2["timestep"] == 300 and list(f2["box_lo"]) == [-2.0, 10.0] and list(f2["box_periodic"]) == [True, True]
        assert list(f2["particles"]) == [8, 12]
        # square4: 2 × 2 cells with r = 1, 0.5, 1
        np.testing.assert_allclose(run["particles/phi"][()], np.repeat([math.pi / 4, math.pi / 16, math.pi / 4], 4))
        assert h5["summary"].attrs["n_frames"] == 3 and h5["summary"].attrs["length_unit"] == "mm"
    assert summary_of(out)["n_particles"] == 12


def test_unknown_length_unit_is_said(tmp_path):
    out = tmp_path / "u.h5"
    write_analysis(out, analyze(read_lammps_dump(SQUARE4)))
    with h5py.File(out) as h5:
        assert h5["runs/0000/pairs/gap"].attrs["unit"] == "unknown"
    assert read_analysis(out).pooled.length_unit is None


def test_reader_refuses_files_that_are_not_complete_analyses(tmp_path):
    out = tmp_path / "ok.h5"
    write_analysis(out, lattice_frames())
    incomplete = tmp_path / "incomplete.h5"
    incomplete.write_bytes(out.read_bytes())
    with h5py.File(incomplete, "r+") as h5:
        del h5.attrs["complete"]
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as h5:
        h5["x"] = [1, 2, 3]
    damaged = tmp_path / "damaged.h5"
    damaged.write_bytes(out.read_bytes())
    with h5py.File(damaged, "r+") as h5:
        del h5["runs/0000/pairs/gap"]
    text = tmp_path / "text.h5"
    text.write_text("hello")
    cases = [
        (incomplete, "incomplete.h5 is incomplete"),
        (foreign, "not a granopack analysis file"),
        (damaged, "damaged.h5 is damaged"),
        (text, "text.h5 is not a readable HDF5 file"),
        (tmp_path / "missing.h5", "missing.h5: no such file"),
        (tmp_path, "is a directory"),
    ]
    for path, message in cases:
        with pytest.raises(InputError, match=message):
            read_gaps(path)
        with pytest.raises(InputError, match=message):
            read_analysis(path)


def test_failed_write_leaves_the_previous_file_and_no_temporary(tmp_path, monkeypatch):
    out = tmp_path / "a.h5"
    write_analysis(out, lattice_frames())
    before = out.read_bytes()
    import granopack.store as store

    def boom(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(store, "_write", boom)
    with pytest.raises(InputError, match="cannot write .*a.h5: No space left on device"):
        write_analysis(out, lattice_frames())
    assert out.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["a.h5"]


def test_a_killed_writer_never_leaves_an_accepted_file(tmp_path):
    """The writing process dies (os._exit: no cleanup) after some data but before 'complete'."""
    script = textwrap.dedent(f"""
        import os, sys
        sys.path.insert(0, {str(os.path.dirname(__file__))!r})
        import granopack.store as store
        from test_store_hdf5 import lattice_frames
        real = store._write
        def dying(h5, *args):
            real(h5, *args)
            h5.flush()
            os._exit(9)  # after every dataset, before the 'complete' attribute and the rename
        store._write = dying
        store.write_analysis(sys.argv[1], lattice_frames())
    """)
    out = tmp_path / "k.h5"
    proc = subprocess.run([sys.executable, "-c", script, str(out)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 9, proc.stderr
    assert not out.exists()
    leftovers = [p for p in tmp_path.iterdir()]
    assert len(leftovers) == 1 and leftovers[0].name.startswith(".k.h5.") and leftovers[0].suffix == ".tmp"
    with pytest.raises(InputError, match="incomplete|not a readable HDF5 file"):  # the file is built in memory
        read_gaps(leftovers[0])


def test_bad_output_paths(tmp_path):
    pooled = lattice_frames()
    with pytest.raises(InputError, match="folder .* does not exist"):
        write_analysis(tmp_path / "no" / "a.h5", pooled)
    with pytest.raises(InputError, match="is a directory"):
        write_analysis(tmp_path, pooled)
    with pytest.raises(InputError, match="not JSON-serialisable"):
        write_analysis(tmp_path / "a.h5", pooled, parameters={"x": object()})


def test_summary_of_a_file_written_before_the_summary_held_n_empty(tmp_path):
    # schema 1 files of granopack <= 0.1 (2026-12-12) had n_empty in each frame group only
    out = tmp_path / "old.h5"
    # a 4 x 4 square lattice of touching disks, plus a small disk inside one of them: its cell is hidden
    grid = (np.stack(np.meshgrid(np.arange(4), np.arange(4)), -1).reshape(-1, 2) + 0.5).astype(float)
    pos = np.vstack([grid, [[0.51, 0.5]]])
    rad = np.array([0.5] * 16 + [0.05])
    packing = Packing(pos, rad, np.ones(17, int), np.arange(17), Box(lo=(0, 0), hi=(4, 4), periodic=(True, True)),
                      source=Provenance(file="a"))
    write_analysis(out, pool([measure(packing, allow_overlaps=True)]))
    expected = summary_of(out)["n_empty"]
    assert expected == 1
    with h5py.File(out, "r+") as h5:
        del h5["summary"].attrs["n_empty"]
    assert summary_of(out)["n_empty"] == expected


def test_positions_cell_areas_and_frame_groups_named_by_dump_frame(tmp_path):
    frames = list(read_lammps_dump(SQUARE4, length_unit="mm", frames=slice(1, None)))
    out = tmp_path / "f.h5"
    write_analysis(out, analyze(frames))
    with h5py.File(out) as h5:
        run = h5["runs/0000"]
        assert sorted(run["frames"]) == ["000001", "000002"]  # the frames' places in the dump
        assert [run["frames"][n].attrs["timestep"] for n in ("000001", "000002")] == [200, 300]
        assert [run["frames"][n].attrs["index"] for n in ("000001", "000002")] == [0, 1]
        # square4: 2 × 2 cells, Φ = 4 π r² / 16 with r = 0.5 then 1
        assert run["frames/000001"].attrs["phi_global"] == pytest.approx(math.pi / 16, rel=1e-15)
        assert run["frames/000002"].attrs["phi_global"] == pytest.approx(math.pi / 4, rel=1e-15)
        assert run["particles/position"].shape == (8, 2) and run["particles/position"].attrs["unit"] == "mm"
        assert run["particles/cell_area"].attrs["unit"] == "mm^2"
        np.testing.assert_allclose(run["particles/cell_area"][()], 4.0, rtol=1e-12)
        a, b = run["frames/000002"].attrs["particles"]
        np.testing.assert_array_equal(run["particles/position"][a:b], frames[1].positions)
        assert h5["summary"].attrs["phi_global"] == pytest.approx((math.pi / 16 + math.pi / 4) / 2, rel=1e-15)


def test_analysis_order_survives_frame_names_and_a_file_given_twice(tmp_path):
    backwards = list(read_lammps_dump(SQUARE4, frames=slice(None, None, -1)))
    twice = backwards + backwards  # the same file twice in a row: one run, each frame twice
    pooled = analyze(twice)
    out = tmp_path / "b.h5"
    write_analysis(out, pooled)
    with h5py.File(out) as h5:
        assert sorted(h5["runs/0000/frames"]) == ["000000", "000000.1", "000001", "000001.1", "000002",
                                                 "000002.1"]
    back = read_analysis(out).pooled
    assert [f.source.frame for f in back.frames] == [2, 1, 0, 2, 1, 0]
    assert [f.timestep for f in back.frames] == [300, 200, 100, 300, 200, 100]
    np.testing.assert_array_equal(back.phi, pooled.phi)


def test_a_version_1_file_is_still_read(tmp_path):
    back = read_analysis(ANALYSIS_V1)
    p = back.pooled
    assert back.granopack_version == "0.1.0" and p.n_frames == 2 and p.length_unit == "mm"
    assert [f.source.frame for f in p.frames] == [0, 2] and [f.timestep for f in p.frames] == [100, 300]
    # what version 1 did not store: positions are unknown, cell areas follow from phi = pi r^2 / V
    assert p.positions.shape == (8, 2) and np.isnan(p.positions).all()
    np.testing.assert_allclose(p.cell_areas, 4.0, rtol=1e-12)  # square4: 2 × 2 cells
    assert all(math.isnan(f.phi_global) for f in p.frames) and math.isnan(p.phi_global)
    assert p.phi_mean == pytest.approx(math.pi / 4, rel=1e-15)
    summary = summary_of(ANALYSIS_V1)
    assert math.isnan(summary["phi_global"]) and summary["n_particles"] == 8 and summary["n_empty"] == 0
    assert read_gaps(ANALYSIS_V1).r_small == 1.0
    # read, then written again: a version-2 file with the same samples
    again = tmp_path / "v2.h5"
    write_analysis(again, p)
    def flat(summary):  # nested dicts (s_max_rs_by_pair) as keys of their own, for approx
        return {f"{k}.{sub}" if sub else k: v for k, value in summary.items()
                for sub, v in (value.items() if isinstance(value, dict) else [(None, value)])}

    assert flat(read_analysis(again).pooled.summary()) == pytest.approx(flat(p.summary()), nan_ok=True)
