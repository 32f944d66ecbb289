"""The one runner skeleton: every engine of :data:`granopack.engines.ENGINES` runs through :func:`run`.

A run happens in one folder and writes nowhere else: the rendered input, the engine's output
and log, ``final.dump`` (LAMMPS dump format, whatever the engine) and ``parameters.json``. The
engine is started with an argument list (never through a shell) in its own process group, under
a wall-clock timeout that kills the whole group; its output is searched for the record's failure
lines, and ``final.dump`` is checked by granopack itself (:func:`verify_packing`).

Everything engine-specific comes from the engine's record (:class:`granopack.engines.Engine`):
this module names no engine. Imports: ``granopack.engines`` (records, rendering),
``granopack.contacts`` (the overlap check), ``granopack.io`` (reading ``final.dump`` back),
``granopack._files``, ``granopack._process``, ``granopack._checks``.
"""
from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from granopack import _checks
from granopack._files import atomic_text
from granopack._process import die_with_parent
from granopack.contacts import area_fraction, max_overlap
from granopack.engines import (
    DEFAULT_TIMEOUT_S, ENGINES, PROTOCOLS, Engine, GrowthParameters, engine_command, protocol_of, record_for, render,
    resolve,
)
from granopack.errors import InputError

__all__ = [
    "DUMP_NAME",
    "EngineError",
    "EngineFailedError",
    "EngineNotFoundError",
    "EngineTimeoutError",
    "RelaxationError",
    "RunResult",
    "earlier_outputs",
    "find_binary",
    "log_tail",
    "prepare_run_dir",
    "read_markers",
    "run",
]

#: The final configuration in every run folder.
DUMP_NAME = "final.dump"
#: The growth trajectory, when ``dump_every`` is set.
TRAJECTORY_NAME = "traj.dump"
#: The parameters of the run, as JSON.
PARAMETERS_NAME = "parameters.json"
#: The analysis that `granopack run` writes after the run (a failed rerun must not leave the old one).
ANALYSIS_NAME = "packing.h5"
#: The per-tick wall file of a driven run (``granopack.driven_frames``).
WALLS_NAME = "walls.dat"

#: The most MPI ranks of a run, and the longest wall-clock timeout (s).
MAX_RANKS = 256
MAX_TIMEOUT_S = 7 * 86400.0

#: Lines of the log carried by an error.
TAIL_LINES = 25


class EngineError(RuntimeError):
    """An engine run failed. The message ends with the tail of the engine's log.

    Attributes
    ----------
    engine : str
        The engine's name.
    run_dir : pathlib.Path or None
        The run folder.
    log_path : pathlib.Path or None
        The log that the tail comes from.
    log_tail : str
        Its last lines ('' when there is no log).
    returncode : int or None
        The exit code, None when the process was killed or never started.
    """

    def __init__(self, message: str, *, engine: str, run_dir=None, log_path=None, returncode=None) -> None:
        self.reason = message
        self.engine = engine
        self.run_dir = None if run_dir is None else Path(run_dir)
        self.log_path = None if log_path is None else Path(log_path)
        self.returncode = returncode
        self.log_tail = log_tail(self.log_path) if self.log_path else ""
        text = message
        if self.log_tail:
            text += f"\n--- last lines of {self.log_path} ---\n{self.log_tail}"
        super().__init__(text)


class EngineNotFoundError(EngineError):
    """The engine's binary (or mpirun) is not installed; the message names the Debian package."""


class EngineTimeoutError(EngineError):
    """The run exceeded its wall-clock timeout and its process group was killed."""


class EngineFailedError(EngineError):
    """The engine exited with an error code, printed an ERROR line, lost atoms or wrote no output."""


class RelaxationError(EngineError):
    """The relaxation ended without the largest overlap below the tolerance."""


