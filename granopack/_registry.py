"""The one kind of table every variant is declared in: engines, P(s) families, batch systems.

A :class:`Registry` is a dict from name to declaration, in declaration order, that refuses a
name declared twice and answers a lookup of an unknown name with the one choice wording of
:func:`granopack._checks.choice`. (Input formats have their own table in
:mod:`granopack.io.registry`, which also merges their options.)
"""
from __future__ import annotations

from typing import Generic, TypeVar

from . import _checks

T = TypeVar("T")

__all__ = ["Registry"]


class Registry(dict, Generic[T]):
    """Name -> declaration of one kind of variant (`what`, e.g. ``"engine"``, for messages)."""

    def __init__(self, what: str) -> None:
        super().__init__()
        self.what = what

    def add(self, name: str, item: T) -> T:
        """Declare `item` under `name` (a name may be declared once)."""
        if name in self:
            raise ValueError(f"{self.what} {name!r} is declared twice")
        self[name] = item
        return item

    def lookup(self, name: object, key: str | None = None, among=None) -> T:
        """The declaration called `name` (one of `among`, default all), or an InputError naming
        `key` (default the kind) and the choices."""
        return self[_checks.choice(name, key or self.what, tuple(self) if among is None else tuple(among))]
