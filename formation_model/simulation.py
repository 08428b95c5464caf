"""Running a scenario and reading its trace.

:func:`simulate_scenario` builds the model and the supervisor of a scenario
and runs ``hybrid.simulate`` in the chosen semantics; the run record
(:meth:`Scenario.record`) is the trace's ``params``, so a trace alone says
everything that made it. :func:`signals` recomputes the paper's outputs
over a trace, :func:`summary` condenses it to the ``summary.json`` of
``formation simulate``.

References
----------
Guerra et al. 2015, eq. (2), (3), (9), sections 3.3-3.4.
"""

import hybrid
import numpy as np

from .avoidance import z2 as z2_output
from .differentiator import leader_velocity_estimates
from .geometry import DENSE_LIMIT, leader_relative, wrap
from .model import LOCATIONS, FormationModel, avoidance_geometry, check_batch_variants
from .supervisor import build_system, initial_modes

__all__ = ["simulate_scenario", "simulate_batch", "semantics_of", "signals", "summary", "min_pair_distances",
           "system_of_trace", "verify_trace", "verify_traces", "CHUNK_SIZE", "SOLUTION_FACTOR"]

#: Runs simulated together by :func:`simulate_batch` unless told otherwise: a
#: 60 s ``paper`` trace is about 1.3 MB, so a chunk holds ~130 MB of traces,
#: and 100 runs already amortise the per-sample cost of the engine (see
#: benchmarks/bench_batch.py).
CHUNK_SIZE = 100
#: Residual bound of :func:`verify_trace` for continuous traces, in units of
#: the trace's ``atol + rtol |x|`` (``hybrid.check_solution``'s ``factor``;
#: sampled steps are compared to round-off whatever it is). The generic
#: default of ``hybrid`` (100) is for smooth flows; this model's flow is not
#: Lipschitz everywhere (the differentiator's ``|e|^(1/2)``, ``|e|^(3/4)``
#: terms, ``omega`` saturated in avoidance, the meeting point a few
#: centimetres from a follower), and there RK45's own local error over one
#: sample of the nominal continuous ``paper`` trace at ``rtol = atol = 1e-6``
#: reaches 100-650 (x86_64): proportional to the tolerance (318, 3.1, 0.03 at
#: 1e-6, 1e-8, 1e-10 for the sample at 14.33 s), so the solver's error, not a
#: wrong trace. A wrong side after a sliding exit gave 1e4 and more on the
#: same run, a crossing missed inside a step 2.9e4.
SOLUTION_FACTOR = 1000.0


def semantics_of(sc, semantics=None):
    """The ``hybrid`` semantics object of a scenario.

    Parameters
    ----------
    sc : Scenario
    semantics : {'continuous', 'sampled'}, hybrid.Continuous, hybrid.Sampled or None
        ``None`` takes ``sc.semantics``. Names use the scenario's ``solver``
        options (``rtol``, ``atol``; ``surface_tol``) and ``t_s``.

    Returns
    -------
    hybrid.Continuous or hybrid.Sampled
    """
    if isinstance(semantics, (hybrid.Continuous, hybrid.Sampled)):
        return semantics
    name = sc.semantics if semantics is None else semantics
    if name == "continuous":
        return hybrid.Continuous(rtol=sc.solver["rtol"], atol=sc.solver["atol"])
    if name == "sampled":
        return hybrid.Sampled(ts=sc.params["t_s"], surface_tol=sc.solver["surface_tol"])
    raise ValueError(f"semantics: {name!r} must be 'continuous' or 'sampled'")


def simulate_scenario(sc, semantics=None, progress=False):
    """Simulate a scenario.

    Parameters
    ----------
    sc : Scenario
    semantics : str, hybrid semantics object or None
        See :func:`semantics_of`.
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    hybrid.Trace
        ``trace.params`` is the run record; agents are ``follower[i]``. In
        continuous time the state is stored on the grid ``k t_s`` (and at
        every event), as in sampled time.
    """
    record = sc.record()
    sem = semantics_of(sc, semantics)
    model = FormationModel(record, probes=sem.name == "continuous")
    x0 = model.initial_state()
    t_eval = None
    if sem.name == "continuous":
        n = int(np.floor(sc.duration / sc.params["t_s"] + 1e-9))
        t_eval = np.minimum(np.arange(n + 1) * sc.params["t_s"], sc.duration)
        t_eval = np.unique(np.append(t_eval, sc.duration))
    return hybrid.simulate(build_system(model), x0, initial_modes(model, x0), (0.0, sc.duration),
                           params=record, semantics=sem, t_eval=t_eval, progress=progress)


