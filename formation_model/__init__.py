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

from . import scenario
from .model import LOCATIONS, FormationModel
from .scenario import Scenario, ScenarioError
from .simulation import (CHUNK_SIZE, semantics_of, signals, simulate_batch, simulate_scenario, summary,
                         system_of_trace, verify_trace)
from .supervisor import build_automaton, build_system, initial_modes
from .variants import VARIANTS

__all__ = ["scenario", "Scenario", "ScenarioError", "simulate_scenario", "simulate_batch", "semantics_of", "signals",
           "summary", "FormationModel", "LOCATIONS", "build_automaton", "build_system",
           "initial_modes", "VARIANTS", "CHUNK_SIZE", "system_of_trace", "verify_trace"]
