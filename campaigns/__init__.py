"""Campaigns: many runs of a scenario (docs/design.md §11).

Ensembles with Clopper-Pearson intervals (:mod:`campaigns.ensemble`,
statistics in :mod:`campaigns.stats`), admissibility and behaviour sweeps
(:mod:`campaigns.sweep`), falsification of a bound or an STL requirement
(:mod:`campaigns.falsify`, :mod:`campaigns.stl`, :mod:`campaigns.optimizers`),
perturbation spaces (:mod:`campaigns.space`), the spec and the per-run job
(:mod:`campaigns.jobs`), the row schema naming every column of a run's row
(:mod:`campaigns.rows`), the one job runner, in-process or on Dask
(:mod:`campaigns.execute`), the resumable chunk store (:mod:`campaigns.store`),
the chunk reduction of sampled runs (:mod:`campaigns.monitor`), campaign
reports (:mod:`campaigns.report`, pages written by :mod:`reports.page`), one run exported as a scenario
(:mod:`campaigns.export`); rare-event probabilities by subset simulation
(:mod:`campaigns.rare`) and Sobol sensitivity indices
(:mod:`campaigns.sensitivity`), both running given points through
:mod:`campaigns.points` (contract: docs/rare-events.md). ``campaigns`` imports ``hybrid``,
``formation_model``, ``proofs`` and ``reports``; nothing below imports it.
"""

from . import space
from .space import Space, SpaceError, parse_space

__all__ = ["space", "Space", "SpaceError", "parse_space"]
