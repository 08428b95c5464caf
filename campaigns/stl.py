"""Signal Temporal Logic requirements over the runs of the formation model.

A requirement is an STL formula over the run's signals, monitored with
`rtamt` in its discrete-time offline semantics on the samples; its value is
the quantitative robustness of the whole trace at ``t = 0`` (the standard
space robustness of Donzé and Maler: ``x >= c`` has robustness ``x - c``,
``always`` takes the minimum, ``eventually`` the maximum, ``not`` the
negation; negative = violated).

**Time bounds are seconds of simulated time.** rtamt counts samples unless it
is told the sampling period; :func:`compile_requirement` sets it (in integer
nanoseconds, so that ``0.01`` s is exact), hence ``eventually[0:30]`` means
30 s whatever ``t_s`` is. A bound that is not a multiple of the sampling
period is refused.

**Bounded before any run** (:func:`check_formula`). rtamt keeps a buffer of
``bound / dt`` samples per temporal operator and parses and evaluates the
formula recursively, so a formula is refused, with one line, when a time
bound is negative, reversed (``[5:1]``), or beyond the run (a bound longer
than the run monitors nothing it can see, and ``1e12`` s would allocate
terabytes); when it has more than :data:`MAX_SPEC_OPERATORS` operators or
nests deeper than :data:`MAX_SPEC_DEPTH` (rtamt's recursion); and when it is
not a requirement over the run's signals (an assignment ``x = 5``, several
statements, or no signal at all).

**Signals** (:func:`signal_names`): for follower ``i`` (0-based) every
per-follower signal of :func:`formation_model.signals` as ``NAME_i``
(``z1_0``, ``eps_f_1``, ``eps_rdv_0``, ``gamma_2``, ``d_c_0``, ``z2_1``,
``v_L_hat_0``, ``omega_L_hat_0``, ``d1_0``, ``d2_0``), ``clearance_i`` (the
distance from follower ``i`` to the nearest robot, leader included, or
obstacle [m]), ``mode_i`` (0 following, 1 rendezvous, 2 avoidance); the
leader's inputs ``v_L``, ``omega_L``; and ``t`` [s]. ``gamma_i`` is
undefined while nobody takes part in an avoidance; it is offered as 0 there
(no avoidance, no orientation error to correct). ``d_c_i`` is ``+inf`` then,
which rtamt propagates (``d_c_0 >= 1`` holds with robustness ``+inf``).

**Hybrid time.** A trace stores two samples at a jump instant (before and
after) and, in continuous time, extra samples at events between grid points.
Such a trace is not uniformly sampled: it is resampled onto the uniform grid
``k dt`` (``dt`` the scenario's ``t_s``), each grid point taking the last
sample at or before it, i.e. the value after the jumps of that instant
(zero-order hold, right-continuous). On a uniform trace without jumps this is
the identity. Violations that last less than one ``dt`` between grid points
(continuous semantics) are therefore not seen.

References
----------
A. Donzé, O. Maler, "Robust satisfaction of temporal logic over real-valued
signals", FORMATS 2010; D. Ničković, T. Yamaguchi, "RTAMT: online robustness
monitors from STL", ATVA 2020.
"""

from __future__ import annotations

import functools
import logging
import math
import re
from dataclasses import dataclass

import numpy as np

from formation_model.scenario import ScenarioError

__all__ = ["Requirement", "SpecError", "PER_FOLLOWER_SIGNALS", "signal_names", "compile_requirement",
           "trace_signals", "resample_uniform", "robustness_of_trace", "check_formula", "MAX_SPEC_OPERATORS",
           "MAX_SPEC_DEPTH", "MAX_SPEC_CHARS"]

#: Per-follower signals of ``formation_model.signals`` offered as ``NAME_i``
#: (arrays of shape (n, n_followers)).
PER_FOLLOWER_SIGNALS = ("z1", "eps_f", "eps_rdv", "gamma", "d_c", "z2", "clearance", "v_L_hat",
                        "omega_L_hat", "d1", "d2")
