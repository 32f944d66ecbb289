"""The per-frame view of a pooled analysis: the series of φ̄, σ², Φ, checks on what was pooled,
and the per-particle columns that ``granopack analyze --export`` writes.

Pooling (:func:`granopack.stats.pool`) treats every frame as a sample of one ensemble. Two
checks say when that is doubtful, from the per-frame numbers alone:

- a *perfect lattice* pooled with frames that are not (an initial configuration left in the
  dump): every φ_i of the frame equal to within 1e-9 relative;
- a frame whose φ̄ is *far from the others'*: with three or more frames, farther from the
  median of the frames' φ̄ than both :data:`FAR_MIN` and :data:`FAR_SE` standard errors of a
  frame's φ̄ (the median over the frames of σ_k / √K_k, σ_k the spread of the K_k φ_i of frame
  k). Frames of one stationary ensemble differ in φ̄ by about one standard error, so this fires
  on frames of different packings (a compression dumped along the way, a lattice), not on
  the frames of one packing moving.

Neither changes what is pooled: they are warnings for the user, who selects frames with
``--frames``.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from .errors import InputError
from .io import Packing
from .stats import FrameStats, PooledStats, StreamedStats

__all__ = ["frame_rows", "pooling_warnings", "export_columns", "export_frames", "EXPORT_COLUMNS",
           "LATTICE_RTOL", "FAR_SE", "FAR_MIN"]

#: A frame is a perfect lattice when its φ_i spread (max − min) is below this times their mean.
LATTICE_RTOL = 1e-9

#: A far frame's φ̄ is more than this many standard errors of a frame's φ̄ from the median ...
FAR_SE = 10.0
#: ... and more than this (φ̄ of the packings of the paper span 0.80 to 0.85).
FAR_MIN = 0.02

#: The columns ``--export`` adds to each particle's line, in order, by dimension: in 3D the cell
#: volume and the local Steinhardt q6_i take the places of the cell area and |ψ6_i|.
EXPORT_COLUMNS = {2: ("phi", "cell_area", "n_neighbours", "psi6"), 3: ("phi", "cell_volume", "n_neighbours", "q6")}


def frame_rows(pooled: PooledStats | StreamedStats) -> list[dict]:
    """One row per pooled frame, in analysis order (``granopack analyze --per-frame``).

    Returns
    -------
    list of dict
        ``file`` (the input file the frame was read from, None if the source has none),
        ``frame`` (0-based index of the frame in its file, None if the source has none),
        ``timestep`` (the engine step, None if none), ``phi_mean`` φ̄ and ``phi_var`` σ² of the
        frame's counted φ_i, ``phi_global`` Φ = Σ π r² / box area of all its disks (in 3D
        Σ (4/3) π r³ / box volume of its spheres),
        ``n_particles`` its counted particles. NaN where there is nothing to average.
    """
    rows = []
    for k, info in enumerate(pooled.frames):
        phi, mean, var = pooled.frame_phi(k)
        rows.append({"file": info.source.file, "frame": info.source.frame, "timestep": info.timestep,
                     "phi_mean": mean, "phi_var": var, "phi_global": info.phi_global,
                     "n_particles": int(phi.size)})
    return rows


def _label(info) -> str:
    src = info.source
    where = f"frame {src.frame}" if src.frame is not None else "a frame"
    if info.timestep is not None:
        where += f" (timestep {info.timestep})"
    return where + (f" of {src.file}" if src.file else "")


def _is_lattice(phi: np.ndarray) -> bool:
    return phi.size >= 2 and float(np.ptp(phi)) <= LATTICE_RTOL * float(np.mean(phi))


def pooling_warnings(pooled: PooledStats | StreamedStats) -> list[str]:
    """Lines telling that some pooled frames look like other packings (see the module doc).

    Returns
    -------
    list of str
        At most two lines (one for lattices, one for far frames), empty when pooling looks sound.
    """
    n = pooled.n_frames
    if n < 2:
        return []
    lattice, means, errors = [], [], []
    for k in range(n):  # one frame's phi_i at a time
        phi, mean, var = pooled.frame_phi(k)
        lattice.append(_is_lattice(phi))
        means.append(mean)
        if phi.size >= 2:
            errors.append(math.sqrt(var / phi.size))
    means = np.array(means)
    out = []
    if any(lattice) and not all(lattice):
        hit = [k for k in range(n) if lattice[k]]
        shown = "; ".join(f"{_label(pooled.frames[k])}, every phi_i = {means[k]:.4g}" for k in hit[:3])
        more = f" and {len(hit) - 3} more" if len(hit) > 3 else ""
        out.append(f"{len(hit)} of {n} pooled frames {'is a' if len(hit) == 1 else 'are'} perfect "
                   f"lattice{'' if len(hit) == 1 else 's'} ({shown}{more}), pooled with frames that are not; if "
                   "it is the initial configuration, leave it out with --frames (see --per-frame)")
    if n >= 3 and errors and np.all(np.isfinite(means)):
        limit = max(FAR_SE * float(np.median(errors)), FAR_MIN)
        centre = float(np.median(means))
        far = [k for k in range(n) if not lattice[k] and abs(means[k] - centre) > limit]
        if far:
            shown = "; ".join(f"{_label(pooled.frames[k])}: phi_mean {means[k]:.4g}" for k in far[:3])
            more = f" and {len(far) - 3} more" if len(far) > 3 else ""
            out.append(f"{len(far)} of {n} pooled frames have a phi_mean far from the others' (more than "
                       f"{limit:.2g} from their median {centre:.4g}: {shown}{more}); pooled frames should be one "
                       "ensemble: see --per-frame, select frames with --frames")
    return out


def export_columns(packing: Packing, stats: FrameStats) -> dict[str, np.ndarray]:
    """The :data:`EXPORT_COLUMNS` (of its dimension) of every particle of `packing`, from its measured `stats`.

    Parameters
    ----------
    packing : Packing
        The frame as read (N particles, ids ascending).
    stats : FrameStats
        Its measurement (K counted particles).

    Returns
    -------
    dict of str to (N,) float64
        2D: ``phi`` φ_i = π r_i² / V_i, ``cell_area`` V_i (length unit squared), ``n_neighbours``
        n_i, ``psi6`` |ψ6_i| (the modulus of the hexatic order); 3D: ``phi`` φ_i = (4/3) π r_i³ /
        V_i, ``cell_volume`` V_i (length unit cubed), ``n_neighbours``, ``q6`` q6_i. NaN for a
        particle that was not counted (an empty cell, or outside ``--region``).
    """
    rows = np.searchsorted(packing.ids, stats.ids)
    if stats.ids.size and (rows.max() >= packing.n_particles or np.any(packing.ids[rows] != stats.ids)):
        raise InputError(f"{packing.source.where()}the frame read again for the export holds other particles "
                         "than the frame analysed (did the file change during the analysis?)")
    out = {}
    order = np.abs(stats.psi6) if stats.dim == 2 else stats.q6_i
    for name, values in zip(EXPORT_COLUMNS[stats.dim], (stats.phi, stats.cell_volumes, stats.neighbours, order)):
        col = np.full(packing.n_particles, np.nan)
        col[rows] = values
        out[name] = col
    return out


def export_frames(packings, pooled: PooledStats | StreamedStats):
    """Pair the packings read again with the pooled frames: ``(packing, columns)`` each, the
    columns being the packing's own other columns (``Packing.extra``) then :func:`export_columns`.

    Parameters
    ----------
    packings : iterable of Packing
        The same files and frames as analysed, in the same order (read with
        ``keep_columns=True`` to carry the input's other columns along).
    pooled : PooledStats or StreamedStats

    Yields
    ------
    (Packing, dict)

    Warns
    -----
    UserWarning
        When an input column has the name of one of :data:`EXPORT_COLUMNS` (of the frame's dimension): granopack's value
        is written, the input's left out.

    Raises
    ------
    InputError
        If a packing is not the frame analysed at its place (the input changed in between).
    """
    k = -1
    for k, packing in enumerate(packings):
        if k >= pooled.n_frames:
            return
        info = pooled.frames[k]
        if (packing.source.file, packing.source.frame, packing.n_particles) != (
                info.source.file, info.source.frame, info.n_atoms):
            raise InputError(f"{packing.source.where()}read again for the export, this is not the frame analysed "
                             f"at its place ({_label(info)}, {info.n_atoms} particles); did the input change?")
        names = EXPORT_COLUMNS[info.box.dim]
        clash = [c for c in packing.extra if c in names]
        if clash:
            warnings.warn(f"{packing.source.file}: the input's column{'s' if len(clash) > 1 else ''} "
                          f"{', '.join(clash)} {'are' if len(clash) > 1 else 'is'} left out of the export, which "
                          "writes granopack's own", stacklevel=2)
        own = {c: v for c, v in packing.extra.items() if c not in names}
        yield packing, {**own, **export_columns(packing, pooled.frame(k))}
    if k + 1 < pooled.n_frames:
        raise InputError(f"read again for the export, the inputs hold {k + 1} of the {pooled.n_frames} frames "
                         "analysed; did they change during the analysis?")