@dataclass(frozen=True)
class RunResult:
    """A finished, successful engine run.

    Attributes
    ----------
    engine : str
    params : GrowthParameters
        As run: resolved for the engine (``damping`` filled in).
    run_dir : pathlib.Path
        The run folder (absolute).
    input_path, log_path, dump_path : pathlib.Path
        The rendered input, the engine's log and ``final.dump``.
    command : tuple of str
        The argument list that was run (in `run_dir`).
    returncode : int
    wall_s : float
        Wall-clock time of the engine process, in seconds.
    report : dict
        What the engine itself reported on its ``GRANOPACK`` lines (``growth``, ``relax``,
        ``done``, each a dict of numbers): its word, not a check.
    phi : float or None
        Global area fraction Σ π r² / box area (3D: volume fraction Σ (4/3) π r³ / box volume)
        from the radii and box in ``final.dump``
        (a driven run: the mean over its frames of Σ π r² / region area); None if the run was
        not verified.
    max_overlap_rs : float or None
        Largest overlap in ``final.dump`` by granopack's periodic KD-tree check, in units of
        r_S (a driven run: over all frames, walls included); None if the run was not verified.
    checked : object or None
        A driven run's :class:`granopack.driven_frames.DrivenCheck` (frames, escapes, force
        balance, wall displacement); None otherwise.
    protocol : str
        The name of the run's protocol in ``granopack.engines.PROTOCOLS`` (``ls``, ``driven``).
    """

    engine: str
    params: GrowthParameters
    run_dir: Path
    input_path: Path
    log_path: Path
    dump_path: Path
    command: tuple[str, ...]
    returncode: int
    wall_s: float
    report: dict = field(default_factory=dict)
    phi: float | None = None
    max_overlap_rs: float | None = None
    checked: object = None
    protocol: str = "ls"

    def packings(self):
        """The frames to analyse: the final packing (growth), or every frame of a driven run,
        each in the region of its walls (``granopack.driven_frames.frames``)."""
        if PROTOCOLS[self.protocol].check == "frames":
            from granopack.driven_frames import frames

            return list(frames(self.run_dir, self.params))
        return [self.packing()]

    def packing(self):
        """The final configuration read back from ``final.dump`` (a granopack.io.Packing)."""
        from granopack.io import read_lammps_dump

        # a final.dump cut short (a full disk) is an error here, never an empty result
        packing = next(read_lammps_dump(self.dump_path, radius_column="radius", truncated="error",
                                        length_unit=PROTOCOLS[self.protocol].length_unit(self.params)), None)
        if packing is None:
            raise EngineFailedError(f"{DUMP_NAME} holds no frame", engine=self.engine, run_dir=self.run_dir,
                                    log_path=self.log_path, returncode=self.returncode)
        return packing

    def stats(self, region=None):
        """The measured local statistics of the run's frames, pooled (a granopack.stats.PooledStats),
        of the particles inside `region` (a granopack.stats.Region); None: the protocol's own
        analysis region (growth: every cell; a driven run: the disks whose centres lie in the
        central 20 % of the region).

        Never refused as implausible (``allow_overlaps``): the runner has checked the packing
        itself (its largest overlap against the tolerance).
        """
        from granopack.stats import measure, parse_region, pool

        text = PROTOCOLS[self.protocol].region
        if region is None and text is not None:
            region = parse_region(text)
        return pool([measure(p, region=region, allow_overlaps=True) for p in self.packings()])


def find_binary(name: str, engine: str, package: str | None = None) -> str:
    """The absolute path of an engine binary, or an error naming the Debian package to install.

    Parameters
    ----------
    name : str
        A binary's name (``lmp``), or a path to an executable.
    engine : str
        For the error.
    package : str, optional
        The Debian package that installs it, for the error.
    """
    path = shutil.which(name)
    if path is None:
        hint = (f"install Debian's package: apt-get install -y {package}" if package
                else "give the path of an executable")
        raise EngineNotFoundError(f"{name!r} was not found on PATH; {hint}", engine=engine)
    return path


def prepare_run_dir(run_dir, engine: str, params, *, template_dir=None) -> tuple[Path, Path]:
    """Create the run folder, clear the outputs of an earlier run, write the input.

    Parameters
    ----------
    run_dir : path-like
        Created if missing (with its parents). If it exists it must be a folder; the files
        granopack writes there are replaced, anything else is left alone.
    engine : str
        A name in :data:`granopack.engines.ENGINES`.
    params : GrowthParameters or another protocol's parameters
        Resolved for `engine` before it is written to ``parameters.json``.
    template_dir : path-like, optional
        The user's template folder, searched first.

    Returns
    -------
    run_dir : pathlib.Path
        Absolute.
    input_path : pathlib.Path
        The rendered input inside it.
    """
    protocol = protocol_of(params)
    params = resolve(params, engine)
    text = render(params, engine, template_dir=template_dir)  # before touching the disk
    folder = Path(os.fspath(run_dir)).absolute()
    if folder.exists() and not folder.is_dir():
        raise InputError(f"run folder {str(folder)!r} exists and is not a directory")
    folder.mkdir(parents=True, exist_ok=True)
    for name in earlier_outputs(folder):
        (folder / name).unlink()
    input_path = folder / record_for(params, engine).input_name
    # atomic (a full disk leaves no half-written input) and never through a link to elsewhere
    atomic_text(input_path, text)
    parameters = json.dumps({"engine": engine, "protocol": protocol.name, **params.to_dict()}, indent=1,
                            sort_keys=True) + "\n"
    atomic_text(folder / PARAMETERS_NAME, parameters)
    return folder, input_path


