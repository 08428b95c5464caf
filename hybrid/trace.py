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
import re
import zipfile
from dataclasses import asdict, dataclass, fields
from functools import cached_property

import numpy as np

from .atomic import atomic_write_bytes
from .jsonio import dumps, to_jsonable

__all__ = ["Trace", "Event", "SlidingInterval", "TraceFormatError", "FORMAT_VERSION", "STATUSES",
           "META_FIELDS"]

FORMAT_VERSION = 1
#: How a run ends: reached the end of its time span; event times accumulate
#: (Zeno); too many jumps at one instant; the solver failed or exceeded its
#: work budget; the state became non-finite; integration stops repeat
#: without time passing, or without changing anything, or the solver's steps
#: collapse (``stalled``).
STATUSES = ("finished", "zeno", "instantaneous_loop", "solver_failed", "non_finite", "stalled")
#: Metadata fields every trace file holds.
META_FIELDS = ("format", "format_version", "agents", "location_names", "events", "sliding", "stats",
               "params", "semantics", "status", "message", "zeno_detected")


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
        was enabled by another jump at the same instant, ``'kink'``,
        ``'scale'`` or ``'break'`` for a guard found holding at such a stop of
        continuous time, ``hybrid/engine.py``).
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


@dataclass(kw_only=True, eq=False)
class Trace:
    """Hybrid-time trace of a simulation (built by keyword).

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

    t: np.ndarray
    j: np.ndarray
    x: np.ndarray
    modes: np.ndarray
    agents: list
    location_names: list
    events: list
    sliding: list
    stats: dict
    params: dict
    semantics: dict
    status: str
    message: str
    zeno_detected: dict | None = None

    def __post_init__(self):
        self.t = np.asarray(self.t, dtype=float)
        self.j = np.asarray(self.j, dtype=np.int64)
        self.x = np.asarray(self.x, dtype=float)
        self.modes = np.asarray(self.modes, dtype=np.int64)
        self.agents = list(self.agents)
        self.location_names = [list(n) for n in self.location_names]
        self.events = list(self.events)
        self.sliding = list(self.sliding)
        self.stats = dict(self.stats)
        if self.status not in STATUSES:
            raise ValueError(f"Trace status: {self.status!r} is not one of {STATUSES}")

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
            "stats": to_jsonable(self.stats),
            "params": to_jsonable(self.params),
            "semantics": to_jsonable(self.semantics),
            "status": self.status,
            "message": self.message,
            "zeno_detected": to_jsonable(self.zeno_detected),
        }

    def save(self, path):
        """Write the trace to ``path`` (``.npz``) atomically.

        The file is written to a temporary file in the same folder and
        renamed, so an interrupted save leaves the old file or the new one.
        """
        buf = io.BytesIO()
        np.savez(buf, t=self.t, j=self.j, x=self.x, modes=self.modes,
                 meta=np.array(dumps(self._meta(), indent=None)))
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path):
        """Read a trace written by `save`, checking everything it reads.

        Raises
        ------
        FileNotFoundError
            If ``path`` does not exist.
        TraceFormatError
            If the file is not a trace, is corrupt, has another format
            version, or its contents are inconsistent (missing metadata
            fields, unknown status, arrays of the wrong shape or length, mode
            indices out of range, non-finite states, events naming unknown
            agents, a ``finished`` run that does not reach its end time).
        """
        path = os.fspath(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                missing = [k for k in ("t", "j", "x", "modes", "meta") if k not in data.files]
                if missing:
                    raise TraceFormatError(f"{path}: not a hybrid trace: arrays {missing} are missing")
                arrays = {k: data[k] for k in ("t", "j", "x", "modes", "meta")}
        except (FileNotFoundError, IsADirectoryError, TraceFormatError):
            raise
        except (KeyError, ValueError, OSError, zipfile.BadZipFile, EOFError):
            # numpy's own message suggests allow_pickle=True, which would run
            # code from an untrusted file: never hint at it
            raise TraceFormatError(f"{path}: not a readable hybrid trace (expected an .npz archive written by "
                                   "Trace.save)") from None
        try:
            meta = json.loads(str(arrays["meta"]))
        except json.JSONDecodeError as exc:
            raise TraceFormatError(f"{path}: trace metadata is not valid JSON ({exc})") from exc
        if not isinstance(meta, dict):
            raise TraceFormatError(f"{path}: trace metadata is not a JSON object")
        if meta.get("format") != "hybrid.Trace":
            raise TraceFormatError(f"{path}: metadata format {meta.get('format')!r} is not 'hybrid.Trace'")
        if meta.get("format_version") != FORMAT_VERSION:
            raise TraceFormatError(
                f"{path}: trace format version {meta.get('format_version')!r}; this version of "
                f"hybrid reads version {FORMAT_VERSION} only")
        missing = [k for k in META_FIELDS if k not in meta]
        if missing:
            raise TraceFormatError(f"{path}: trace metadata lacks the fields {missing}")
        _check_contents(path, arrays, meta)
        return cls(t=arrays["t"], j=arrays["j"], x=arrays["x"], modes=arrays["modes"],
                   agents=meta["agents"], location_names=meta["location_names"],
                   events=[Event(**e) for e in meta["events"]],
                   sliding=[SlidingInterval(**s) for s in meta["sliding"]], stats=meta["stats"],
                   params=meta["params"], semantics=meta["semantics"], status=meta["status"],
                   message=meta["message"], zeno_detected=meta["zeno_detected"])

    def __repr__(self):
        return (f"Trace(status={self.status!r}, samples={self.t.size}, events={len(self.events)}, "
                f"t=[{self.t[0]:g}, {self.t[-1]:g}])")


#: The message of a finished run names the end time it reached.
_REACHED = re.compile(r"^reached t=(\S+)$")


def _check_contents(path, arrays, meta):
    """Raise `TraceFormatError` naming the first inconsistency of a trace file."""
    def bad(what):
        raise TraceFormatError(f"{path}: {what}")

    # Times in messages go through float(): the repr of a numpy scalar is
    # 'np.float64(0.2)' (numpy >= 2), not the number a reader wants.

    t, j, x, modes = arrays["t"], arrays["j"], arrays["x"], arrays["modes"]
    if meta["status"] not in STATUSES:
        bad(f"status {meta['status']!r} is not one of {STATUSES}")
    if not isinstance(meta["message"], str):
        bad(f"message {meta['message']!r} is not text")
    for name, arr, ndim, kinds in (("t", t, 1, "fi"), ("j", j, 1, "iu"), ("x", x, 2, "fi"),
                                   ("modes", modes, 2, "iu")):
        if arr.ndim != ndim:
            bad(f"array {name} has shape {arr.shape}; it must be {ndim}-D")
        if arr.dtype.kind not in kinds:
            bad(f"array {name} has dtype {arr.dtype}; expected {'integers' if 'u' in kinds else 'numbers'}")
    n = t.shape[0]
    if n == 0:
        bad("the trace has no samples")
    if x.shape[0] != n or modes.shape[0] != n or j.shape[0] != n:
        bad(f"arrays t, j, x, modes have different lengths ({n}, {j.shape[0]}, {x.shape[0]}, "
            f"{modes.shape[0]})")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        bad("t must be finite and non-decreasing")
    if np.any(np.diff(j) < 0):
        bad("the jump counts j must be non-decreasing")
    finite = np.isfinite(x)
    if not finite.all():
        k = int(np.flatnonzero(~finite.all(axis=1))[0])
        bad(f"x holds {int((~finite).sum())} non-finite values (first at sample {k}, t={float(t[k])!r}); "
            "the engine never stores a non-finite state")
    agents, names = meta["agents"], meta["location_names"]
    if not isinstance(agents, list) or not all(isinstance(a, str) for a in agents):
        bad("agents must be a list of labels")
    if not isinstance(names, list) or len(names) != len(agents):
        bad(f"location_names must give one list per agent ({len(agents)} agents)")
    if modes.shape[1] != len(agents):
        bad(f"modes has {modes.shape[1]} columns for {len(agents)} agents")
    for i, (label, locs) in enumerate(zip(agents, names)):
        col = modes[:, i]
        if col.min() < 0 or col.max() >= len(locs):
            bad(f"mode indices of agent {label!r} range over [{col.min()}, {col.max()}]; "
                f"it has {len(locs)} locations {locs}")
    for kind, record, items in (("event", Event, meta["events"]), ("sliding interval", SlidingInterval,
                                                                    meta["sliding"])):
        want = {f.name for f in fields(record)}
        if not isinstance(items, list):
            bad(f"{kind}s must be a list")
        for n_item, item in enumerate(items):
            if not isinstance(item, dict) or set(item) != want:
                bad(f"{kind} {n_item} {item!r} must have exactly the fields {sorted(want)}")
            if item["agent"] not in agents:
                bad(f"{kind} {n_item} names agent {item['agent']!r}, not one of {agents}")
    for n_item, e in enumerate(meta["events"]):
        if not (t[0] <= e["t"] <= t[-1]):
            bad(f"event {n_item} at t={e['t']!r} lies outside the samples [{float(t[0])!r}, {float(t[-1])!r}]")
    if meta["status"] == "finished":
        match = _REACHED.match(meta["message"])
        try:
            end = float(match.group(1)) if match else None
        except ValueError:
            end = None
        if end is None:
            bad(f"status 'finished' with message {meta['message']!r}; a finished run says "
                "'reached t=<end>'")
        if t[-1] != end:
            bad(f"status 'finished' claims to have reached t={end!r} but the samples end at "
                f"t={float(t[-1])!r}: the trace is cut short")
