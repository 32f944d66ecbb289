"""`granopack render`: print the engine input that `granopack run` would run.

The parameter options are generated from the fields of `GrowthParameters` (their metadata:
help, placeholder, the example value `render` uses, whether `run` requires them), the engines
from `ENGINES`: nothing is restated here.
"""
from __future__ import annotations

import argparse
import sys
import types
import typing
from dataclasses import MISSING, fields

from ..engines import ENGINES, GrowthParameters, render
from ._common import number, numbers


def _parser_of(annotation) -> typing.Callable[[str], object]:
    """The argparse `type=` of a field's annotation (int, float, tuple of floats, str, optional)."""
    if isinstance(annotation, types.UnionType):  # int | None
        (annotation,) = [a for a in typing.get_args(annotation) if a is not type(None)]
    kind = typing.get_origin(annotation) or annotation
    return {int: number(int), float: number(float), tuple: numbers, str: str}[kind]


def _shown(value) -> str:
    if value is None:
        return "none"
    if isinstance(value, tuple):
        return ",".join(f"{v:g}" for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def add_parameter_arguments(p: argparse.ArgumentParser, *, required: bool) -> None:
    """The growth parameters, shared by `render` and `run` (`required`: the fields marked
    ``required_by_run`` have no default, and exactly one field of a ``one_of`` group is
    required); ranges are checked by GrowthParameters."""
    p.add_argument("--engine", choices=ENGINES, required=True, help=f"the engine: {' or '.join(ENGINES)}")
    hints = typing.get_type_hints(GrowthParameters)
    groups: dict = {}
    for f in fields(GrowthParameters):
        meta = f.metadata
        where = p
        if meta["one_of"]:
            # exactly one of the group on the command line; render falls back to the example
            if meta["one_of"] not in groups:
                groups[meta["one_of"]] = p.add_mutually_exclusive_group(required=required and meta["required_by_run"])
            where = groups[meta["one_of"]]
        needed = required and meta["required_by_run"]
        default = meta["example"] if f.default is MISSING or meta["one_of"] else f.default
        shown = meta["default_text"] or _shown(default)
        tail = ""
        if meta["one_of"]:
            others = " or ".join("--" + name.replace("_", "-") for name in meta["one_of"] if name != f.name)
            tail = f" (exactly one of this and {others})" if needed else (
                f" (default {shown} unless {others} is given)" if default is not None else f" (or {others})")
        elif not needed:
            tail = f" (default {shown})"
        # None on the command line means "GrowthParameters' default" (see from_options)
        where.add_argument("--" + f.name.replace("_", "-"), dest=f.name, type=_parser_of(hints[f.name]),
                           required=needed and not meta["one_of"], choices=meta["choices"],
                           default=None if needed or meta["one_of"] or f.default is not MISSING else default,
                           metavar=meta["metavar"], help=meta["help"] + tail)
    p.add_argument("--template-dir", metavar="DIR", default=None,
                   help="a folder of your own templates (" + ", ".join(e.template for e in ENGINES.values())
                   + "), searched before granopack's; granopack's stay reachable as granopack/<name>")


def parameters_from(args: argparse.Namespace) -> GrowthParameters:
    """The validated parameter object from parsed arguments (InputError if out of range); a
    ``one_of`` group given no option takes its first field's example (render's acceptance run)."""
    options = {f.name: getattr(args, f.name) for f in fields(GrowthParameters)}
    for f in fields(GrowthParameters):
        group = f.metadata["one_of"]
        if group and f.name == group[0] and all(options[name] is None for name in group):
            options[f.name] = f.metadata["example"]
    return GrowthParameters.from_options(**options)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "render",
        help="print the input of a Lubachevsky-Stillinger packing run for one engine ("
        + ", ".join(ENGINES) + ")",
        description="Render the engine input for the given parameters and print it, exactly as "
        "`granopack run` would write it into its run folder.",
    )
    add_parameter_arguments(p, required=False)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    text = render(parameters_from(args), args.engine, template_dir=args.template_dir)
    sys.stdout.write(text)
    return 0
