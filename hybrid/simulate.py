"""The simulation drivers: validate the input, then run one semantics.

`simulate` runs one run; `simulate_batch` runs a batch of independent runs
of one declaration in sampled-data semantics (docs/design.md §5). A sampled
`simulate` is a batch of one: the same code path.
"""

from collections.abc import Mapping

import numpy as np

from .automaton import Automaton, DeclarationError, System
from .batch import BatchParams
from .engine import run_continuous, run_sampled
from .semantics import Continuous, Sampled

__all__ = ["simulate", "simulate_batch"]

#: Allowed values of ``progress``.
_PROGRESS = (False, True, "auto")


def simulate(system, x0, mode0=None, t_span=(0.0, 1.0), params=None, semantics=None,
             t_eval=None, progress=False):
    """Simulate a hybrid automaton or system.

    Parameters
    ----------
    system : Automaton or System
    x0 : array_like, shape (n_state,)
        Initial continuous state.
    mode0 : str, sequence of str or None
        Initial location: one name for every agent, one name per agent, or
        None for each automaton's first location. In every case guards that
        hold at ``t0`` are taken at once (urgent semantics), so a declaration
        whose edges encode an initial-mode rule selects the mode itself.
    t_span : (float, float)
        Start and end time, s.
    params : dict, optional
        Passed to every callback as ``p`` and recorded in the trace.
    semantics : Continuous or Sampled, optional
        Default ``Continuous()``.
    t_eval : array_like, optional
        Continuous semantics: times at which to store the state (event
        instants are always stored). Default: every solver step.
    progress : bool or 'auto'
        Show a tqdm progress bar (``'auto'``: once the run has lasted 2 s).
        Sampled: samples done; continuous: simulated time and RHS
        evaluations so far.

    Returns
    -------
    Trace
        With ``status`` one of `STATUSES` and a ``message``; a failed run
        returns the trace up to the failure.

    Raises
    ------
    ValueError
        For invalid input (named field, value and rule), before any work;
        `DeclarationError` for a declaration that cannot run (a flow of the
        wrong shape, a batched system in continuous time).
    """
    system = _system(system)
    semantics = Continuous() if semantics is None else semantics
    _check_semantics(semantics, "simulate")
    params = {} if params is None else params
    if not isinstance(params, Mapping):
        raise TypeError(f"simulate params: expected a dict, got {type(params).__name__}")
    t0, t1 = _span(t_span, "simulate")
    x0 = _state(x0, "simulate x0")
    modes = _initial_modes(system, mode0, "simulate mode0")
    _check_progress(progress, "simulate")
    if t_eval is not None:
        if semantics.name == "sampled":
            raise ValueError("simulate t_eval: sampled semantics stores every sample; leave t_eval None")
        t_eval = np.asarray(t_eval, dtype=float)
        if t_eval.ndim != 1 or np.any(np.diff(t_eval) <= 0) or t_eval.min() < t0 or t_eval.max() > t1:
            raise ValueError("simulate t_eval: must be strictly increasing and inside t_span")
    if semantics.name == "sampled":
        _check_sampled(system, semantics)
        _check_memory(semantics, (t0, t1), 1, x0.size, system.n_agents, "simulate")
        _check_shapes(system, t0, x0[None, :], [dict(params)], [modes], "simulate x0")
        return run_sampled(system, x0[None, :], [modes], (t0, t1), [params], semantics, progress)[0]
    if system.batched:
        raise DeclarationError("simulate: a System(batched=True) runs under Sampled semantics only "
                               "(continuous time locates each run's events on its own)")
    _check_shapes(system, t0, x0[None, :], [dict(params)], [modes], "simulate x0")
    return run_continuous(system, x0, modes, (t0, t1), params, semantics, t_eval, progress)


