"""The Jinja environment of every template granopack renders (engine inputs, batch scripts).

One construction for all of them: the user's template folder first, then the package's
templates (shipped as ``granopack.templates``, the top-level ``templates/`` folder of the
repository), which also stay reachable under the prefix ``granopack/`` so that a user template
can ``{% extends "granopack/<name>" %}`` and override one block with ``{{ super() }}``.
``StrictUndefined`` makes a misspelt variable an error, not an empty string.

Filters: ``num`` (a number at full precision, read back exactly by LAMMPS and Python),
``pytuple`` (a Python tuple literal of numbers) and ``shquote`` (``shlex.quote``, for anything
that reaches a shell).
"""
from __future__ import annotations

import math
import numbers
import os
import shlex
from functools import lru_cache
from importlib.resources import files
from pathlib import Path

import jinja2
from jinja2.loaders import split_template_path

from .errors import InputError

__all__ = ["environment", "render"]


class _ResourceLoader(jinja2.BaseLoader):
    """Templates shipped inside the package, read through importlib.resources.

    Works the same from a checkout (editable install) and from an installed wheel, zipped or
    not, because it never assumes the resources are plain files on disk.
    """

    def __init__(self, folder: str = "", package: str = "granopack.templates") -> None:
        self.package = package
        self.folder = folder

    def _root(self):
        node = files(self.package)
        for part in split_template_path(self.folder) if self.folder else ():
            node = node.joinpath(part)
        return node

    def get_source(self, environment, template):  # noqa: D102 - jinja2 API
        node = self._root()
        for part in split_template_path(template):  # refuses '..'
            node = node.joinpath(part)
        if not node.is_file():
            raise jinja2.TemplateNotFound(template)
        return node.read_text(encoding="utf-8"), None, lambda: True

    def list_templates(self):  # noqa: D102 - jinja2 API
        out = []

        def walk(node, prefix):
            for child in node.iterdir():
                if child.is_dir():
                    walk(child, f"{prefix}{child.name}/")
                elif child.name.endswith(".j2"):
                    out.append(prefix + child.name)

        walk(self._root(), "")
        return sorted(out)


def environment(template_dir=None, folder: str = "") -> jinja2.Environment:
    """The Jinja environment for the package's templates under `folder`.

    Parameters
    ----------
    template_dir : path-like, optional
        A folder of the user's own templates, searched first (a file there with the name of a
        package template replaces it).
    folder : str
        The package's template subfolder the names are relative to (``""`` for engine inputs,
        whose names are ``lammps/in.ls.j2``; ``"batch"`` for batch scripts, ``slurm.sh.j2``).

    Raises
    ------
    InputError
        If `template_dir` is not a directory.
    """
    if template_dir is not None:
        folder_path = Path(os.fspath(template_dir))
        if not folder_path.is_dir():
            raise InputError(f"template folder {str(folder_path)!r} is not a directory")
        template_dir = str(folder_path)
    return _environment(template_dir, folder)


@lru_cache(maxsize=16)
def _environment(template_dir: str | None, folder: str) -> jinja2.Environment:
    package = _ResourceLoader(folder)
    loaders: list[jinja2.BaseLoader] = []
    if template_dir is not None:
        loaders.append(jinja2.FileSystemLoader(template_dir))
    loaders += [package, jinja2.PrefixLoader({"granopack": package})]
    env = jinja2.Environment(
        loader=jinja2.ChoiceLoader(loaders),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
        auto_reload=True,  # a user's template edited between two renders is read again
    )
    env.filters["num"] = _num
    env.filters["pytuple"] = _pytuple
    env.filters["shquote"] = lambda value: shlex.quote(str(value))
    return env


def render(env: jinja2.Environment, name: str, context: dict) -> str:
    """Render template `name` of `env`; a template error becomes one :class:`InputError` line
    naming the template and line (a syntax error, a misspelt variable, a missing template)."""
    try:
        return env.get_template(name).render(context)
    except jinja2.TemplateSyntaxError as exc:
        raise InputError(f"template {exc.filename or exc.name}, line {exc.lineno}: {exc.message}") from None
    except jinja2.UndefinedError as exc:
        raise InputError(f"template {name}: {exc.message}") from None
    except jinja2.TemplateNotFound as exc:
        raise InputError(f"template {exc.name} not found in the template folders") from None


def _num(value) -> str:
    """A number as text that LAMMPS and Python both read back exactly."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"the num filter takes a number, got {value!r}")
    if isinstance(value, numbers.Integral):
        return str(int(value))
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"the num filter takes a finite number, got {value!r}")
    return repr(x)


def _pytuple(values) -> str:
    items = [_num(v) for v in values]
    return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"
