"""Atomic writing of output files and output folders.

Files: every output file of the project (traces, summaries, reports) goes
through `atomic_write_bytes` (or its text/JSON forms): the content is written
to a temporary file in the destination directory and moved over the
destination with :func:`os.replace`, which is atomic on POSIX and Windows
when both paths are on the same file system.  An interrupted write therefore
leaves either the previous file or the new one, never a truncated mixture.

Folders: a command's outputs form a set (``trace.npz`` with its
``summary.json``; a report's pages, figures and verdicts) and must appear
together or not at all (docs/design.md §12).  `atomic_output_dir` checks the
destination *before* any work (`check_output_dir`), hands the caller a
temporary sibling folder to write into, and moves it into place only when the
body has finished::

    with atomic_output_dir("runs/a", kind="simulate", force=False) as tmp:
        ...                      # long work; write files into tmp
    # here runs/a is the complete new folder; on any exception
    # (KeyboardInterrupt, ENOSPC, a bug) runs/a is untouched and tmp is gone

Each output folder is marked with its *kind* and the names of its entries in
a small file (`MARKER`), so that an output of the same kind is replaced as a
whole and an output of another kind only with ``force=True``.  A folder that
holds anything the tool did not write (no marker, or an entry the marker does
not list: a file someone added since) is refused always, ``force`` or not,
naming that entry (`foreign_entry`): replacing it would delete someone's
files.  Campaign folders, which grow in place and resume, are checked by the
same rule through `check_campaign_dir`.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_write_json",
           "OutputError", "MARKER", "check_output_dir", "atomic_output_dir", "output_kind", "foreign_entry",
           "check_campaign_dir"]

#: Name of the file that marks a folder as an output and says of which kind
#: (one JSON object ``{"kind": ..., "entries": [...]}``, the names the output
#: put in the folder).  Hidden, so listings show only results.  A marker
#: without ``entries`` (written before they were recorded) vouches for the
#: whole folder.
MARKER = ".output-kind"

#: Prefix of the temporary sibling folders.  It contains a hash of the
#: destination's name rather than the name itself, so that a destination
#: whose name is close to the file-system limit still has a legal sibling,
#: and the process id, so that a later run can tell a killed run's leftover
#: (its process is gone: removed) from a concurrent run (left alone).
_TMP_PREFIX = ".partial-"

#: Fallback for ``PC_NAME_MAX`` where ``os.pathconf`` is unavailable: the
#: limit of ext4, XFS, APFS and NTFS (bytes of one path component).
_NAME_MAX_FALLBACK = 255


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
        os.chmod(tmp, 0o666 & ~_umask())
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


class OutputError(ValueError):
    """An output location that cannot be used (a file, under a file,
    read-only, a name too long, a folder of another kind), or an output that
    could not be written (disk full).  The message is one line that names
    the path and the reason; nothing was left at the destination."""


def _name_max(existing_dir: Path) -> int:
    try:
        return os.pathconf(existing_dir, "PC_NAME_MAX")
    except (AttributeError, OSError, ValueError):
        return _NAME_MAX_FALLBACK


def _marker(path: Path) -> dict | None:
    """The JSON object of a folder's `MARKER`, or ``None`` (absent, unreadable, no kind)."""
    try:
        doc = json.loads((path / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and isinstance(doc.get("kind"), str) else None


def output_kind(path: str | os.PathLike) -> str | None:
    """The kind recorded in a folder's `MARKER`, or ``None`` if unmarked.

    Parameters
    ----------
    path : str or os.PathLike
        A folder.

    Returns
    -------
    str or None
    """
    doc = _marker(Path(path))
    return None if doc is None else doc["kind"]


def _leftover_of(name: str, own: set[str]) -> bool:
    """Whether ``name`` is a temporary file of `atomic_write_bytes` for one of
    the names ``own`` (``.NAME.<random>.tmp``), left behind by ``kill -9``."""
    return name.startswith(".") and name.endswith(".tmp") and any(name.startswith(f".{o}.") for o in own)


def foreign_entry(path: str | os.PathLike, own=()) -> str | None:
    """The first entry of a folder that the tool did not write, or ``None``.

    Parameters
    ----------
    path : str or os.PathLike
        A folder (missing or not a folder: ``None``, nothing in it is foreign).
    own : iterable of str
        Names the caller writes there itself besides a marked output's
        entries (a campaign's layout, see `check_campaign_dir`).

    Returns
    -------
    str or None
        In sorted order, the first entry that is neither a valid `MARKER`,
        nor listed by it, nor in ``own``, nor a temporary file of one of
        those.  A marker written before entries were recorded (no
        ``entries``) vouches for the whole folder.
    """
    folder = Path(path)
    try:
        names = sorted(os.listdir(folder))
    except OSError:
        return None
    mine = set(own)
    doc = _marker(folder)
    if doc is not None:
        listed = doc.get("entries")
        if not isinstance(listed, list):
            return None
        mine |= {MARKER} | {n for n in listed if isinstance(n, str)}
    for name in names:
        if name not in mine and not _leftover_of(name, mine):
            return name
    return None


def _foreign_message(dest: Path, name: str) -> str:
    return (f"{_describe(dest)} holds {name!r}, which no command of this tool wrote: choose another "
            "folder (--force replaces only earlier outputs, never a folder with other files)")


def check_campaign_dir(path: str | os.PathLike, own) -> None:
    """Refuse a campaign folder that holds an entry the campaign did not write.

    A campaign folder is written in place (it grows chunk by chunk and
    resumes), so it carries no `MARKER`; its layout ``own`` says what is its.
    ``force`` of a campaign discards another spec's store, never someone's
    files, so there is no way past this check.

    Parameters
    ----------
    path : str or os.PathLike
        The campaign's output folder (need not exist).
    own : iterable of str
        The names a campaign writes at the top of its folder.

    Raises
    ------
    OutputError
        Naming the first foreign entry.
    """
    dest = Path(os.path.abspath(os.fspath(path)))
    name = foreign_entry(dest, own)
    if name is not None:
        raise OutputError(_foreign_message(dest, name))


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except OSError:  # ENAMETOOLONG and the like: treat as absent, reported by the caller
        return False


def _describe(path: Path) -> str:
    return f"--out {str(path)!r}"


def check_output_dir(path: str | os.PathLike, kind: str, force: bool = False) -> Path:
    """Check that ``path`` can receive an output folder of ``kind``, without writing.

    Parameters
    ----------
    path : str or os.PathLike
        Destination folder (need not exist; its missing parents are created
        by `atomic_output_dir`).
    kind : str
        What the folder holds (``"simulate"``, ``"report"``, ...).
    force : bool
        Accept replacing an earlier output of another kind.  Never a folder
        holding anything else (`foreign_entry`).

    Returns
    -------
    pathlib.Path
        The absolute destination.

    Raises
    ------
    OutputError
        Empty name; an existing file; a file among the parents; a name
        longer than the file system allows; a read-only parent; an output
        of another kind (without ``force``); a folder holding an entry that
        no output of the tool wrote, the current folder or one of its
        parents, or the home folder (never replaced, even with ``force``).
    """
    text = os.fspath(path)
    if not str(text).strip():
        raise OutputError("--out '': must name a folder (use '.' only through an explicit path)")
    dest = Path(os.path.abspath(text))
    existing = dest  # the deepest path that exists: dest itself or one of its parents
    while not _exists(existing):
        existing = existing.parent
    limit = _name_max(existing if existing.is_dir() else existing.parent)
    for part in dest.relative_to(existing).parts:
        if len(os.fsencode(part)) > limit:
            raise OutputError(f"{_describe(dest)}: the name {part[:40]!r}... is {len(os.fsencode(part))} bytes, "
                              f"longer than the file system's limit of {limit}")
    if existing == dest and not dest.is_dir():
        raise OutputError(f"{_describe(dest)} is a file, not a folder")
    if not existing.is_dir():
        raise OutputError(f"{_describe(dest)} is under {str(existing)!r}, which is a file")
    parent = existing if existing != dest else dest.parent
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{_describe(dest)}: the folder {str(parent)!r} is not writable")
    if dest.is_dir() and any(dest.iterdir()):
        cwd = Path.cwd().resolve()
        real = dest.resolve()
        if real == cwd or real in cwd.parents or real == Path.home().resolve():
            raise OutputError(f"{_describe(dest)} is the current folder, one of its parents or the home "
                              "folder: choose a new folder")
        stranger = foreign_entry(dest)
        if stranger is not None:  # someone's files: --force must not delete them (issue 17)
            raise OutputError(_foreign_message(dest, stranger))
        found = output_kind(dest)
        if found != kind and not force:
            raise OutputError(f"{_describe(dest)} is an output of kind {found!r}, not {kind!r}: choose another "
                              "folder, or pass --force to replace it")
    return dest


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # exists but is not ours, or cannot tell: leave its folder alone
    return True


def _tmp_stem(dest: Path) -> str:
    return _TMP_PREFIX + hashlib.sha1(os.fsencode(dest.name)).hexdigest()[:12] + "-"


def _clean_leftovers(dest: Path) -> None:
    """Remove temporary siblings of ``dest`` left by runs that were killed."""
    stem = _tmp_stem(dest)
    for entry in dest.parent.glob(stem + "*"):
        pid_text = entry.name[len(stem):].split("-", 1)[0]
        if pid_text.isdigit() and not _pid_alive(int(pid_text)):
            shutil.rmtree(entry, ignore_errors=True)


@contextlib.contextmanager
def atomic_output_dir(path: str | os.PathLike, kind: str, force: bool = False) -> Iterator[Path]:
    """Build an output folder in a temporary sibling and move it into place whole.

    Parameters
    ----------
    path : str or os.PathLike
        Destination folder.
    kind : str
        Kind of output, recorded in `MARKER` (see `check_output_dir`).
    force : bool
        See `check_output_dir`.

    Yields
    ------
    pathlib.Path
        An empty temporary folder beside the destination (same file system,
        so the final move is a rename).  Write every output file into it.

    Raises
    ------
    OutputError
        Before the body runs: the destination is unusable
        (`check_output_dir`), or the temporary folder cannot be created.
        After the body: an `OSError` while the body wrote (``ENOSPC`` disk
        full, ``ENAMETOOLONG``, ``EACCES``) is turned into an `OutputError`
        naming the destination.  In every failing case (and on
        ``KeyboardInterrupt``) the temporary folder is removed and the
        destination is left as it was.

    Notes
    -----
    When the destination already holds an earlier output, it is renamed
    aside only after the new folder is complete, then the new folder is
    renamed into place and the old one deleted: a reader sees the old
    complete folder or the new complete one (between the two renames, for
    microseconds, no folder), never a mixture.  Temporary siblings of runs
    that were killed (``kill -9``: no clean-up possible) are removed by the
    next run to the same destination.
    """
    dest = check_output_dir(path, kind, force)
    created = []  # missing parents we create, removed again if nothing arrives
    for parent in reversed(dest.parents):
        if not parent.exists():
            created.append(parent)
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        _clean_leftovers(dest)
        tmp = Path(tempfile.mkdtemp(prefix=f"{_tmp_stem(dest)}{os.getpid()}-", dir=dest.parent))
    except OSError as exc:
        _remove_empty(created)
        raise OutputError(f"{_describe(dest)}: cannot create a folder there ({exc.strerror or exc})") from exc
    try:
        try:
            yield tmp
            # The entries are recorded so that a file added to the folder later is seen as
            # someone's (foreign_entry), not replaced with the output.
            entries = sorted(os.listdir(tmp))
            (tmp / MARKER).write_text(json.dumps({"kind": kind, "entries": entries}) + "\n", encoding="utf-8")
            os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes it 0700; give it ordinary permissions
            if dest.exists():
                old = Path(tempfile.mkdtemp(prefix=f"{_tmp_stem(dest)}{os.getpid()}-old-", dir=dest.parent))
                os.replace(dest, old)
                try:
                    os.replace(tmp, dest)
                except BaseException:
                    os.replace(old, dest)  # Ctrl-C or a failure between the renames: the old output back
                    raise
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.replace(tmp, dest)
        except OSError as exc:
            if exc.errno == errno.ENOSPC:
                reason = "the disk is full"
            else:
                reason = exc.strerror or str(exc)
            raise OutputError(f"{_describe(dest)}: could not write the output ({reason}); "
                              "nothing was written") from exc
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        _remove_empty(created)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _remove_empty(folders: list[Path]) -> None:
    for folder in reversed(folders):
        try:
            folder.rmdir()
        except OSError:
            pass