def simulate_batch(system, x0, mode0=None, t_span=(0.0, 1.0), params=None, semantics=None,
                   progress=False, reduce=None):
    """Simulate a batch of independent sampled-data runs of one declaration.

    Parameters
    ----------
    system : Automaton or System
        With ``System(..., batched=True)`` every callback is evaluated once
        per sample for all active runs (see `BatchParams` and
        ``docs/interfaces.md``); otherwise once per run.
    x0 : array_like, shape (B, n_state)
        Initial state of each run.
    mode0 : None, str, sequence of str, or sequence of B sequences of str
        As in `simulate` for every run, or one list of names per run.
    t_span : (float, float)
        Start and end time, s, shared by the runs.
    params : sequence of B dicts, optional
        Each run's parameters (default: empty dicts).
    semantics : Sampled, optional
        Default ``Sampled()``.
    progress : bool or 'auto'
        Progress bar over the samples of all runs.
    reduce : callable, optional
        ``reduce(trace) -> row``: each run's trace is reduced as soon as it
        is built and only the rows are returned, so a chunk of runs never
        holds all its traces at once.

    Returns
    -------
    list
        One `Trace` (or ``reduce(trace)``) per run, in batch order. Each run
        has its own status: a run that ends early (``non_finite``,
        ``instantaneous_loop``, ...) stops alone. A run's trace equals bit
        for bit the trace of `simulate` on that run alone.
    """
    system = _system(system)
    semantics = Sampled() if semantics is None else semantics
    if not isinstance(semantics, Sampled):
        raise ValueError(f"simulate_batch semantics: {semantics!r} must be Sampled(...); continuous "
                         "runs locate their own events: call simulate once per run")
    _check_sampled(system, semantics)
    X0 = np.array(x0, dtype=float) if not isinstance(x0, np.ndarray) else x0.astype(float, copy=True)
    if X0.ndim != 2 or X0.shape[0] == 0 or X0.shape[1] == 0:
        raise ValueError(f"simulate_batch x0: shape {X0.shape} must be (B, n_state) with B >= 1")
    if not np.all(np.isfinite(X0)):
        rows = np.flatnonzero(~np.all(np.isfinite(X0), axis=1)).tolist()
        raise ValueError(f"simulate_batch x0: rows {rows} are not finite")
    B = X0.shape[0]
    params = [{}] * B if params is None else list(params)
    if len(params) != B:
        raise ValueError(f"simulate_batch params: {len(params)} dicts for {B} runs; give one per run")
    for b, p in enumerate(params):
        if not isinstance(p, Mapping):
            raise TypeError(f"simulate_batch params[{b}]: expected a dict, got {type(p).__name__}")
    t0, t1 = _span(t_span, "simulate_batch")
    _check_progress(progress, "simulate_batch")
    if reduce is not None and not callable(reduce):
        raise TypeError(f"simulate_batch reduce: {reduce!r} is not callable")
    if mode0 is not None and not isinstance(mode0, str) and len(mode0) == B and B and all(
            not isinstance(m, str) and m is not None for m in mode0):
        modes = [_initial_modes(system, m, f"simulate_batch mode0[{b}]") for b, m in enumerate(mode0)]
    else:
        modes = [_initial_modes(system, mode0, "simulate_batch mode0")] * B
    _check_memory(semantics, (t0, t1), B, X0.shape[1], system.n_agents, "simulate_batch")
    _check_shapes(system, t0, X0, [dict(p) for p in params], modes, "simulate_batch x0")
    return run_sampled(system, X0, modes, (t0, t1), params, semantics, progress, reduce)


# ---------------------------------------------------------------------------- checks


def _system(system):
    if isinstance(system, Automaton):
        system = System([system])
    if not isinstance(system, System):
        raise TypeError(f"simulate system: expected an Automaton or System, got {type(system).__name__}")
    return system


def _check_semantics(semantics, where):
    if not isinstance(semantics, (Continuous, Sampled)):
        raise TypeError(f"{where} semantics: expected Continuous(...) or Sampled(...), got {semantics!r}")


def _check_sampled(system, semantics):
    if system.batched and semantics.plant_method != "rk4":
        raise DeclarationError(
            f"Sampled.plant_method: {semantics.plant_method!r} with a batched system; batched runs "
            "need the fixed-step 'rk4' (an adaptive step would be shared by the runs)")


def _check_memory(semantics, t_span, n_runs, n_state, n_agents, where):
    """Refuse a sampled simulation whose sample buffers exceed the limit."""
    need = semantics.buffer_bytes(t_span, n_runs, n_state, n_agents)
    if need > semantics.max_memory_bytes:
        n = semantics.n_samples(t_span)
        raise ValueError(
            f"{where}: {n_runs} run(s) x {n:.4g} samples (t_span {t_span[1] - t_span[0]:.4g} s at "
            f"ts={semantics.ts:g} s) x {n_state + n_agents + 1} numbers need about {need / 2**30:.3g} GiB "
            f"of sample buffers (and as much for the traces), over Sampled.max_memory_bytes="
            f"{semantics.max_memory_bytes:.3g}; shorten the run, raise max_memory_bytes, or simulate "
            "fewer runs at a time (hybrid.chunks)")


