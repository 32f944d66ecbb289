"""The one table of input formats: what `read_packings` dispatches on and `granopack analyze` offers.

A format is one module with a reader and a `Format` record, registered once (the built-in
ones in ``granopack/io/__init__.py``)::

    register(Format(name="xyz", description="XYZ files", read=read_xyz,
                    sniff=lambda line: line.startswith(b"XYZ")))

The reader is called as ``read(path, frames=..., length_unit=..., **options)`` with the
format's own `options`; `sniff` sees the first lines of a file (stripped, blank lines
skipped, up to the first that is not a ``#`` comment) and claims the file or not. Formats are
asked in registration order, a `fallback` one (the plain table) last.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable, Iterator

from .._checks import Alphabet, choice, token
from ..errors import InputError
from .frames import FrameSelection, frames_text, parse_frames
from .packing import EXCLUDED, Packing, check_types, parse_types, select_frames
from .text import Lines, parse_dim

__all__ = ["DIM", "Format", "Option", "register", "formats", "format_names", "options", "options_json", "detect_format",
           "read_packings", "count_frames"]

_NAME = Alphabet("lowercase letters, digits and -", r"a-z0-9\-", "a-z", 32)


@dataclass(frozen=True)
class Option:
    """One reader option: a keyword of `read_packings` and (if `flag`) an option of ``granopack analyze``.

    Attributes
    ----------
    name : str
        The keyword (``radius_map``); the command-line flag is ``--radius-map``.
    default : object
        The value meaning "not given" (a format that does not accept the option refuses any
        other value, unless `ignored_elsewhere`). A bool default (False) makes the flag a
        switch that takes no value.
    help : str
        Command-line help.
    metavar : str, optional
    parse : callable, optional
        Command-line text -> value, raising InputError (None: the text itself).
    choices : tuple of str, optional
        The accepted values (the reader checks them with `_checks.choice`).
    group : str, optional
        Options of one group exclude each other, and are named together in messages.
    flag : bool
        Offered by ``granopack analyze``.
    ignored_elsewhere : bool
        Formats that do not accept it ignore it instead of refusing it.
    to_json : callable, optional
        Value -> what ``granopack analyze -o`` records in the HDF5 ``parameters`` (None: as is).
    """

    name: str
    default: Any
    help: str
    metavar: str | None = None
    parse: Callable[[str], Any] | None = None
    choices: tuple[str, ...] | None = None
    group: str | None = None
    flag: bool = True
    ignored_elsewhere: bool = False
    to_json: Callable[[Any], Any] | None = None

    @property
    def cli_flag(self) -> str:
        """``--radius-map`` for ``radius_map``."""
        return "--" + self.name.replace("_", "-")


@dataclass(frozen=True)
class Format:
    """One input format.

    Attributes
    ----------
    name : str
        ``--format`` value and `Provenance.format` (lowercase letters, digits, ``-``).
    description : str
        Plural noun phrase for messages: ``"LAMMPS dumps"``.
    read : callable
        ``read(path, *, frames, length_unit, **options) -> Iterator[Packing]``.
    sniff : callable
        ``sniff(line: bytes) -> bool``: this line (stripped, not blank) makes the file this format.
    options : tuple of Option
        The options beyond `frames` and `length_unit` it accepts.
    fallback : bool
        Asked last (claims what no other format claims).
    magic : bytes
        The first bytes of every file of a binary format: such a file is claimed by them (its
        lines are not read, and `sniff` is not asked).
    """

    name: str
    description: str
    read: Callable[..., Iterator[Packing]]
    sniff: Callable[[bytes], bool]
    options: tuple[Option, ...] = ()
    fallback: bool = False
    magic: bytes = b""


#: The options every format accepts.
COMMON = (
    Option("frames", slice(None), "frames of each file to analyse, 0-based, negative from the end (--frames -5: the "
           "last five; default: all)", metavar="START:STOP:STEP", parse=parse_frames,
           to_json=frames_text),
    Option("length_unit", None, "length unit of the inputs, recorded in the output (LAMMPS dumps with "
           "'ITEM: UNITS' say it themselves)", metavar="UNIT"),
    Option("types", None, "count only the particles of these types (LAMMPS atom type, YADE matId, a table's "
           "type column), e.g. 1,2; the others are --excluded", metavar="TYPE,...", parse=parse_types,
           group="types", to_json=lambda t: None if t is None else list(t)),
    Option("exclude_types", None, "count every particle but those of these types (walls, frozen particles), "
           "e.g. 3", metavar="TYPE,...", parse=parse_types, group="types",
           to_json=lambda t: None if t is None else list(t)),
    Option("excluded", "boundaries", "what happens to the particles --types/--exclude-types leave out: kept "
           "in the tessellation as boundaries, not counted (default: walls bound their neighbours' cells as in the "
           "run), or removed before it", choices=EXCLUDED),
)

#: The dimension option, listed by each format that can hold 2D or 3D packings.
DIM = Option("dim", None, "dimension of the packings, 2 or 3 (default: from the data: 3D when the particles' z "
             "values spread, 2D when there is no z or one z for all; 3 reads even one plane in 3D)",
             metavar="2|3", parse=parse_dim)

_FORMATS: dict[str, Format] = {}


def register(fmt: Format) -> Format:
    """Add a format (its name must be new; an option it shares with another format must be declared identically)."""
    if not isinstance(fmt, Format):
        raise InputError(f"register() takes a granopack.io.Format, got {type(fmt).__name__}")
    name = token(fmt.name, "format name", _NAME)
    if name == "auto" or name in _FORMATS:
        raise InputError(f"format name {name!r} is taken; expected a new name")
    known = {o.name: o for o in options()}
    for opt in fmt.options:
        if opt.name in known and known[opt.name] != opt:
            raise InputError(f"format {name!r}: option {opt.name!r} differs from the one already declared")
    _FORMATS[name] = fmt
    return fmt


def formats() -> tuple[Format, ...]:
    """The registered formats in sniffing order (fallback formats last)."""
    return tuple(sorted(_FORMATS.values(), key=lambda f: f.fallback))


def format_names() -> tuple[str, ...]:
    """``'auto'`` then the registered format names: the values of ``format`` / ``--format``."""
    return ("auto", *(f.name for f in formats()))


def options() -> tuple[Option, ...]:
    """Every reader option: the common ones, then each format's, once each."""
    out = {o.name: o for o in COMMON}
    for f in formats():
        for o in f.options:
            out.setdefault(o.name, o)
    return tuple(out.values())


