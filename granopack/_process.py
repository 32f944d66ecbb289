"""Child processes that never outlive their parent (Linux), and signals held while they are forked."""
from __future__ import annotations

import ctypes
import os
import signal
from contextlib import contextmanager

_PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """Ask the kernel to SIGKILL this process when its parent dies, even by SIGKILL.

    Used as the `preexec_fn` of engine processes and the initializer of campaign workers, so
    that killing a campaign never leaves an engine writing into a run folder that a rerun is
    about to reuse.
    """
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() == 1:  # the parent died before prctl took effect
        os._exit(1)


#: Held while worker processes are forked: a Python handler that raises (``granopack.cli``'s
#: SIGTERM handler) would otherwise raise inside fork's hooks, where the exception is printed and lost.
FORK_HELD = (signal.SIGTERM,)


@contextmanager
def signals_held(signals=FORK_HELD):
    """Block `signals` in this thread while the body runs; one that came meanwhile is delivered
    when it ends, outside the body. Children forked inside inherit the block:
    :func:`release_signals` (their pool initializer) lifts it."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def release_signals(signals=FORK_HELD) -> None:
    """Unblock `signals` (the initializer of workers forked inside :func:`signals_held`)."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, signals)