def _check_progress(progress, where):
    if not any(progress is v or (isinstance(v, str) and progress == v) for v in _PROGRESS):
        raise ValueError(f"{where} progress: {progress!r} must be True, False or 'auto'")


def _span(t_span, where):
    try:
        t0, t1 = (float(v) for v in t_span)
    except (TypeError, ValueError):
        raise ValueError(f"{where} t_span: {t_span!r} must be two numbers (t0, t1)") from None
    if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
        raise ValueError(f"{where} t_span: {t_span!r} must be finite with t1 > t0")
    return t0, t1


def _state(x0, what):
    try:
        x0 = np.array(x0, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: {x0!r} must be an array of numbers") from None
    if x0.ndim != 1 or x0.size == 0:
        raise ValueError(f"{what}: shape {x0.shape} must be a non-empty 1-D state vector")
    if not np.all(np.isfinite(x0)):
        raise ValueError(f"{what}: {x0.tolist()} must be finite")
    return x0


def _initial_modes(system, mode0, what):
    n = system.n_agents
    if mode0 is None:
        return [0] * n
    if isinstance(mode0, str):
        names = [mode0] * n
    elif isinstance(mode0, (list, tuple, np.ndarray)):
        names = list(mode0)
    else:
        raise ValueError(f"{what}: {mode0!r} must be a location name, a list of names (one per "
                         "agent) or None")
    if len(names) != n:
        raise ValueError(f"{what}: {len(names)} names for {n} agents; give one per agent")
    out = []
    for ag, name in zip(system.agents, names):
        if not isinstance(name, str):
            raise ValueError(f"{what}: {name!r} for agent {ag.label!r} must be a location name "
                             f"(one of {ag.automaton.location_names})")
        try:
            out.append(ag.automaton.index(name))
        except DeclarationError:
            raise ValueError(f"{what}: {name!r} is not a location of agent {ag.label!r} "
                             f"({ag.automaton.location_names})") from None
    return out


def _check_shapes(system, t0, X0, params, modes, what):
    """Evaluate the dynamics once at the start and refuse a wrong shape,
    naming the location (or the system callback) that returned it.

    Every location of a single-run declaration is probed at ``x0`` (side
    vector zero), so a wrong flow is found before the run reaches it. A
    state too short for a flow (``IndexError`` from the user's code) is
    reported as a bad ``x0``.
    """
    n_state = X0.shape[1]
    try:
        if system.batched:
            P = BatchParams(params)
            M = np.array(modes, dtype=np.int64)
            S = np.zeros((X0.shape[0], system.n_agents, max(1, system.n_slots)))
            if system.control is not None:
                dx = system.plant(t0, X0, P, M, system.control(t0, X0, P, M, S))
            else:
                dx = system.flow(t0, X0, P, M, S)
            _shape_ok(np.shape(dx), X0.shape, "System plant" if system.control else "System flow")
            return
        x, p = X0[0], params[0]
        sigma = np.zeros((system.n_agents, max(1, system.n_slots)))
        if system.vectorized:
            dx = system.rhs(t0, x, p, np.array(modes[0], dtype=np.int64), sigma)
            _shape_ok(np.shape(dx), x.shape, "System plant" if system.control else "System flow")
            return
        for a in system.automata:
            for loc in a.locations:
                s = np.zeros(len(loc.surfaces))
                if loc.control is not None:
                    u = loc.control(t0, x, p, s) if loc.surfaces else loc.control(t0, x, p)
                    dx = loc.flow(t0, x, p, u)
                else:
                    dx = loc.flow(t0, x, p, s) if loc.surfaces else loc.flow(t0, x, p)
                _shape_ok(np.shape(dx), x.shape, f"flow of location {loc.name!r} of automaton {a.name!r}")
    except IndexError as exc:
        raise ValueError(f"{what}: a state of length {n_state} is too short for the declaration "
                         f"(IndexError in a flow at t0: {exc})") from None


def _shape_ok(shape, want, where):
    if tuple(shape) != tuple(want):
        raise DeclarationError(f"{where}: returned shape {tuple(shape)} at t0, the state has shape "
                               f"{tuple(want)}; a flow returns dx/dt of the state's shape")
