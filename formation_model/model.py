"""The closed loop: state layout and the vectorized callbacks of the system.

One :class:`FormationModel` is built from a *run record*, the flat JSON-able
dict that :meth:`formation_model.scenario.Scenario.record` returns and that
every trace stores as ``trace.params``: the paper parameters plus
``variants``, ``seed``, ``duration``, ``leader``, ``robots``, ``obstacles``
and ``solver``. The model therefore holds nothing a trace does not record.

**Batches.** Built from a *list* of records of one shape (same number of
followers and of obstacles), the model is ``B`` independent runs side by
side: states ``(B, 9 n)``, modes ``(B, n)``, sides ``(B, n, 2)``, controls
``(B, 2, n)``, atoms and surfaces ``(B, n)``. Every parameter, the seed, the
initial poses, the leader path, the obstacles and the variants may differ
per run (variants are selected per run with ``np.where``; only
``rendezvous_omega = eq16`` cannot share a batch with the other two, since
its location has one discontinuity surface fewer). Runs never interact:
distances are taken within a run only. A single record is computed as a
batch of one by the same code, with the callbacks taking and returning the
shapes of one run (``(9 n,)``, ``(n,)``, ``(2, n)``); a run gives the same
bits alone and in a batch (tests/formation_model/test_batch.py).

State vector (``n`` followers, ``9 n`` entries)::

    x[0:n]      x_i          x[n:2n]   y_i          x[2n:3n]  theta_i
    x[3n:6n]    xi_1 of the differentiator, channels (x_L, y_L, theta_L) x followers
    x[6n:9n]    xi_2 of the differentiator, same layout

The leader is a closed-form function of time (:mod:`formation_model.leader`)
and has no slot. The callbacks follow the ``hybrid.System`` contract:

- ``control(t, x, p, modes, sigma) -> u``, ``u`` of shape ``(4, n)``
  (rows ``v_i``, ``omega_i`` and the held parts of ``d_{1,i}``, ``d_{2,i}``
  at ``t``, so that the engine holds them over a sample with the control): each follower's law by its mode (U1, U2, U3;
  the meeting points of U3 only when a follower is in ``avoidance``, since
  they need neighbour queries);
- ``plant_step(t, h, x, p, modes, u)``: one RK4 step of the plant with ``u``
  held (compiled; the engine's RK4 of ``plant`` bit for bit);
- ``all_surfaces(t, x, p, modes)``: every follower's current-location
  surfaces in one compiled call (``System(surfaces=...)``);
- ``plant(t, x, p, modes, u) -> dx``: eq. 1 with the disturbances, and the
  differentiator of section 3.1 driven by the leader's pose;
- atoms ``z1`` and ``clearance`` and the discontinuity surfaces of each
  location, each returning an array ``(n,)``.

What several callbacks need at the same ``(t, x)`` is computed once. At
every sample the engine evaluates the atoms, then the surfaces, then the
control at one state, and the plant's first RK4 stage there too. The
Filippov combinations of continuous time evaluate the control and the
plant at one state with several side vectors and controls, and probe the
surfaces at perturbed states. Hence the memos, each a :class:`hybrid.Memo`
(states recognised by array identity, docs/design.md §4): the bearing of
the leader, the clearance with its distance block, the meeting points and
each location's surfaces per point; the leader's pose, the
differentiator's inputs and the disturbances' held parts per instant; the
model of the runs still active per set of runs. Memo hits return the very
arrays computed before, so results do not depend on the memos.

Every formula is evaluated by the loops of :mod:`formation_model.kernels`
(compiled when numba is installed, plain Python with the same bits
otherwise): the plant and its RK4 step over a sample
(:meth:`FormationModel.plant_step`), the three laws, the surfaces,
positions, bearings, the dense distance block and the meeting points.

References
----------
Guerra et al. 2015, eq. (1)-(3), (7)-(19), section 3.1.
"""

import functools
import inspect
import math
import types

import numpy as np

from hybrid import Memo

from .avoidance import kinks, time_scale
from .disturbance import Disturbance, hold_index
from .geometry import EXACT_BELOW, Neighbours, fading_meetings, meetings, participants
from .kernels import (AVOIDANCE, FOLLOWING, LAW_CODES, LAW_PARAMS, RENDEZVOUS, bearing_kernel, laws_kernel,
                      meeting_finish_kernel, plant_kernel, positions_kernel, rk4_kernel, surfaces_kernel)
from .leader import LeaderPath

__all__ = ["FormationModel", "avoidance_geometry", "check_batch_variants", "FOLLOWING", "RENDEZVOUS",
           "AVOIDANCE", "LOCATIONS"]

