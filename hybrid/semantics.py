"""The two execution semantics of a hybrid system declaration.

One declaration serves both: `Continuous` integrates with event location and
Filippov sliding, `Sampled` evaluates guards and control laws at the samples
``t_k = t0 + k ts`` only and holds the control between them.
"""

import math
from dataclasses import asdict, dataclass, field

import numpy as np

__all__ = ["Continuous", "Sampled", "SLIDING_TREATMENTS", "SAMPLE_COUNT_RTOL", "MIN_RTOL", "MAX_RTOL"]

SLIDING_TREATMENTS = ("filippov", "boundary_layer", "none")
#: Round-off allowance when counting samples: a span that is a whole number of
#: ``ts`` up to round-off gets no extra, nearly empty sample.
SAMPLE_COUNT_RTOL = 1e-9
_IVP_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")


#: Largest relative tolerance accepted: beyond it an error estimate is no
#: longer small against the solution and the results mean nothing.
MAX_RTOL = 0.1
#: Smallest relative tolerance accepted: below a few ulps of double precision
#: the step-size control cannot meet it (scipy warns and clamps at 100 eps).
MIN_RTOL = 100 * np.finfo(float).eps


def _number(name, value, owner):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{owner}.{name}: {value!r} must be a number")


def _positive(name, value, owner):
    _number(name, value, owner)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{owner}.{name}: {value!r} must be a finite number > 0")


def _tolerances(rtol, atol, owner):
    _positive("rtol", rtol, owner)
    _positive("atol", atol, owner)
    if not MIN_RTOL <= rtol <= MAX_RTOL:
        raise ValueError(f"{owner}.rtol: {rtol!r} must lie in [{MIN_RTOL:.3g}, {MAX_RTOL:g}] "
                         "(a relative tolerance is small against 1 and above round-off)")


def _count(name, value, owner, low):
    _number(name, value, owner)
    if int(value) != value or value < low:
        raise ValueError(f"{owner}.{name}: {value!r} must be an integer >= {low}")


@dataclass(frozen=True)
class Continuous:
    """Continuous-time semantics on `scipy.integrate.solve_ivp` with events.

    Parameters
    ----------
    rtol, atol : float
        Integration tolerances passed to ``solve_ivp``.
    method : str
        A ``solve_ivp`` method name.
    sliding : {'filippov', 'boundary_layer', 'none'}
        Treatment of the ``sign()`` discontinuity surfaces: exact Filippov
        sliding (equivalent dynamics, Piiroinen & Kuznetsov 2008), a
        saturation ``clip(s / boundary_width, -1, 1)``, or plain
        ``sign(s)`` integrated as is (the chattering baseline).
    boundary_width : float
        Width of the boundary layer, in the surface's units.
    max_step : float
        Largest solver step, s.
    event_tol : float
        At an event instant an atom counts as holding when its violation is
        ``<= event_tol`` (absolute, in the units of the atom's function): the
        root finder leaves the crossing atom at zero only up to its accuracy.
        Surfaces closer to zero than this at a mode change are tested for
        sliding.
    max_jumps_per_instant : int
        Cap on edges fired at one instant; beyond it the run ends with
        status ``'instantaneous_loop'``.
    zeno_tail : int
        Number of consecutive shrinking inter-event intervals that, once the
        last one is shorter than ``zeno_dwell``, end the run as ``'zeno'``.
    zeno_dwell : float or None
        Interval length below which a geometric tail is taken as Zeno;
        default ``1e-4 * (t_end - t0)``.
    max_nfev_per_second : float or None
        Work budget: a run that needs more right-hand-side evaluations than
        ``max_nfev_per_second * (t - t0 + 1 s)`` by simulated time ``t``
        ends as ``'solver_failed'`` naming the cause (a solver crawling on
        stiff or exploding dynamics ends instead of running for hours).
        None disables the budget. The default is ~100 times what the
        formation ``paper`` run needs (about 1000 per simulated second).
    max_crawl_evals : int or None
        A run whose solver spends more right-hand-side evaluations than this
        while simulated time advances by less than ``CRAWL_RTOL * max(1,
        |t|)`` (`hybrid.engine`) ends as ``'stalled'``, naming its sliding
        set: the step size collapsed, and the run would crawl for minutes
        or hours (it may escape the crawl eventually; None lets it try). A
        healthy run spends some hundreds to thousands per simulated second.
    solve_ivp_kwargs : dict
        Further options passed through to ``solve_ivp``.
    """

    rtol: float = 1e-9
    atol: float = 1e-11
    method: str = "RK45"
    sliding: str = "filippov"
    boundary_width: float = 1e-3
    max_step: float = np.inf
    event_tol: float = 1e-9
    max_jumps_per_instant: int = 100
    zeno_tail: int = 10
    zeno_dwell: float | None = None
    max_nfev_per_second: float | None = 1e5
    max_crawl_evals: int | None = 20_000
    solve_ivp_kwargs: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.sliding not in SLIDING_TREATMENTS:
            raise ValueError(f"Continuous.sliding: {self.sliding!r} is not one of {SLIDING_TREATMENTS}")
        if self.method not in _IVP_METHODS:
            raise ValueError(f"Continuous.method: {self.method!r} is not one of {_IVP_METHODS}")
        _tolerances(self.rtol, self.atol, "Continuous")
        for name in ("boundary_width", "max_step", "event_tol"):
            value = getattr(self, name)
            if not (value == np.inf and name == "max_step"):
                _positive(name, value, "Continuous")
        _count("max_jumps_per_instant", self.max_jumps_per_instant, "Continuous", 1)
        _count("zeno_tail", self.zeno_tail, "Continuous", 3)
        if self.zeno_dwell is not None:
            _positive("zeno_dwell", self.zeno_dwell, "Continuous")
        if self.max_nfev_per_second is not None:
            _positive("max_nfev_per_second", self.max_nfev_per_second, "Continuous")
        if self.max_crawl_evals is not None:
            _count("max_crawl_evals", self.max_crawl_evals, "Continuous", 1)
        if not isinstance(self.solve_ivp_kwargs, dict):
            raise ValueError(f"Continuous.solve_ivp_kwargs: {self.solve_ivp_kwargs!r} must be a dict")

    name = "continuous"

    def to_dict(self):
        """JSON-able description recorded in every trace."""
        d = asdict(self)
        d["max_step"] = None if self.max_step == np.inf else self.max_step
        return {"name": "continuous", **d}


