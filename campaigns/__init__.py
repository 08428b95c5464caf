"""Campaigns: many runs of a scenario (DESIGN.md section 9).

Ensembles with Clopper-Pearson intervals (:mod:`campaigns.ensemble`),
admissibility and behaviour sweeps (:mod:`campaigns.sweep`), perturbation
spaces (:mod:`campaigns.space`), the per-run job (:mod:`campaigns.jobs`),
execution on Dask (:mod:`campaigns.execute`) and the resumable chunk store
(:mod:`campaigns.store`). ``campaigns`` imports ``hybrid``,
``formation_model``, ``proofs`` and ``reports``; nothing below imports it.
"""

from . import space
from .space import Space, SpaceError, parse_space

__all__ = ["space", "Space", "SpaceError", "parse_space"]