#: Location names in automaton order; index ``p_i - 1`` of eq. 7 (the indices
#: FOLLOWING, RENDEZVOUS, AVOIDANCE are defined with the kernels, which test them).
LOCATIONS = ("following", "rendezvous", "avoidance")


def _per_run(values):
    """One value for every run (a float) or one per run (shape ``(B, 1)``).

    A parameter shared by the whole batch stays a Python float, so that a
    run computes with the very operands it has alone."""
    first = values[0]
    if all(v == first for v in values):
        return first
    return np.array(values)[:, None]


def _per_run_subset(value, rows):
    """A :func:`_per_run` value for the followers of the given runs."""
    return value[rows, 0] if isinstance(value, np.ndarray) else value


def check_batch_variants(variants):
    """Check that runs with these variants can share a batch.

    Parameters
    ----------
    variants : sequence of dict
        The ``variants`` of each run.

    Returns
    -------
    bool
        Whether the rendezvous location has the ``sign(eps_rdv)`` surface
        (eq. 14 and its correction; eq. 16 has none).

    Raises
    ------
    ValueError
        ``rendezvous_omega = eq16`` mixed with ``eq14`` or ``corrected``: the
        locations of the batch would need different surfaces.
    """
    signs = {v["rendezvous_omega"] in ("eq14", "corrected") for v in variants}
    if len(signs) > 1:
        raise ValueError("variants.rendezvous_omega: 'eq16' mixed with 'eq14'/'corrected'; they cannot "
                         "share a batch (eq. 16 has no sign(eps_rdv) discontinuity surface)")
    return signs.pop()


class _Leaders:
    """The leader paths of a batch; each distinct path is evaluated once per instant.

    ``pose(t)`` gives ``(x_L, y_L, theta_L)``: floats when every run has the
    same path, else arrays of shape ``(B, 1)``. Remembered for the last three
    instants (atoms, surfaces, control and the plant stages all ask; the
    Filippov rates at ``t +- h`` between them).
    """

    def __init__(self, dicts):
        keys = [repr((list(d["start"]), [list(s) for s in d["segments"]])) for d in dicts]
        unique = list(dict.fromkeys(keys))
        self.paths = [LeaderPath.from_dict(dicts[keys.index(k)]) for k in unique]
        self.index = np.array([unique.index(k) for k in keys])
        self.pose = Memo(self._pose, size=3)

    def _pose(self, t):
        if len(self.paths) == 1:
            return self.paths[0].state(t)[:3]
        S = np.array([path.state(t)[:3] for path in self.paths])[self.index]
        return S[:, 0:1], S[:, 1:2], S[:, 2:3]


class _Disturbances:
    """The disturbances of a batch: held parts ``(B, 2, n)`` per instant and
    ``d = held + chi sin(t)``.

    The held tables of the runs are stacked once; a run alone is evaluated
    by its own :class:`Disturbance`, whose arithmetic (held value plus
    ``chi sin(t)``) the stacked form repeats operand for operand.
    """

    def __init__(self, dists):
        self.dists = dists
        holds = [d.hold for d in dists]
        tables = [d.held for d in dists]
        self.lengths = np.array([len(tb) for tb in tables])
        self.holds = holds
        self.shared_index = len(set(holds)) == 1 and len(set(self.lengths.tolist())) == 1
        n_max = int(self.lengths.max())
        self.table = np.zeros((len(dists), n_max) + tables[0].shape[1:])
        for b, tb in enumerate(tables):
            self.table[b, :len(tb)] = tb
        chi = _per_run([d.chi for d in dists])
        self.chi = chi if not isinstance(chi, np.ndarray) else chi[:, :, None]
        self._rows = np.arange(len(dists))

    def held(self, t):
        """Held parts on the hold interval that contains ``t``, shape ``(B, 2, n)``."""
        if len(self.dists) == 1:
            return self.dists[0].held_at(t)[None]
        if self.shared_index:
            return self.table[:, hold_index(t, self.holds[0], int(self.lengths[0]))]
        m = [hold_index(t, h, int(L)) for h, L in zip(self.holds, self.lengths)]
        return self.table[self._rows, m]

    def value(self, held, t):
        """``d_{k,i}(t) = held + chi sin(t)`` (eq. 1), shape ``(B, 2, n)``."""
        if len(self.dists) == 1:
            return held + self.dists[0].chi * math.sin(t)
        return held + self.chi * math.sin(t)


