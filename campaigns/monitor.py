"""The rows of a chunk of runs, reduced together: the signals of every run at once, then the registry.

:func:`campaigns.jobs.reduce_trace` reduces one trace: ``formation_model.signals``
(the paper's signals at every sample), the registry's bounds on them, the
switching analysis. Most of its ~35 ms a run is not arithmetic but Python
around small arrays: the leader's pose evaluated sample by sample
(``LeaderPath.state``, the operands the supervisor saw), a neighbour query
per block of samples, a formula call per mode visit. :func:`reduce_chunk`
gives the same rows, value for value, for the runs of a chunk of a campaign:

- the samples of all runs are stacked on one axis and the signals the rows
  read (``z1``, ``eps_f``, ``eps_rdv``, ``gamma``, ``z2``, ``clearance``)
  are computed by the model's own functions (``leader_relative``, ``wrap``,
  ``Neighbours``, ``avoidance_geometry``, ``z2``) in one call each, as
  ``formation_model.signals`` computes them for one run; the leader's pose
  is evaluated once per distinct instant of runs that share a leader path
  (a campaign's runs share its time grid), not once per sample of every
  run;
- each run's slice then goes through the registry (:func:`reports.registry.evaluate`):
  the one home of every bound, with the derived quantities
  (``proofs.check(...).derived``) computed once per distinct parameter set;
- switch counts, Zeno verdicts and final modes come from
  :func:`hybrid.analyze_switching` of each trace.

Every step is elementwise per sample, so a run's values do not depend on
the other runs of the chunk (tests/campaigns/test_monitor.py holds the rows
equal to :func:`campaigns.jobs.reduce_trace` on 100 runs).

References
----------
docs/design.md (a campaign's flow); Guerra et al. 2015, eq. 2-3, 9, section 3.3-3.4 (the signals).
"""

from __future__ import annotations

import json

import numpy as np

import hybrid
import proofs
from formation_model import LOCATIONS, FormationModel
from formation_model.avoidance import z2 as z2_output
from formation_model.geometry import leader_relative, wrap
from formation_model.model import avoidance_geometry
from proofs.params import REQUIRED_FOLLOWER, REQUIRED_SCALARS
from reports import registry
from reports.checks import tolerances_for

__all__ = ["reduce_chunk", "chunk_signals", "row_of", "BLOCK"]

#: Samples per neighbour query (rows of the stacked runs): the block of
#: ``formation_model.simulation`` (about 32 MB of distances for ``paper``).
BLOCK = 200_000
#: The parameters ``proofs.check`` reads (its derived quantities depend on nothing else).
_PROOF_KEYS = (*REQUIRED_SCALARS, *REQUIRED_FOLLOWER, "Delta", "delta_min", "delta_max", "n_followers",
               "n_obstacles", "variants")


def _key(params, keys):
    return json.dumps(hybrid.jsonio.to_jsonable({k: params.get(k) for k in keys}), sort_keys=True)


def chunk_signals(traces):
    """The signals the rows read, for every trace of a chunk.

    Parameters
    ----------
    traces : sequence of hybrid.Trace
        Traces of the formation model (``trace.params`` the run record).

    Returns
    -------
    list of dict
        Per trace, what ``formation_model.signals(trace)`` gives for ``mode``
        (names), ``z1`` [m], ``eps_f``, ``eps_rdv``, ``gamma`` (``nan`` where
        nobody takes part) [rad], ``z2`` [-] and ``clearance`` [m], shape
        ``(n, n_followers)``.
    """
    out = [None] * len(traces)
    # Runs that share the leader path and the obstacles share the leader's
    # poses at shared instants and one neighbour structure.
    groups = {}
    for r, tr in enumerate(traces):
        groups.setdefault(_key(tr.params, ("leader", "obstacles", "n_followers")), []).append(r)
    for members in groups.values():
        for r, sig in zip(members, _group_signals([traces[r] for r in members])):
            out[r] = sig
    return out


