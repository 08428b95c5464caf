"""The closed loop: state layout and the vectorized callbacks of the system.

One :class:`FormationModel` is built from a *run record*, the flat JSON-able
dict that :meth:`formation_model.scenario.Scenario.record` returns and that
every trace stores as ``trace.params``: the paper parameters plus
``variants``, ``seed``, ``duration``, ``leader``, ``robots``, ``obstacles``
and ``solver``. The model therefore holds nothing a trace does not record.

State vector (``n`` followers, ``9 n`` entries)::

    x[0:n]      x_i          x[n:2n]   y_i          x[2n:3n]  theta_i
    x[3n:6n]    xi_1 of the differentiator, channels (x_L, y_L, theta_L) x followers
    x[6n:9n]    xi_2 of the differentiator, same layout

The leader is a closed-form function of time (:mod:`formation_model.leader`)
and has no slot. The callbacks follow the ``hybrid.System`` contract:

- ``control(t, x, p, modes, sigma) -> u``, ``u`` of shape ``(2, n)``
  (rows ``v_i``, ``omega_i``): U1, U2 and U3 evaluated with numpy over the
  followers and selected by mode masks (U3 only for the followers in
  ``avoidance``, since it needs neighbour queries);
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
laws, and the differentiator's derivative. The leader's pose and the
disturbances are functions of time alone, and are remembered per instant
for the plant. Memo hits return the very arrays computed before, so
results do not depend on the memos.

References
----------
Guerra et al. 2015, eq. (1)-(3), (7)-(19), section 3.1.
"""

import math

import numpy as np

from .avoidance import avoidance_control
from .differentiator import differentiator_rhs, leader_velocity_estimates
from .disturbance import Disturbance
from .following import following_control
from .geometry import Neighbours, leader_relative, wrap
from .leader import LeaderPath
from .rendezvous import rendezvous_control
from .robots import unicycle_rhs

__all__ = ["FormationModel", "FOLLOWING", "RENDEZVOUS", "AVOIDANCE", "LOCATIONS"]

#: Location names in automaton order; index ``p_i - 1`` of eq. 7.
LOCATIONS = ("following", "rendezvous", "avoidance")
FOLLOWING, RENDEZVOUS, AVOIDANCE = 0, 1, 2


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


