"""Files that appear whole or not at all: every result granopack writes goes through here.

:func:`atomic_file` yields a temporary name in the target's folder; on success the file is
fsync'ed, given the permissions a plain new file would have, renamed over the target, and the
folder is fsync'ed. A crash at any moment leaves the previous file (or none) and at most a
stray ``.<name>.*.tmp``; never a half-written file under the target's name.
"""
from __future__ import annotations

import contextlib
import io
import os
import tempfile

from .errors import InputError

__all__ = ["atomic_file", "atomic_h5", "atomic_text"]


@contextlib.contextmanager
def atomic_file(path):
    """Yield a temporary file name in `path`'s folder; on success fsync it, give it the
    permissions a plain new file would have (umask applied), rename it over `path` and fsync
    the folder. On any error the temporary file is removed and `path` is untouched."""
    target = os.path.abspath(os.fspath(path))
    folder = os.path.dirname(target)
    if os.path.isdir(target):
        raise InputError(f"{os.fspath(path)} is a directory; expected an output file name")
    if not os.path.isdir(folder):
        raise InputError(f"cannot write {os.fspath(path)}: folder {folder} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(target)}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise InputError(f"cannot write in {folder}: {exc.strerror or exc}") from None
    os.close(fd)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; results are often shared
        os.replace(tmp, target)
        tmp = None
        dir_fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError as exc:
        raise InputError(f"cannot write {os.fspath(path)}: {exc.strerror or exc}") from None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


@contextlib.contextmanager
def atomic_h5(path):
    """Write an HDF5 file atomically: yields an open h5py.File on a temporary file in the
    same folder; on success sets the root attribute ``complete`` last, fsyncs, and renames it
    over `path`. On any error the temporary file is removed and `path` is untouched.

    Raises
    ------
    InputError
        If the folder does not exist, `path` is a folder, or the disk refuses the write.
    """
    import h5py

    with atomic_file(path) as tmp:
        # Built in memory, then written with plain file I/O: HDF5 meeting a full disk on its own
        # writes raises RuntimeError, prints tracebacks from its destructors and can segfault.
        image = io.BytesIO()
        with h5py.File(image, "w") as h5:
            yield h5
            h5.flush()
            h5.attrs["complete"] = True  # last: a reader accepts nothing without it
        with open(tmp, "wb") as fh:
            fh.write(image.getbuffer())


def atomic_text(path, text: str) -> None:
    """Write a text file atomically (same guarantees as :func:`atomic_h5`)."""
    with atomic_file(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
