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
  the meeting points of U3 only for the followers in ``avoidance``, since
  they need neighbour queries), compiled or with numpy over the followers
  and selected by mode masks;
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
surfaces at perturbed states. Hence the memos (:class:`_Memo`): the
bearing of the leader, the geometry of the laws, the clearance with its
distance block, the meeting points, the side-independent terms of the
laws, and the differentiator's derivative. The leader's pose is a function
of time alone, and is remembered per instant for the plant. Memo hits return the very arrays computed before, so
results do not depend on the memos.

The plant and its RK4 step over a sample (:meth:`FormationModel.plant_step`),
the three laws, the surfaces, positions, bearings, the dense distance block
and the elementwise parts of the meeting points run compiled when numba is
installed (:mod:`formation_model.kernels`), with the bits of the numpy path.

References
----------
Guerra et al. 2015, eq. (1)-(3), (7)-(19), section 3.1.
"""

import math

import numpy as np

from .avoidance import avoidance_control
from .differentiator import differentiator_rhs, leader_velocity_estimates
from .disturbance import Disturbance, hold_index
from .following import following_control
from .geometry import Neighbours, participation_weights, leader_relative, wrap
from .kernels import (AVOIDANCE, FOLLOWING, LAW_CODES, LAW_PARAMS, RENDEZVOUS, bearing_kernel, laws_kernel,
                      meeting_finish_kernel, meeting_weights_kernel, plant_kernel, positions_kernel, rk4_kernel,
                      surfaces_kernel)
from .leader import LeaderPath
from .rendezvous import rendezvous_control
from .robots import unicycle_rhs

__all__ = ["FormationModel", "avoidance_geometry", "check_batch_variants", "FOLLOWING", "RENDEZVOUS",
           "AVOIDANCE", "LOCATIONS"]

#: Location names in automaton order; index ``p_i - 1`` of eq. 7 (the indices
#: FOLLOWING, RENDEZVOUS, AVOIDANCE are defined with the kernels, which test them).
LOCATIONS = ("following", "rendezvous", "avoidance")


class _Memo:
    """The last few values of a function of ``(t, x)``, most recent first.

    A point is recognised by the identity of its state array, then (with
    ``by_value``) by the array's bytes. Identity is what the engine offers
    within a sample: the atoms, the surfaces, the control and the first
    plant stage all receive the same array. Bytes are for the Filippov
    rates, which probe each surface function at its own copy of one
    perturbed state and alternate between ``x + h v`` and ``x - h v``; that
    is why the memos behind surfaces keep two points. Bytes rather than
    ``==``, because ``0.0`` and ``-0.0`` compare equal yet may give different
    results. Entries keep their arrays alive, so the id of a remembered
    array cannot be reused by another one.

    Parameters
    ----------
    fn : callable
        ``fn(t, x)``, a pure function of the point.
    size : int
        Number of points remembered.
    by_value : bool
        Also recognise an equal state held in another array. Each miss then
        costs an ``x.tobytes()``.
    """

    __slots__ = ("fn", "size", "by_value", "entries")

    def __init__(self, fn, size=1, by_value=True):
        self.fn = fn
        self.size = size
        self.by_value = by_value
        self.entries = []            # (t, x, bytes of x or None, value)

    def __call__(self, t, x):
        entries = self.entries
        for e in entries:
            if e[1] is x and e[0] == t:
                return e[3]
        key = None
        if self.by_value:
            key = x.tobytes()
            for e in entries:
                if e[0] == t and e[2] == key:
                    return e[3]
        value = self.fn(t, x)
        entries.insert(0, (t, x, key, value))
        del entries[self.size:]
        return value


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
    same path, else arrays of shape ``(B, 1)``. Remembered for the last two
    instants (atoms, surfaces, control and the plant stages all ask).
    """

    def __init__(self, dicts):
        keys = [repr((list(d["start"]), [list(s) for s in d["segments"]])) for d in dicts]
        unique = list(dict.fromkeys(keys))
        self.paths = [LeaderPath.from_dict(dicts[keys.index(k)]) for k in unique]
        self.index = np.array([unique.index(k) for k in keys])
        self._at = [(None, None), (None, None)]

    def pose(self, t):
        c = self._at
        if c[0][0] == t:
            return c[0][1]
        if c[1][0] == t:
            return c[1][1]
        if len(self.paths) == 1:
            value = self.paths[0].state(t)[:3]
        else:
            S = np.array([path.state(t)[:3] for path in self.paths])[self.index]
            value = (S[:, 0:1], S[:, 1:2], S[:, 2:3])
        c[1] = c[0]
        c[0] = (t, value)
        return value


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