def options_json(values: dict[str, Any]) -> dict[str, Any]:
    """Reader option values as ``granopack analyze -o`` records them in the HDF5 ``parameters``."""
    declared = {o.name: o for o in options()}
    return {k: v if declared[k].to_json is None else declared[k].to_json(v) for k, v in values.items()}


def detect_format(path) -> str:
    """The name of the format that claims the file from its first bytes or lines (see the module docstring)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(64)
    except OSError:
        head = b""  # Lines says why
    for f in formats():
        if f.magic and head.startswith(f.magic):
            return f.name
    with Lines(path) as lines:
        while True:
            text = lines.readline()
            if not text:
                names = ", ".join(f.description for f in formats())
                raise InputError(f"{lines.name} has no data; expected one of: {names}")
            text = text.strip()
            if not text:
                continue
            for f in formats():
                if f.sniff(text):
                    return f.name
            if not text.startswith(b"#"):
                raise InputError(f"{lines.name}: no format recognises the line {text[:60].decode('ascii', 'replace')!r}")


def read_packings(path, *, format: str = "auto", frames: slice | int = slice(None), length_unit: str | None = None,
                  **kwargs: Any) -> Iterator[Packing]:
    """Read any registered format frame by frame.

    Parameters
    ----------
    path : str or path-like
    format : str
        A registered format name, or ``'auto'``: the format whose `sniff` claims the file.
    frames : slice or int
        Which frames to read, 0-based, negative from the end (a one-frame format has frame 0).
    length_unit : str, optional
        The length unit, if the file does not say.
    **kwargs
        The format's own options (:func:`options`; e.g. for LAMMPS dumps ``radius_column``,
        ``radius_map``, ``truncated``, ``backend``, see :func:`read_lammps_dump`). An option
        the format does not accept is refused unless it has its default value. ``types`` /
        ``exclude_types`` (and ``excluded``) select the counted particles of every format:
        :func:`granopack.io.packing.select_types`.

    Yields
    ------
    Packing
    """
    choice(format, "format", format_names())
    selection = _selection(kwargs)
    declared = {o.name: o for o in options()}
    unknown = sorted(set(kwargs) - set(declared))
    if unknown:
        raise InputError(f"unknown reader option {unknown[0]!r}; the readers accept {', '.join(declared)}")
    FrameSelection(frames)  # checked before the file is opened
    fmt = _FORMATS[detect_format(path) if format == "auto" else format]
    accepted = {o.name for o in fmt.options}
    mine = {}
    for name, value in kwargs.items():
        if name in accepted:
            mine[name] = value
            continue
        opt = declared[name]
        if value is opt.default or value == opt.default or opt.ignored_elsewhere:
            continue
        group = [o.name for o in declared.values() if opt.group is not None and o.group == opt.group]
        where = " or ".join(f.description for f in formats() if any(o.name in (group or [name]) for o in f.options))
        said = "/".join(group) + " apply" if len(group) > 1 else f"{name}={value!r} applies"
        raise InputError(f"{os.fspath(path)} is a {fmt.name} file: {said} to {where} only", key=name)
    packings = fmt.read(path, frames=frames, length_unit=length_unit, **mine)
    if selection is None:
        return packings
    return select_frames(packings, **selection)


def _selection(kwargs: dict) -> dict | None:
    """Pop and check the type selection options (None: every particle counted)."""
    types = check_types(kwargs.pop("types", None), "types")
    exclude = check_types(kwargs.pop("exclude_types", None), "exclude_types")
    excluded = choice(kwargs.pop("excluded", "boundaries"), "excluded", EXCLUDED)
    if types is not None and exclude is not None:
        raise InputError("give either types or exclude_types, not both", key="types")
    if types is None and exclude is None:
        if excluded != "boundaries":
            raise InputError(f"excluded={excluded!r} (--excluded) goes with types or exclude_types (--types, "
                             "--exclude-types)", key="excluded")
        return None
    return {"types": types, "exclude_types": exclude, "excluded": excluded}


def count_frames(path, *, format: str = "auto", **kwargs: Any) -> int:
    """The number of complete frames of a file (as :func:`read_packings` reads it, same options).

    One pass counts the frames without parsing them, then the last one is read (any format
    that reads negative selections counts this way).
    """
    kwargs.pop("frames", None)
    last = list(read_packings(path, format=format, frames=-1, **kwargs))
    return 0 if not last else (last[0].source.frame or 0) + 1
