"""The rows of a chunk of runs, reduced together.

:func:`campaigns.jobs.reduce_trace` reduces one trace: ``formation_model.signals``
(the paper's signals at every sample), the registry's bounds on them, the
switching analysis. :func:`reduce_chunk` gives the same rows, value for
value, for the traces of a chunk of a campaign, doing once per chunk what
does not depend on the run: the derived quantities of the bounds
(``proofs.check(...).derived``, about 1.3 ms) once per distinct parameter
set, the tolerances once per semantics. The signals stay those of
``formation_model.signals``, the one home of their definitions, and each
run's bounds those of the registry, the one home of every bound: a row
keeps a bound's ``holds`` and ``margin``, which
:func:`reports.registry.margins` gives for all followers and bounds of a
run in one pass, the values of :func:`reports.registry.evaluate`'s checks.

Where a sampled run's reduction goes (about 21 ms of CPU a 60 s ``paper``
run in a chunk of 32 on the developers' machine, issue 19): ``signals``
~7 ms, of which ~4 ms recompute the clearance and the avoidance geometry
the supervisor already computed at every sample (the leader's pose, the
operands the supervisor saw, is ``LeaderPath.state_each``: one evaluation
per instant for the whole chunk, ~0.4 ms a run where it was ~12 ms sample
by sample); the registry ~14 ms, a formula call per mode visit and bound
and a ``check_upper_bound`` per follower and bound, now ~6 ms
(:func:`reports.registry.followers_of` ~1 ms, :func:`reports.registry.margins`
~5 ms: a formula call per follower and bound, one reduction for the run;
128-run chunk, loaded machine).
What would remove the geometry lives in the model (docs/design.md §11, a
campaign's flow): the supervisor recording per sample what it computes
anyway (clearance, ``gamma``, ``d_c``); a stacked copy of ``signals``
here measured 12-18 against 17-21 ms a run, not enough to keep a second
home of the signals while the model is being rewritten.

Every step is per run, so a run's values do not depend on the other runs of
the chunk (tests/campaigns/test_monitor.py holds the rows equal to
:func:`campaigns.jobs.reduce_trace` on 100 runs).

References
----------
docs/design.md §11 (a campaign's flow); Guerra et al. 2015 (the bounds, via :mod:`reports.registry`).
"""

from __future__ import annotations

import json

import numpy as np

import hybrid
import proofs
from formation_model import LOCATIONS, signals
from proofs.params import REQUIRED_FOLLOWER, REQUIRED_SCALARS
from reports import registry
from reports.checks import tolerances_for

from .rows import SOLUTION_COLUMNS, RowSchema

__all__ = ["reduce_chunk", "ChunkReducer", "row_of"]

#: The parameters ``proofs.check`` reads (its derived quantities depend on nothing else).
_PROOF_KEYS = (*REQUIRED_SCALARS, *REQUIRED_FOLLOWER, "Delta", "delta_min", "delta_max", "n_followers",
               "n_obstacles", "variants")


def _key(params, keys):
    return json.dumps(hybrid.jsonio.to_jsonable({k: params.get(k) for k in keys}), sort_keys=True)


def reduce_chunk(traces, schema=None):
    """The verdict part of the rows of a chunk's traces: :func:`campaigns.jobs.reduce_trace` of each.

    Parameters
    ----------
    traces : sequence of hybrid.Trace
    schema : campaigns.rows.RowSchema, optional
        The campaign's (its column names); default: the schema of the
        traces' followers.

    Returns
    -------
    list of dict
        One row per trace, in order, equal to ``reduce_trace(trace)``.
    """
    if schema is None and traces:
        schema = RowSchema.of(len(traces[0].agents))
    reduce = ChunkReducer(schema)
    return [reduce(tr) for tr in traces]


class ChunkReducer:
    """:func:`reduce_chunk` one trace at a time: call it on each trace of a
    chunk as the trace is built, so that a chunk never holds all its traces
    (``formation_model.simulate_batch(reduce=...)``, :func:`campaigns.jobs.run_chunk`).

    What does not depend on the run (the derived quantities of the bounds
    per distinct parameter set, the tolerances per semantics) is computed
    at the first trace that needs it and kept for the others.

    Parameters
    ----------
    schema : campaigns.rows.RowSchema
        The campaign's (its column names).
    """

    def __init__(self, schema):
        self.schema = schema
        self._derived, self._tolerances = {}, {}

    def __call__(self, tr):
        """The verdict part of ``tr``'s row, equal to ``reduce_trace(tr, schema)``.

        Parameters
        ----------
        tr : hybrid.Trace

        Returns
        -------
        dict
        """
        derived, tolerances = self._derived, self._tolerances
        key = _key(tr.params, _PROOF_KEYS)
        if key not in derived:
            derived[key] = proofs.check(tr.params, tr.params.get("variants"), lemmas=False,
                                        feasibility=False).derived
        sem = json.dumps(hybrid.jsonio.to_jsonable(tr.semantics), sort_keys=True)
        if sem not in tolerances:
            tolerances[sem] = tolerances_for(tr.semantics)
        if not tr.t.size:
            return row_of(tr, [], None, self.schema)
        sig = signals(tr)
        followers = registry.followers_of(tr.t, sig, list(tr.agents), tr.params, derived[key],
                                          tolerances=tolerances[sem])
        verdicts = [(b.id, f.robot, holds, margin) for f, per_bound in zip(followers, registry.margins(followers))
                    for b, (holds, margin) in zip(registry.BOUNDS, per_bound)]
        return row_of(tr, verdicts, sig["clearance"], self.schema)


def row_of(trace, verdicts, clearance, schema):
    """The verdict part of a run's row from the registry's verdicts on its trace.

    Parameters
    ----------
    trace : hybrid.Trace
    verdicts : iterable of tuple
        ``(bound id, robot, holds, margin)`` of each bound and follower:
        those of the checks of :func:`reports.registry.evaluate`, or
        :func:`reports.registry.margins` (the same values).
    clearance : array_like or None
        The ``clearance`` signal [m] (None: no samples).
    schema : campaigns.rows.RowSchema
        The column names; follower ``i`` is ``trace.agents[i]``.

    Returns
    -------
    dict
        See :func:`campaigns.jobs.reduce_trace`.
    """
    zeno = hybrid.analyze_switching(trace)
    index = {lab: i for i, lab in enumerate(trace.agents)}
    row = {"status": trace.status, **dict.fromkeys(SOLUTION_COLUMNS)}
    modes = np.asarray(trace.modes)
    for i, lab in enumerate(trace.agents):
        agent = zeno.agents[lab]
        row[schema.final_mode(i)] = LOCATIONS[modes[-1, i]]
        row[schema.switches(i)] = int(agent.switches)
        row[schema.zeno(i)] = agent.verdict
    for bound, robot, holds, margin in verdicts:
        i = index[robot]
        row[schema.applied(bound, i)] = holds is not None
        row[schema.holds(bound, i)] = holds
        row[schema.margin(bound, i)] = None if margin is None else float(margin)
    clearance = np.empty(0) if clearance is None else np.asarray(clearance, float)
    row["min_separation"] = float(np.min(clearance)) if clearance.size else None
    return row