def avoidance_geometry(neighbours, P, theta, radius, band, clear, sq=None):
    """``gamma_i`` and ``d_ci`` of section 3.4 where somebody takes part.

    Followers with nobody within ``radius`` get placeholders ``gamma = 0``,
    ``d_c = inf`` instead of a neighbour query (in the model they cannot be
    in ``avoidance``: they would have left it).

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

    Returns
    -------
    gamma : ndarray, shape (B, n)
        ``theta_i - (gamma_bar_i + pi)`` wrapped to ``[-pi, pi)`` [rad].
    d_c : ndarray, shape (B, n)
        Distance to the meeting point [m].
    """
    gamma = np.zeros(theta.shape)
    d_c = np.full(theta.shape, np.inf)
    if len(P) == 1 and sq is not None and np.ndim(band) == 0:
        _single_avoidance_geometry(neighbours, P[0], theta, radius, band, clear, sq, gamma, d_c)
        return gamma, d_c
    b_idx, i_idx = np.nonzero(clear <= radius)
    if b_idx.size:
        c, _ = neighbours.meeting_points(P, (b_idx, i_idx), radius[b_idx, i_idx],
                                         _per_run_subset(band, b_idx), sq)
        rel = c - P[b_idx, i_idx + 1]
        d_c[b_idx, i_idx] = np.hypot(rel[:, 0], rel[:, 1])
        gamma_bar = np.arctan2(rel[:, 1], rel[:, 0])
        gamma[b_idx, i_idx] = wrap(theta[b_idx, i_idx] - (gamma_bar + np.pi))
    return gamma, d_c


