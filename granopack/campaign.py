"""Campaign files: a TOML sweep of packing runs, validated before anything runs, and its plan.

A campaign is the product of the lists in ``[sweep]`` (or the union of the products of several
``[[sweep]]`` tables) times ``replicas``; each product element
is a *point* with fully resolved engine parameters, a seed derived deterministically from the
campaign seed, and a key (a hash of everything that determines its result) under which it is
stored, so that rerunning a campaign skips what is done.
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import re
import tomllib
from pathlib import Path
from typing import Any, Callable

from .engines import PROTOCOLS
from .parameters import MAX_SEED, GrowthParameters
from . import _checks
from .errors import InputError
from .families import measured_families
from .granocentric import CONSTRUCTIONS, REDISTRIBUTIONS
from .scheduling import LOCAL, BatchSettings, executor_kinds

NAME = re.compile(r"[A-Za-z0-9_-]{1,64}")
MAX_POINTS = 10_000
#: Engine parameters a campaign may set (growth; another protocol: its parameters' fields); the
#: seed is derived per point, never given.
ENGINE_FIELDS = tuple(f for f in GrowthParameters.field_names() if f != "seed")


def engine_fields(protocol: str) -> tuple[str, ...]:
    """The ``[engine]``/``[sweep]`` keys of `protocol`'s parameters (the seed aside)."""
    return tuple(f for f in PROTOCOLS[protocol].parameters.field_names() if f != "seed")


def _required_fields(protocol: str) -> tuple[str, ...]:
    """The fields a campaign must give (those without a default)."""
    return tuple(f.name for f in dataclasses.fields(PROTOCOLS[protocol].parameters)
                 if f.default is dataclasses.MISSING)


@dataclasses.dataclass(frozen=True)
class Point:
    """One run of a campaign.

    Attributes
    ----------
    index : int
        Position in the plan (0-based), the order of `Campaign.points`.
    key : str
        16 hex digits: a hash of the engine, its parameters (seed included), the analysis and
        model settings. A stored result with this key is this point's result.
    engine : str
        ``"lammps"`` or ``"yade"``.
    params : GrowthParameters or DrivenParameters
        Everything the engine run needs (of the campaign's ``engine.protocol``).
    replica : int
        Replica number, 0 ... replicas − 1.
    swept : dict
        The values this point takes from ``[sweep]`` (name -> value).
    """

    index: int
    key: str
    engine: str
    params: Any
    replica: int
    swept: dict


@dataclasses.dataclass(frozen=True)
class Campaign:
    """A validated campaign file. Build it with :func:`load`."""

    path: Path
    name: str
    seed: int
    replicas: int
    output: Path
    engine: str
    engine_params: dict
    timeout: float
    template_dir: Path | None
    sweep: list
    analysis: dict
    model: dict
    executor: dict
    protocol: str = "ls"

    @property
    def points(self) -> list[Point]:
        """Every point of the campaign, in plan order: each ``[[sweep]]`` table in turn, the
        product of its lists (keys sorted), each value combination `replicas` times."""
        out = []
        for table in self.sweep:
            names = sorted(table)
            for combo in itertools.product(*(table[k] for k in names)):
                swept = dict(zip(names, combo))
                for replica in range(self.replicas):
                    base = {**self.engine_params, **swept}
                    seed = derive_seed(self.seed, self.engine, base, replica)
                    params = PROTOCOLS[self.protocol].parameters(**base, seed=seed)
                    key = point_key(self.engine, params, self.analysis, self.model)
                    out.append(Point(len(out), key, self.engine, params, replica, swept))
        return out


def derive_seed(campaign_seed: int, engine: str, params: dict, replica: int) -> int:
    """A seed in [1, MAX_SEED] from the campaign seed, the point's parameters and its replica."""
    text = json.dumps([campaign_seed, engine, params, replica], sort_keys=True, default=list)
    return int(hashlib.sha256(text.encode()).hexdigest(), 16) % MAX_SEED + 1


