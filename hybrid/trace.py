"""The result of a simulation: hybrid time, states, modes, events, sliding.

A `Trace` is saved as one ``.npz`` file: the arrays ``t``, ``j``, ``x``,
``modes`` and a JSON document ``meta`` (events, sliding intervals, counters,
parameters, semantics, status). Loading uses ``allow_pickle=False`` and checks
the format version, so a file of another version or a corrupt file is refused
with a clear `TraceFormatError` instead of being misread.
"""

import io
import json
import os
import zipfile
from dataclasses import asdict, dataclass
from functools import cached_property

import numpy as np

from .atomic import atomic_write_bytes

__all__ = ["Trace", "Event", "SlidingInterval", "TraceFormatError", "FORMAT_VERSION", "STATUSES",
           "jsonable"]

FORMAT_VERSION = 1
STATUSES = ("finished", "zeno", "instantaneous_loop", "solver_failed", "non_finite")


class TraceFormatError(ValueError):
    """A trace file that is not a readable trace of this format version."""


@dataclass(frozen=True)
class Event:
    """One discrete transition.

    Attributes
    ----------
    t : float
        Time of the jump, s.
    j : int
        Jump count after the transition.
    agent : str
        Agent label.
    edge, source, target : str
        Edge name and its locations.
    predicate : str
        The atom whose crossing triggered the check (``'initial'`` at
        ``t0``, ``'sample'`` in sampled semantics, ``'cascade'`` when the edge
        was enabled by another jump at the same instant).
    """

    t: float
    j: int
    agent: str
    edge: str
    source: str
    target: str
    predicate: str


@dataclass(frozen=True)
class SlidingInterval:
    """A time interval spent sliding on a discontinuity surface.

    Attributes
    ----------
    agent : str
    surface : str
        Surface name of the agent's location.
    start, end : float
        Interval, s; ``end`` is the end of the run when it never left.
    """

    agent: str
    surface: str
    start: float
    end: float


def jsonable(obj):
    """Convert parameters to JSON types (numpy arrays to lists, scalars to float/int)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj)
    if obj is None or isinstance(obj, str):
        return obj
    # Callables and other objects cannot be stored losslessly; keep their
    # text so that the trace still names every parameter that made it.
    return {"__repr__": repr(obj)}


class Trace:
    """Hybrid-time trace of a simulation.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times, s; a jump stores two samples at the same time.
    j : ndarray of int, shape (n,)
        Jump count of each sample (hybrid time is ``(t, j)``).
    x : ndarray, shape (n, n_state)
    modes : ndarray of int, shape (n, n_agents)
        Location index of every agent at every sample.
    agents : list of str
    location_names : list of list of str
        Per agent, the names of the location indices.
    events : list of Event
    sliding : list of SlidingInterval
    stats : dict
        ``nfev`` (right-hand-side evaluations), ``nstep`` (accepted solver
        steps or samples), ``nevents`` (integration stops on events),
        ``njumps``, ``wall_time_s``.
    params : dict
    semantics : dict
    status : str
        One of `STATUSES`.
    message : str
    zeno_detected : dict or None
        Set when the run stopped on accumulating events: ``agent``,
        ``edges``, ``accumulation_time``.
    """

    def __init__(self, t, j, x, modes, agents, location_names, events, sliding, stats,
                 params, semantics, status, message, zeno_detected=None):
        self.t = np.asarray(t, dtype=float)
        self.j = np.asarray(j, dtype=np.int64)
        self.x = np.asarray(x, dtype=float)
        self.modes = np.asarray(modes, dtype=np.int64)
        self.agents = list(agents)
        self.location_names = [list(n) for n in location_names]
        self.events = list(events)
        self.sliding = list(sliding)
        self.stats = dict(stats)
        self.params = params
        self.semantics = semantics
        if status not in STATUSES:
            raise ValueError(f"Trace status: {status!r} is not one of {STATUSES}")
        self.status = status
        self.message = message
        self.zeno_detected = zeno_detected

    @property
    def success(self):
        """True when the run reached the end of its time span."""
        return self.status == "finished"

    def mode_names(self, agent):
        """Location names of ``agent`` (label or index) at every sample."""
        i = self.agents.index(agent) if isinstance(agent, str) else int(agent)
        return np.asarray(self.location_names[i])[self.modes[:, i]]

    @cached_property
    def zeno(self):
        """Switching analysis with default settings (see `analyze_switching`),
        computed once per trace."""
        from .zeno import analyze_switching
        return analyze_switching(self)

    def _meta(self):
        return {
            "format": "hybrid.Trace",
            "format_version": FORMAT_VERSION,
            "agents": self.agents,
            "location_names": self.location_names,
            "events": [asdict(e) for e in self.events],
            "sliding": [asdict(s) for s in self.sliding],
            "stats": jsonable(self.stats),
            "params": jsonable(self.params),
            "semantics": jsonable(self.semantics),
            "status": self.status,
            "message": self.message,
            "zeno_detected": jsonable(self.zeno_detected),
        }

    def save(self, path):
        """Write the trace to ``path`` (``.npz``) atomically.

        The file is written to a temporary file in the same folder and
        renamed, so an interrupted save leaves the old file or the new one.
        """
        buf = io.BytesIO()
        np.savez(buf, t=self.t, j=self.j, x=self.x, modes=self.modes,
                 meta=np.array(json.dumps(self._meta())))
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path):
        """Read a trace written by `save`.

        Raises
        ------
        TraceFormatError
            If the file is not a trace, is corrupt, or has another format version.
        """
        path = os.fspath(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in ("t", "j", "x", "modes", "meta")}
        except FileNotFoundError:
            raise
        except (KeyError, ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
            raise TraceFormatError(f"{path}: not a readable hybrid trace ({exc})") from exc
        try:
            meta = json.loads(str(arrays["meta"]))
        except json.JSONDecodeError as exc:
            raise TraceFormatError(f"{path}: trace metadata is not valid JSON ({exc})") from exc
        if meta.get("format") != "hybrid.Trace":
            raise TraceFormatError(f"{path}: metadata format {meta.get('format')!r} is not 'hybrid.Trace'")
        if meta.get("format_version") != FORMAT_VERSION:
            raise TraceFormatError(
                f"{path}: trace format version {meta.get('format_version')!r}; this version of "
                f"hybrid reads version {FORMAT_VERSION} only")
        n = arrays["t"].shape[0]
        if arrays["x"].shape[0] != n or arrays["modes"].shape[0] != n or arrays["j"].shape[0] != n:
            raise TraceFormatError(f"{path}: arrays t, j, x, modes have different lengths")
        return cls(arrays["t"], arrays["j"], arrays["x"], arrays["modes"], meta["agents"],
                   meta["location_names"], [Event(**e) for e in meta["events"]],
                   [SlidingInterval(**s) for s in meta["sliding"]], meta["stats"], meta["params"],
                   meta["semantics"], meta["status"], meta["message"], meta["zeno_detected"])

    def __repr__(self):
        return (f"Trace(status={self.status!r}, samples={self.t.size}, events={len(self.events)}, "
                f"t=[{self.t[0]:g}, {self.t[-1]:g}])")