def _single_avoidance_geometry(neighbours, P0, theta, radius, band, clear, sq, gamma, d_c):
    """:func:`avoidance_geometry` of one run with its dense block: the
    operations of ``Neighbours.meeting_points`` (robots, then obstacles, each
    summed on its own; one (1 x N) @ (N x 2) product per participant) without
    the batch indexing. Fills ``gamma`` and ``d_c`` (shape (1, n)) in place."""
    # the elementwise parts compiled when numba is there (formation_model.kernels);
    # the sums stay numpy's (matmul and sum: their summation order is numpy's own)
    if meeting_weights_kernel is not None:
        i_idx, w = meeting_weights_kernel(sq[0], clear[0], radius[0], float(band))
        if not i_idx.size:
            return
    else:
        i_idx = np.flatnonzero(clear[0] <= radius[0])
        if not i_idx.size:
            return
        w = participation_weights(np.sqrt(sq[0, i_idx]), radius[0, i_idx][:, None], band)
    n_r = P0.shape[0]
    num = np.zeros((len(i_idx), 2))
    M = np.zeros(len(i_idx))
    num += np.matmul(w[:, None, :n_r], P0)[:, 0]
    M += w[:, :n_r].sum(axis=1)
    if neighbours.n_obstacles:
        w_o = w[:, n_r:]
        num += np.matmul(w_o[:, None, :], neighbours.obstacles)[:, 0]
        M += w_o.sum(axis=1)
    if meeting_finish_kernel is not None:
        meeting_finish_kernel(num, M, P0, i_idx, theta[0], gamma[0], d_c[0])
        return
    rel = num / M[:, None] - P0[i_idx + 1]
    d_c[0, i_idx] = np.hypot(rel[:, 0], rel[:, 1])
    gamma_bar = np.arctan2(rel[:, 1], rel[:, 0])
    gamma[0, i_idx] = wrap(theta[0, i_idx] - (gamma_bar + np.pi))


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
        self.p = p
        self.records = records
        self.B = B = len(records)
        robots = [np.asarray(r["robots"], dtype=float).reshape(-1, 3) for r in records]
        obstacles = [np.asarray(r["obstacles"], dtype=float).reshape(-1, 2) for r in records]
        self.n = n = len(robots[0])
        self.n_state = 9 * n
        for b in range(B):
            for field_name, got, want in (("robots", len(robots[b]), n),
                                          ("obstacles", len(obstacles[b]), len(obstacles[0]))):
                if got != want:
                    raise ValueError(f"records[{b}].{field_name}: {got} entries where run 0 has {want}; "
                                     "the runs of a batch must have one shape")
            for key in ("duration", "t_s"):
                if key in records[b] and records[b][key] != records[0][key]:
                    raise ValueError(f"records[{b}].{key}: {records[b][key]!r} where run 0 has "
                                     f"{records[0][key]!r}; the runs of a batch share one time grid")
        self._robots = np.stack(robots)
        self._leaders = _Leaders([r["leader"] for r in records])
        self._disturbances = _Disturbances([Disturbance.from_record(r) for r in records])
        shared_obstacles = all(np.array_equal(o, obstacles[0]) for o in obstacles)
        self.neighbours = Neighbours(obstacles[0] if shared_obstacles else np.stack(obstacles), n + 1)

        def per(key):
            return np.stack([np.asarray(r[key], dtype=float).reshape(n) for r in records])

        def scalar(key):
            return _per_run([float(r[key]) for r in records])

        def variant(key):
            return _per_run([r["variants"][key] for r in records])

        self._delta, self._Delta, self._delta_tilde = per("delta"), per("Delta"), per("delta_tilde")
        self._lam, self._Lam = per("lambda"), per("Lambda")
        exit_corrected = np.array([r["variants"]["avoidance_exit"] == "corrected" for r in records])
        self._r_exit = np.where(exit_corrected[:, None], self._Lam, self._lam)
        self.meeting_band = scalar("meeting_band")
        self.cos_kappa = _per_run([math.cos(r["kappa"] * math.pi / 2.0) for r in records])
        self.cos_k = _per_run([math.cos(r["k"] * math.pi) for r in records])
        self._u1 = dict(K_f=scalar("K_f"), rho_f=scalar("rho_f"), eta_bar=scalar("eta_bar"),
                        d_min=scalar("d_min"), d_max=scalar("d_max"), delta=self._delta,
                        delta_tilde=self._delta_tilde, variant=variant("denominator"))
        self._u2 = dict(rho_rdv=scalar("rho_rdv"), K_rdv=scalar("K_rdv"), eta_bar=scalar("eta_bar"),
                        d_min=scalar("d_min"), d_max=scalar("d_max"), omega_max=scalar("omega_max"),
                        variant=variant("denominator"), omega_variant=variant("rendezvous_omega"),
                        eta_v_variant=variant("eta_v"))
        self._u3 = dict(v_max=scalar("v_max"), rho_2=scalar("rho_2"), d_min=scalar("d_min"),
                        d_max=scalar("d_max"), omega_max=scalar("omega_max"), variant=variant("denominator"))
        self.alpha_gain, self.beta_gain = scalar("alpha"), scalar("beta")
        # per-run gains as the compiled plant reads them
        self._gains_b = tuple(np.ascontiguousarray(np.broadcast_to(np.ravel(g), B), dtype=float)
                              for g in (self.alpha_gain, self.beta_gain))
        # the laws' parameters and readings as the compiled U1-U3 read them
        self._law_prm = np.array([[float(r[k]) for k in LAW_PARAMS] for r in records])
        self._law_codes = np.array([[choices.index(r["variants"][key]) for key, choices in LAW_CODES]
                                    for r in records], dtype=np.int64)
        # d_c and gamma when nobody avoids (the kernels read them for followers in avoidance only)
        self._no_meeting = np.full((B, n), np.inf)
        self._no_gamma = np.zeros((B, n))
        self._gates = np.column_stack([np.broadcast_to(np.ravel(g), B) for g in (self.cos_kappa, self.cos_k)])
        # eq. 14 and its correction have sign(eps_rdv), eq. 16 has not.
        self.rdv_sign = check_batch_variants([r["variants"] for r in records])
        # Public per-run views: shape (n,) for a single record.
        view = (lambda a: a) if self.batched else (lambda a: a[0])
        self.delta, self.Delta = view(self._delta), view(self._Delta)
        self.delta_tilde = view(self._delta_tilde)
        self.lam, self.Lam, self.r_exit = view(self._lam), view(self._Lam), view(self._r_exit)
        self.robots = view(self._robots)
        self.obstacles = obstacles[0] if not self.batched else np.stack(obstacles)
        if not self.batched:
            self.leader = self._leaders.paths[0]
            self.disturbance = self._disturbances.dists[0]
        # Two points for what the surfaces read (see _Memo); one for the rest.
        by_value = (not self.batched) if probes is None else bool(probes)
        self._bear = _Memo(self._bearing, size=2, by_value=by_value)
        self._geom = _Memo(self._geometry, size=2, by_value=by_value)
        self._clear = _Memo(self._clearance, size=2, by_value=by_value)
        self._avoid = _Memo(self._avoid_geometry, size=2, by_value=by_value)
        # The engine evaluates the control at one (t, x) with several side
        # vectors and the plant with several controls (Filippov combinations),
        # always with the same array: the parts that depend on the state only
        # are kept for that array.
        self._terms = _Memo(lambda t, x: {}, by_value=False)
        self._diff = _Memo(self._differentiator, by_value=False)
        self._inputs_at = [(None, None), (None, None)]
        self._pose_at = (None, None)
        self._modes_at = (None, None)
        self._active = (None, None)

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
        index = np.asarray(p.index)
        if len(index) == self.B:
            return self
        key = index.tobytes()
        if self._active[0] != key:
            self._active = (key, FormationModel([self.records[i] for i in index], probes=self._bear.by_value))
        return self._active[1]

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
        n = self.n
        X = self._rows(x)
        if positions_kernel is not None:
            P = positions_kernel(X, self._pose_rows(t), n)
            return P if x.ndim == 2 else P[0]
        x_L, y_L, _ = self._leaders.pose(t)
        P = np.empty((len(X), n + 1, 2))
        # a float for one leader path, (B, 1) for several
        P[:, 0, 0] = x_L if not isinstance(x_L, np.ndarray) else x_L[:, 0]
        P[:, 0, 1] = y_L if not isinstance(y_L, np.ndarray) else y_L[:, 0]
        P[:, 1:, 0] = X[:, :n]
        P[:, 1:, 1] = X[:, n:2 * n]
        return P if x.ndim == 2 else P[0]

    # -- time-only inputs ----------------------------------------------------------------

    def _inputs(self, t):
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
        c = self._inputs_at
        if c[0][0] == t:
            return c[0][1]
        if c[1][0] == t:
            return c[1][1]
        pose = self._leaders.pose(t)
        n = self.n
        if isinstance(pose[0], np.ndarray):
            f = np.repeat(np.hstack(pose), n, axis=1)
        else:
            # a list is cheaper to build than np.repeat of a tuple, same values
            f = np.array([pose[0]] * n + [pose[1]] * n + [pose[2]] * n)
        c[1] = c[0]
        c[0] = (t, f)
        return f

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

    # -- geometry (cached per point) -------------------------------------------------

    def _bearing(self, t, x):
        """``z_1i`` [m], the bearing ``alpha_i`` [rad] and ``theta_L`` [rad], each (B, n)."""
        n = self.n
        X = self._rows(x)
        x_L, y_L, th_L = self._leaders.pose(t)
        if bearing_kernel is not None:
            z1, alpha = bearing_kernel(X, self._pose_rows(t), n)
        else:
            z1, alpha = leader_relative(X[:, :n], X[:, n:2 * n], x_L, y_L)
        return z1, alpha, th_L

    def _geometry(self, t, x):
        n = self.n
        X = self._rows(x)
        z1, alpha, th_L = self._bear(t, x)
        TH = X[:, 2 * n:3 * n]
        v_hat, omega_hat = leader_velocity_estimates(X[:, 6 * n:].reshape(-1, 3, n).transpose(1, 0, 2))
        rel = alpha - th_L
        return {"z1": z1, "eps_f": wrap(th_L - TH), "eps_rdv": wrap(TH - alpha),
                "C_alpha": np.cos(rel), "S_alpha": np.sin(rel), "v_hat": v_hat, "omega_hat": omega_hat}

    def _clearance(self, t, x):
        """Clearance of every follower [m], the positions and (dense case) the
        squared distances it was computed from, which the meeting points reuse."""
        P = self.positions(t, x).reshape(-1, self.n + 1, 2)
        if self.neighbours.dense:
            sq, clear = self.neighbours.dense_block(P)
            return clear, P, sq
        return self.neighbours.clearance(P), P, None

    def _avoid_geometry(self, t, x):
        """``gamma_i`` and ``d_ci`` (section 3.4), each (B, n): :func:`avoidance_geometry`."""
        clear, P, sq = self._clear(t, x)
        TH = self._rows(x)[:, 2 * self.n:3 * self.n]
        return avoidance_geometry(self.neighbours, P, TH, self._r_exit, self.meeting_band, clear, sq)

    @staticmethod
    def _out(x, value):
        """A (B, ...) result in the shape of one run when ``x`` is one run's state."""
        return value if x.ndim == 2 else value[0]

    # -- atoms of the guards (section 3 sets) ----------------------------------------

    def z1(self, t, x, p):
        """``z_1i`` of eq. 2 [m], shape (n,) or (B, n): ``q_i in X_delta`` iff ``z1 <= delta_i``."""
        if self.batched and len(x) != self.B:
            return self.active(p).z1(t, x, p)
        return self._out(x, self._bear(t, x)[0])

    def clearance(self, t, x, p):
        """Distance to the nearest other robot or obstacle [m], shape (n,) or
        (B, n): ``q in X_lambda_i`` iff ``clearance <= lambda_i``."""
        if self.batched and len(x) != self.B:
            return self.active(p).clearance(t, x, p)
        return self._out(x, self._clear(t, x)[0])

    # -- discontinuity surfaces --------------------------------------------------------
    # Surfaces are evaluated far more often than anything else (Filippov
    # side rates and equivalent values probe them at perturbed states), so
    # each one computes only what it needs, from the unwrapped angles (sin
    # and cos do not depend on the wrapping).

    def s_eps_f(self, t, x, p):
        """``sin(eps_f)``: surface of ``sign(eps_f)`` in eq. 10."""
        if self.batched and len(x) != self.B:
            return self.active(p).s_eps_f(t, x, p)
        n = self.n
        th_L = self._leaders.pose(t)[2]
        return self._out(x, np.sin(th_L - self._rows(x)[:, 2 * n:3 * n]))

    def s_C_alpha(self, t, x, p):
        """``C_alpha``: surface of ``sign(C_alpha)`` in eq. 12."""
        if self.batched and len(x) != self.B:
            return self.active(p).s_C_alpha(t, x, p)
        _, alpha, th_L = self._bear(t, x)
        return self._out(x, np.cos(alpha - th_L))

    def s_eps_rdv(self, t, x, p):
        """``sin(eps_rdv)``: surface of ``sign(eps_rdv)`` in eq. 14 and its correction."""
        if self.batched and len(x) != self.B:
            return self.active(p).s_eps_rdv(t, x, p)
        n = self.n
        return self._out(x, np.sin(self._rows(x)[:, 2 * n:3 * n] - self._bear(t, x)[1]))

    def s_gate_rdv(self, t, x, p):
        """``cos(eps_rdv) - cos(kappa pi/2)``: the gate of eq. 13."""
        if self.batched and len(x) != self.B:
            return self.active(p).s_gate_rdv(t, x, p)
        n = self.n
        return self._out(x, np.cos(self._rows(x)[:, 2 * n:3 * n] - self._bear(t, x)[1]) - self.cos_kappa)

    def s_gamma(self, t, x, p):
        """``sin(gamma_i)``: surface of ``sign(gamma_i)`` in eq. 19."""
        if self.batched and len(x) != self.B:
            return self.active(p).s_gamma(t, x, p)
        return self._out(x, np.sin(self._avoid(t, x)[0]))

    def s_gate_ca(self, t, x, p):
        """``cos(gamma_i) - cos(k pi)``: the gate of eq. 19."""
        if self.batched and len(x) != self.B:
            return self.active(p).s_gate_ca(t, x, p)
        return self._out(x, np.cos(self._avoid(t, x)[0]) - self.cos_k)

    def all_surfaces(self, t, x, p, modes):
        """Every follower's current-location surfaces at once (``hybrid.System(surfaces=...)``).

        Compiled (:data:`formation_model.kernels.surfaces_kernel`): the
        values of :meth:`s_eps_f`, :meth:`s_C_alpha` (following),
        :meth:`s_gate_rdv`, :meth:`s_eps_rdv` (rendezvous), :meth:`s_gamma`,
        :meth:`s_gate_ca` (avoidance), bit for bit.

        Returns
        -------
        ndarray, shape (n, 2) or (B, n, 2)
        """
        if self.batched and len(x) != self.B:
            return self.active(p).all_surfaces(t, x, p, modes)
        modes = np.asarray(modes).reshape(-1, self.n)
        n_avoid = self._mode_split(modes)[1][AVOIDANCE]
        gamma = self._avoid(t, x)[0] if n_avoid else self._no_gamma
        return self._out(x, surfaces_kernel(self._rows(x), self._pose_rows(t), modes, gamma, self._gates, self.n))

    # -- callbacks -------------------------------------------------------------------------

    def control(self, t, x, p, modes, sigma):
        """Supervisory control of eq. 7: ``u_i = U_{p_i}`` per follower.

        Each law is evaluated over all followers (vectorized) when at least
        one follower is in its location, and selected by mode masks (U3
        only for the followers in ``avoidance``, since it needs neighbour
        queries).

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
        if self.batched and len(x) != self.B:
            return self.active(p).control(t, x, p, modes, sigma)
        n = self.n
        modes = np.asarray(modes).reshape(-1, n)
        sigma = sigma.reshape(-1, n, sigma.shape[-1])
        mkey, (n_foll, n_rdv, n_avoid), foll, avoid, u3 = self._mode_split(modes)
        if laws_kernel is not None:
            # the three laws in one compiled call, with the numpy path's bits
            d_c = self._avoid(t, x)[1] if n_avoid else self._no_meeting
            laws = laws_kernel(self._rows(x), self._pose_rows(t), modes, sigma, self._law_prm,
                               self._law_codes, self._delta, self._delta_tilde, d_c, n)
            return self._out(x, np.concatenate((laws, self._disturbances.held(t)), axis=1))
        terms = self._terms(t, x)
        s0, s1 = sigma[..., 0], sigma[..., 1]
        u = np.empty((len(modes), 4, n))
        u[:, 2:] = self._disturbances.held(t)
        g = self._geom(t, x)
        if n_foll:
            v1, w1 = following_control(g["eps_f"], s0, s1, g["z1"], g["v_hat"], g["omega_hat"],
                                       state_terms=terms, **self._u1)
        if n_rdv:
            v2, w2 = rendezvous_control(g["eps_rdv"], s1, s0, g["z1"], g["C_alpha"], g["S_alpha"],
                                        g["v_hat"], state_terms=terms, **self._u2)
        if n_foll and n_rdv:
            u[:, 0] = np.where(foll, v1, v2)
            u[:, 1] = np.where(foll, w1, w2)
        elif n_foll:
            u[:, 0], u[:, 1] = v1, w1
        elif n_rdv:
            u[:, 0], u[:, 1] = v2, w2
        if n_avoid:
            _, d_c = self._avoid(t, x)
            # the gain of U3 is kept per set of avoiding followers: the
            # modes may change at one state (urgent edges at an instant)
            v3, w3 = avoidance_control(s0[avoid], s1[avoid], d_c[avoid], state_terms=terms.setdefault(mkey, {}),
                                       **u3)
            u_v, u_w = u[:, 0], u[:, 1]
            u_v[avoid] = v3
            u_w[avoid] = w3
        return self._out(x, u)

    def _pose_rows(self, t):
        """The leader's pose of every run, shape (B, 3) [m, m, rad] (what the
        compiled kernels read), remembered for the last instant."""
        if self._pose_at[0] == t:
            return self._pose_at[1]
        pose = self._leaders.pose(t)
        if isinstance(pose[0], np.ndarray):
            rows = np.hstack(pose)
        else:
            rows = np.empty((self.B, 3))
            rows[:] = pose
        self._pose_at = (t, rows)
        return rows

    def _mode_split(self, modes):
        """What :meth:`control` needs of a mode array ``(B, n)``, kept for
        the last one (modes change only at events).

        Returns
        -------
        key : bytes
            ``modes.tobytes()``.
        counts : list of int
            Followers in each location.
        foll, avoid : ndarray of bool, shape (B, n)
            Followers in ``following``, in ``avoidance``.
        u3 : dict
            Parameters of U3 for the avoiding followers.
        """
        key = modes.tobytes()
        if self._modes_at[0] != key:
            avoid = modes == AVOIDANCE
            runs = np.nonzero(avoid)[0]
            self._modes_at = (key, (key, np.bincount(modes.ravel(), minlength=3).tolist(), modes == FOLLOWING,
                                    avoid, {k: _per_run_subset(v, runs) for k, v in self._u3.items()}))
        return self._modes_at[1]

    def _differentiator(self, t, x):
        """``xi_1'`` and ``xi_2'`` of section 3.1, each of shape (B, 3 n) in the state layout."""
        n = self.n
        X = self._rows(x)
        return differentiator_rhs(X[:, 3 * n:6 * n], X[:, 6 * n:], self._inputs(t), self.alpha_gain,
                                  self.beta_gain)

    def plant(self, t, x, p, modes, u):
        """Eq. 1 with disturbances and the differentiator of section 3.1.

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
        if self.batched and len(x) != self.B:
            return self.active(p).plant(t, x, p, modes, u)
        n = self.n
        U = u.reshape(-1, 4, n)
        d, f = self._disturbances.value(U[:, 2:], t), self._inputs(t)
        if plant_kernel is not None:
            # the same arithmetic in one compiled loop (formation_model.kernels)
            return self._out(x, plant_kernel(self._rows(x), U, d, f.reshape(-1, 3 * n), *self._gains_b, n))
        dX, dY, dTH = unicycle_rhs(self._rows(x)[:, 2 * n:3 * n], U[:, 0], U[:, 1], d[:, 0], d[:, 1])
        dxi1, dxi2 = self._diff(t, x)
        return self._out(x, np.concatenate((dX, dY, dTH, dxi1, dxi2), axis=1))

    def plant_step(self, t, h, x, p, modes, u):
        """One RK4 step of :meth:`plant` over ``[t, t + h]`` with ``u`` held,
        in one compiled call (:data:`formation_model.kernels.rk4_kernel`).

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
        if self.batched and len(x) != self.B:
            return self.active(p).plant_step(t, h, x, p, modes, u)
        n = self.n
        U = u.reshape(-1, 4, n)
        held, dist = U[:, 2:], self._disturbances.value
        d0, dm, d1 = dist(held, t), dist(held, t + h / 2), dist(held, t + h)
        f0, fm, f1 = self._inputs(t), self._inputs(t + h / 2), self._inputs(t + h)
        return self._out(x, rk4_kernel(self._rows(x), U, d0, dm, d1, f0.reshape(-1, 3 * n),
                                       fm.reshape(-1, 3 * n), f1.reshape(-1, 3 * n), *self._gains_b, n, h))