@dataclass(frozen=True)
class Sampled:
    """Sampled-data semantics with zero-order hold.

    Parameters
    ----------
    ts : float
        Sampling time, s. Guards and control laws are evaluated at
        ``t_k = t0 + k ts`` only.
    surface_tol : float
        At a sample, ``|s_j| <= surface_tol`` counts as being on the surface
        (``sigma_j = 0``); elsewhere ``sigma_j = sign(s_j)``. This is the
        stated tolerance that replaces "``s = 0``" of the continuous model.
    plant_method : str
        ``'rk4'`` (fixed-step classical Runge-Kutta, ``substeps`` per sample)
        or a ``solve_ivp`` method name (adaptive, with ``rtol``/``atol``).
    substeps : int
        RK4 steps per sampling interval.
    rtol, atol : float
        Tolerances of an adaptive ``plant_method``.
    max_jumps_per_instant : int
        Cap on edges fired at one sample.
    max_memory_bytes : float
        Limit on the sample buffers of a run or batch, estimated before any
        work as ``B (n_samples + 1) (n_state + n_agents + 1) 8`` bytes (the
        traces need as much again); a larger simulation is refused with the
        estimate (raise the limit to allow it, or simulate in chunks).
    """

    ts: float = 0.01
    surface_tol: float = 1e-3
    plant_method: str = "rk4"
    substeps: int = 1
    rtol: float = 1e-8
    atol: float = 1e-10
    max_jumps_per_instant: int = 100
    max_memory_bytes: float = 4e9

    def __post_init__(self):
        _positive("ts", self.ts, "Sampled")
        _positive("max_memory_bytes", self.max_memory_bytes, "Sampled")
        _number("surface_tol", self.surface_tol, "Sampled")
        _tolerances(self.rtol, self.atol, "Sampled")
        if self.surface_tol < 0 or not np.isfinite(self.surface_tol):
            raise ValueError(f"Sampled.surface_tol: {self.surface_tol!r} must be a finite number >= 0")
        if self.plant_method != "rk4" and self.plant_method not in _IVP_METHODS:
            raise ValueError(
                f"Sampled.plant_method: {self.plant_method!r} is not 'rk4' or one of {_IVP_METHODS}")
        _count("substeps", self.substeps, "Sampled", 1)
        _count("max_jumps_per_instant", self.max_jumps_per_instant, "Sampled", 1)

    name = "sampled"

    def n_samples(self, t_span):
        """Number of sampling intervals over ``t_span`` (float: may be huge)."""
        return math.ceil((t_span[1] - t_span[0]) / self.ts - SAMPLE_COUNT_RTOL) \
            if math.isfinite((t_span[1] - t_span[0]) / self.ts) else math.inf

    def buffer_bytes(self, t_span, n_runs, n_state, n_agents):
        """Bytes of the sample buffers of ``n_runs`` runs (see ``max_memory_bytes``)."""
        return float(n_runs) * (float(self.n_samples(t_span)) + 1.0) * (n_state + n_agents + 1) * 8.0

    def to_dict(self):
        """JSON-able description recorded in every trace."""
        return {"name": "sampled", **asdict(self)}
