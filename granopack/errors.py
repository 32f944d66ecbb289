"""The one exception type for a user's mistake.

`InputError` subclasses `ValueError`, so library callers can catch either; the command line
turns it into one line on stderr and exit code 2. Anything else that escapes is a bug.
"""
from __future__ import annotations


class InputError(ValueError):
    """Bad input: the message says what was given and what was expected.

    Parameters
    ----------
    message : str
        The whole line shown to the user.
    key : str, optional
        The name of the offending parameter as the checking code knows it (``"phi"``,
        ``"radii[1]"``), so that a caller that knows where the value came from (a TOML path,
        a command-line flag) can say so with :meth:`at`, without parsing the message.
    """

    def __init__(self, message: str, *, key: str | None = None) -> None:
        super().__init__(message)
        self.key = key

    @property
    def field(self) -> str | None:
        """The parameter part of `key`: ``"radii"`` for ``"radii[1]"`` (None without a key)."""
        return None if self.key is None else self.key.split("[", 1)[0].split(".", 1)[0]

    def at(self, where: str) -> "InputError":
        """The same error prefixed with where the value came from: ``"sweep.phi[2]: ..."``."""
        return type(self)(f"{where}: {self}", key=self.key)