def simulate_batch(scenarios, reduce=None, chunk_size=CHUNK_SIZE, progress=False):
    """Simulate many scenarios of one shape as one vectorized sampled-data system.

    The runs (same number of followers and of obstacles, same duration,
    ``t_s`` and ``surface_tol``; seeds, initial poses, parameter values,
    leader paths, obstacle positions and variants free, except that
    ``rendezvous_omega = eq16`` cannot share a batch with the other two) are
    simulated ``chunk_size`` at a time with ``hybrid.simulate_batch``; each
    run's trace equals bit for bit the trace of :func:`simulate_scenario`
    in sampled semantics. With ``reduce`` each trace is reduced to a row
    as soon as it is built, so memory holds at most one chunk of runs.

    Parameters
    ----------
    scenarios : sequence of Scenario
    reduce : callable, optional
        ``reduce(trace, scenario) -> row``; default: keep the traces (then
        memory grows with the number of runs).
    chunk_size : int
        Runs per vectorized batch.
    progress : bool
        Progress bar of each chunk.

    Returns
    -------
    list
        One row (or trace) per scenario, in order.

    Raises
    ------
    ValueError
        Before any simulation, naming the scenario and the field, when the
        scenarios cannot share a batch.
    """
    scenarios = list(scenarios)
    if not scenarios:
        raise ValueError("simulate_batch scenarios: an empty list; give at least one scenario")
    if int(chunk_size) != chunk_size or chunk_size < 1:
        raise ValueError(f"simulate_batch chunk_size: {chunk_size!r} must be an integer >= 1")
    if reduce is not None and not callable(reduce):
        raise TypeError(f"simulate_batch reduce: {reduce!r} is not callable")
    first = scenarios[0]
    for k, sc in enumerate(scenarios):
        for name, got, want in (("n_followers", sc.n_followers, first.n_followers),
                                ("obstacles", len(sc.obstacles), len(first.obstacles)),
                                ("duration", sc.duration, first.duration),
                                ("t_s", sc.params["t_s"], first.params["t_s"]),
                                ("solver.surface_tol", sc.solver["surface_tol"],
                                 first.solver["surface_tol"])):
            if got != want:
                raise ValueError(f"simulate_batch scenarios[{k}].{name}: {got!r} where scenarios[0] has "
                                 f"{want!r}; the runs of a batch must have one shape and one time grid")
    check_batch_variants([sc.variants for sc in scenarios])
    sem = semantics_of(first, "sampled")
    rows = []
    for chunk in hybrid.chunks(len(scenarios), int(chunk_size)):
        members = [scenarios[i] for i in chunk]
        records = [sc.record() for sc in members]
        if len(records) == 1:
            # a chunk of one: the single-record model, whose callbacks skip
            # the batch bookkeeping (same bits, tests/formation_model/test_batch.py)
            model = FormationModel(records[0])
            x0 = model.initial_state()[None]
            modes0 = [initial_modes(model, x0[0])]
        else:
            model = FormationModel(records)
            x0 = model.initial_state()
            modes0 = initial_modes(model, x0)
        pending = iter(members)
        # hybrid.simulate_batch reduces the traces in batch order
        run_reduce = None if reduce is None else (lambda tr: reduce(tr, next(pending)))
        rows.extend(hybrid.simulate_batch(build_system(model), x0, modes0, (0.0, first.duration),
                                          params=records, semantics=sem, progress=progress, reduce=run_reduce))
    return rows


def min_pair_distances(P):
    """Closest distance between any two points, per sample.

    Parameters
    ----------
    P : ndarray, shape (n_samples, N, 2)

    Returns
    -------
    ndarray, shape (n_samples,)
        [m]; ``inf`` for fewer than two points.
    """
    n_s, N, _ = P.shape
    if N < 2:
        return np.full(n_s, np.inf)
    if N <= DENSE_LIMIT:
        iu = np.triu_indices(N, 1)
        diff = P[:, iu[0], :] - P[:, iu[1], :]
        return np.sqrt(np.einsum("ijk,ijk->ij", diff, diff).min(axis=1))
    from scipy.spatial import cKDTree   # loaded on first use (start-up time)

    return np.array([cKDTree(Pk).query(Pk, k=2)[0][:, 1].min() for Pk in P])