def earlier_outputs(folder) -> list[str]:
    """The names of the files in `folder` that a run writes (``final.dump``, ``parameters.json``,
    ``packing.h5``, the trajectory, the walls' record, and every engine's log and screen output,
    so that a folder reused with another engine keeps no stale log): what :func:`prepare_run_dir`
    replaces. Empty for a missing folder."""
    logs = {name for record in ENGINES.values() for name in (record.output_name, record.log_name)}
    names = (DUMP_NAME, TRAJECTORY_NAME, PARAMETERS_NAME, ANALYSIS_NAME, WALLS_NAME, *sorted(logs))
    path = Path(os.fspath(folder))
    return [name for name in names if (path / name).is_symlink() or (path / name).is_file()]


def run_process(command: list[str], *, cwd: Path, log_path: Path, timeout: float, engine: str,
                env: dict | None = None) -> tuple[int, float]:
    """Run `command` in `cwd`, stdout and stderr into `log_path`, under a wall-clock timeout.

    The process gets its own session (process group); on timeout the whole group gets SIGTERM,
    then SIGKILL two seconds later, so mpirun's ranks and YADE's threads go too. It is also
    killed by the kernel if this process dies (`die_with_parent`), so no engine outlives it.

    Returns
    -------
    returncode : int
    wall_s : float

    Raises
    ------
    EngineTimeoutError
    """
    start = time.perf_counter()
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            command, cwd=cwd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
            env=env, start_new_session=True, preexec_fn=die_with_parent,
        )
        try:
            rc = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            _kill_group(proc)
            wall = time.perf_counter() - start
            raise EngineTimeoutError(
                f"{engine} exceeded the timeout of {timeout:g} s (killed after {wall:.1f} s)",
                engine=engine, run_dir=cwd, log_path=log_path,
            ) from None
        except BaseException:  # KeyboardInterrupt: leave no engine behind
            _kill_group(proc)
            raise
    return rc, time.perf_counter() - start


