"""Child processes that never outlive their parent (Linux)."""
from __future__ import annotations

import ctypes
import os
import signal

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
