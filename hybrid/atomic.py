"""Atomic writing of output files.

Every output file of the project (traces, summaries, reports) goes through
this module: the content is
written to a temporary file in the destination directory and moved over the
destination with :func:`os.replace`, which is atomic on POSIX and Windows
when both paths are on the same file system.  An interrupted command
therefore leaves either the previous file or the new one, never a truncated
mixture (DESIGN.md section 6).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_write_json"]


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file.  Its parent directory is created if missing.
    data : bytes
        Complete content of the file.

    Returns
    -------
    pathlib.Path
        The destination path.

    Notes
    -----
    The temporary file lives in the destination directory (not in the
    system temporary directory) because :func:`os.replace` is only atomic
    within one file system.  It is flushed and ``fsync``-ed before the
    rename so that a crash right after the rename cannot expose an empty
    file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp creates the file with mode 0600; give the result the
        # permissions an ordinary open() would have (0666 minus umask).
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        # Covers KeyboardInterrupt too: the half-written temporary file must
        # not be left behind next to the outputs.
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write the string ``text`` to ``path`` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file.
    text : str
        Complete content of the file.
    encoding : str, optional
        Text encoding, UTF-8 by default.

    Returns
    -------
    pathlib.Path
        The destination path.
    """
    return atomic_write_bytes(path, text.encode(encoding))


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Serialize ``obj`` as indented JSON and write it atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file.
    obj : object
        JSON-able object.  Non-finite floats are refused (``allow_nan=False``)
        because ``NaN``/``Infinity`` are not JSON and most readers reject them;
        callers encode "no value" as ``None``.

    Returns
    -------
    pathlib.Path
        The destination path.
    """
    text = json.dumps(obj, indent=2, allow_nan=False, sort_keys=False) + "\n"
    return atomic_write_text(path, text)