def signals(trace, sc=None):
    """The paper's signals over a trace.

    Parameters
    ----------
    trace : hybrid.Trace
        From :func:`simulate_scenario` (its ``params`` is the run record).
    sc : Scenario, optional
        Accepted for symmetry with the reports; the trace's own record is
        what is used, so signals always match the run.

    Returns
    -------
    dict of ndarray
        Over the ``n`` samples of ``trace.t``:

        - ``t`` (n,);
        - ``x``, ``y``, ``theta`` (n, N): column 0 the leader;
        - ``z1`` (eq. 2), ``eps_f`` (eq. 9), ``eps_rdv`` (section 3.3),
          ``gamma`` (section 3.4; NaN where nobody takes part), ``d_c``
          (distance to the meeting point; ``inf`` where nobody takes part),
          ``z2`` (eq. 3), ``clearance`` (distance to the nearest other robot
          or obstacle), ``v_L_hat``, ``omega_L_hat``, ``d1``, ``d2``:
          (n, n_followers);
        - ``v_L``, ``omega_L`` (n,): the leader's true inputs;
        - ``mode`` (n, n_followers): location names.
    """
    model = FormationModel(trace.params)
    t = np.asarray(trace.t, dtype=float)
    xs = np.asarray(trace.x, dtype=float)
    n = model.n
    L = model.leader.states(t)
    X, Y, TH = xs[:, :n], xs[:, n:2 * n], xs[:, 2 * n:3 * n]
    z1, alpha = leader_relative(X, Y, L[:, :1], L[:, 1:2])
    v_hat, omega_hat = leader_velocity_estimates(xs[:, 6 * n:].reshape(-1, 3, n).transpose(1, 0, 2))
    clear, gamma, d_c = _avoidance_signals(model, t, xs)
    gamma[~np.isfinite(d_c)] = np.nan
    dist = model.disturbance.at(t)
    modes = np.asarray(trace.modes)
    return {
        "t": t,
        "x": np.column_stack((L[:, 0], X)), "y": np.column_stack((L[:, 1], Y)),
        "theta": np.column_stack((L[:, 2], TH)),
        "z1": z1, "eps_f": wrap(L[:, 2:3] - TH), "eps_rdv": wrap(TH - alpha),
        "gamma": gamma, "d_c": d_c, "z2": z2_output(d_c, model.Lam), "clearance": clear,
        "v_L_hat": v_hat, "omega_L_hat": omega_hat,
        "v_L": L[:, 3], "omega_L": L[:, 4], "d1": dist[:, 0], "d2": dist[:, 1],
        "mode": np.asarray(LOCATIONS)[modes],
    }


#: Entries of the distance blocks computed at once by :func:`signals` (samples x
#: followers x robots and obstacles): about 32 MB of float64 per block, so that
#: memory stays bounded for long runs of large formations.
_SIGNAL_BLOCK = 4_000_000


def _positions(L, xs, n):
    """Robot positions ``(S, N, 2)`` at every sample, leader in row 0 [m]."""
    P = np.empty((len(xs), n + 1, 2))
    P[:, 0, 0], P[:, 0, 1] = L[:, 0], L[:, 1]
    P[:, 1:, 0], P[:, 1:, 1] = xs[:, :n], xs[:, n:2 * n]
    return P