def _group_signals(traces):
    model = FormationModel(traces[0].params)
    n = model.n
    lengths = [tr.t.size for tr in traces]
    ends = np.cumsum(lengths)
    t = np.concatenate([tr.t for tr in traces])
    xs = np.concatenate([tr.x for tr in traces])
    # per-run constants as per-sample rows
    per_run = [FormationModel(tr.params) if k else model for k, tr in enumerate(traces)]
    radius = np.repeat(np.stack([np.broadcast_to(m.r_exit, (n,)) for m in per_run]), lengths, axis=0)
    Lam = np.repeat(np.stack([np.broadcast_to(m.Lam, (n,)) for m in per_run]), lengths, axis=0)
    band = np.repeat(np.array([float(m.meeting_band) for m in per_run])[:, None], lengths, axis=0)

    L = model.leader.states(t)
    X, Y, TH = xs[:, :n], xs[:, n:2 * n], xs[:, 2 * n:3 * n]
    z1, alpha = leader_relative(X, Y, L[:, :1], L[:, 1:2])
    eps_f, eps_rdv = wrap(L[:, 2:3] - TH), wrap(TH - alpha)
    # The leader's position as the supervisor had it (LeaderPath.state, whose last bits differ
    # from the vectorized states), once per distinct instant.
    instants, where = np.unique(t, return_inverse=True)
    poses = np.array([model.leader.state(ti)[:2] for ti in instants.tolist()]).reshape(-1, 2)[where]
    P = np.empty((t.size, n + 1, 2))
    P[:, 0] = poses
    P[:, 1:, 0], P[:, 1:, 1] = X, Y
    clear, gamma, d_c = np.empty((t.size, n)), np.empty((t.size, n)), np.empty((t.size, n))
    nb = model.neighbours
    for a in range(0, t.size, BLOCK):
        b = min(t.size, a + BLOCK)
        sq = nb.sq_distances(P[a:b]) if nb.dense else None
        clear[a:b] = nb.clearance(P[a:b], sq)
        gamma[a:b], d_c[a:b] = avoidance_geometry(nb, P[a:b], TH[a:b], radius[a:b], band[a:b], clear[a:b], sq)
    gamma[~np.isfinite(d_c)] = np.nan
    z2 = z2_output(d_c, Lam)
    names = np.asarray(LOCATIONS)
    sigs = []
    for tr, a, b in zip(traces, ends - lengths, ends):
        sigs.append({"mode": names[np.asarray(tr.modes)], "z1": z1[a:b], "eps_f": eps_f[a:b],
                     "eps_rdv": eps_rdv[a:b], "gamma": gamma[a:b], "z2": z2[a:b], "clearance": clear[a:b]})
    return sigs


def reduce_chunk(traces):
    """The verdict part of the rows of a chunk's traces: :func:`campaigns.jobs.reduce_trace` of each.

    Parameters
    ----------
    traces : sequence of hybrid.Trace

    Returns
    -------
    list of dict
        One row per trace, in order, equal to ``reduce_trace(trace)``.
    """
    rows = [None] * len(traces)
    live = [r for r, tr in enumerate(traces) if tr.t.size]
    sigs = dict(zip(live, chunk_signals([traces[r] for r in live])))
    derived = {}
    for r, tr in enumerate(traces):
        key = _key(tr.params, _PROOF_KEYS)
        if key not in derived:
            derived[key] = proofs.check(tr.params, tr.params.get("variants"), lemmas=False,
                                        feasibility=False).derived
        sig = sigs.get(r)
        checks = [] if sig is None else registry.evaluate(tr.t, sig, list(tr.agents), tr.params, derived[key],
                                                          tolerances=tolerances_for(tr.semantics))
        rows[r] = row_of(tr, checks, None if sig is None else sig["clearance"])
    return rows


def row_of(trace, checks, clearance):
    """The verdict part of a run's row from the registry's checks of its trace.

    Parameters
    ----------
    trace : hybrid.Trace
    checks : list of reports.checks.Check
        :func:`reports.registry.evaluate` of the trace.
    clearance : array_like or None
        The ``clearance`` signal [m] (None: no samples).

    Returns
    -------
    dict
        See :func:`campaigns.jobs.reduce_trace`.
    """
    zeno = hybrid.analyze_switching(trace)
    index = {lab: i for i, lab in enumerate(trace.agents)}
    row = {"status": trace.status, "solution_ok": None, "solution_residual": None, "solution_violations": None}
    modes = np.asarray(trace.modes)
    for i, lab in enumerate(trace.agents):
        agent = zeno.agents[lab]
        row[f"final_mode_{i}"] = LOCATIONS[modes[-1, i]]
        row[f"switches_{i}"] = int(agent.switches)
        row[f"zeno_{i}"] = agent.verdict
    for c in checks:
        i = index[c.robot]
        row[f"{c.id}_{i}_applied"] = c.holds is not None
        row[f"{c.id}_{i}_holds"] = c.holds
        row[f"{c.id}_{i}_margin"] = None if c.margin is None else float(c.margin)
    clearance = np.empty(0) if clearance is None else np.asarray(clearance, float)
    row["min_separation"] = float(np.min(clearance)) if clearance.size else None
    return row
