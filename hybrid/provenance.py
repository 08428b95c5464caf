"""Where an output came from: package, commit, interpreter, libraries, machine.

Every output of the project (traces' summaries, reports, campaign files)
records `provenance()`, because a verdict of this switched closed loop can
change with the CPU and the library builds (the last bits of ``sin`` differ
between x86 and ARM builds of numpy): a reader must be able to tell which
machine and which versions produced a number.
"""

from __future__ import annotations

import functools
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

__all__ = ["provenance", "DISTRIBUTION"]

#: Name of the installed distribution whose version is reported.
DISTRIBUTION = "formation-hybrid"

#: Libraries whose versions decide numerical results.
_LIBRARIES = ("numpy", "scipy", "sympy", "networkx", "matplotlib", "dask", "distributed", "rtamt", "cma",
              "numba")

#: Seconds to wait for ``git``: provenance must never stall a command.
_GIT_TIMEOUT_S = 2.0


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _git(*args: str) -> str | None:
    root = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=_GIT_TIMEOUT_S)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else None


@functools.lru_cache(maxsize=1)
def provenance() -> dict:
    """The provenance record of this process.

    Returns
    -------
    dict
        ``package`` (distribution name), ``version`` (its installed version,
        ``None`` when run from a source tree that is not installed),
        ``commit`` (``git rev-parse HEAD`` of the source tree, ``None`` if
        unknown), ``dirty`` (uncommitted changes in the tree, ``None`` if
        unknown), ``python``, ``platform`` (``platform.platform()``),
        ``machine`` (``platform.machine()``, e.g. ``x86_64``/``aarch64``),
        ``libraries`` (name -> version or ``None`` when not installed).
        Computed once per process.
    """
    status = _git("status", "--porcelain", "--untracked-files=no")
    commit = _git("rev-parse", "HEAD")
    return {
        "package": DISTRIBUTION,
        "version": _version(DISTRIBUTION),
        "commit": commit,
        "dirty": None if commit is None else bool(status),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "machine": platform.machine(),
        "libraries": {name: _version(name) for name in _LIBRARIES},
    }
