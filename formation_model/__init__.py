"""The paper's closed loop on the ``hybrid`` engine.

Robots with input disturbances (eq. 1), a leader on a predefined path, the
homogeneous differentiator of section 3.1, the controllers U1 (eq. 10-12),
U2 (eq. 13-16) and U3 (eq. 19), and the supervisor of eq. 7-8 as one
``hybrid`` automaton family; scenarios (built-in ``paper`` or TOML), their
simulation in either semantics (one run, or a batch of sampled runs), the
paper's signals over a trace and the check that a trace is a solution. The
command line is the ``formation`` package, on top of this one.

Each per-follower formula is one function of floats in the module of its
concept (``robots``, ``differentiator``, ``following``, ``rendezvous``,
``avoidance``, ``geometry``; the shared definitions in ``constants``),
compiled by numba when it is there (``scalar``) and evaluated by the loops of
``kernels`` (docs/design.md §8). Scenarios: ``scenario`` (schema and
validation), ``scenario_toml`` (files), ``placement`` (where robots start).

>>> from formation_model import scenario, simulate_scenario, signals
>>> sc = scenario.load("paper", overrides={"duration": 5.0})
>>> trace = simulate_scenario(sc, semantics="sampled")
>>> sig = signals(trace, sc)

References
----------
M. Guerra, D. Efimov, G. Zheng, W. Perruquetti, "Robust Decentralized
Supervisory Control in a Leader-Follower Configuration with Obstacle
Avoidance", IFAC MICNON 2015.
"""

import importlib

#: Public name -> the submodule that defines it. The package loads its
#: submodules on first use (PEP 562), so that ``proofs`` can import the
#: shared definitions of ``constants`` without the whole model
#: (docs/design.md §1).
_HOMES = {"Scenario": "scenario", "ScenarioError": "scenario", "LOCATIONS": "model", "FormationModel": "model",
          "CHUNK_SIZE": "simulation", "semantics_of": "simulation", "signals": "simulation",
          "simulate_batch": "simulation", "simulate_scenario": "simulation", "summary": "simulation",
          "system_of_trace": "simulation", "verify_trace": "simulation",
          "verify_traces": "simulation", "build_automaton": "supervisor",
          "build_system": "supervisor", "initial_modes": "supervisor", "VARIANTS": "variants"}

__all__ = ["scenario", "Scenario", "ScenarioError", "simulate_scenario", "simulate_batch", "semantics_of", "signals",
           "summary", "FormationModel", "LOCATIONS", "build_automaton", "build_system",
           "initial_modes", "VARIANTS", "CHUNK_SIZE", "system_of_trace", "verify_trace", "verify_traces"]


def __getattr__(name):
    """``formation_model.NAME``: a public name of `_HOMES`, or a submodule."""
    if name in _HOMES:
        value = getattr(importlib.import_module(f"{__name__}.{_HOMES[name]}"), name)
    else:
        try:
            value = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
