"""The `granopack` command line: one module per subcommand, errors as one line and exit 2.

Each module named in `COMMANDS` defines ``add_parser(subparsers)``, which registers its
subcommand and sets ``run=`` to a function ``run(args) -> int``.
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading
import warnings

from .. import __version__
from ..errors import InputError

#: Subcommand modules, in the order `granopack --help` lists them.
COMMANDS = ("example", "analyze", "model", "render", "run", "campaign", "report", "fit", "doctor")


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (and exit code 2) instead of usage + message, and the
    package's one wording for a bad choice (:func:`granopack._checks.choice`)."""

    def _check_value(self, action, value):  # noqa: D102 - argparse API
        if action.choices is not None and value not in action.choices:
            flag = "/".join(action.option_strings) or action.dest
            raise argparse.ArgumentError(None, f"{flag} {value!r} is not a valid option. Please choose one of "
                                         + ", ".join(map(str, action.choices)))

    def error(self, message: str):  # noqa: D102 - argparse API
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def parse_known_args(self, args=None, namespace=None):  # noqa: D102 - argparse API
        return super().parse_known_args(_signed_values(sys.argv[1:] if args is None else args), namespace)


#: Options whose value may start with a minus sign (``--frames -5:``, the last five frames), which
#: argparse would take for an option of its own.
SIGNED_VALUE_FLAGS = ("--frames",)


def _signed_values(args) -> list[str]:
    """`args` with ``FLAG -N...`` of :data:`SIGNED_VALUE_FLAGS` written as ``FLAG=-N...``."""
    out, rest = [], list(args)
    while rest:
        word = rest.pop(0)
        if word in SIGNED_VALUE_FLAGS and rest and rest[0][:1] == "-" and rest[0][1:2].isdigit():
            word = f"{word}={rest.pop(0)}"
        out.append(word)
    return out


class Terminated(BaseException):
    """SIGTERM (a batch system's time limit, ``kill``): raised in the main thread so that every
    ``with`` and ``finally`` on the way out runs, as for Ctrl-C: temporary files and folders are
    removed, results already written stay, nothing half-written keeps its final name."""


#: The process that installed :func:`_terminated` (``main``'s): a process forked from it (an
#: ``analyze --jobs`` worker, even mid-fork) inherits the handler but is not it.
_main_pid: int | None = None


def _terminated(signum, frame):
    if os.getpid() != _main_pid:  # a forked worker: end at once and silently, the parent says it once
        os._exit(128 + signum)
    raise Terminated


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="granopack",
        description="Local volume-fraction fluctuations in dense granular packings.",
    )
    parser.add_argument("--version", action="version", version=f"granopack {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `granopack` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    previous = warnings.showwarning
    warnings.showwarning = _one_line_warning(args.command)
    main_thread = threading.current_thread() is threading.main_thread()
    global _main_pid
    _main_pid = os.getpid()
    previous_term = signal.signal(signal.SIGTERM, _terminated) if main_thread else None
    try:
        return int(args.run(args) or 0)
    except InputError as exc:
        print(f"granopack {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"granopack {args.command}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"granopack {args.command}: terminated (SIGTERM)", file=sys.stderr)
        return 128 + signal.SIGTERM
    except BrokenPipeError:  # `granopack ... | head`: the reader left; say nothing more
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:  # a missing or unwritable path, a full disk: one line too
        where = f": {exc.filename}" if exc.filename else ""
        print(f"granopack {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    finally:
        warnings.showwarning = previous
        if main_thread:
            signal.signal(signal.SIGTERM, previous_term)


def _one_line_warning(command: str):
    """A warning as one 'granopack COMMAND: warning: ...' line on stderr (not Python's
    'file:line: Category: message' and the source line)."""

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"granopack {command}: warning: {message}", file=sys.stderr if file is None else file)

    return show
