"""The simulation driver: validate the input, then run one semantics."""

import numpy as np

from .automaton import Automaton, DeclarationError, System
from .engine import run
from .semantics import Continuous, Sampled

__all__ = ["simulate"]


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
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    Trace
        With ``status`` one of ``'finished'``, ``'zeno'``,
        ``'instantaneous_loop'``, ``'solver_failed'``, ``'non_finite'`` and a
        ``message``; a failed run returns the trace up to the failure.

    Raises
    ------
    ValueError
        For invalid input (named field, value and rule), before any work.
    """
    if isinstance(system, Automaton):
        system = System([system])
    if not isinstance(system, System):
        raise TypeError(f"simulate system: expected an Automaton or System, got {type(system).__name__}")
    semantics = Continuous() if semantics is None else semantics
    if not isinstance(semantics, (Continuous, Sampled)):
        raise TypeError(f"simulate semantics: expected Continuous(...) or Sampled(...), got {semantics!r}")
    params = {} if params is None else params
    if not isinstance(params, dict):
        raise TypeError(f"simulate params: expected a dict, got {type(params).__name__}")
    try:
        t0, t1 = (float(v) for v in t_span)
    except (TypeError, ValueError):
        raise ValueError(f"simulate t_span: {t_span!r} must be two numbers (t0, t1)") from None
    if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
        raise ValueError(f"simulate t_span: {t_span!r} must be finite with t1 > t0")
    x0 = np.array(x0, dtype=float)
    if x0.ndim != 1 or x0.size == 0:
        raise ValueError(f"simulate x0: shape {x0.shape} must be a non-empty 1-D state vector")
    if not np.all(np.isfinite(x0)):
        raise ValueError(f"simulate x0: {x0.tolist()} must be finite")
    modes = _initial_modes(system, mode0)
    if t_eval is not None:
        t_eval = np.asarray(t_eval, dtype=float)
        if t_eval.ndim != 1 or np.any(np.diff(t_eval) <= 0) or t_eval.min() < t0 or t_eval.max() > t1:
            raise ValueError("simulate t_eval: must be strictly increasing and inside t_span")
        if semantics.name == "sampled":
            raise ValueError("simulate t_eval: sampled semantics stores every sample; leave t_eval None")
    return run(system, x0, modes, (t0, t1), params, semantics, t_eval, progress)


def _initial_modes(system, mode0):
    n = system.n_agents
    if mode0 is None:
        return [0] * n
    names = [mode0] * n if isinstance(mode0, str) else list(mode0)
    if len(names) != n:
        raise ValueError(f"simulate mode0: {len(names)} names for {n} agents; give one per agent")
    out = []
    for (label, a, _), name in zip(system.agents, names):
        try:
            out.append(a.index(name))
        except DeclarationError:
            raise ValueError(f"simulate mode0: {name!r} is not a location of agent {label!r} "
                             f"({a.location_names})") from None
    return out
