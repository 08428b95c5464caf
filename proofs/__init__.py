"""The paper's bounds, envelopes, admissibility conditions and lemma checks.

``proofs`` takes parameter dicts (docs/interfaces.md) and numpy arrays; it
never simulates.

>>> import proofs
>>> res = proofs.check(params, variants)          # doctest: +SKIP
>>> res.derived["T_f_bar"], res.failed, res.to_json()  # doctest: +SKIP

Modules: :mod:`~proofs.bounds` (derived quantities), :mod:`~proofs.envelopes`
(time envelopes with numeric twins), :mod:`~proofs.conditions`
(admissibility), :mod:`~proofs.lemmas` and :mod:`~proofs.decide` (lemma
inequalities, proof or counterexample), :mod:`~proofs.feasibility` (joint
feasibility), :mod:`~proofs.check` (entry point; the command line is
``formation check``, in the top package :mod:`formation`).

References
----------
M. Guerra, D. Efimov, G. Zheng, W. Perruquetti, "Robust Decentralized
Supervisory Control in a Leader-Follower Configuration with Obstacle
Avoidance", IFAC MICNON 2015, hal-01162686.
"""
from . import bounds, conditions, envelopes, feasibility, lemmas
from .check import CheckResult, check, derived, margins_grid
from .conditions import Condition
from .lemmas import LemmaResult
from .params import DEFAULT_VARIANTS, VARIANTS, ParameterError

__all__ = ["check", "CheckResult", "Condition", "LemmaResult", "margins_grid", "derived",
           "ParameterError", "VARIANTS", "DEFAULT_VARIANTS", "bounds", "envelopes",
           "conditions", "lemmas", "feasibility"]