def _avoidance_signals(model, t, xs):
    """Clearance, ``gamma`` and ``d_c`` at every sample, vectorized over samples.

    The samples of one run are handed to the model's neighbour queries as a
    batch of instants (the leader's pose per sample, the obstacles shared):
    the same operations, row for row, as the model performs at one sample,
    so the values equal those the supervisor saw. The leader's position is
    that of ``LeaderPath.state``, as in the model, whose last bits differ
    from the vectorized ``LeaderPath.states``; ``LeaderPath.state_each``
    evaluates it once per instant for all the runs of a chunk (a few
    microseconds a sample).

    Parameters
    ----------
    model : FormationModel
        Of one record.
    t : ndarray, shape (S,)
        Sample times [s].
    xs : ndarray, shape (S, 9 n)

    Returns
    -------
    clear, gamma, d_c : ndarray, shape (S, n)
    """
    n = model.n
    S = len(xs)
    P = _positions(model.leader.state_each(t), xs, n)
    TH = xs[:, 2 * n:3 * n]
    radius = np.broadcast_to(model.r_exit, (S, n))
    clear, gamma, d_c = np.empty((S, n)), np.empty((S, n)), np.empty((S, n))
    step = max(1, _SIGNAL_BLOCK // max(1, n * (n + 1 + len(model.obstacles))))
    for a in range(0, S, step):
        b = min(S, a + step)
        if model.neighbours.dense:
            sq, clear[a:b] = model.neighbours.dense_block(P[a:b])
        else:
            sq, clear[a:b] = None, model.neighbours.clearance(P[a:b])
        gamma[a:b], d_c[a:b] = avoidance_geometry(model.neighbours, P[a:b], TH[a:b], radius[a:b],
                                                  model.meeting_band, clear[a:b], sq)
    return clear, gamma, d_c


def summary(trace, wall_time_s=None):
    """The ``summary.json`` document of ``formation simulate``.

    Parameters
    ----------
    trace : hybrid.Trace
    wall_time_s : float, optional
        Defaults to the engine's ``trace.stats['wall_time_s']`` (simulation
        only, imports and set-up excluded).

    Returns
    -------
    dict
        ``scenario``, ``status``, ``message``, ``semantics``, ``variants``,
        ``seed``, ``duration``, ``switches`` and ``final_modes`` (per
        follower), ``time_in_mode`` (per follower and mode, s),
        ``min_separation`` (closest approach of any two robots, leader
        included, m), ``min_obstacle_distance`` (m, ``None`` without
        obstacles), ``rhs_evaluations``, ``events``, ``sliding_intervals``,
        ``wall_time_s``, ``warnings`` (the scenario's warnings recorded in
        the run record, a list of str).
    """
    rec = trace.params
    model = FormationModel(rec)
    t = np.asarray(trace.t, dtype=float)
    xs = np.asarray(trace.x, dtype=float)
    modes = np.asarray(trace.modes)
    P = _positions(model.leader.states(t), xs, model.n)
    min_obs = None
    if len(model.obstacles):
        do = P[:, :, None, :] - model.obstacles[None, None, :, :]
        min_obs = float(np.sqrt(np.einsum("...k,...k->...", do, do).min()))
    dt = np.diff(t)
    labels = list(trace.agents)
    switches = {lab: 0 for lab in labels}
    for ev in trace.events:
        switches[ev.agent] += 1
    time_in_mode = {lab: {name: float(dt[modes[:-1, i] == m].sum()) for m, name in enumerate(LOCATIONS)}
                    for i, lab in enumerate(labels)}
    return {
        "scenario": rec.get("scenario"),
        "status": trace.status,
        "message": trace.message,
        "semantics": trace.semantics,
        "variants": rec["variants"],
        "seed": rec["seed"],
        "duration": rec["duration"],
        "switches": switches,
        "final_modes": {lab: LOCATIONS[modes[-1, i]] for i, lab in enumerate(labels)},
        "time_in_mode": time_in_mode,
        "min_separation": float(min_pair_distances(P).min()),
        "min_obstacle_distance": min_obs,
        "rhs_evaluations": int(trace.stats["nfev"]),
        "events": len(trace.events),
        "sliding_intervals": len(trace.sliding),
        "wall_time_s": float(trace.stats["wall_time_s"] if wall_time_s is None else wall_time_s),
        "warnings": list(rec.get("warnings", [])),
    }


def system_of_trace(trace):
    """The ``hybrid.System`` a formation trace was simulated from, rebuilt from its record.

    Built as :func:`simulate_scenario` builds it (``FormationModel(record)``
    and :func:`formation_model.supervisor.build_system`).

    Returns
    -------
    system : hybrid.System
    owners : ndarray of int, shape (9 n,)
        The follower of every state component (``hybrid.check_solution``'s
        ``owners``).
    """
    model = FormationModel(trace.params, probes=(trace.semantics or {}).get("name") == "continuous")
    return build_system(model), np.arange(model.n_state) % model.n


def verify_trace(trace, **options):
    """``hybrid.check_solution`` of a formation trace against its rebuilt system.

    Parameters
    ----------
    trace : hybrid.Trace
    **options
        Passed to :func:`hybrid.check_solution` (``factor``, ``window``,
        ...); ``factor`` defaults to :data:`SOLUTION_FACTOR`.

    Returns
    -------
    hybrid.SolutionCheck
    """
    system, owners = system_of_trace(trace)
    options.setdefault("factor", SOLUTION_FACTOR)
    return hybrid.check_solution(system, trace, owners=owners, **options)


def verify_traces(traces, **options):
    """:func:`verify_trace` of several traces, the same results, checked together.

    Sampled traces of one batch's shape are checked with
    ``hybrid.check_solutions`` over the batched model of their records
    (``FormationModel(records)``): the hold steps of all of them in one
    pass (issue 19: a sampled check costs a few times a run, and most of it
    is per instant, not per run).

    Parameters
    ----------
    traces : sequence of hybrid.Trace
    **options
        As :func:`verify_trace`.

    Returns
    -------
    list of hybrid.SolutionCheck
        One per trace, in order, equal to ``verify_trace(trace, **options)``.
    """
    traces = list(traces)
    options.setdefault("factor", SOLUTION_FACTOR)
    built = [system_of_trace(tr) for tr in traces]
    batch = None
    if len(traces) > 1 and all((tr.semantics or {}).get("name") == "sampled" for tr in traces):
        try:
            batch = build_system(FormationModel([tr.params for tr in traces]))
        except ValueError:
            batch = None        # records of different shapes: each trace is checked on its own
    if batch is None:
        return [hybrid.check_solution(system, tr, owners=owners, **options) for (system, owners), tr
                in zip(built, traces)]
    owners = built[0][1]
    if any(not np.array_equal(o, owners) for _, o in built):
        return [hybrid.check_solution(system, tr, owners=o, **options) for (system, o), tr in zip(built, traces)]
    return hybrid.check_solutions(batch, [system for system, _ in built], traces, owners=owners, **options)