def avoidance_geometry(neighbours, P, theta, radius, band, clear, sq=None, extend=False):
    """``gamma_i`` and ``d_ci`` of section 3.4 where somebody takes part.

    Followers whose other participants weigh less than
    :data:`~formation_model.geometry.EXACT_BELOW` in all (the last one
    fading out) get them from the weighted offsets, without the
    cancellation of ``c - p_i`` (:func:`~formation_model.geometry.fading_meeting`).
    Followers with nobody within ``radius`` get placeholders ``gamma = 0``,
    ``d_c = inf`` (nobody takes part: the signals' reading), or with
    ``extend`` the limit of the meeting point as its last participant fades
    out, so that U3 and the surfaces of ``avoidance`` are continuous across
    the exit guard, where a continuous-time solver evaluates them (the
    stages of the step that crosses it; docs/design.md §2, rule 7).

    Parameters
    ----------
    neighbours : Neighbours
    P : ndarray, shape (B, N, 2)
        Robot positions of ``B`` runs (or instants of one run), leader first [m].
    theta : ndarray, shape (B, n)
        Follower headings [rad].
    radius : ndarray, shape (B, n)
        Participation radius (``r_exit``) [m].
    band : float or ndarray, shape (B, 1)
        ``meeting_band`` [m].
    clear : ndarray, shape (B, n)
        ``neighbours.clearance(P)`` [m].
    sq : ndarray, optional
        ``neighbours.sq_distances(P)`` (dense case).
    extend : bool
        The continuous extension beyond ``radius`` (the model's callbacks)
        instead of the placeholders (the signals).

    Returns
    -------
    gamma : ndarray, shape (B, n)
        ``theta_i - (gamma_bar_i + pi)`` wrapped to ``[-pi, pi)`` [rad].
    d_c : ndarray, shape (B, n)
        Distance to the meeting point [m].
    """
    if isinstance(band, np.ndarray) and band.ndim:
        bands = np.asarray(band, dtype=float).reshape(-1)
    else:
        bands = np.full(len(P), band, dtype=float)
    radius = np.ascontiguousarray(radius)
    obstacles = neighbours.obstacle_sets
    if sq is not None:
        # the dense case in three steps: the participants and their weights
        # (compiled), the weighted sums of the positions (numpy's matmul,
        # whose order of operations is part of the result: the batch path's,
        # one (1 x N) @ (N x 2) product per participant, the robots' and the
        # obstacles' each on its own), the meeting points (compiled)
        b_idx, i_idx, w = participants(sq, clear, radius, bands)
        n_r = P.shape[1]
        num_r = np.matmul(w[:, None, :n_r], P[0] if len(P) == 1 else P[b_idx])[:, 0]
        if neighbours.n_obstacles:
            O = obstacles[0] if len(obstacles) == 1 else obstacles[b_idx]
            num_o = np.matmul(w[:, None, n_r:], O)[:, 0]
        else:
            num_o = np.zeros((len(b_idx), 2))
        return meetings(P, obstacles, b_idx, i_idx, w, num_r, num_o, theta, radius, bands, extend)
    gamma = np.zeros(theta.shape)
    d_c = np.full(theta.shape, np.inf)
    inside = clear <= radius
    b_idx, i_idx = np.nonzero(inside)
    fading = ~inside if extend else np.zeros(theta.shape, dtype=bool)
    if b_idx.size:
        c, M = neighbours.meeting_points(P, (b_idx, i_idx), radius[b_idx, i_idx], _per_run_subset(band, b_idx))
        meeting_finish_kernel(c, P, b_idx, i_idx, theta, gamma, d_c)
        # M = 1 + W, the follower's own weight first
        fading[b_idx, i_idx] = M - 1.0 < EXACT_BELOW
    if fading.any():
        f_b, f_i = np.nonzero(fading)
        fading_meetings(P, obstacles, f_b, f_i, theta, radius, bands, gamma, d_c)
    return gamma, d_c