def point_key(engine: str, params, analysis: dict, model: dict) -> str:
    """16 hex digits identifying everything that determines a point's stored result."""
    text = json.dumps([engine, params.to_dict(), analysis, model], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load(path: str | os.PathLike, *, output: Path | None = None) -> Campaign:
    """Read and validate a campaign file.

    `output` overrides ``campaign.output`` (used for the copy kept in a campaign folder).

    Raises
    ------
    InputError
        For an unreadable or malformed file, an unknown key, or a value of the wrong type or
        out of range; the message names the key path (e.g. ``sweep.phi[2]``) and what was
        expected.
    """
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such campaign file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the campaign file ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:  # tomllib recurses once per nested array or inline table
        raise InputError(f"{path}: not valid TOML: values nested too deeply") from None
    try:
        campaign = _campaign(path, doc, check_output=output is None)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    return campaign if output is None else dataclasses.replace(campaign, output=Path(output))


def _campaign(path: Path, doc: dict, *, check_output: bool = True) -> Campaign:
    _keys(doc, "", {"campaign", "engine", "sweep", "analysis", "model", "executor"}, required={"campaign", "engine"})
    top = _table(doc, "campaign")
    _keys(top, "campaign", {"name", "seed", "replicas", "output", "description"}, required={"name", "seed"})
    name = _checks.string(_value(top, "campaign.name"), "campaign.name")
    if not NAME.fullmatch(name):
        raise InputError(f"campaign.name must match [A-Za-z0-9_-]{{1,64}}, got {name!r}")
    seed = _checks.integer(_value(top, "campaign.seed"), "campaign.seed", 0, 2**63 - 1)
    replicas = _checks.integer(_value(top, "campaign.replicas", 1), "campaign.replicas", 1, 1000)
    if "description" in top:
        _checks.string(top["description"], "campaign.description")
    output = Path(_checks.string(_value(top, "campaign.output", f"results/{name}"), "campaign.output"))
    if "\x00" in str(output):
        raise InputError("campaign.output must be a path without NUL characters")
    if check_output and (output.is_absolute() or ".." in output.parts):
        # a campaign file names a folder next to itself, never a place elsewhere on the machine
        # (it may come from someone else); put the file where the results should go instead
        raise InputError(f"campaign.output must be a relative path inside the campaign file's folder "
                         f"(not absolute, no '..'), got {str(output)!r}")
    output = output if output.is_absolute() else (path.resolve().parent / output)

    eng = _table(doc, "engine")
    protocol = _checks.choice(_value(eng, "engine.protocol", "ls"), "engine.protocol", PROTOCOLS)
    fields = engine_fields(protocol)
    _keys(eng, "engine", {"name", "protocol", "timeout", "template_dir", *fields}, required={"name"})
    engine = _checks.choice(_value(eng, "engine.name"), "engine.name", PROTOCOLS[protocol].engines())
    timeout = _checks.number(_value(eng, "engine.timeout", 3600.0), "engine.timeout", 1.0, 7 * 24 * 3600.0)
    template_dir = None
    if "template_dir" in eng:
        template_dir = path.resolve().parent / _checks.string(eng["template_dir"], "engine.template_dir")
        if not template_dir.is_dir():
            raise InputError(f"engine.template_dir: {template_dir} is not a folder")
    engine_params = {k: v for k, v in eng.items() if k not in ("name", "protocol", "timeout", "template_dir")}

    raw = doc.get("sweep", [{}])
    tables = raw if isinstance(raw, list) else [raw]
    if not tables or not all(isinstance(t, dict) for t in tables):
        raise InputError("[sweep] must be a table, or [[sweep]] tables (the campaign is the union of their products)")
    sweep = []
    for number, table in enumerate(tables):
        where = "sweep" if not isinstance(raw, list) else f"sweep[{number}]"
        _keys(table, where, set(fields))
        for k, values in table.items():
            if not isinstance(values, list) or not values:
                raise InputError(f"{where}.{k} must be a non-empty list of values, got {values!r}")
            if len(values) > MAX_POINTS:
                raise InputError(f"{where}.{k} has {len(values)} values; at most {MAX_POINTS}")
            if k in eng:
                raise InputError(f"{k} is set in both [engine] and [{where}]; give it in one place")
        required = _required_fields(protocol)
        if any(f not in eng and f not in table for f in required):
            raise InputError(" and ".join(f"engine.{f}" for f in required) + " (or "
                             + " / ".join(f"{where}.{f}" for f in required) + ") are required")
        firsts = {kk: vv[0] for kk, vv in table.items()}
        check = PROTOCOLS[protocol].parameters
        _engine_params(check, {**engine_params, **firsts},
                       lambda field: f"{where}.{field}[0]" if field in table else f"engine.{field}")
        for k, values in table.items():  # every value must make valid parameters on its own
            for i, value in enumerate(values):
                _engine_params(check, {**engine_params, **firsts, k: value}, lambda field: f"{where}.{k}[{i}]")
        sweep.append(table)
    total = replicas * sum(math.prod(len(v) for v in t.values()) for t in sweep)
    if total > MAX_POINTS:
        raise InputError(f"the campaign has {total} points; at most {MAX_POINTS} (split it, or sweep fewer values)")

    ana = _table(doc, "analysis", default={})
    _keys(ana, "analysis", {"phi_bins", "gap_bins"})
    analysis = {k: _checks.integer(_value(ana, f"analysis.{k}", 60), f"analysis.{k}", 5, 1000)
                for k in ("phi_bins", "gap_bins")}

    mod = _table(doc, "model", default={})
    _keys(mod, "model", {"gaps", "samples", "redistribute", "construction"})
    families = measured_families()
    gaps = mod.get("gaps", list(families))
    if not isinstance(gaps, list) or not all(isinstance(g, str) for g in gaps) or len(set(gaps)) != len(gaps):
        raise InputError(f"model.gaps must be a list of distinct names from {', '.join(families)}, got {gaps!r}")
    for i, g in enumerate(gaps):
        _checks.choice(g, f"model.gaps[{i}]", families)
    model = {
        "gaps": gaps,
        "samples": _checks.integer(_value(mod, "model.samples", 10_000), "model.samples", 100, 10**8),
        "redistribute": _checks.choice(_value(mod, "model.redistribute", "paper"), "model.redistribute",
                                       REDISTRIBUTIONS),
        "construction": _checks.choice(_value(mod, "model.construction", "half"), "model.construction",
                                       CONSTRUCTIONS),
    }

    executor = dict(_table(doc, "executor", default={}))
    kind = _checks.choice(_value(executor, "executor.kind", LOCAL), "executor.kind", executor_kinds())
    jobs = None if "jobs" not in executor else _checks.integer(executor["jobs"], "executor.jobs", 1, 1024)
    if kind == LOCAL:
        _keys(executor, "executor", {"kind", "jobs"})
        executor = {"kind": LOCAL, "jobs": jobs}
    else:
        executor = {"kind": kind, "jobs": jobs,
                    "batch": BatchSettings.from_table(executor, base_dir=path.resolve().parent, extra_keys=("jobs",))}
    return Campaign(path, name, seed, replicas, output, engine, engine_params, timeout, template_dir, sweep,
                    analysis, model, executor, protocol)


def _engine_params(kind: type, params: dict, where: Callable[[str], str]):
    """`kind` (the protocol's parameters) from `params`, or its InputError prefixed with
    where(field), the field the error names (`InputError.field`)."""
    try:
        return kind(**params, seed=1)
    except InputError as exc:
        raise exc.at(where(exc.field)) from None


def _keys(table: dict, where: str, allowed: set, required: set = frozenset()) -> None:
    for k in table:
        if k not in allowed:
            place = f"[{where}]" if where else "the top level"
            raise InputError(f"unknown key {(where + '.' if where else '') + k!r} in {place}; expected one of {', '.join(sorted(allowed))}")
    for k in sorted(required):
        if k not in table:
            raise InputError(f"missing key {(where + '.' if where else '') + k}")


def _table(doc: dict, name: str, default: Any = None) -> dict:
    if name not in doc:
        return default
    value = doc[name]
    if not isinstance(value, dict):
        raise InputError(f"[{name}] must be a table, got {type(value).__name__}")
    return value


_REQUIRED = object()


def _value(table: dict, where: str, default: Any = _REQUIRED) -> Any:
    """``table[key]`` for the last part of the TOML path `where`, else `default` (if given)."""
    key = where.rsplit(".", 1)[-1]
    if key in table:
        return table[key]
    if default is _REQUIRED:
        raise InputError(f"missing key {where}", key=where)
    return default