#: Run-wide signals: the leader's true inputs and the time.
RUN_SIGNALS = ("v_L", "omega_L", "t")
#: Integer nanoseconds per second: rtamt's finest time unit; a sampling
#: period given in it is exact for every ``t_s`` of the form ``k * 1e-9``.
_NS = 10 ** 9
#: Relative slack on a grid instant when picking the last sample at or before
#: it: grid times ``k dt`` and stored times ``k t_s`` may differ in the last bits.
_GRID_SLACK = 1e-9
#: Most operators (logical, temporal, comparison, arithmetic) in a formula.
#: rtamt's parser and monitor recurse once per operator of a chain (3000
#: ``and`` terms overflow Python's stack); 200 nested ``always`` already do,
#: 150 do not. A requirement of the paper's kind has a few dozen.
MAX_SPEC_OPERATORS = 100
#: Deepest nesting of parentheses and prefix operators (``not``, ``always``,
#: ...) in a formula: 1000 parentheses or 500 ``not`` overflow the stack.
MAX_SPEC_DEPTH = 32
#: Most characters of a formula (the operators and depth are counted on it).
MAX_SPEC_CHARS = 10_000
#: Characters of a formula an error message quotes (the line stays readable).
_SHOWN_CHARS = 80
#: Seconds per time unit rtamt accepts in a bound (``[0:5s]``, ``[0:500ms]``);
#: a bare number is seconds here (the module docstring).
_UNITS = {"": 1.0, "s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
#: Prefix operators of rtamt's STL: each nests its operand one level deeper.
_PREFIX = {"not", "always", "eventually", "historically", "once", "prev", "next", "rise", "fall",
           "abs", "sqrt", "exp", "G", "F", "H", "O", "X", "!"}
#: Infix keywords of rtamt's STL (their symbols are counted as symbol runs).
_INFIX = {"and", "or", "implies", "iff", "xor", "until", "since", "unless", "U", "S", "precedes"}
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*|[0-9.]+(?:[eE][-+]?[0-9]+)?[a-z]*|[&|!<>=+*/-]+|\S")
_BOUND = re.compile(r"\[([^\[\]]*)\]")
_BOUND_END = re.compile(r"\s*([-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?)\s*([a-z]*)\s*")


class SpecError(ScenarioError):
    """A formula that cannot be monitored: syntax, unknown signal or time bound.

    A :class:`formation_model.ScenarioError` (field ``--spec``, the formula,
    the rule), so that the command line reports it as bad input.

    Attributes
    ----------
    formula : str
    reason : str
        rtamt's message (parse error) or the rule broken.
    signals : tuple of str
        The signals a formula may use.
    """

    def __init__(self, formula, reason, signals):
        self.formula, self.reason, self.signals = formula, reason, tuple(signals)
        shown = formula if not isinstance(formula, str) or len(formula) <= _SHOWN_CHARS \
            else formula[:_SHOWN_CHARS] + "..."
        super().__init__("--spec", shown, f"{reason}; signals: {', '.join(self.signals)}")


def signal_names(n_followers):
    """The signal names a formula may use, for ``n_followers`` followers.

    Returns
    -------
    tuple of str
        ``NAME_i`` for every per-follower signal, ``mode_i``, then ``v_L``,
        ``omega_L``, ``t``.
    """
    per = tuple(f"{name}_{i}" for name in PER_FOLLOWER_SIGNALS + ("mode",) for i in range(n_followers))
    return per + RUN_SIGNALS


@dataclass(frozen=True)
class Requirement:
    """A compiled STL requirement (picklable: the rtamt monitor is rebuilt per process).

    Attributes
    ----------
    formula : str
        rtamt STL syntax, time bounds in seconds.
    variables : tuple of str
        Signals the formula uses (a subset of :func:`signal_names`).
    dt : float
        Sampling period of the monitor [s].
    """

    formula: str
    variables: tuple
    dt: float

    @property
    def dt_ns(self):
        """Sampling period in integer nanoseconds (what rtamt is given)."""
        return int(round(self.dt * _NS))

    def robustness(self, t, values):
        """Robustness at ``t = 0`` of the formula on uniformly sampled signals.

        Parameters
        ----------
        t : array_like, shape (n,)
            Uniform time grid with step ``dt`` starting at 0 [s].
        values : dict of str -> array_like, shape (n,)
            At least the signals of ``variables``.

        Returns
        -------
        float
            Negative = violated.
        """
        monitor = _monitor(self.formula, self.variables, self.dt_ns)
        data = {"time": np.asarray(t, float).tolist()}
        for name in self.variables:
            data[name] = np.asarray(values[name], float).tolist()
        return float(monitor.evaluate(data)[0][1])


def _new_spec(formula, variables, dt_ns):
    import rtamt

    spec = rtamt.StlDiscreteTimeSpecification()
    for name in variables:
        spec.declare_var(name, "float")
    spec.spec = formula
    spec.set_sampling_period(dt_ns, "ns", 0.1)
    spec.parse()
    return spec


@functools.lru_cache(maxsize=32)
def _monitor(formula, variables, dt_ns):
    # One parsed monitor per process and formula: parsing (ANTLR) costs more
    # than evaluating short traces; offline evaluation keeps no state between calls.
    return _new_spec(formula, variables, dt_ns)


def compile_requirement(formula, n_followers, dt, horizon=None):
    """Parse and check a formula before any run.

    Parameters
    ----------
    formula : str
        rtamt STL, e.g. ``"always[0:60](clearance_0 >= 0.3)"``; time bounds [s].
    n_followers : int
    dt : float
        Sampling period of the monitor, the scenario's ``t_s`` [s].
    horizon : float, optional
        Length of the runs, the scenario's ``duration`` [s]: no time bound
        may reach beyond it.

    Returns
    -------
    Requirement

    Raises
    ------
    SpecError
        Syntax error (rtamt's message), unknown signal, a time bound that is
        not a multiple of ``dt``, any refusal of :func:`check_formula`, an
        assignment or a formula that reads no signal; the message lists the
        signals.
    """
    import rtamt

    names = signal_names(n_followers)
    if not isinstance(formula, str) or not formula.strip():
        raise SpecError(formula, "empty formula", names)
    if not (dt > 0 and math.isfinite(dt)):
        raise SpecError(formula, f"sampling period {dt!r} must be > 0 s", names)
    check_formula(formula, names, horizon)
    logger = logging.getLogger()
    level = logger.level
    # rtamt logs a warning before failing on an undeclared name; the
    # SpecError below says it better.
    logger.setLevel(logging.ERROR)
    try:
        spec = _new_spec(formula, names, int(round(dt * _NS)))
        if len(spec.ast.specs) != 1 or spec.ast.out_var != _RTAMT_OUT:
            raise SpecError(formula, "not a requirement over the run's signals: an assignment (NAME = ...) "
                            "or several statements; give one formula, comparing with ==, <=, >=", names)
        used = tuple(n for n in names if n in spec.ast.vars and _mentions(formula, n))
        # Time bounds are converted (and refused if not multiples of dt)
        # only on evaluation: evaluate on two samples now.
        data = {"time": [0.0, dt], **{n: [0.0, 0.0] for n in used}}
        spec.evaluate(data)
    except KeyError as exc:
        raise SpecError(formula, f"unknown signal {exc.args[0]!r}", names) from None
    except RecursionError:  # check_formula's limits should keep rtamt below this
        raise SpecError(formula, f"nested too deeply for rtamt (at most {MAX_SPEC_DEPTH} levels and "
                        f"{MAX_SPEC_OPERATORS} operators)", names) from None
    except rtamt.RTAMTException as exc:
        raise SpecError(formula, str(exc).replace("RTAMT Exception:", "").strip(), names) from None
    finally:
        logger.setLevel(level)
    if not used:
        raise SpecError(formula, "not a requirement over the run's signals: it reads none", names)
    return Requirement(formula, used, float(dt))


#: The output variable rtamt gives a formula that assigns none.
_RTAMT_OUT = "out"


def check_formula(formula, names=(), horizon=None):
    """Refuse, before rtamt sees it, a formula too large or with unusable time bounds.

    Parameters
    ----------
    formula : str
    names : sequence of str
        The signals (listed in the error).
    horizon : float, optional
        Length of the run [s]; a time bound beyond it is refused.

    Raises
    ------
    SpecError
        More than :data:`MAX_SPEC_CHARS` characters, :data:`MAX_SPEC_OPERATORS`
        operators or :data:`MAX_SPEC_DEPTH` levels of nesting; a time bound
        that is not ``[LO:HI]`` of finite numbers (seconds, or with a unit
        s, ms, us, ns), negative, reversed, or longer than ``horizon``.
    """
    if len(formula) > MAX_SPEC_CHARS:
        raise SpecError(formula, f"{len(formula)} characters; at most {MAX_SPEC_CHARS}", names)
    operators = depth = deepest = 0
    open_prefix = []  # per parenthesis level: prefix operators waiting for their operand
    pending = 0
    for tok in _TOKEN.findall(_BOUND.sub(" ", formula)):
        if tok == "(":
            open_prefix.append(pending)
            depth += 1 + pending
            pending = 0
        elif tok == ")":
            depth -= 1 + (open_prefix.pop() if open_prefix else 0)
        elif tok in _PREFIX:
            operators += 1
            pending += 1
        elif tok in _INFIX or tok[0] in "&|!<>=+*/-":
            operators += 1
            pending = 0
        else:
            # An operand: the prefix operators before it end with it (``not not x``).
            deepest = max(deepest, depth + pending)
            pending = 0
        deepest = max(deepest, depth)
    if operators > MAX_SPEC_OPERATORS:
        raise SpecError(formula, f"{operators} operators; at most {MAX_SPEC_OPERATORS} (rtamt recurses "
                        "once per operator)", names)
    if deepest > MAX_SPEC_DEPTH:
        raise SpecError(formula, f"nested {deepest} levels deep; at most {MAX_SPEC_DEPTH} (rtamt recurses "
                        "once per level)", names)
    for match in _BOUND.finditer(formula):
        parts = re.split(r"[:,]", match.group(1))
        ends = [_BOUND_END.fullmatch(p) for p in parts]
        if len(parts) != 2 or not all(ends) or any(e.group(2) not in _UNITS for e in ends):
            raise SpecError(formula, f"time bound [{match.group(1)}] must be [LO:HI], numbers of seconds "
                            "(or with a unit: s, ms, us, ns)", names)
        lo, hi = (float(e.group(1)) * _UNITS[e.group(2)] for e in ends)
        text = f"time bound [{match.group(1)}]"
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise SpecError(formula, f"{text} must be finite", names)
        if lo < 0:
            raise SpecError(formula, f"{text} is negative; bounds are delays >= 0 s", names)
        if lo > hi:
            raise SpecError(formula, f"{text} is reversed; must be LO <= HI", names)
        if horizon is not None and hi > horizon * (1 + _GRID_SLACK):
            raise SpecError(formula, f"{text} reaches beyond the run's {horizon:g} s", names)


def _mentions(formula, name):
    return re.search(rf"(?<![A-Za-z0-9_]){re.escape(name)}(?![A-Za-z0-9_])", formula) is not None


def resample_uniform(t, dt):
    """Indices of the samples that represent the uniform grid ``k dt``.

    Parameters
    ----------
    t : array_like, shape (n,)
        Hybrid time axis (non-decreasing; jump instants repeated) [s].
    dt : float
        Grid step [s].

    Returns
    -------
    grid : ndarray, shape (m,)
        ``k dt`` for ``k = 0 .. floor((t[-1] - t[0]) / dt)``, shifted by ``t[0]``.
    index : ndarray of int, shape (m,)
        For each grid instant, the last sample at or before it.
    """
    t = np.asarray(t, float)
    m = int(math.floor((t[-1] - t[0]) / dt + _GRID_SLACK)) + 1
    grid = t[0] + dt * np.arange(m)
    index = np.searchsorted(t, grid + _GRID_SLACK * dt, side="right") - 1
    return grid, np.maximum(index, 0)


def trace_signals(trace, dt=None):
    """The signals of a run, on the uniform grid of the monitor.

    Parameters
    ----------
    trace : hybrid.Trace
        A run of :func:`formation_model.simulate_scenario`.
    dt : float, optional
        Grid step [s]; default the run's ``t_s``.

    Returns
    -------
    grid : ndarray, shape (m,)
    values : dict of str -> ndarray, shape (m,)
        Every name of :func:`signal_names`.
    """
    from formation_model import LOCATIONS, signals

    sig = signals(trace)
    dt = float(trace.params["t_s"] if dt is None else dt)
    grid, idx = resample_uniform(trace.t, dt)
    values = {}
    for name in PER_FOLLOWER_SIGNALS:
        arr = np.asarray(sig[name], float)[idx]
        if name == "gamma":
            arr = np.where(np.isnan(arr), 0.0, arr)
        for i in range(arr.shape[1]):
            values[f"{name}_{i}"] = arr[:, i]
    code = {name: k for k, name in enumerate(LOCATIONS)}
    modes = np.vectorize(code.__getitem__, otypes=[float])(np.asarray(sig["mode"])[idx])
    for i in range(modes.shape[1]):
        values[f"mode_{i}"] = modes[:, i]
    values["v_L"] = np.asarray(sig["v_L"], float)[idx]
    values["omega_L"] = np.asarray(sig["omega_L"], float)[idx]
    values["t"] = grid
    return grid, values


def robustness_of_trace(requirement, trace):
    """Robustness of a requirement on a run (see the module docstring for the grid).

    Parameters
    ----------
    requirement : Requirement
    trace : hybrid.Trace

    Returns
    -------
    float
    """
    grid, values = trace_signals(trace, requirement.dt)
    return requirement.robustness(grid - grid[0], values)