class FormationModel:
    """The paper's closed loop for one run record.

    Parameters
    ----------
    p : dict
        Run record (see module docstring).

    Attributes
    ----------
    n : int
        Number of followers.
    leader : LeaderPath
    disturbance : Disturbance
    neighbours : Neighbours
    delta, Delta, lam, Lam, delta_tilde, r_exit : ndarray, shape (n,)
        Per-follower thresholds [m]; ``r_exit`` is ``lambda`` or ``Lambda``
        by the ``avoidance_exit`` variant.
    """

    def __init__(self, p):
        self.p = p
        robots = np.asarray(p["robots"], dtype=float).reshape(-1, 3)
        self.n = n = len(robots)
        self.robots = robots
        self.leader = LeaderPath.from_dict(p["leader"])
        self.obstacles = np.asarray(p["obstacles"], dtype=float).reshape(-1, 2)
        self.neighbours = Neighbours(self.obstacles, n + 1)
        self.disturbance = Disturbance(n, p["chi"], p["rand_amp"], p["rand_hold"], p["duration"], p["seed"])
        per = lambda key: np.asarray(p[key], dtype=float).reshape(n)  # noqa: E731
        self.delta, self.Delta, self.delta_tilde = per("delta"), per("Delta"), per("delta_tilde")
        self.lam, self.Lam = per("lambda"), per("Lambda")
        v = p["variants"]
        self.r_exit = self.Lam if v["avoidance_exit"] == "corrected" else self.lam
        self.meeting_band = float(p["meeting_band"])
        self.cos_kappa = math.cos(p["kappa"] * math.pi / 2.0)
        self.cos_k = math.cos(p["k"] * math.pi)
        self._u1 = dict(K_f=p["K_f"], rho_f=p["rho_f"], eta_bar=p["eta_bar"], d_min=p["d_min"],
                        d_max=p["d_max"], delta=self.delta, delta_tilde=self.delta_tilde,
                        variant=v["denominator"])
        self._u2 = dict(rho_rdv=p["rho_rdv"], K_rdv=p["K_rdv"], eta_bar=p["eta_bar"], d_min=p["d_min"],
                        d_max=p["d_max"], omega_max=p["omega_max"], variant=v["denominator"],
                        omega_variant=v["rendezvous_omega"], eta_v_variant=v["eta_v"])
        self._u3 = dict(v_max=p["v_max"], rho_2=p["rho_2"], d_min=p["d_min"], d_max=p["d_max"],
                        omega_max=p["omega_max"], variant=v["denominator"])
        self.alpha_gain, self.beta_gain = float(p["alpha"]), float(p["beta"])
        # eq. 14 and its correction have sign(eps_rdv), eq. 16 has not.
        self.rdv_sign = v["rendezvous_omega"] in ("eq14", "corrected")
        # Two points for what the surfaces read (see _Memo); one for the rest.
        self._bear = _Memo(self._bearing, size=2)
        self._geom = _Memo(self._geometry, size=2)
        self._clear = _Memo(self._clearance, size=2)
        self._avoid = _Memo(self._avoid_geometry, size=2)
        # The engine evaluates the control at one (t, x) with several side
        # vectors and the plant with several controls (Filippov combinations),
        # always with the same array: the parts that depend on the state only
        # are kept for that array.
        self._terms = _Memo(lambda t, x: {}, by_value=False)
        self._diff = _Memo(self._differentiator, by_value=False)
        self._inputs_at = [(None, None), (None, None)]

    # -- state layout --------------------------------------------------------------

    def initial_state(self):
        """Initial state: robots from the record, differentiators at rest.

        The differentiator starts at ``xi_1 = f(0)`` (the first measurement)
        and ``xi_2 = 0`` (no velocity known), so ``v_L_hat`` starts at 0.

        Returns
        -------
        ndarray, shape (9 n,)
        """
        n = self.n
        x_L, y_L, th_L, _, _ = self.leader.state(0.0)
        xi1 = np.repeat([[x_L], [y_L], [th_L]], n, axis=1)
        return np.concatenate((self.robots[:, 0], self.robots[:, 1], self.robots[:, 2],
                               xi1.ravel(), np.zeros(3 * n)))

    def positions(self, t, x):
        """Robot positions ``(N, 2)`` with the leader in row 0 [m]."""
        n = self.n
        x_L, y_L = self.leader.state(t)[:2]
        P = np.empty((n + 1, 2))
        P[0] = x_L, y_L
        P[1:, 0] = x[:n]
        P[1:, 1] = x[n:2 * n]
        return P

    # -- time-only inputs ----------------------------------------------------------------

    def _inputs(self, t):
        """Disturbances and the leader's pose as the differentiator measures it.

        Remembered for the last two instants: RK4 evaluates the plant twice
        at the mid-point of a sample, and its last stage falls on the next
        sample's first (``t + (t_next - t) == t_next`` exactly).

        Returns
        -------
        d : ndarray, shape (2, n)
            ``d_{1,i}(t)``, ``d_{2,i}(t)`` (eq. 1).
        f : ndarray, shape (3 n,)
            ``(x_L, y_L, theta_L)`` [m, m, rad], each repeated for the ``n``
            followers: the layout of ``xi_1`` in the state.
        """
        c = self._inputs_at
        if c[0][0] == t:
            return c[0][1]
        if c[1][0] == t:
            return c[1][1]
        x_L, y_L, th_L, _, _ = self.leader.state(t)
        value = (self.disturbance(t), np.repeat((x_L, y_L, th_L), self.n))
        c[1] = c[0]
        c[0] = (t, value)
        return value

    # -- geometry (cached per point) -------------------------------------------------

    def _bearing(self, t, x):
        """``z_1i`` [m], the bearing ``alpha_i`` [rad] and ``theta_L`` [rad]."""
        n = self.n
        x_L, y_L, th_L, _, _ = self.leader.state(t)
        z1, alpha = leader_relative(x[:n], x[n:2 * n], x_L, y_L)
        return z1, alpha, th_L

    def _geometry(self, t, x):
        n = self.n
        z1, alpha, th_L = self._bear(t, x)
        TH = x[2 * n:3 * n]
        v_hat, omega_hat = leader_velocity_estimates(x[6 * n:].reshape(3, n))
        rel = alpha - th_L
        return {"z1": z1, "eps_f": wrap(th_L - TH), "eps_rdv": wrap(TH - alpha),
                "C_alpha": np.cos(rel), "S_alpha": np.sin(rel), "v_hat": v_hat, "omega_hat": omega_hat}

    def _clearance(self, t, x):
        """Clearance of every follower [m], the positions and (dense case) the
        squared distances it was computed from, which the meeting points reuse."""
        P = self.positions(t, x)
        sq = self.neighbours.sq_distances(P) if self.neighbours.dense else None
        return self.neighbours.clearance(P, sq), P, sq

    def _avoid_geometry(self, t, x):
        """``gamma_i`` and ``d_ci`` (section 3.4) where somebody takes part.

        Followers with nobody within ``r_exit`` cannot be in ``avoidance``
        (they would have left it), so they get placeholders ``gamma = 0``,
        ``d_c = inf`` instead of a neighbour query.
        """
        n = self.n
        gamma = np.zeros(n)
        d_c = np.full(n, np.inf)
        clear, P, sq = self._clear(t, x)
        idx = np.flatnonzero(clear <= self.r_exit)
        if idx.size:
            c, _ = self.neighbours.meeting_points(P, idx, self.r_exit[idx], self.meeting_band, sq)
            rel = c - P[idx + 1]
            d_c[idx] = np.hypot(rel[:, 0], rel[:, 1])
            gamma_bar = np.arctan2(rel[:, 1], rel[:, 0])
            gamma[idx] = wrap(x[2 * n + idx] - (gamma_bar + np.pi))
        return gamma, d_c

    # -- atoms of the guards (section 3 sets) ----------------------------------------

    def z1(self, t, x, p):
        """``z_1i`` of eq. 2 [m], shape (n,): ``q_i in X_delta`` iff ``z1 <= delta_i``."""
        return self._bear(t, x)[0]

    def clearance(self, t, x, p):
        """Distance to the nearest other robot or obstacle [m], shape (n,):
        ``q in X_lambda_i`` iff ``clearance <= lambda_i``."""
        return self._clear(t, x)[0]

    # -- discontinuity surfaces --------------------------------------------------------
    # Surfaces are evaluated far more often than anything else (Filippov
    # side rates and equivalent values probe them at perturbed states), so
    # each one computes only what it needs, from the unwrapped angles (sin
    # and cos do not depend on the wrapping).

    def s_eps_f(self, t, x, p):
        """``sin(eps_f)``: surface of ``sign(eps_f)`` in eq. 10."""
        n = self.n
        return np.sin(self.leader.state(t)[2] - x[2 * n:3 * n])

    def s_C_alpha(self, t, x, p):
        """``C_alpha``: surface of ``sign(C_alpha)`` in eq. 12."""
        return self._geom(t, x)["C_alpha"]

    def s_eps_rdv(self, t, x, p):
        """``sin(eps_rdv)``: surface of ``sign(eps_rdv)`` in eq. 14 and its correction."""
        n = self.n
        return np.sin(x[2 * n:3 * n] - self._bear(t, x)[1])

    def s_gate_rdv(self, t, x, p):
        """``cos(eps_rdv) - cos(kappa pi/2)``: the gate of eq. 13."""
        n = self.n
        return np.cos(x[2 * n:3 * n] - self._bear(t, x)[1]) - self.cos_kappa

    def s_gamma(self, t, x, p):
        """``sin(gamma_i)``: surface of ``sign(gamma_i)`` in eq. 19."""
        return np.sin(self._avoid(t, x)[0])

    def s_gate_ca(self, t, x, p):
        """``cos(gamma_i) - cos(k pi)``: the gate of eq. 19."""
        return np.cos(self._avoid(t, x)[0]) - self.cos_k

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
        x : ndarray, shape (9 n,)
        p : dict
            Run record (the model already holds what it needs).
        modes : ndarray of int, shape (n,)
            Location indices (``p_i - 1``).
        sigma : ndarray, shape (n, 2)
            Surface sides of each follower's location: following
            ``(eps_f, C_alpha)``, rendezvous ``(gate, eps_rdv)``, avoidance
            ``(gamma, gate)``.

        Returns
        -------
        ndarray, shape (2, n)
            ``v_i`` [m/s] and ``omega_i`` [rad/s].
        """
        g = self._geom(t, x)
        terms = self._terms(t, x)
        s0, s1 = sigma[:, 0], sigma[:, 1]
        n_foll, n_rdv, n_avoid = np.bincount(modes, minlength=3).tolist()
        u = np.empty((2, self.n))
        if n_foll:
            v1, w1 = following_control(g["eps_f"], s0, s1, g["z1"], g["v_hat"], g["omega_hat"],
                                       state_terms=terms, **self._u1)
        if n_rdv:
            v2, w2 = rendezvous_control(g["eps_rdv"], s1, s0, g["z1"], g["C_alpha"], g["S_alpha"],
                                        g["v_hat"], state_terms=terms, **self._u2)
        if n_foll and n_rdv:
            foll = modes == FOLLOWING
            u[0] = np.where(foll, v1, v2)
            u[1] = np.where(foll, w1, w2)
        elif n_foll:
            u[0], u[1] = v1, w1
        elif n_rdv:
            u[0], u[1] = v2, w2
        if n_avoid:
            avoid = np.flatnonzero(modes == AVOIDANCE)
            _, d_c = self._avoid(t, x)
            v3, w3 = avoidance_control(s0[avoid], s1[avoid], d_c[avoid], **self._u3)
            u[0, avoid] = v3
            u[1, avoid] = w3
        return u

    def _differentiator(self, t, x):
        """``xi_1'`` and ``xi_2'`` of section 3.1, each of shape (3 n,) in the state layout."""
        n = self.n
        return differentiator_rhs(x[3 * n:6 * n], x[6 * n:], self._inputs(t)[1], self.alpha_gain,
                                  self.beta_gain)

    def plant(self, t, x, p, modes, u):
        """Eq. 1 with disturbances and the differentiator of section 3.1.

        Parameters
        ----------
        t : float
        x : ndarray, shape (9 n,)
        p : dict
        modes : ndarray of int, shape (n,)
        u : ndarray, shape (2, n)
            Held control (sampled) or the control at ``(t, x)`` (continuous).

        Returns
        -------
        ndarray, shape (9 n,)
        """
        n = self.n
        d = self._inputs(t)[0]
        dX, dY, dTH = unicycle_rhs(x[2 * n:3 * n], u[0], u[1], d[0], d[1])
        dxi1, dxi2 = self._diff(t, x)
        return np.concatenate((dX, dY, dTH, dxi1, dxi2))