def _parameters(records, n):
    """Every number the callbacks read, per run, built once from the run records.

    Returns
    -------
    dict
        ``delta``, ``Delta``, ``delta_tilde``, ``lam``, ``Lam`` and
        ``r_exit`` (``lambda`` or ``Lambda`` by the ``avoidance_exit``
        variant), each ``(B, n)`` [m]; ``meeting_band`` (:func:`_per_run`)
        [m]; ``gates``, ``(B, 2)``: ``cos(kappa pi/2)`` and ``cos(k pi)``;
        ``law_prm`` ``(B, len(LAW_PARAMS))`` and ``law_codes`` ``(B,
        len(LAW_CODES))``, the laws' parameters and readings as the kernels
        read them; ``gains``, the differentiator's ``alpha`` and ``beta``,
        each ``(B,)``; ``rdv_sign`` (:func:`check_batch_variants`).
    """
    def per(key):
        return np.stack([np.asarray(r[key], dtype=float).reshape(n) for r in records])

    out = {name: per(key) for name, key in (("delta", "delta"), ("Delta", "Delta"), ("delta_tilde", "delta_tilde"),
                                            ("lam", "lambda"), ("Lam", "Lambda"))}
    exit_corrected = np.array([r["variants"]["avoidance_exit"] == "corrected" for r in records])
    out["r_exit"] = np.where(exit_corrected[:, None], out["Lam"], out["lam"])
    out["meeting_band"] = _per_run([float(r["meeting_band"]) for r in records])
    out["gates"] = np.array([[math.cos(r["kappa"] * math.pi / 2.0), math.cos(r["k"] * math.pi)] for r in records])
    out["law_prm"] = np.array([[float(r[k]) for k in LAW_PARAMS] for r in records])
    out["law_codes"] = np.array([[choices.index(r["variants"][key]) for key, choices in LAW_CODES]
                                 for r in records], dtype=np.int64)
    out["gains"] = tuple(np.array([float(r[k]) for r in records]) for k in ("alpha", "beta"))
    # eq. 14 and its correction have sign(eps_rdv), eq. 16 has not.
    out["rdv_sign"] = check_batch_variants([r["variants"] for r in records])
    return out


def _check_shapes(records, robots, obstacles):
    """Refuse a batch whose runs differ in shape or time grid (before any work)."""
    n = len(robots[0])
    for b, rec in enumerate(records):
        for field_name, got, want in (("robots", len(robots[b]), n),
                                      ("obstacles", len(obstacles[b]), len(obstacles[0]))):
            if got != want:
                raise ValueError(f"records[{b}].{field_name}: {got} entries where run 0 has {want}; "
                                 "the runs of a batch must have one shape")
        for key in ("duration", "t_s"):
            if key in rec and rec[key] != records[0][key]:
                raise ValueError(f"records[{b}].{key}: {rec[key]!r} where run 0 has "
                                 f"{records[0][key]!r}; the runs of a batch share one time grid")


def _on_active_runs(method):
    """A batched callback asked for fewer rows than the batch has is answered
    by the model of those runs (:meth:`FormationModel.active`); written once
    here for every callback taking ``x`` and ``p``. The method itself is
    ``callback.on_every_run`` (a single record's model calls it directly)."""
    names = list(inspect.signature(method).parameters)[1:]
    at_x, at_p = names.index("x"), names.index("p")

    @functools.wraps(method)
    def callback(self, *args):
        if self.batched and len(args[at_x]) != self.B:
            return method(self.active(args[at_p]), *args)
        return method(self, *args)
    callback.on_every_run = method
    return callback