def _kill_group(proc: subprocess.Popen) -> None:
    for sig, wait in ((signal.SIGTERM, 2.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(timeout=wait)
            break
        except subprocess.TimeoutExpired:
            continue


def log_tail(path, lines: int = TAIL_LINES) -> str:
    """The last `lines` lines of a text file ('' if it does not exist)."""
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(0, size - 200 * lines))
            data = fh.read()
    except (FileNotFoundError, IsADirectoryError, TypeError):
        return ""
    text = data.decode("utf-8", errors="replace").splitlines()
    return "\n".join(text[-lines:])


_MARKER = re.compile(r"^GRANOPACK (\w+)((?: \w+=\S+)*)\s*$")


def read_markers(text: str) -> dict:
    """The ``GRANOPACK <stage> key=value ...`` lines of a log, as ``{stage: {key: number}}``."""
    out: dict = {}
    for line in text.splitlines():
        m = _MARKER.match(line.strip())
        if not m:
            continue
        values = {}
        for item in m.group(2).split():
            key, _, raw = item.partition("=")
            try:
                values[key] = int(raw)
            except ValueError:
                try:
                    values[key] = float(raw)
                except ValueError:
                    values[key] = raw
        out[m.group(1)] = values
    return out


def check_outcome(*, engine: str, params: GrowthParameters, run_dir: Path, log_path: Path, rc: int,
                  text: str, error_lines: list[str]) -> dict:
    """Turn an exit code and a log into a report, or the right error.

    Raises
    ------
    EngineFailedError
        Non-zero exit code, an error line, or no ``final.dump``/done line.
    RelaxationError
        The engine said the relaxation did not reach the tolerance.
    """
    markers = read_markers(text)
    common = dict(engine=engine, run_dir=run_dir, log_path=log_path, returncode=rc)
    if error_lines:
        raise EngineFailedError(f"{engine} failed: {error_lines[0].strip()}", **common)
    if rc != 0:
        raise EngineFailedError(f"{engine} exited with code {rc}", **common)
    relax = markers.get("relax")
    if relax is not None and relax.get("converged") != 1:
        raise RelaxationError(
            f"{engine}: the relaxation did not reach the overlap tolerance {params.tolerance:g} r_S in "
            f"{params.relax_steps} steps (largest overlap {relax.get('max_overlap_rs')} r_S); "
            "raise relax_steps or grow more slowly (more growth_steps)",
            **common,
        )
    if "done" not in markers or not (run_dir / DUMP_NAME).is_file():
        raise EngineFailedError(f"{engine} ended without writing {DUMP_NAME}", **common)
    return markers


def verify_packing(result: RunResult) -> RunResult:
    """granopack's own check of ``final.dump``, whatever the engine said.

    Reads the dump back (``granopack.io``), measures the global area (3D: volume) fraction from
    the dumped radii and box, and the largest overlap with a periodic KD-tree over the dumped
    centres (2D or 3D, as the run's ``dimension``).

    Returns
    -------
    RunResult
        `result` with ``phi`` and ``max_overlap_rs`` filled in.

    Raises
    ------
    RelaxationError
        When the largest overlap exceeds ``params.tolerance`` r_S.
    EngineFailedError
        When the dump does not hold the requested number of disks, or not in the run's dimension.
    """
    packing = result.packing()
    p = result.params
    common = dict(engine=result.engine, run_dir=result.run_dir, log_path=result.log_path, returncode=result.returncode)
    if packing.n_particles != p.n:
        raise EngineFailedError(f"{DUMP_NAME} holds {packing.n_particles} {p.noun}, expected {p.n}", **common)
    if packing.dim != p.dimension:
        raise EngineFailedError(f"{DUMP_NAME} holds a {packing.dim}D packing, expected {p.dimension}D", **common)
    phi = area_fraction(packing.radii, packing.box)
    overlap_rs = max_overlap(packing.positions, packing.radii, packing.box) / p.r_small
    if overlap_rs > p.tolerance:
        raise RelaxationError(
            f"{result.engine}: largest overlap in {DUMP_NAME} is {overlap_rs:.4g} r_S by granopack's own check, "
            f"above the tolerance {p.tolerance:g} r_S",
            **common,
        )
    return dataclasses.replace(result, phi=phi, max_overlap_rs=overlap_rs)


def verify_frames(result: RunResult) -> RunResult:
    """granopack's own check of a driven run (``granopack.driven_frames.check``): its frames
    and wall file read back, escapes and overlaps counted, the wall's force and position.

    Raises
    ------
    EngineFailedError
        When a disk left the region, a frame is missing, or the largest overlap exceeds
        ``driven_frames.MAX_OVERLAP_RS`` r_S (contacts too soft for the driving).
    """
    from granopack.driven_frames import MAX_OVERLAP_RS, check

    common = dict(engine=result.engine, run_dir=result.run_dir, log_path=result.log_path, returncode=result.returncode)
    try:
        checked = check(result.run_dir, result.params)
    except InputError as exc:
        raise EngineFailedError(f"{result.engine}: {exc}", **common) from None
    expected = result.params.frames
    if checked.n_frames != expected:
        raise EngineFailedError(f"{DUMP_NAME} holds {checked.n_frames} frames, expected {expected}", **common)
    if checked.escaped:
        raise EngineFailedError(f"{checked.escaped} disks left the region (granopack's own check of {DUMP_NAME})",
                                **common)
    if checked.max_overlap_rs > MAX_OVERLAP_RS:
        raise EngineFailedError(
            f"largest overlap {checked.max_overlap_rs:.3g} r_S in {DUMP_NAME} exceeds {MAX_OVERLAP_RS:g} r_S: the "
            "contacts are too soft for the driving (raise stiffness, lower the bumper speed)", **common)
    return dataclasses.replace(result, phi=checked.phi_global_mean, max_overlap_rs=checked.max_overlap_rs,
                               checked=checked)


#: The checks of a protocol's output (``Protocol.check``), by name.
VERIFIERS = {"packing": verify_packing, "frames": verify_frames}


def run(engine: str, params: GrowthParameters, run_dir, *, np: int = 1, timeout: float = DEFAULT_TIMEOUT_S,
        template_dir=None, verify: bool = True, command=None, **binaries: str) -> RunResult:
    """Render `engine`'s input into `run_dir`, run it there, check what it wrote.

    Parameters
    ----------
    engine : str
        A name in :data:`granopack.engines.ENGINES`.
    params : GrowthParameters or another protocol's parameters (``DrivenParameters``)
    run_dir : path-like
        The run folder, created if missing; the only place written (the input, the engine's
        output and log, ``final.dump``, ``parameters.json``, ``traj.dump`` if asked for, a
        driven run's ``walls.dat``).
    np : int
        MPI ranks, 1 ... 256 (default 1, the reproducible choice); more only for an engine
        whose record ``supports_mpi``.
    timeout : float
        Wall-clock limit in seconds, in (0, 604800] (default 3600); the process group is killed
        when it is reached.
    template_dir : path-like, optional
        The user's template folder, searched before granopack's.
    verify : bool
        Read ``final.dump`` back and check Φ and the largest overlap with granopack's own
        KD-tree (default True); the protocol's check (``Protocol.check``, :data:`VERIFIERS`).
    command : str or sequence of str, optional
        The words that start the engine, instead of the record's launcher (``"mpirun -np 4
        lmp_mpi"``, ``"srun lmp"``, ``["env", "yade"]``): checked by
        :func:`granopack.engines.engine_command` (a string is split into words, never given to a
        shell); the first word is looked up on PATH; the engine's own arguments follow. Not
        together with ``np > 1`` (the command says how many ranks).
    **binaries : str
        Names or paths replacing the record's binaries (``lmp=``, ``mpirun=``, ``yade=``).

    Returns
    -------
    RunResult

    Raises
    ------
    InputError
        Bad arguments (before anything runs or is written).
    EngineNotFoundError, EngineTimeoutError, EngineFailedError, RelaxationError
        Subclasses of ``EngineError``, whose message ends with the tail of the log.
    """
    record = record_for(params, engine)
    np = _checks.integer(np, "np", 1, MAX_RANKS)
    if np != 1 and not record.supports_mpi:
        raise InputError(f"np = {np!r}: {record.serial_reason}", key="np")
    timeout = _checks.number(timeout, "timeout", 0.0, MAX_TIMEOUT_S, lo_open=True)
    params = resolve(params, record.name)
    # a missing binary: nothing written yet
    command = _launcher(record, np, command, binaries) + record.arguments(record)
    folder, input_path = prepare_run_dir(run_dir, record.name, params, template_dir=template_dir)
    output = folder / record.output_name
    scratch = None if record.scratch_name is None else folder / record.scratch_name
    if scratch is not None:
        shutil.rmtree(scratch, ignore_errors=True)
        scratch.mkdir()
    env = record.environment(dict(os.environ), scratch) | {"OMP_NUM_THREADS": "1"}
    try:
        rc, wall = run_process(command, cwd=folder, log_path=output, timeout=timeout, engine=record.name, env=env)
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
    text = output.read_text(encoding="utf-8", errors="replace")
    report = check_outcome(engine=record.name, params=params, run_dir=folder, log_path=output, rc=rc, text=text,
                           error_lines=record.failure.findall(text))
    protocol = protocol_of(params)
    result = RunResult(record.name, params, folder, input_path, folder / record.log_name, folder / DUMP_NAME,
                       tuple(command), rc, wall, report, protocol=protocol.name)
    return VERIFIERS[protocol.check](result) if verify else result


def _launcher(record: Engine, np: int, command, binaries: dict) -> list[str]:
    """The words that start `record`'s engine: the user's command (first word resolved on PATH) or the record's."""
    if command is None:
        return record.launcher(np, _finder(record, binaries))
    words = engine_command(command)
    if np != 1:
        raise InputError(f"np = {np} and an engine command: give the ranks in the command "
                         f"(e.g. 'mpirun -np {np} lmp'), not both", key="np")
    return [find_binary(words[0], record.name), *words[1:]]


def _finder(record: Engine, replacements: dict):
    """`find(binary)` for `record.command`: the absolute path of the binary or of its replacement."""
    chosen = {_checks.choice(k, "binary", record.binaries): _checks.string(v, k) for k, v in replacements.items()}
    return lambda name: find_binary(chosen.get(name, name), record.name, record.binaries[name])
