"""`store.AnalysisWriter` appends frames in batches, and the workers of `analyze --jobs` send small
frames through the pool's pipe, large ones through spool files: neither changes a bit of the file.

Oracles: the in-memory pool of the same frames (`stats.pool`), frame attributes as h5py's
high-level ``attrs[...] =`` writes them (the documented layout, docs/hdf5.md), and `stats.measure`
in this process for what a worker sends.
"""
import os
from dataclasses import replace

import h5py
import numpy as np
import pytest

from granopack.io import from_arrays
from granopack.io.packing import Provenance
from granopack.stats import SPOOL_BYTES, _SAMPLES, _measure_task, _received, measure, pool
from granopack.store import AnalysisWriter, read_analysis
from granopack.synthetic import bidisperse_disks, jittered_spheres
from test_stats_streamed import frames_2d


def frames_of(n_frames, *, files=("a.dump",)):
    """Measured frames of a moving packing (300 disks), the k-th as read from ``files[k % len(files)]``."""
    return [replace(f, timestep=100 * k, source=Provenance(
        file=files[k % len(files)], format="lammps", frame=k // len(files), timestep=100 * k, line=1 + 9 * k,
        length_unit="um")) for k, f in enumerate(frames_2d(n_frames, n=300, seed=1))]


def written(path, frames, batch_bytes):
    with h5py.File(path, "w") as h5:
        writer = AnalysisWriter(h5, batch_bytes=batch_bytes)
        for f in frames:
            writer.add(f)
        writer.finish({"phi_mean": 0.5})
        h5.attrs["complete"] = True
    return path


def contents(path):
    """Every dataset (dtype, shape, bytes) and every attribute (HDF5 type, shape, bytes) of a file."""
    out = {}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            out[name] = (obj.dtype.str, obj.shape, obj.chunks, obj[()].tobytes())
        for key in obj.attrs:
            aid = obj.attrs.get_id(key)
            if key != "created":
                out[f"{name}@{key}"] = (aid.get_type().get_class(), aid.dtype.str, aid.shape,
                                        np.asarray(obj.attrs[key]).tobytes())

    with h5py.File(path, "r") as h5:
        visit("/", h5)
        h5.visititems(visit)
    return out


@pytest.mark.parametrize("files", [("a.dump",), ("a.dump", "b.dump")])  # one run; runs alternating
def test_the_file_does_not_depend_on_the_batches(tmp_path, files):
    frames = frames_of(7, files=files)
    one = sum(getattr(frames[0], name).nbytes for name in _SAMPLES if name != "q6_i")  # what a 2D frame writes
    sizes = [1, one, 3 * one, 1 << 30]  # every frame alone, one, three, all in one batch
    files_written = [written(tmp_path / f"b{b}.h5", frames, b) for b in sizes]
    want = contents(files_written[0])
    assert sum(k.endswith("/frames") for k in want) == 0 and sum("@particles" in k for k in want) == 7
    for path in files_written[1:]:
        got = contents(path)
        assert got.keys() == want.keys()
        assert [k for k in want if got[k] != want[k]] == []
    # the oracle: the frames pooled in memory
    pooled, back = pool(frames), read_analysis(files_written[2]).pooled
    for name in ("phi", "phi_ids", "positions", "cell_volumes", "neighbours", "psi6", "gaps", "gap_ids",
                 "gap_angles"):
        assert getattr(back, name).tobytes() == getattr(pooled, name).tobytes(), name
    assert [(f.particles, f.pairs, f.timestep, f.source.file, f.source.frame, f.source.line) for f in back.frames] == [
        (f.particles, f.pairs, f.timestep, f.source.file, f.source.frame, f.source.line) for f in pooled.frames]


def test_frame_attributes_are_those_of_h5py_attrs(tmp_path):
    """The low-level attribute writes make what ``group.attrs[name] = value`` makes (type class,
    dtype, shape, bytes), 2D and 3D."""
    pos, rad, box = jittered_spheres(4, seed=2)
    for frames in (frames_of(2), [measure(from_arrays(pos, rad, box))]):
        path = written(tmp_path / "f.h5", frames, 1 << 20)
        with h5py.File(path, "a") as h5:
            group = h5["runs/0000/frames"][sorted(h5["runs/0000/frames"])[-1]]
            reference = h5.create_group("reference")
            for key in group.attrs:
                reference.attrs[key] = group.attrs[key]
            for key in group.attrs:
                a, b = group.attrs.get_id(key), reference.attrs.get_id(key)
                assert (a.get_type().get_class(), a.dtype, a.shape) == (b.get_type().get_class(), b.dtype, b.shape), key
                assert a.get_type().equal(b.get_type()), key
            assert sorted(group.attrs) == sorted(["index", "phi_global", "frame", "timestep", "has_timestep", "line",
                                                  "n_atoms", "n_empty", "r_small", "box_lo", "box_hi", "box_periodic",
                                                  "box_tilt", "particles", "pairs"])
            assert group.attrs["has_timestep"].dtype == bool and group.attrs["box_lo"].shape == (frames[0].dim,)
        os.unlink(path)


def test_stats_before_finish_sees_every_frame_added(tmp_path):
    """`stats()` writes the frames gathered so far: the streamed summary is the pooled one."""
    frames = frames_of(5)
    with h5py.File(tmp_path / "s.h5", "w") as h5:
        writer = AnalysisWriter(h5, batch_bytes=1 << 30)  # nothing written before stats()
        for f in frames:
            writer.add(f)
        assert writer.stats().summary() == pool(frames).summary()
        writer.finish({})


def test_a_worker_sends_small_frames_through_the_pipe_and_large_ones_through_files(tmp_path):
    """What `_measure_task` returns for a frame below and above SPOOL_BYTES, received, is what
    `measure` gives in this process, bit for bit; only the large one leaves files (removed on
    receipt)."""
    small = from_arrays(*bidisperse_disks(400, 0.8, seed=4, relax_iterations=10))
    pos, rad, box = bidisperse_disks(40_000, 0.8, seed=5, relax_iterations=0)
    large = from_arrays(pos, rad, box)
    for packing, spooled in ((small, False), (large, True)):
        want = measure(packing)
        assert (sum(getattr(want, n).nbytes for n in _SAMPLES) > SPOOL_BYTES) is spooled
        sent = _measure_task((packing, None, False, str(tmp_path)))
        assert isinstance(sent.phi, str) is spooled and len(os.listdir(tmp_path)) == (len(_SAMPLES) if spooled else 0)
        got = _received(sent)
        assert os.listdir(tmp_path) == []
        for name in _SAMPLES:
            a, b = getattr(got, name), getattr(want, name)
            assert (a.dtype, a.shape, a.tobytes()) == (b.dtype, b.shape, b.tobytes()), name
        del got
