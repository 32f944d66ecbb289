"""The analysis store: pooled statistics in one HDF5 file (schema in ``docs/hdf5.md``).

:func:`write_analysis` writes atomically — into a temporary file in the same folder, flushed
and fsync'ed, then renamed over the target — and sets the root attribute ``complete`` last, so
a crash at any moment leaves either no file, the previous file, or a stray ``.*.tmp`` file, and
never a file that :func:`read_analysis` accepts. Readers refuse files without ``complete``.
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import math
import os
import tempfile
from dataclasses import dataclass, field

import numpy as np

from . import __version__
from .box import Box
from ._files import atomic_file, atomic_h5
from .errors import InputError
from .io import Provenance
from .stats import (PAIRS, STREAM_CHUNK, SUMMARY_KEYS, FrameInfo, FrameStats, Measured, PooledStats, StreamedStats,
                    radius_distribution)

__all__ = ["FORMAT", "SCHEMA_VERSION", "Analysis", "Run", "write_analysis", "AnalysisWriter", "stream_analysis", "read_analysis", "read_gaps",
           "sha256_file", "PointResult", "write_point", "read_point", "write_campaign",
           "read_campaign", "CAMPAIGN_FORMAT", "Summarised", "read_summaries", "summary_of"]

#: Value of the root attribute ``format``.
FORMAT = "granopack-analysis"
#: Schema version of a 3D file, the newest (readers accept this one and older). Version 2 added
#: the particles' ``position`` and ``cell_area``, the frames' ``phi_global`` and ``index``, and
#: names the frame groups by their frame in the dump (version 1: by analysis order); version 3
#: the root attribute ``dim`` and 3D analyses (``cell_volume``, ``q6``, (M, 2) ``angle``).
SCHEMA_VERSION = 3
#: Schema version of a 2D file: its layout is version 2's (plus the root attribute ``dim``), so
#: granopack versions that read version 2 still read it; they refuse a 3D file.
SCHEMA_VERSION_2D = 2

UNKNOWN_UNIT = "unknown"

_PARTICLE_SETS = (
    # name in file, PooledStats attribute, unit kind, description by dimension (written in those)
    ("phi", "phi", "1", {2: "local area fraction pi r^2 / V (V the Laguerre cell area)",
                         3: "local volume fraction (4/3) pi r^3 / V (V the Laguerre cell volume)"}),
    ("id", "phi_ids", "1", {2: "particle id", 3: "particle id"}),
    ("type", "phi_types", "1", {2: "species (atom type)", 3: "species (atom type)"}),
    ("radius", "phi_radii", "length", {2: "disk radius", 3: "sphere radius"}),
    ("position", "positions", "length", {2: "disk centre (x, y), folded into the box on periodic axes",
                                         3: "sphere centre (x, y, z), folded into the box on periodic axes"}),
    ("cell_area", "cell_volumes", "area", {2: "Laguerre cell area V (the phi of the row is pi r^2 / V)"}),
    ("cell_volume", "cell_volumes", "volume", {3: "Laguerre cell volume V (the phi of the row is (4/3) pi r^3 / V)"}),
    ("neighbours", "neighbours", "1", {2: "number of Laguerre neighbours",
                                       3: "number of Laguerre neighbours (cells sharing a face)"}),
    ("psi6", "psi6", "1", {2: "hexatic order (1/n) sum_j exp(6 i theta_ij)"}),
    ("q6", "q6_i", "1", {3: "local Steinhardt order q6_i = (4 pi / 13 sum_m |(1/n) sum_j Y_6m(bond ij)|^2)^(1/2) "
                            "over the Laguerre neighbours (nan without neighbours)"}),
)
_PAIR_SETS = (
    ("gap", "gaps", "length", {d: "edge-to-edge gap: centre distance - r_i - r_j (minimum image)" for d in (2, 3)}),
    ("id", "gap_ids", "1", {d: "ids of the two particles, ascending" for d in (2, 3)}),
    ("type", "gap_types", "1", {d: "species of the two particles, in the order of the ids" for d in (2, 3)}),
    ("radius", "gap_radii", "length", {d: "radii of the two particles, in the order of the ids" for d in (2, 3)}),
    ("angle", "gap_angles", "rad", {
        2: "bond direction (centre to centre, minimum image) from the x axis, in [0, pi)",
        3: "bond direction (centre to centre, minimum image; of the two senses the one with z >= 0) as (polar "
           "angle from the z axis in [0, pi/2], azimuth from the x axis in [0, 2 pi))"}),
)
#: The sample datasets of a run's groups, in the order they are written.
_SETS = (("particles", _PARTICLE_SETS), ("pairs", _PAIR_SETS))
#: Particle attributes of the other dimension, absent from a file: read back as these (NaN).
_ABSENT = {"psi6": complex(math.nan, 0.0), "q6_i": math.nan}
#: Pair datasets that files of granopack before 2026-12 lack: read back as NaN (attribute -> row width).
_PAIR_SETS_ADDED = {"gap_radii": 2, "gap_angles": None}


@dataclass(frozen=True)
class Run:
    """One input file of an analysis.

    Attributes
    ----------
    file : str
        The path as it was given.
    sha256 : str or None
        SHA-256 of the file's bytes when it was analysed (None if it could not be read).
    size : int or None
        Its size in bytes.
    format : str or None
        ``'lammps'``, ``'yade'`` or ``'plain'``.
    """

    file: str
    sha256: str | None
    size: int | None
    format: str | None


@dataclass(frozen=True, eq=False)
class Analysis:
    """An analysis file read back.

    Attributes
    ----------
    pooled : PooledStats
        Every sample of every run, runs in file order.
    runs : tuple of Run
    parameters : dict
        The analysis parameters as written (JSON-compatible).
    granopack_version : str
        The version that wrote the file.
    created : str
        UTC time of writing, ISO 8601.
    summary : dict
        The summary attributes as written (the keys of ``SUMMARY_KEYS`` plus ``r_small``).
    """

    pooled: PooledStats
    runs: tuple
    parameters: dict = field(default_factory=dict)
    granopack_version: str = ""
    created: str = ""
    summary: dict = field(default_factory=dict)


def sha256_file(path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_analysis(path, pooled: PooledStats, *, parameters: dict | None = None,
                   hashes: dict | None = None, summary: dict | None = None) -> None:
    """Write pooled statistics to an HDF5 analysis file, atomically.

    Parameters
    ----------
    path : str or path-like
        Output file; its folder must exist. An existing file is replaced only once the new
        one is complete.
    pooled : PooledStats
    parameters : dict, optional
        Analysis parameters to record (must be JSON-serialisable), e.g. the region and the
        frame selection.
    hashes : dict, optional
        ``{source file: sha256}`` computed before the analysis (a file that changes during
        the analysis would otherwise be hashed as it is at the end); missing ones are computed
        now.
    summary : dict, optional
        The summary to store (``pooled.summary(...)`` with the caller's measurement settings);
        default ``pooled.summary()``.

    Raises
    ------
    InputError
        If the folder does not exist, `path` is a folder, or it cannot be written.
    """
    if not isinstance(pooled, PooledStats):
        raise InputError(f"write_analysis() takes a PooledStats, got {type(pooled).__name__}")
    try:
        params_json = json.dumps(parameters or {}, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise InputError(f"analysis parameters are not JSON-serialisable: {exc}") from None
    with atomic_h5(path) as h5:
        _write(h5, pooled, params_json, hashes or {}, summary)


def _unit(kind: str, length_unit: str | None) -> str:
    """The ``unit`` attribute of a dataset of `kind` ``'1'``, ``'rad'``, ``'length'``, ``'area'`` or ``'volume'``."""
    if kind in ("1", "rad"):
        return kind
    if length_unit is None:
        return UNKNOWN_UNIT
    return length_unit + {"area": "^2", "volume": "^3"}.get(kind, "")


#: Particle datasets a version-1 file lacks: how to fill them when reading it, from the run's
#: ``particles`` group.
_FALLBACKS = {
    "position": lambda p: np.full((p["phi"].shape[0], 2), np.nan),
    "cell_area": lambda p: np.pi * p["radius"][()] ** 2 / p["phi"][()],
}


def frame_group_names(frames) -> list[str]:
    """Names of a run's frame groups: the frame's index in its file (``000007``), or its place in
    the run when the source has none; a frame analysed again (the same file given twice in a row)
    gets ``.1``, ``.2``, ...

    Parameters
    ----------
    frames : sequence of FrameInfo
        The run's frames, in analysis order.
    """
    seen: dict = {}
    return [_frame_group_name(k, f.source, seen) for k, f in enumerate(frames)]


def _frame_group_name(k: int, source: Provenance, seen: dict) -> str:
    """The name of the k-th frame group of a run (`seen`: the names given so far, counted)."""
    base = f"{k if source.frame is None else int(source.frame):06d}"
    repeat = seen.get(base, 0)
    seen[base] = repeat + 1
    return base if repeat == 0 else f"{base}.{repeat}"


def _write(h5, pooled: PooledStats, params_json: str, hashes: dict, values: dict | None = None) -> None:
    writer = AnalysisWriter(h5, params_json, hashes)
    for k in range(pooled.n_frames):
        writer.add(pooled.frame(k))
    writer.finish(pooled.summary() if values is None else values)


#: Rows per HDF5 chunk of the sample datasets, which grow frame by frame: at most this many,
#: at least :data:`_CHUNK_MIN`, else the rows of the first frame (a chunk is allocated whole, so
#: a file of small frames stays the size of its samples).
_CHUNK_ROWS = 1 << 14
_CHUNK_MIN = 256
#: Free space an appended frame must leave, beyond twice its own bytes: HDF5's chunk cache (1 MB)
#: and metadata are written when it flushes, and HDF5 meeting a full disk on its own writes
#: raises from its destructors and can crash the process, so a frame that may not fit is refused
#: before it is written.
_SPARE_BYTES = 1 << 21
#: Bytes of samples the writer gathers before it appends them (one resize and one write per
#: dataset for the batch rather than per frame: a 10⁴-disk frame holds 2.7 MB); a frame this
#: large is written alone as it comes, so the memory it takes stays bounded.
_BATCH_BYTES = 1 << 24


@dataclass
class _RunGroup:
    """A run's group being written: where its samples start in the pooled arrays, and its frames' names."""

    group: object
    particles: int
    pairs: int
    n_frames: int = 0
    names: dict = field(default_factory=dict)
    datasets: dict = field(default_factory=dict)  # (group, name) -> its h5py dataset
    pending: list = field(default_factory=list)  # (FrameInfo, sample arrays) of the frames not written yet
    pending_bytes: int = 0


class AnalysisWriter:
    """An analysis file written frame by frame (the layout of docs/hdf5.md): each frame's samples
    are appended to its run's datasets in batches of `batch_bytes` (default :data:`_BATCH_BYTES`,
    16 MiB; a larger frame alone, as it comes), so that no more than a batch stays in memory.

    Use :func:`stream_analysis`, or give an open, empty ``h5py.File``; call :meth:`add` for
    each frame in analysis order, then :meth:`stats` for the statistics read back from the file
    and :meth:`finish` with the summary. Datasets are chunked (:data:`_CHUNK_ROWS` rows: a chunk
    of the widest fits HDF5's default chunk cache of 1 MB, so appending rewrites no chunk) and
    hold the numbers of the pooled frames, bit for bit, whatever the batches.
    """

    def __init__(self, h5, params_json: str = "{}", hashes: dict | None = None, *, name: str | None = None,
                 batch_bytes: int = _BATCH_BYTES):
        self._h5, self._hashes = h5, dict(hashes or {})
        self._batch = batch_bytes
        self._name = name  # the file as messages name it; None: an in-memory file, no space to check
        self._frames: list[FrameInfo] = []
        self._runs: list[_RunGroup] = []
        self._units: set = set()
        self._k = self._p = 0
        self._attr_types: dict = {}  # (name, dtype, shape) -> the HDF5 name, type and space of a frame attribute
        self.spool: str | None = None  # a folder for the workers' frames (stream_analysis)
        h5.attrs["format"] = FORMAT
        h5.attrs["granopack_version"] = __version__
        h5.attrs["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        h5.attrs["parameters"] = params_json
        h5.create_group("runs")

    def add(self, stats: FrameStats) -> None:
        """Append one frame's samples (frames of one dimension; a new run when its file changes).

        The frame is gathered with the frames before it and written with them once they hold
        `batch_bytes` (default :data:`_BATCH_BYTES`) of samples (a frame that large alone, at once), when its run ends,
        or at :meth:`stats` / :meth:`finish`: what the file holds in the end does not depend on
        the batches."""
        if self._frames and stats.dim != self._frames[0].box.dim:
            raise InputError(f"{stats.source.where()}a {stats.dim}D frame pooled with {self._frames[0].box.dim}D "
                             "ones; expected frames of one dimension")
        if not self._frames:
            self._h5.attrs["schema_version"] = SCHEMA_VERSION_2D if stats.dim == 2 else SCHEMA_VERSION
            self._h5.attrs["dim"] = stats.dim
        if not self._frames or stats.source.file != self._frames[-1].source.file:
            self._flush()
            self._runs.append(self._new_run(stats))
        run, dim = self._runs[-1], stats.dim
        samples = [getattr(stats, _FRAME_ATTR.get(attr, attr)) for _, sets in _SETS
                   for _, attr, _, desc in sets if dim in desc]
        nbytes = sum(a.nbytes for a in samples)
        if run.pending and run.pending_bytes + nbytes > self._batch:
            self._flush()
        k1, p1 = self._k + stats.phi.size, self._p + stats.gaps.size
        info = FrameInfo(source=stats.source, timestep=stats.timestep, box=stats.box, n_atoms=stats.n_atoms,
                         n_empty=stats.n_empty, r_small=stats.r_small, phi_global=stats.phi_global,
                         particles=(self._k, k1), pairs=(self._p, p1))
        run.pending.append((info, samples))
        run.pending_bytes += nbytes
        self._frames.append(info)
        self._units.add(stats.source.length_unit)
        self._k, self._p = k1, p1
        if run.pending_bytes >= self._batch:
            self._flush()

    def _flush(self) -> None:
        """Write the frames gathered in the current run: one resize and one write per dataset, then
        their frame groups."""
        if not self._runs or not self._runs[-1].pending:
            return
        run = self._runs[-1]
        pending, nbytes = run.pending, run.pending_bytes
        run.pending, run.pending_bytes = [], 0
        first, last = pending[0][0], pending[-1][0]
        self._check_space(last.source, nbytes, len(pending))
        dim = first.box.dim
        starts = {"particles": first.particles[0] - run.particles, "pairs": first.pairs[0] - run.pairs}
        try:
            j = 0
            for group, sets in _SETS:
                for fname, _, kind, desc in sets:
                    if dim not in desc:
                        continue
                    parts = [samples[j] for _, samples in pending]
                    j += 1
                    if (group, fname) not in run.datasets:
                        run.datasets[group, fname] = self._created(run.group[group], fname, parts[0], kind,
                                                                   desc[dim], first.source.length_unit)
                    _append(run.datasets[group, fname], starts[group], parts)
            for info, _ in pending:
                self._frame_group(run, info)
        except (OSError, RuntimeError) as exc:  # HDF5 refused a write
            raise InputError(f"cannot write {self._name or 'the analysis file'}: {exc}") from None
        run.group.attrs["n_frames"] = run.n_frames

    def _frame_group(self, run: _RunGroup, info: FrameInfo) -> None:
        """The frame group of `info`, the run's next frame (docs/hdf5.md)."""
        fg = run.group["frames"].create_group(_frame_group_name(run.n_frames, info.source, run.names))
        self._attributes(fg, {
            "index": run.n_frames, "phi_global": info.phi_global,
            "frame": -1 if info.source.frame is None else int(info.source.frame),
            "timestep": -1 if info.timestep is None else int(info.timestep),
            "has_timestep": info.timestep is not None, "line": int(info.source.line or 0),
            "n_atoms": info.n_atoms, "n_empty": info.n_empty, "r_small": info.r_small,
            "box_lo": info.box.lo, "box_hi": info.box.hi, "box_periodic": info.box.periodic,
            "box_tilt": np.asarray(info.box.tilt, dtype=np.float64),
            "particles": np.array(info.particles, np.int64) - run.particles,
            "pairs": np.array(info.pairs, np.int64) - run.pairs})
        run.n_frames += 1

    def _attributes(self, group, values: dict) -> None:
        """Set the attributes `values` (numbers, bools, NumPy arrays) of a new `group`: the
        attributes ``group.attrs[name] = value`` makes, through h5py's low-level calls with the
        types and shapes made once per writer (half the time of ``attrs``)."""
        from h5py import h5a, h5s, h5t

        for name, value in values.items():
            a = np.asarray(value)
            key = (name, a.dtype, a.shape)
            if key not in self._attr_types:
                self._attr_types[key] = (name.encode(), h5t.py_create(a.dtype, logical=True),
                                         h5s.create_simple(a.shape) if a.shape else h5s.create(h5s.SCALAR))
            bname, htype, space = self._attr_types[key]
            h5a.create(group.id, bname, htype, space).write(np.ascontiguousarray(a))

    def _check_space(self, source: Provenance, nbytes: int, frames: int) -> None:
        """Refuse `frames` frames of `nbytes` bytes of samples, the last one read at `source`, that
        the file's disk may not hold (one line)."""
        if self._name is None:
            return
        disk = os.statvfs(os.path.dirname(os.path.abspath(self._h5.filename)))
        free, need = disk.f_bavail * disk.f_frsize, 2 * nbytes + _SPARE_BYTES
        if free < need:
            which = "its" if frames == 1 else f"the samples of {frames} frames up to it,"
            raise InputError(f"cannot write {self._name}: No space left on device ({source.where()}{which} "
                             f"samples need about {need / 2**20:.1f} MiB, {free / 2**20:.1f} MiB are free)")

    def _new_run(self, stats: FrameStats) -> _RunGroup:
        g = self._h5["runs"].create_group(f"{len(self._runs):04d}")
        src = stats.source
        name = src.file
        g.attrs["source_file"] = "" if name is None else str(name)
        digest, size = self._hashes.get(name), None
        if name is not None and os.path.isfile(name):
            size = os.path.getsize(name)
            if digest is None:
                digest = sha256_file(name)
        g.attrs["source_sha256"] = digest or ""
        g.attrs["source_bytes"] = -1 if size is None else size
        g.attrs["source_format"] = src.format or ""
        g.attrs["length_unit"] = src.length_unit or UNKNOWN_UNIT
        for sub in ("particles", "pairs", "frames"):
            g.create_group(sub)
        return _RunGroup(group=g, particles=self._k, pairs=self._p)

    @staticmethod
    def _created(group, name: str, data: np.ndarray, kind: str, description: str, length_unit):
        """An empty, growing dataset for samples like `data` (rows appended frame by frame)."""
        ds = group.create_dataset(name, shape=(0, *data.shape[1:]), maxshape=(None, *data.shape[1:]),
                                  dtype=data.dtype,
                                  chunks=(min(_CHUNK_ROWS, max(data.shape[0], _CHUNK_MIN)), *data.shape[1:]))
        ds.attrs["unit"] = _unit(kind, length_unit)
        ds.attrs["description"] = description
        return ds

    @property
    def length_unit(self) -> str | None:
        """The frames' length unit (None if unknown or if they disagree)."""
        return next(iter(self._units)) if len(self._units) == 1 else None

    def stats(self, chunk: int = STREAM_CHUNK) -> StreamedStats:
        """The pooled statistics of the frames added so far, their samples read back from the file.

        Raises
        ------
        InputError
            If no frame was added ("no frames to pool").
        """
        self._flush()
        return StreamedStats(self._frames, self._read, length_unit=self.length_unit, chunk=chunk)

    def _read(self, attr: str, start: int, stop: int) -> np.ndarray:
        """Rows [start, stop) of the pooled array `attr` (a PooledStats attribute) across the runs."""
        pairs = attr in _DATASETS[2]["pairs"]
        group = "pairs" if pairs else "particles"
        fname = _DATASETS[self._frames[0].box.dim][group].get(attr)
        total = self._p if pairs else self._k
        stop = min(stop, total)
        parts = []
        for r, run in enumerate(self._runs):
            first = run.pairs if pairs else run.particles
            end = total if r + 1 == len(self._runs) else (self._runs[r + 1].pairs if pairs else
                                                           self._runs[r + 1].particles)
            a, b = max(start, first), min(stop, end)
            if a < b or (not parts and r + 1 == len(self._runs)):  # the last run gives the empty slice
                b = max(a, b)
                if fname is not None:
                    parts.append(run.group[group][fname][a - first:b - first])
                else:  # a quantity of the other dimension: NaN, as the readers fill it
                    parts.append(np.full(b - a, _ABSENT[attr]))
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def finish(self, summary: dict) -> None:
        """Write the frames not written yet, then the summary (the keys of ``SUMMARY_KEYS``, with the
        caller's settings), r_S and the length unit."""
        self._flush()
        group = self._h5.create_group("summary")
        for key, value in summary.items():
            for name, v in (value.items() if isinstance(value, dict) else [(None, value)]):
                group.attrs[key if name is None else f"{key}_{name}"] = v  # s_max_rs_by_pair_LL, ...
        group.attrs["r_small"] = min((f.r_small for f in self._frames), default=math.nan)
        group.attrs["length_unit"] = self.length_unit or UNKNOWN_UNIT


def _append(ds, start: int, parts) -> None:
    """Write the arrays `parts` (rows of `ds`'s row shape) one after the other from row `start`
    of the growing dataset `ds`, grown once to hold them: h5py's low-level calls, one selection
    per part, no copy of the parts joined."""
    from h5py import h5s

    end = start + sum(p.shape[0] for p in parts)
    if end == start:
        return
    ds.id.set_extent((end, *ds.shape[1:]))
    space = ds.id.get_space()
    for p in parts:
        if p.shape[0]:
            p = np.ascontiguousarray(p)
            space.select_hyperslab((start,) + (0,) * (p.ndim - 1), p.shape)
            ds.id.write(h5s.create_simple(p.shape), space, p)
            start += p.shape[0]


#: FrameStats' names of the PooledStats attributes that differ.
_FRAME_ATTR = {"phi_ids": "ids", "phi_types": "types", "phi_radii": "radii"}
#: Per dimension and group, PooledStats attribute -> the name of its dataset in a run's group.
_DATASETS = {dim: {group: {attr: fname for fname, attr, _, desc in sets if dim in desc}
                   for group, sets in _SETS} for dim in (2, 3)}


@contextlib.contextmanager
def stream_analysis(path=None, *, parameters: dict | None = None, hashes: dict | None = None):
    """An :class:`AnalysisWriter` on an analysis file written on disk frame by frame.

    With `path`, the file is written under a temporary name in its folder (``.NAME.*.tmp``),
    fsync'ed, marked ``complete`` and renamed over `path` when the block ends without an error
    after :meth:`AnalysisWriter.finish`; an error or a killed process leaves `path` untouched
    (a stray ``.tmp`` file at most). Without `path`, the file is a temporary one in the system's
    temporary folder (``TMPDIR``), removed at the end: the samples of an analysis without ``-o``
    pass through it rather than through memory. ``writer.spool`` is a temporary folder beside
    the file (removed at the end) for the workers' frames (``stats.analyze_into(..., spool=)``).

    Raises
    ------
    InputError
        For an unwritable `path` or parameters that are not JSON-serialisable.
    """
    import h5py

    try:
        params_json = json.dumps(parameters or {}, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise InputError(f"analysis parameters are not JSON-serialisable: {exc}") from None
    with contextlib.ExitStack() as stack:
        if path is None:
            tmp = os.path.join(stack.enter_context(tempfile.TemporaryDirectory(prefix="granopack-")), "samples.h5")
        else:
            tmp = stack.enter_context(atomic_file(path))
        spool = stack.enter_context(tempfile.TemporaryDirectory(prefix=".granopack-frames-",
                                                                dir=None if path is None else os.path.dirname(tmp)))
        where = f"the temporary sample file {tmp} (TMPDIR)" if path is None else os.fspath(path)
        with h5py.File(tmp, "w") as h5:
            writer = AnalysisWriter(h5, params_json, hashes, name=where)
            writer.spool = spool
            yield writer
            if "summary" not in h5:
                raise RuntimeError("stream_analysis: finish() was not called")  # a programming error
            try:
                h5.flush()
                h5.attrs["complete"] = True  # last: a reader accepts nothing without it
            except (OSError, RuntimeError) as exc:  # HDF5 meeting a full disk as it writes the samples
                raise InputError(f"cannot write {where}: {exc}") from None


def _open(path):
    import h5py

    name = os.fspath(path)
    if not os.path.exists(name):
        raise InputError(f"{name}: no such file")
    if os.path.isdir(name):
        raise InputError(f"{name} is a directory; expected a granopack analysis file (.h5)")
    try:
        h5 = h5py.File(name, "r")
    except OSError as exc:
        raise InputError(f"{name} is not a readable HDF5 file ({exc}); expected a granopack analysis file written by 'granopack analyze -o'") from None
    try:
        fmt = h5.attrs.get("format")
        if isinstance(fmt, bytes):
            fmt = fmt.decode()
        if fmt != FORMAT:
            raise InputError(f"{name} is an HDF5 file but not a granopack analysis file (format attribute {fmt!r}; expected {FORMAT!r})")
        version = int(h5.attrs.get("schema_version", 0))
        if not 1 <= version <= SCHEMA_VERSION:
            raise InputError(f"{name} has schema version {version}; this granopack reads versions 1 to {SCHEMA_VERSION}")
        if not bool(h5.attrs.get("complete", False)):
            raise InputError(f"{name} is incomplete (its writer did not finish); expected a complete granopack analysis file")
    except Exception:
        h5.close()
        raise
    return h5


def _str(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def read_analysis(path) -> Analysis:
    """Read a complete analysis file written by :func:`write_analysis` / ``granopack analyze -o``.

    Returns
    -------
    Analysis

    Raises
    ------
    InputError
        For a missing, non-HDF5, foreign, incomplete or damaged file.
    """
    with _open(path) as h5:
        return _analysis_in(h5, os.fspath(path))


def _analysis_in(h5, name: str) -> Analysis:
    """The analysis layout of docs/hdf5.md read from a file's root or any group."""
    try:
        dim = _dim_of(h5, name)
        arrays = {attr: [] for _, attr, _, _ in _PARTICLE_SETS + _PAIR_SETS}
        infos, runs = [], []
        k_off = p_off = 0
        for rname in sorted(h5["runs"]):
            g = h5["runs"][rname]
            src_file = _str(g.attrs["source_file"]) or None
            unit = _str(g.attrs["length_unit"])
            unit = None if unit == UNKNOWN_UNIT else unit
            fmt = _str(g.attrs["source_format"]) or None
            runs.append(Run(file=src_file or "", sha256=_str(g.attrs["source_sha256"]) or None,
                            size=None if int(g.attrs["source_bytes"]) < 0 else int(g.attrs["source_bytes"]),
                            format=fmt))
            for group, sets in _SETS:
                for fname, attr, _, desc in sets:
                    if dim not in desc:
                        continue
                    if fname not in g[group] and fname in _FALLBACKS:
                        arrays[attr].append(_FALLBACKS[fname](g[group]))
                        continue
                    if fname not in g[group] and attr in _PAIR_SETS_ADDED:
                        width = _PAIR_SETS_ADDED[attr]
                        rows = g[group]["gap"].shape[0]
                        arrays[attr].append(np.full((rows,) if width is None else (rows, width), np.nan))
                        continue
                    arrays[attr].append(g[group][fname][()])
            for attr, value in _ABSENT.items():
                if len(arrays[attr]) < len(runs):  # a dataset of the other dimension
                    arrays[attr].append(np.full(g["particles"]["phi"].shape[0], value))
            # analysis order: the 'index' attribute (version 1: the names were that order)
            for fg in sorted(g["frames"].values(), key=lambda fg: int(fg.attrs.get("index", -1))):
                a = fg.attrs
                ts = int(a["timestep"]) if bool(a["has_timestep"]) else None
                source = Provenance(file=src_file, format=fmt, frame=None if int(a["frame"]) < 0 else int(a["frame"]),
                                    timestep=ts, line=int(a["line"]) or None, length_unit=unit)
                tilt = a.get("box_tilt")  # absent before triclinic boxes: orthogonal
                box = Box(tuple(a["box_lo"].tolist()), tuple(a["box_hi"].tolist()),
                          tuple(bool(v) for v in a["box_periodic"]), None if tilt is None else tuple(tilt.tolist()))
                pk, pp = a["particles"], a["pairs"]
                infos.append(FrameInfo(source=source, timestep=ts, box=box, n_atoms=int(a["n_atoms"]),
                                       n_empty=int(a["n_empty"]), r_small=float(a["r_small"]),
                                       phi_global=float(a.get("phi_global", math.nan)),
                                       particles=(int(pk[0]) + k_off, int(pk[1]) + k_off),
                                       pairs=(int(pp[0]) + p_off, int(pp[1]) + p_off)))
            k_off += g["particles"]["phi"].shape[0]
            p_off += g["pairs"]["gap"].shape[0]
        summary = {k: _scalar(v) for k, v in h5["summary"].attrs.items()}
        unit = _str(summary.get("length_unit", UNKNOWN_UNIT))
        parameters = json.loads(_str(h5.attrs.get("parameters", "{}")))
        version, created = _str(h5.attrs.get("granopack_version", "")), _str(h5.attrs.get("created", ""))
    except (KeyError, ValueError, TypeError, OSError) as exc:
        raise InputError(f"{name} is damaged: {exc}; expected the layout of docs/hdf5.md") from None
    if not infos:
        raise InputError(f"{name} holds no frames")

    def cat(attr, width=None):
        parts = arrays[attr]
        out = np.concatenate(parts) if parts else np.empty((0,) if width is None else (0, width))
        out = np.ascontiguousarray(out)
        out.flags.writeable = False
        return out

    pooled = PooledStats(
        phi=cat("phi"), phi_ids=cat("phi_ids"), phi_types=cat("phi_types"), phi_radii=cat("phi_radii"),
        positions=cat("positions", dim), cell_volumes=cat("cell_volumes"), neighbours=cat("neighbours"),
        psi6=cat("psi6"), q6_i=cat("q6_i"), gaps=cat("gaps"), gap_ids=cat("gap_ids", 2),
        gap_types=cat("gap_types", 2), gap_radii=cat("gap_radii", 2),
        gap_angles=cat("gap_angles", None if dim == 2 else 2),
        frames=tuple(infos), length_unit=None if unit == UNKNOWN_UNIT else unit,
    )
    return Analysis(pooled=pooled, runs=tuple(runs), parameters=parameters, granopack_version=version,
                    created=created, summary=summary)


def _dim_of(group, name: str) -> int:
    """The root attribute ``dim`` of an analysis (2 for files written before it was recorded)."""
    dim = int(group.attrs.get("dim", 2))
    if dim not in (2, 3):
        raise InputError(f"{name} has dim = {dim}; expected 2 or 3")
    return dim


def _scalar(value):
    if isinstance(value, bytes):
        return value.decode()
    if hasattr(value, "item"):
        return value.item()
    return value


def read_gaps(path) -> Measured:
    """The pooled gaps, r_S and P(r) of an analysis file (for ``granopack model --gaps empirical:``).

    Parameters
    ----------
    path : str or path-like
        A complete file written by ``granopack analyze -o``.

    Returns
    -------
    Measured
        ``dim``: 2 or 3, the root attribute ``dim``; ``gaps``: every counted edge-to-edge gap s
        of every frame of every run, in the length unit of the data (``/summary`` attribute
        ``length_unit``); ``r_small``: r_S, the
        smallest radius of all particles analysed; ``radii``, ``weights``: the measured P(r),
        the distinct radii of the counted particles (largest first, same unit) and how many
        have each, as ``compare`` uses it; ``gap_types``, ``phi_types``, ``phi_radii``: the
        types of each gap's two disks and the type and radius of each counted particle (gaps by
        species); ``length_unit``.

    Raises
    ------
    InputError
        If the file is missing, not HDF5, not a granopack analysis file, incomplete or damaged.
    """
    name = os.fspath(path)
    with _open(path) as h5:
        try:
            runs = [h5["runs"][r] for r in sorted(h5["runs"])]
            parts = [run["pairs"]["gap"][()] for run in runs]
            pair_types = [run["pairs"]["type"][()].reshape(-1, 2) for run in runs]
            radii = [run["particles"]["radius"][()] for run in runs]
            types = [run["particles"]["type"][()] for run in runs]
            r_small = float(h5["summary"].attrs["r_small"])
            unit = _str(h5["summary"].attrs.get("length_unit", UNKNOWN_UNIT))
            dim = _dim_of(h5, name)
        except (KeyError, ValueError, TypeError, OSError) as exc:
            raise InputError(f"{name} is damaged: {exc}; expected the layout of docs/hdf5.md") from None
    gaps = np.concatenate(parts).astype(np.float64) if parts else np.empty(0)
    if gaps.size == 0:
        raise InputError(f"{name} holds no gap samples")
    if not (math.isfinite(r_small) and r_small > 0):
        raise InputError(f"{name} has r_small = {r_small!r}; expected a radius > 0")
    phi_radii = np.concatenate(radii).astype(np.float64)
    sizes, counts = radius_distribution(phi_radii)
    return Measured(gaps=gaps, r_small=r_small, radii=sizes, weights=counts,
                    gap_types=np.concatenate(pair_types).astype(np.int64),
                    phi_types=np.concatenate(types).astype(np.int64), phi_radii=phi_radii,
                    length_unit=None if unit == UNKNOWN_UNIT else unit, dim=dim)


def summary_of(path) -> dict:
    """The ``/summary`` of an analysis file: the analyze ``--json`` keys (``s_max_rs_by_pair`` a
    dict again) + r_small and length_unit. Keys that a file written by an older granopack lacks
    are measured from its samples (at the default settings; NaN where it lacks the data)."""
    name = os.fspath(path)
    with _open(path) as h5:
        return _summary_in(h5, name)


def _summary_in(group, name: str) -> dict:
    try:
        attrs = group["summary"].attrs
        out = {k: _scalar(attrs[k]) for k in SUMMARY_KEYS + ("r_small", "length_unit") if k in attrs}
        for key in SUMMARY_KEYS:
            parts = {sub: _scalar(attrs[f"{key}_{sub}"]) for sub in PAIRS if f"{key}_{sub}" in attrs}
            if parts:
                out[key] = parts
    except (KeyError, ValueError, TypeError, OSError) as exc:
        raise InputError(f"{name} is damaged: {exc}; expected the layout of docs/hdf5.md") from None
    missing = [k for k in SUMMARY_KEYS if k not in out]
    if missing:  # written before the summary held them: measure them from the samples
        measured = _analysis_in(group, name).pooled.summary()
        out.update({k: measured[k] for k in missing})
    return {k: out[k] for k in SUMMARY_KEYS + ("r_small", "length_unit")}


# ------------------------------------------------------------------------- campaign files

#: Value of the root attribute ``format`` of a merged campaign file.
CAMPAIGN_FORMAT = "granopack-campaign"


@dataclass(frozen=True, eq=False)
class PointResult:
    """One campaign point read back (from its own result file or the merged campaign file).

    Attributes
    ----------
    key : str
        The point's key (see `granopack.campaign.point_key`).
    meta : dict
        The ``point`` group's attributes: index, replica, engine, seed, phi_target, mu,
        phi_global, max_overlap_rs, wall_s, ... and ``parameters`` / ``swept`` (dicts).
    analysis : Analysis
        The measured statistics (the analysis layout).
    models : dict
        Gap family -> dict with the model's ``phi_mean``, ``phi_var``, ``n_mean`` and their
        standard errors (``*_se``), ``gap_mean``, and the arrays ``phi`` and ``n``.
    """

    key: str
    meta: dict
    analysis: Analysis
    models: dict


def write_point(path, pooled: PooledStats, *, meta: dict, models: dict, parameters: dict | None = None) -> None:
    """Write one campaign point atomically: the analysis layout plus ``/point`` and ``/model``.

    The file is also a complete analysis file (``read_analysis``, ``read_gaps`` and
    ``granopack model --gaps empirical:FILE`` accept it).

    Parameters
    ----------
    path : path-like
    pooled : PooledStats
        The point's measured statistics.
    meta : dict
        Scalars and strings, stored as attributes of ``/point``; dict or list values are
        stored as JSON text. Must hold ``key``.
    models : dict
        Gap family name -> `granocentric.ModelResult`.
    parameters : dict, optional
        Analysis parameters (root attribute ``parameters``).
    """
    if "key" not in meta:
        raise InputError("write_point() needs meta['key']")
    with atomic_h5(path) as h5:
        _write(h5, pooled, json.dumps(parameters or {}, sort_keys=True), {})
        point = h5.create_group("point")
        for k, v in meta.items():
            point.attrs[k] = json.dumps(v, sort_keys=True) if isinstance(v, (dict, list, tuple)) else v
        group = h5.create_group("model")
        for family, result in models.items():
            g = group.create_group(family)
            for k, v in result.summary().items():
                g.attrs[k] = v
            g.attrs["gap_mean"] = float(result.gaps.mean)
            g.attrs["gaps"] = result.gaps.label
            g.attrs["redistribute"] = result.redistribute
            g.attrs["construction"] = result.construction
            for name, data, desc in (("phi", result.phi, "local area fraction of each model sample"),
                                     ("n", result.n.astype(np.int16), "neighbour count of each model sample")):
                ds = g.create_dataset(name, data=data)
                ds.attrs["unit"] = "1"
                ds.attrs["description"] = desc


def read_point(path) -> PointResult:
    """Read a point result file written by :func:`write_point`."""
    name = os.fspath(path)
    with _open(path) as h5:
        return _point_in(h5, name)


def _point_in(group, name: str) -> PointResult:
    try:
        meta = {k: _scalar(v) for k, v in group["point"].attrs.items()}
        for k in ("parameters", "swept"):
            if k in meta:
                meta[k] = json.loads(meta[k])
        models = {}
        for family in group["model"]:
            g = group["model"][family]
            models[family] = {**{k: _scalar(v) for k, v in g.attrs.items()}, "phi": g["phi"][()], "n": g["n"][()]}
    except (KeyError, ValueError, TypeError, OSError) as exc:
        raise InputError(f"{name} is not a complete campaign point: {exc}") from None
    return PointResult(key=str(meta.get("key")), meta=meta, analysis=_analysis_in(group, name), models=models)


def write_campaign(path, *, meta: dict, point_files: list, failures: list[dict]) -> None:
    """Merge point result files into one campaign file, atomically (the single writer).

    Layout: root attributes ``format = "granopack-campaign"``, ``schema_version``,
    ``granopack_version``, ``created`` and `meta`; ``/points/<key>`` holding each point file's
    content (the analysis layout, ``point``, ``model``); ``/failed/<key>`` with the attributes
    of each failure record (``error``, ``log_tail``, ...).
    """
    with atomic_h5(path) as h5:
        h5.attrs["format"] = CAMPAIGN_FORMAT
        h5.attrs["schema_version"] = max([SCHEMA_VERSION_2D] + [_schema_of(file) for _, file in point_files])
        h5.attrs["granopack_version"] = __version__
        h5.attrs["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        for k, v in meta.items():
            h5.attrs[k] = v
        points = h5.create_group("points")
        for key, file in point_files:
            with _open(file) as src:
                dst = points.create_group(key)
                for name in src:
                    src.copy(src[name], dst, name=name)
                for k, v in src.attrs.items():
                    if k != "complete":
                        dst.attrs[k] = v
        failed = h5.create_group("failed")
        for record in failures:
            g = failed.create_group(record["key"])
            for k, v in record.items():
                g.attrs[k] = json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) else v


def _schema_of(path) -> int:
    with _open(path) as h5:
        return int(h5.attrs["schema_version"])


def read_campaign(path) -> tuple[dict, list[PointResult], list[dict]]:
    """Read a campaign file: (root attributes, points in plan order, failure records)."""
    import h5py

    name = os.fspath(path)
    if not os.path.isfile(name):
        raise InputError(f"{name}: no campaign results (run 'granopack campaign' or 'granopack collect' first)")
    try:
        h5 = h5py.File(name, "r")
    except OSError as exc:
        raise InputError(f"{name} is not a readable HDF5 file ({exc})") from None
    with h5:
        if _str(h5.attrs.get("format", "")) != CAMPAIGN_FORMAT or not bool(h5.attrs.get("complete", False)):
            raise InputError(f"{name} is not a complete granopack campaign file")
        attrs = {k: _scalar(v) for k, v in h5.attrs.items()}
        points = [_point_in(h5["points"][k], f"{name}:/points/{k}") for k in h5["points"]]
        failures = [{k: _scalar(v) for k, v in h5["failed"][key].attrs.items()} for key in h5["failed"]]
    points.sort(key=lambda p: int(p.meta.get("index", 0)))
    return attrs, points, failures


@dataclass(frozen=True)
class Summarised:
    """The summary of one analysed packing (an analysis file, a point file, a campaign point).

    Attributes
    ----------
    source : str
        The file, and ``:/points/<key>`` for a point of a campaign file.
    summary : dict
        As :func:`summary_of`.
    parameters : dict
        The analysis parameters (``label`` if ``granopack analyze --label`` gave one).
    point : dict
        A campaign point's ``/point`` attributes (``mu``, ``phi_target``, ``seed``, ...;
        ``parameters`` and ``swept`` as dicts); empty for a plain analysis file.
    """

    source: str
    summary: dict
    parameters: dict
    point: dict


def read_summaries(path) -> list[Summarised]:
    """The summaries in a granopack result file: one for an analysis or point file, one per
    finished point (plan order) for a campaign file.

    Raises
    ------
    InputError
        For a missing, foreign, incomplete or damaged file.
    """
    import h5py

    name = os.fspath(path)
    try:
        with h5py.File(name, "r") as h5:
            is_campaign = _str(h5.attrs.get("format", "")) == CAMPAIGN_FORMAT
    except OSError:
        is_campaign = False  # _open says what is wrong with it
    if not is_campaign:
        with _open(path) as h5:
            return [_summarised(h5, name)]
    with h5py.File(name, "r") as h5:
        if not bool(h5.attrs.get("complete", False)):
            raise InputError(f"{name} is not a complete granopack campaign file")
        out = [_summarised(h5["points"][k], f"{name}:/points/{k}") for k in h5["points"]]
    return sorted(out, key=lambda s: int(s.point.get("index", 0)))


def _summarised(group, source: str) -> Summarised:
    try:
        parameters = json.loads(_str(group.attrs.get("parameters", "{}")))
        point = {k: _scalar(v) for k, v in group["point"].attrs.items()} if "point" in group else {}
        for k in ("parameters", "swept"):
            if isinstance(point.get(k), str):
                point[k] = json.loads(point[k])
    except (KeyError, ValueError, TypeError, OSError) as exc:
        raise InputError(f"{source} is damaged: {exc}; expected the layout of docs/hdf5.md") from None
    return Summarised(source=source, summary=_summary_in(group, source), parameters=parameters, point=point)