class FormationModel:
    """The paper's closed loop for one run record, or a batch of them.

    Parameters
    ----------
    p : dict or sequence of dict
        Run record (see module docstring), or a list of records of one
        shape (a batch).
    probes : bool, optional
        Whether callbacks will be asked at equal states held in other arrays
        (continuous time: the Filippov rates probe surfaces at copies of
        perturbed states), so that the memos also compare state bytes.
        Default: for a single record. Sampled-data runs hand every callback
        of a sample the same array, and identity is enough; the results are
        the same either way (memo hits return what a fresh evaluation gives).

    Attributes
    ----------
    n : int
        Number of followers (per run).
    B : int
        Number of runs (1 for a single record).
    batched : bool
        Built from a list: callbacks take and return the batch shapes.
    leader : LeaderPath
        Single record only.
    disturbance : Disturbance
        Single record only.
    neighbours : Neighbours
    delta, Delta, lam, Lam, delta_tilde, r_exit : ndarray, shape (n,) or (B, n)
        Per-follower thresholds [m]; ``r_exit`` is ``lambda`` or ``Lambda``
        by the ``avoidance_exit`` variant.

    Raises
    ------
    ValueError
        An empty batch, or runs of different shapes, durations or sampling
        times, or ``rendezvous_omega = eq16`` mixed with the other readings.
    """

    def __init__(self, p, probes=None):
        self.batched = not isinstance(p, dict)
        records = list(p) if self.batched else [p]
        if not records:
            raise ValueError("FormationModel records: an empty batch; give at least one run record")
        robots = [np.asarray(r["robots"], dtype=float).reshape(-1, 3) for r in records]
        obstacles = [np.asarray(r["obstacles"], dtype=float).reshape(-1, 2) for r in records]
        _check_shapes(records, robots, obstacles)
        self.p = p
        self.records = records
        self.B = B = len(records)
        self.n = n = len(robots[0])
        self.n_state = 9 * n
        prm = _parameters(records, n)
        self._robots = np.stack(robots)
        self._leaders = _Leaders([r["leader"] for r in records])
        self._disturbances = _Disturbances([Disturbance.from_record(r) for r in records])
        shared_obstacles = all(np.array_equal(o, obstacles[0]) for o in obstacles)
        self.neighbours = Neighbours(obstacles[0] if shared_obstacles else np.stack(obstacles), n + 1)
        self._delta, self._delta_tilde, self._r_exit = prm["delta"], prm["delta_tilde"], prm["r_exit"]
        self.meeting_band, self.rdv_sign = prm["meeting_band"], prm["rdv_sign"]
        self._gates, self._law_prm, self._law_codes, self._gains = (prm["gates"], prm["law_prm"], prm["law_codes"],
                                                                    prm["gains"])
        # the mode array of every follower in one location (the surface functions of that location)
        self._all_in = tuple(np.full((B, n), loc, dtype=np.int64) for loc in range(len(LOCATIONS)))
        # what the kinks of U3 read per run (avoidance.kinks)
        self._bands = np.full(B, self.meeting_band) if np.ndim(self.meeting_band) == 0 else self.meeting_band[:, 0]
        self._band_rows = self._bands[:, None]
        den = [key for key, _ in LAW_CODES].index("denominator")
        self._kink_prm = tuple(np.ascontiguousarray(self._law_prm[:, LAW_PARAMS.index(k)])
                               for k in ("v_max", "rho_2", "d_min", "d_max", "omega_max")) + (
            self._law_codes[:, den] == dict(LAW_CODES)["denominator"].index("literal"),)
        # d_c and gamma when nobody avoids (the kernels read them for followers in avoidance only)
        self._no_meeting = np.full((B, n), np.inf)
        self._no_gamma = np.zeros((B, n))
        # Public per-run views: shape (n,) for a single record.
        view = (lambda a: a) if self.batched else (lambda a: a[0])
        self.delta, self.Delta, self.delta_tilde = view(prm["delta"]), view(prm["Delta"]), view(prm["delta_tilde"])
        self.lam, self.Lam, self.r_exit = view(prm["lam"]), view(prm["Lam"]), view(prm["r_exit"])
        self.robots = view(self._robots)
        self.obstacles = obstacles[0] if not self.batched else np.stack(obstacles)
        if not self.batched:
            self.leader = self._leaders.paths[0]
            self.disturbance = self._disturbances.dists[0]
        # The memos (hybrid.Memo): two points for what the surfaces read,
        # recognised by bytes too when callbacks are probed at copies.
        self.probes = (not self.batched) if probes is None else bool(probes)
        self._bear = Memo(self._bearing, size=2, by_value=self.probes)
        self._clear = Memo(self._clearance, size=2, by_value=self.probes)
        self._avoid = Memo(self._avoid_geometry, size=2, by_value=self.probes)
        self._surf = tuple(Memo(functools.partial(self._location_surfaces, loc), size=2, by_value=self.probes)
                           for loc in range(len(LOCATIONS)))
        self._inputs = Memo(self._leader_inputs, size=2)
        # three instants: the Filippov rates probe the surfaces at t + h and
        # t - h between evaluations at t
        self._pose_rows = Memo(self._leader_rows, size=3)
        self._held = Memo(self._disturbances.held, size=2)
        self._active = Memo(self._model_of_runs)
        # whether a follower avoids, per mode array (modes change only at events)
        self._avoiding = Memo(lambda key: bool((np.frombuffer(key, dtype=np.int64) == AVOIDANCE).any()))
        if not self.batched:
            # a single record has no active runs to choose: its callbacks
            # (hundreds of thousands of calls in a continuous run) skip that test
            for name in _CALLBACKS:
                setattr(self, name, types.MethodType(getattr(FormationModel, name).on_every_run, self))

    def active(self, p):
        """The model of the runs a batched callback is called for.

        The batched engine compacts runs that have ended out of the batch
        (``p`` is then a ``hybrid.BatchParams`` with fewer rows, ``p.index``
        naming the runs). The model of those runs is built once and kept
        while the set of runs stays the same.

        Parameters
        ----------
        p : dict or hybrid.BatchParams

        Returns
        -------
        FormationModel
            ``self`` for a single record or the full batch.
        """
        if not self.batched:
            return self
        index = np.asarray(p.index, dtype=np.int64)
        if len(index) == self.B:
            return self
        return self._active(index.tobytes())

    def _model_of_runs(self, key):
        return FormationModel([self.records[i] for i in np.frombuffer(key, dtype=np.int64)], probes=self.probes)

    def level(self, name):
        """Per-follower threshold ``name`` (``lam``, ``r_exit``, ``delta``, ``Delta``)
        for the guards: an array for a single record, else ``level(p)`` of the
        runs a batched callback is called for, shape ``(m, n)``."""
        if not self.batched:
            return getattr(self, name)

        def level(p):
            return getattr(self.active(p), name)
        level.__name__ = name
        return level

    # -- state layout --------------------------------------------------------------

    def _rows(self, x):
        """The state as ``(B, 9 n)`` (a view)."""
        return x.reshape(-1, self.n_state)

    def initial_state(self):
        """Initial state: robots from the record, differentiators at rest.

        The differentiator starts at ``xi_1 = f(0)`` (the first measurement)
        and ``xi_2 = 0`` (no velocity known), so ``v_L_hat`` starts at 0.

        Returns
        -------
        ndarray, shape (9 n,) or (B, 9 n)
        """
        n = self.n
        rows = []
        for b in range(self.B):
            path = self._leaders.paths[self._leaders.index[b]]
            x_L, y_L, th_L, _, _ = path.state(0.0)
            xi1 = np.repeat([[x_L], [y_L], [th_L]], n, axis=1)
            R = self._robots[b]
            rows.append(np.concatenate((R[:, 0], R[:, 1], R[:, 2], xi1.ravel(), np.zeros(3 * n))))
        return np.stack(rows) if self.batched else rows[0]

    def positions(self, t, x):
        """Robot positions ``(N, 2)`` (batch: ``(B, N, 2)``) with the leader in row 0 [m]."""
        P = positions_kernel(self._rows(x), self._pose_rows(t), self.n)
        return P if x.ndim == 2 else P[0]

    # -- time-only inputs ----------------------------------------------------------------

    def _leader_inputs(self, t):
        """The leader's pose as the differentiator measures it.

        Remembered for the last two instants: RK4 evaluates the plant twice
        at the mid-point of a sample, and its last stage falls on the next
        sample's first (``t + (t_next - t) == t_next`` exactly).

        Returns
        -------
        ndarray, shape (3 n,) or (B, 3 n)
            ``(x_L, y_L, theta_L)`` [m, m, rad], each repeated for the ``n``
            followers: the layout of ``xi_1`` in the state.
        """
        pose = self._leaders.pose(t)
        n = self.n
        if isinstance(pose[0], np.ndarray):
            return np.repeat(np.hstack(pose), n, axis=1)
        # a list is cheaper to build than np.repeat of a tuple, same values
        return np.array([pose[0]] * n + [pose[1]] * n + [pose[2]] * n)

    def _leader_rows(self, t):
        """The leader's pose of every run, shape (B, 3) [m, m, rad] (what the kernels read)."""
        pose = self._leaders.pose(t)
        if isinstance(pose[0], np.ndarray):
            return np.hstack(pose)
        rows = np.empty((self.B, 3))
        rows[:] = pose
        return rows

    def breaks(self, p):
        """Instants where the disturbances' held parts change [s] (``hybrid.System(breaks=...)``).

        The boundaries ``m * hold`` of every run's hold intervals: continuous
        time restarts the solver there instead of stepping over a jump of
        eq. 1's inputs.

        Returns
        -------
        ndarray, shape (k,)
        """
        return np.unique(np.concatenate([np.arange(1, len(d.held)) * d.hold for d in self._disturbances.dists]))

    # -- geometry (remembered per point) ---------------------------------------------

    def _bearing(self, t, x):
        """``z_1i`` [m] and the bearing ``alpha_i`` [rad], each (B, n)."""
        return bearing_kernel(self._rows(x), self._pose_rows(t), self.n)

    def _clearance(self, t, x):
        """Clearance of every follower [m], the positions and (dense case) the
        squared distances it was computed from, which the meeting points reuse."""
        P = positions_kernel(self._rows(x), self._pose_rows(t), self.n)
        if self.neighbours.dense:
            sq, clear = self.neighbours.dense_block(P)
            return clear, P, sq
        return self.neighbours.clearance(P), P, None

    def _avoid_geometry(self, t, x):
        """``gamma_i`` and ``d_ci`` (section 3.4), each (B, n): :func:`avoidance_geometry`,
        continued beyond the exit guard."""
        clear, P, sq = self._clear(t, x)
        TH = self._rows(x)[:, 2 * self.n:3 * self.n]
        return avoidance_geometry(self.neighbours, P, TH, self._r_exit, self._band_rows, clear, sq, extend=True)

    def _location_surfaces(self, loc, t, x):
        """Both surfaces of location ``loc`` for every follower, (B, n, 2)."""
        gamma = self._avoid(t, x)[0] if loc == AVOIDANCE else self._no_gamma
        return surfaces_kernel(self._rows(x), self._pose_rows(t), self._all_in[loc], gamma, self._gates, self.n)

    @staticmethod
    def _out(x, value):
        """A (B, ...) result in the shape of one run when ``x`` is one run's state."""
        return value if x.ndim == 2 else value[0]

    # -- atoms of the guards (section 3 sets) ----------------------------------------

    @_on_active_runs
    def z1(self, t, x, p):
        """``z_1i`` of eq. 2 [m], shape (n,) or (B, n): ``q_i in X_delta`` iff ``z1 <= delta_i``."""
        return self._out(x, self._bear(t, x)[0])

    @_on_active_runs
    def clearance(self, t, x, p):
        """Distance to the nearest other robot or obstacle [m], shape (n,) or
        (B, n): ``q in X_lambda_i`` iff ``clearance <= lambda_i``."""
        return self._out(x, self._clear(t, x)[0])

    # -- discontinuity surfaces --------------------------------------------------------
    # Surfaces are evaluated far more often than anything else (Filippov
    # side rates and equivalent values probe them at perturbed states); the
    # two of a location are computed together and remembered per point.

    @_on_active_runs
    def s_eps_f(self, t, x, p):
        """``sin(eps_f)``: surface of ``sign(eps_f)`` in eq. 10."""
        return self._out(x, self._surf[FOLLOWING](t, x)[..., 0])

    @_on_active_runs
    def s_C_alpha(self, t, x, p):
        """``C_alpha``: surface of ``sign(C_alpha)`` in eq. 12."""
        return self._out(x, self._surf[FOLLOWING](t, x)[..., 1])

    @_on_active_runs
    def s_eps_rdv(self, t, x, p):
        """``sin(eps_rdv)``: surface of ``sign(eps_rdv)`` in eq. 14 and its correction."""
        return self._out(x, self._surf[RENDEZVOUS](t, x)[..., 1])

    @_on_active_runs
    def s_gate_rdv(self, t, x, p):
        """``cos(eps_rdv) - cos(kappa pi/2)``: the gate of eq. 13."""
        return self._out(x, self._surf[RENDEZVOUS](t, x)[..., 0])

    @_on_active_runs
    def s_gamma(self, t, x, p):
        """``sin(gamma_i)``: surface of ``sign(gamma_i)`` in eq. 19."""
        return self._out(x, self._surf[AVOIDANCE](t, x)[..., 0])

    @_on_active_runs
    def s_gate_ca(self, t, x, p):
        """``cos(gamma_i) - cos(k pi)``: the gate of eq. 19."""
        return self._out(x, self._surf[AVOIDANCE](t, x)[..., 1])

    @_on_active_runs
    def k_avoidance(self, t, x, p):
        """Kinks of U3 (``hybrid.Location(kinks=...)``), per follower.

        For every other robot (leader first) and obstacle ``j``, ``r_exit -
        d_ij`` and ``r_exit - meeting_band - d_ij`` (its weight in the meeting
        point reaching 0 and 1: the clip of
        :func:`~formation_model.geometry.participation_weight`), then the
        gain's :func:`~formation_model.avoidance.saturation_margin`
        (:func:`~formation_model.avoidance.kinks`).

        Returns
        -------
        ndarray, shape (n, 2 (N + n_o - 1) + 1) or (B, n, ...)
            [m], [m], [m^2/s].
        """
        clear, P, sq = self._clear(t, x)
        if sq is None:
            sq = self.neighbours.sq_distances(P)
        return self._out(x, kinks(sq, self._r_exit, self._bands, self._avoid(t, x)[1], *self._kink_prm))

    @_on_active_runs
    def t_avoidance(self, t, x, p):
        """Time scale of U3 (``hybrid.Location(time_scale=...)``), per follower:
        :func:`~formation_model.avoidance.time_scale` of the positions and ``d_ci``.

        Returns
        -------
        ndarray, shape (n,) or (B, n)
            [s].
        """
        P = self._clear(t, x)[1]
        return self._out(x, time_scale(P, self.neighbours.obstacle_sets, self._r_exit, self._bands,
                                       self._avoid(t, x)[1], *self._kink_prm))

    @_on_active_runs
    def all_surfaces(self, t, x, p, modes):
        """Every follower's current-location surfaces at once (``hybrid.System(surfaces=...)``).

        :data:`formation_model.kernels.surfaces_kernel`: the values of
        :meth:`s_eps_f`, :meth:`s_C_alpha` (following), :meth:`s_gate_rdv`,
        :meth:`s_eps_rdv` (rendezvous), :meth:`s_gamma`, :meth:`s_gate_ca`
        (avoidance), bit for bit.

        Returns
        -------
        ndarray, shape (n, 2) or (B, n, 2)
        """
        modes = np.asarray(modes, dtype=np.int64).reshape(-1, self.n)
        gamma = self._avoid(t, x)[0] if self._avoiding(modes.tobytes()) else self._no_gamma
        return self._out(x, surfaces_kernel(self._rows(x), self._pose_rows(t), modes, gamma, self._gates, self.n))

    # -- callbacks -------------------------------------------------------------------------

    @_on_active_runs
    def control(self, t, x, p, modes, sigma):
        """Supervisory control of eq. 7: ``u_i = U_{p_i}`` per follower.

        :data:`formation_model.kernels.laws_kernel`: each follower's law by
        its mode (the meeting points of U3 are computed only when a follower
        is in ``avoidance``, since they need neighbour queries).

        Parameters
        ----------
        t : float
        x : ndarray, shape (9 n,) or (B, 9 n)
        p : dict
            Run record (the model already holds what it needs).
        modes : ndarray of int, shape (n,) or (B, n)
            Location indices (``p_i - 1``).
        sigma : ndarray, shape (n, 2) or (B, n, 2)
            Surface sides of each follower's location: following
            ``(eps_f, C_alpha)``, rendezvous ``(gate, eps_rdv)``, avoidance
            ``(gamma, gate)``.

        Returns
        -------
        ndarray, shape (4, n) or (B, 4, n)
            ``v_i`` [m/s] and ``omega_i`` [rad/s]; rows 2 and 3 are the held
            parts of ``d_{1,i}``, ``d_{2,i}`` on the hold interval that
            contains ``t`` (:meth:`Disturbance.held_at`), handed to the plant
            with the control so that sampled data hold them over
            ``[t_k, t_{k+1})`` like the control (every RK4 stage integrates
            the value of that interval).
        """
        n = self.n
        modes = np.asarray(modes, dtype=np.int64).reshape(-1, n)
        sigma = sigma.reshape(-1, n, sigma.shape[-1])
        d_c = self._avoid(t, x)[1] if self._avoiding(modes.tobytes()) else self._no_meeting
        laws = laws_kernel(self._rows(x), self._pose_rows(t), modes, sigma, self._law_prm, self._law_codes,
                           self._delta, self._delta_tilde, d_c, n)
        return self._out(x, np.concatenate((laws, self._held(t)), axis=1))

    @_on_active_runs
    def plant(self, t, x, p, modes, u):
        """Eq. 1 with disturbances and the differentiator of section 3.1
        (:data:`formation_model.kernels.plant_kernel`).

        Parameters
        ----------
        t : float
        x : ndarray, shape (9 n,) or (B, 9 n)
        p : dict
        modes : ndarray of int, shape (n,) or (B, n)
        u : ndarray, shape (4, n) or (B, 4, n)
            Held input (sampled) or the input at ``(t, x)`` (continuous) of
            :meth:`control`: ``v_i``, ``omega_i`` and the held parts of the
            disturbances, so ``d = u[2:] + chi sin(t)``.

        Returns
        -------
        ndarray, shape (9 n,) or (B, 9 n)
        """
        n = self.n
        U = u.reshape(-1, 4, n)
        d, f = self._disturbances.value(U[:, 2:], t), self._inputs(t)
        return self._out(x, plant_kernel(self._rows(x), U, d, f.reshape(-1, 3 * n), *self._gains, n))

    @_on_active_runs
    def plant_step(self, t, h, x, p, modes, u):
        """One RK4 step of :meth:`plant` over ``[t, t + h]`` with ``u`` held,
        in one call (:data:`formation_model.kernels.rk4_kernel`).

        ``hybrid.System(plant_step=...)``: the same values, bit for bit, as
        the engine's four :meth:`plant` calls (``hybrid.rk4_step``);
        tests/formation_model/test_kernels.py holds the two together.

        Parameters
        ----------
        t, h : float
            Start of the step and its length [s].
        x, p, modes, u
            As :meth:`plant`.

        Returns
        -------
        ndarray, shape (9 n,) or (B, 9 n)
            The state at ``t + h``.
        """
        n = self.n
        U = u.reshape(-1, 4, n)
        held, dist = U[:, 2:], self._disturbances.value
        d0, dm, d1 = dist(held, t), dist(held, t + h / 2), dist(held, t + h)
        f0, fm, f1 = self._inputs(t), self._inputs(t + h / 2), self._inputs(t + h)
        return self._out(x, rk4_kernel(self._rows(x), U, d0, dm, d1, f0.reshape(-1, 3 * n),
                                       fm.reshape(-1, 3 * n), f1.reshape(-1, 3 * n), *self._gains, n, h))


#: The callbacks that answer for the active runs of a batch (:func:`_on_active_runs`).
_CALLBACKS = tuple(name for name, member in vars(FormationModel).items() if hasattr(member, "on_every_run"))
