"""Reading LAMMPS dumps: atoms per second of granopack's reader against its peers, in the same run.

    .venv/bin/python benchmarks/bench_reading.py [--repeats 5] [--tools ...] [--ovito-python PYTHON]
        [--baseline-python PYTHON]

Three files (columns ``id type x y z radius``, floats as Python's repr: up to 17 digits, z = 0, a
2D periodic box; the layout of ``benchmarks/bench_analysis.py``'s dump): one frame of 10⁴
atoms, one frame of 10⁶ atoms, 100 frames of 10⁴ atoms. For each, every tool reads every frame
into float64 arrays, everything included (opening the file, finding the frames, parsing,
building its object):

- ``granopack``: ``read_lammps_dump`` (a checked ``Packing`` per frame, ids sorted, box);
- ``granopack-1``: the same with the compiled parser in one thread (``granopack`` parses a frame
  of >= 65 536 atoms in two threads where two cores are the process's);
- ``granopack-scan``: ``read_lammps_dump(..., deferred=True)``, the parent's scan of the frame
  offsets for ``analyze --jobs`` (100-frame file only: atoms scanned per second);
- ``loadtxt``: ``numpy.loadtxt`` of each frame's atom lines (the header lines read by hand);
- ``mdanalysis``: MDAnalysis' ``DumpReader`` with ``additional_columns=['radius']``, every frame
  (its constructor scans the frame offsets);
- ``pandas``: ``pandas.read_csv`` with the C engine (``sep=' '``) of the atom lines of each
  frame (single frames only: pandas has no frame loop; skipped when pandas is not installed);
- ``ovito``: OVITO's ``import_file(...).compute(frame)`` in a subprocess of `--ovito-python`
  (a Python with the ovito module; skipped without it);
- ``baseline``: another version's ``read_lammps_dump`` (before/after: `--baseline-python` of
  main's checkout) in a subprocess, timed as ``granopack``.

Prints, with the load average before and after, the median of `--repeats` runs (after one
untimed run; a run of the 10⁴-atom frame reads it 20 times and counts the mean) of CPU seconds
(user + system of the process; for OVITO of its subprocess's timed part) and wall seconds,
atoms per second of CPU, and each tool's ratio to granopack's CPU time. The tools run in the
same order in every repeat, interleaved. Target (issue 17): granopack >= 5e6 atoms/s on the
10⁴-atom frame.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from granopack.io import read_lammps_dump

HEADER = 9  # header lines of a frame: TIMESTEP, NUMBER OF ATOMS, BOX BOUNDS (3 rows), ATOMS


def write_dump(path: Path, n: int, frames: int, *, seed: int = 0) -> None:
    """`frames` frames of `n` disks at seeded random positions in a periodic square (radii 43 and
    29, the paper's), floats written with repr."""
    rng = np.random.default_rng(seed)
    length = float(np.sqrt(n * np.pi * (43.0**2 + 29.0**2) / 2 / 0.8))
    radii = np.where(np.arange(n) % 2 == 0, 43.0, 29.0)
    types = np.where(radii > 30, 1, 2)
    with open(path, "w") as fh:
        for k in range(frames):
            pos = rng.uniform(0.0, length, (n, 2))
            fh.write(f"ITEM: TIMESTEP\n{1000 * k}\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS pp pp pp\n"
                     f"0.0 {length!r}\n0.0 {length!r}\n-43.0 43.0\nITEM: ATOMS id type x y z radius\n")
            fh.writelines(f"{i + 1} {t} {x!r} {y!r} 0 {r!r}\n"
                          for i, (t, x, y, r) in enumerate(zip(types.tolist(), pos[:, 0].tolist(),
                                                               pos[:, 1].tolist(), radii.tolist())))


def _granopack(path: Path, n: int, frames: int) -> int:
    return sum(p.n_particles for p in read_lammps_dump(path))


def _granopack_1(path: Path, n: int, frames: int) -> int:
    from granopack.io import lammps

    threads, lammps._PARSE_THREADS = lammps._PARSE_THREADS, 1
    try:
        return _granopack(path, n, frames)
    finally:
        lammps._PARSE_THREADS = threads


def _granopack_scan(path: Path, n: int, frames: int) -> int:
    return n * len(list(read_lammps_dump(path, deferred=True)))


def _loadtxt(path: Path, n: int, frames: int) -> int:
    got = 0
    with open(path, "rb") as fh:
        for _ in range(frames):
            for _ in range(HEADER):
                fh.readline()
            got += np.loadtxt(fh, max_rows=n, dtype=np.float64, ndmin=2).shape[0]
    return got


def _mdanalysis(path: Path, n: int, frames: int) -> int:
    from MDAnalysis.coordinates.LAMMPS import DumpReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = DumpReader(str(path), additional_columns=["radius"])
        got = sum(ts.n_atoms for ts in reader if ts.data["radius"].dtype == np.float64)
        reader.close()
    return got


def _pandas(path: Path, n: int, frames: int) -> int | None:
    if frames != 1:
        return None
    import pandas

    table = pandas.read_csv(path, sep=" ", header=None, skiprows=HEADER, nrows=n, engine="c", dtype=np.float64)
    return table.shape[0]


_OVITO = """
import json, sys, time
from ovito.io import import_file
path, repeats, inner = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
columns = ["Particle Identifier", "Particle Type", "Position.X", "Position.Y", "Position.Z", "Radius"]
cpu, wall = [], []
for r in range(repeats + 1):  # the first run untimed
    c, t = time.process_time(), time.perf_counter()
    for _ in range(inner):
        pipeline = import_file(path, columns=columns)
        n = sum(pipeline.compute(k).particles.count for k in range(pipeline.source.num_frames))
    if r:
        cpu.append((time.process_time() - c) / inner)
        wall.append((time.perf_counter() - t) / inner)
print(json.dumps({"cpu": cpu, "wall": wall, "atoms": n}))
"""

_BASELINE = """
import json, sys, time
from granopack.io import read_lammps_dump
path, repeats, inner = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
cpu, wall = [], []
for r in range(repeats + 1):  # the first run untimed
    c, t = time.process_time(), time.perf_counter()
    for _ in range(inner):
        n = sum(p.n_particles for p in read_lammps_dump(path))
    if r:
        cpu.append((time.process_time() - c) / inner)
        wall.append((time.perf_counter() - t) / inner)
print(json.dumps({"cpu": cpu, "wall": wall, "atoms": n}))
"""


def _subprocess(python: str, code: str, path: Path, repeats: int, inner: int, atoms: int) -> tuple[float, float]:
    """Median CPU and wall seconds of `code` run by `python` in a subprocess (in a neutral folder,
    so that it imports its own granopack, not this checkout's)."""
    with tempfile.TemporaryDirectory() as cwd:
        res = subprocess.run([python, "-c", code, str(path), str(repeats), str(inner)], capture_output=True,
                             text=True, check=True, cwd=cwd)
    got = json.loads(res.stdout.strip().splitlines()[-1])
    assert got["atoms"] == atoms, (python, got["atoms"])
    return statistics.median(got["cpu"]), statistics.median(got["wall"])


TOOLS = {"granopack": _granopack, "granopack-1": _granopack_1, "granopack-scan": _granopack_scan, "loadtxt": _loadtxt,
         "mdanalysis": _mdanalysis, "pandas": _pandas}


def _have_pandas() -> bool:
    try:
        import pandas  # noqa: F401
    except ImportError:
        return False
    return True


def bench(path: Path, n: int, frames: int, tools: list[str], repeats: int, ovito: str | None,
          baseline: str | None = None) -> dict:
    """Median CPU and wall seconds per tool on one file (None: the tool does not read it); with
    `baseline` (a Python whose granopack is another version, e.g. main's), its read_lammps_dump too."""
    times: dict[str, tuple[list[float], list[float]]] = {t: ([], []) for t in tools}
    inner = max(1, 200_000 // (n * frames))  # a small file is read `inner` times per run
    tools = [t for t in tools if not (t == "granopack-scan" and frames == 1)]
    for tool in tools:  # warm up: imports, first allocations
        TOOLS[tool](path, n, frames)
    for _ in range(repeats):
        for tool in tools:
            c, t = time.process_time(), time.perf_counter()
            for _ in range(inner):
                atoms = TOOLS[tool](path, n, frames)
            cpu, wall = (time.process_time() - c) / inner, (time.perf_counter() - t) / inner
            if atoms is None:
                continue
            assert atoms == n * frames, (tool, atoms)
            times[tool][0].append(cpu)
            times[tool][1].append(wall)
    out = {t: (statistics.median(c), statistics.median(w)) for t, (c, w) in times.items() if c}
    if baseline:
        out["baseline"] = _subprocess(baseline, _BASELINE, path, repeats, inner, n * frames)
    if ovito:
        out["ovito"] = _subprocess(ovito, _OVITO, path, repeats, inner, n * frames)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--tools", nargs="+", default=[t for t in TOOLS if t != "pandas" or _have_pandas()],
                    choices=list(TOOLS))
    ap.add_argument("--ovito-python", default=None, help="a Python with the ovito module (default: no OVITO)")
    ap.add_argument("--baseline-python", default=None,
                    help="a Python with another granopack (e.g. /work/base/.venv/bin/python, main's): its reader "
                         "in a subprocess, as 'baseline' (default: none)")
    ap.add_argument("--cases", nargs="+", default=["1e4", "1e6", "100x1e4"], choices=["1e4", "1e6", "100x1e4"])
    args = ap.parse_args(argv)
    cases = {"1e4": (10_000, 1), "1e6": (1_000_000, 1), "100x1e4": (10_000, 100)}
    with tempfile.TemporaryDirectory() as tmp:
        for case in args.cases:
            n, frames = cases[case]
            path = Path(tmp) / f"{case}.dump"
            write_dump(path, n, frames)
            load = open("/proc/loadavg").read().split()[0]
            res = bench(path, n, frames, args.tools, args.repeats, args.ovito_python, args.baseline_python)
            after = open("/proc/loadavg").read().split()[0]
            atoms = n * frames
            print(f"{case}: {frames} frame(s) of {n} atoms, {os.path.getsize(path) / 1e6:.1f} MB; median of "
                  f"{args.repeats}; load average {load} -> {after} (2 cores)")
            ref = res.get("granopack", (None,))[0]
            for tool, (cpu, wall) in res.items():
                ratio = f"{cpu / ref:6.2f}x granopack's CPU" if ref else ""
                print(f"  {tool:15s} CPU {cpu * 1e3:9.2f} ms  wall {wall * 1e3:9.2f} ms  "
                      f"{atoms / cpu:9.3g} atoms/s of CPU  {atoms / wall:9.3g} atoms/s wall  {ratio}")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
