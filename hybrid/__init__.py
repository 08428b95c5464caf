"""Generic hybrid-automaton engine.

Declare automata (`Location`, `Edge`, `Automaton`, `System`) with guards built
from atomic predicates (`below`, `above`), and `simulate` them under
`Continuous` (event-detecting ``solve_ivp`` with exact Filippov sliding) or
`Sampled` (zero-order hold) semantics; `simulate_batch` runs a batch of
sampled-data runs in one vectorized pass. The result is a `Trace`; its switching
is judged by `analyze_switching`, `zeno_candidates` inspects the graph, and
`check_solution` checks independently of the engine that a trace solves its declaration.

This package knows nothing about robots.
"""

from .automaton import Agent, Automaton, DeclarationError, Edge, Location, System
from .batch import BatchParams, chunks
from .engine import rk4_step
from .guards import Atom, Guard, above, below
from .memo import Memo as Memo  # one cache for model callbacks (hybrid/memo.py)
from .semantics import Continuous, Sampled
from .simulate import simulate, simulate_batch
from .trace import STATUSES, Event, SlidingInterval, Trace, TraceFormatError
from .verify import SegmentCheck, SolutionCheck, Violation, check_solution, check_solutions
from .zeno import (AgentSwitching, SwitchingReport, analyze_switching, geometric_tail,
                   tail_estimate, zeno_candidates)

__all__ = [
    "Automaton", "Location", "Edge", "System", "Agent", "DeclarationError",
    "Guard", "Atom", "below", "above",
    "Continuous", "Sampled", "simulate", "simulate_batch", "BatchParams", "chunks", "rk4_step",
    "Trace", "Event", "SlidingInterval", "TraceFormatError", "STATUSES",
    "analyze_switching", "zeno_candidates", "geometric_tail", "tail_estimate", "SwitchingReport", "AgentSwitching",
    "check_solution", "check_solutions", "SolutionCheck", "SegmentCheck", "Violation",
]
