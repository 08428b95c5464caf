"""Optional compiled kernels (numba) of the plant, the control laws, the surfaces and the geometry, measured to pay.

The plant (eq. 1 with the disturbances, and the differentiator of section
3.1) is evaluated four times per sample by RK4. In numpy it is some twenty
array operations on a few elements per run, and for a single run their
per-call overhead, not the arithmetic, sets the cost
(benchmarks/bench_batch.py). This kernel does the same arithmetic in one
compiled loop:

- the same operations in the same order as
  :func:`formation_model.robots.unicycle_rhs` and
  :func:`formation_model.differentiator.differentiator_rhs` (no fused
  multiply-add: numba does not contract without ``fastmath``), the same
  ``sign`` (0 at ``+-0``, NaN at NaN) and the same libm ``sin``, ``cos``
  and correctly rounded ``sqrt``, so its results are the numpy path's bit
  for bit (tests/formation_model/test_kernels.py checks it);
- numba is optional: without it, or with ``FORMATION_NUMBA=0`` in the
  environment, :data:`plant_kernel` is ``None`` and the model uses the numpy
  functions.

:data:`rk4_kernel` is a whole RK4 step of that plant over one sample (the
four stages and their sum, for ``hybrid.System(plant_step=...)``),
:data:`laws_kernel` the three laws U1-U3 with their geometry, and
:data:`surfaces_kernel` every follower's surfaces at once: for a single run
the numpy forms of these cost a few microseconds per call each, some sixty
calls per sample, against a plain per-robot loop (issue 9); in continuous
time the control is evaluated at every RHS call. :data:`positions_kernel`,
:data:`bearing_kernel` and the meeting-point kernels cut the geometry's
small calls the same way.

The dense distance block of the neighbour queries (section 3, sets
``X_lambda``) is the other per-sample cost that pays to compile: for a batch
of 1000 runs its numpy form builds a ``(B, n, N + n_o, 2)`` temporary at every
sample. :data:`distance_kernel` does the same subtractions, products and sums
(exact, whatever the compiler) and the minimum.

References
----------
Guerra et al. 2015, eq. (1)-(3), (10)-(19), sections 3.1 and 3.4.
"""

import math
import os

import numpy as np

#: Largest finite double: what np.nan_to_num puts for +inf.
_FLOAT_MAX = float(np.finfo(float).max)

__all__ = ["plant_kernel", "rk4_kernel", "laws_kernel", "meeting_weights_kernel", "meeting_finish_kernel",
           "distance_kernel", "positions_kernel", "bearing_kernel", "surfaces_kernel", "ENABLED", "LAW_PARAMS",
           "LAW_CODES", "FOLLOWING", "RENDEZVOUS", "AVOIDANCE"]

try:  # pragma: no cover - depends on the installation
    if os.environ.get("FORMATION_NUMBA", "1") == "0":
        raise ImportError("disabled by FORMATION_NUMBA=0")
    from numba import njit
except ImportError:
    njit = None


def _plant(X, U, d, f, alpha, beta, n):
    """``dx/dt`` of every run: eq. 1, then ``xi_1'``, ``xi_2'`` of section 3.1.

    Parameters
    ----------
    X : ndarray, shape (B, 9 n)
        States (layout of :mod:`formation_model.model`).
    U : ndarray, shape (B, 2, n)
        ``v_i``, ``omega_i`` [m/s, rad/s].
    d : ndarray, shape (B, 2, n)
        ``d_{1,i}``, ``d_{2,i}`` [-].
    f : ndarray, shape (1, 3 n) or (B, 3 n)
        Measured ``(x_L, y_L, theta_L)`` repeated per follower.
    alpha, beta : ndarray, shape (B,)
        Differentiator gains of each run.
    n : int
        Followers per run.

    Returns
    -------
    ndarray, shape (B, 9 n)
    """
    B = X.shape[0]
    out = np.empty((B, 9 * n))
    shared_f = f.shape[0] == 1
    for b in range(B):
        for i in range(n):
            speed = (1.0 + d[b, 0, i]) * U[b, 0, i]
            th = X[b, 2 * n + i]
            out[b, i] = math.cos(th) * speed
            out[b, n + i] = math.sin(th) * speed
            out[b, 2 * n + i] = (1.0 + d[b, 1, i]) * U[b, 1, i]
        fb = 0 if shared_f else b
        for k in range(3 * n):
            e = X[b, 3 * n + k] - f[fb, k]
            s = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else (0.0 if e == 0.0 else e))
            sqrt_a = math.sqrt(abs(e))
            out[b, 3 * n + k] = -alpha[b] * s * sqrt_a * math.sqrt(sqrt_a) + X[b, 6 * n + k]
            out[b, 6 * n + k] = -beta[b] * s * sqrt_a
    return out


def _rk4(X, U, d0, dm, d1, f0, fm, f1, alpha, beta, n, h):
    """One classical RK4 step of :func:`_plant` over ``[t, t + h]`` with ``U`` held.

    The stages and their combination are the engine's
    (:func:`hybrid.rk4_step`): ``k2`` at ``X + (h/2) k1``, ``k3`` at
    ``X + (h/2) k2``, ``k4`` at ``X + h k3``, then ``X + (h/6)(((k1 + 2 k2)
    + 2 k3) + k4)``, elementwise in that order, so the step is the engine's
    four plant calls bit for bit in one call.

    Parameters
    ----------
    X, U, alpha, beta, n
        As :func:`_plant`.
    d0, dm, d1 : ndarray, shape (B, 2, n)
        Disturbances at ``t``, ``t + h/2`` and ``t + h``.
    f0, fm, f1 : ndarray, shape (1, 3 n) or (B, 3 n)
        Measured leader pose at the same instants.
    h : float
        Step [s].

    Returns
    -------
    ndarray, shape (B, 9 n)
        The state at ``t + h``.
    """
    half = h / 2
    k1 = _plant_compiled(X, U, d0, f0, alpha, beta, n)
    k2 = _plant_compiled(X + half * k1, U, dm, fm, alpha, beta, n)
    k3 = _plant_compiled(X + half * k2, U, dm, fm, alpha, beta, n)
    k4 = _plant_compiled(X + h * k3, U, d1, f1, alpha, beta, n)
    return X + h / 6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


#: Columns of the ``prm`` array of :func:`_laws` (per run).
LAW_PARAMS = ("K_f", "rho_f", "eta_bar", "d_min", "d_max", "rho_rdv", "K_rdv", "omega_max", "v_max", "rho_2")
#: Columns of the ``codes`` array of :func:`_laws` and the readings they encode
#: (formation_model.variants): index in each tuple.
LAW_CODES = (("denominator", ("literal", "corrected")),
             ("rendezvous_omega", ("eq14", "corrected", "eq16")),
             ("eta_v", ("zero", "bound")))
# the codes the kernels test, named from LAW_CODES
_LITERAL = LAW_CODES[0][1].index("literal")
_EQ14, _CORRECTED = LAW_CODES[1][1].index("eq14"), LAW_CODES[1][1].index("corrected")
_ETA_BOUND = LAW_CODES[2][1].index("bound")
#: Location indices in the order of formation_model.model.LOCATIONS, which
#: imports them from here (this module cannot import the model, which imports it).
FOLLOWING, RENDEZVOUS, AVOIDANCE = 0, 1, 2


def _maximum(a, b):
    # np.maximum: NaN propagates from either operand
    return a if (a >= b or a != a) else b


def _minimum(a, b):
    # np.minimum: NaN propagates from either operand
    return a if (a <= b or a != a) else b


def _wrap(a):
    # formation_model.geometry.wrap, on one angle
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _leader_relative(x_L, y_L, xi, yi):
    # formation_model.geometry.leader_relative, for one follower: z_1i, alpha_i
    dx, dy = x_L - xi, y_L - yi
    return math.hypot(dx, dy), math.atan2(dy, dx)


def _laws(X, pose, modes, sigma, prm, codes, delta, delta_tilde, d_c, n):
    """U1 (eq. 10-12), U2 (eq. 13-14, 16 or the correction) and U3 (eq. 19)
    of every follower by its mode, one run and follower at a time.

    The operations, in the order and with the operands of the numpy path:
    the geometry of :meth:`formation_model.model.FormationModel._geometry`
    (:func:`formation_model.geometry.leader_relative`, ``wrap``,
    :func:`formation_model.differentiator.leader_velocity_estimates`), then
    :func:`formation_model.following.following_control` and
    :func:`formation_model.rendezvous.rendezvous_control` (with
    :func:`~formation_model.rendezvous.rendezvous_omega_corrected`) and
    :func:`formation_model.avoidance.avoidance_control`, each variant as its
    reading in :mod:`formation_model.variants`. ``np.maximum``,
    ``np.minimum``, ``np.clip`` and ``np.nan_to_num`` are written out with
    numpy's NaN rules; tests/formation_model/test_kernels.py holds the two
    paths equal bit for bit.

    Parameters
    ----------
    X : ndarray, shape (B, 9 n)
        States.
    pose : ndarray, shape (B, 3)
        Leader pose ``x_L, y_L, theta_L`` of each run [m, m, rad].
    modes : ndarray of int, shape (B, n)
        0 following, 1 rendezvous, 2 avoidance.
    sigma : ndarray, shape (B, n, 2)
        Sides: following ``(eps_f, C_alpha)``, rendezvous ``(gate, eps_rdv)``,
        avoidance ``(gamma, gate)``.
    prm : ndarray, shape (B, len(LAW_PARAMS))
    codes : ndarray of int, shape (B, len(LAW_CODES))
    delta, delta_tilde : ndarray, shape (B, n)
        ``zeta`` thresholds [m].
    d_c : ndarray, shape (B, n)
        Distance to the meeting point [m] (read for followers in avoidance).
    n : int

    Returns
    -------
    ndarray, shape (B, 2, n)
        ``v_i`` [m/s], ``omega_i`` [rad/s].
    """
    B = X.shape[0]
    u = np.zeros((B, 2, n))
    for b in range(B):
        K_f, rho_f, eta_bar, d_min, d_max = prm[b, 0], prm[b, 1], prm[b, 2], prm[b, 3], prm[b, 4]
        rho_rdv, K_rdv, omega_max, v_max, rho_2 = prm[b, 5], prm[b, 6], prm[b, 7], prm[b, 8], prm[b, 9]
        literal = codes[b, 0] == _LITERAL
        den = 1.0 - d_min if literal else 1.0 + d_min
        spread = d_max - d_min
        x_L, y_L, th_L = pose[b, 0], pose[b, 1], pose[b, 2]
        for i in range(n):
            m = modes[b, i]
            if m == AVOIDANCE:
                s_gamma, s_gate = sigma[b, i, 0], sigma[b, i, 1]
                gain = _minimum((v_max * (1.0 + d_max) / d_c[b, i] + rho_2) / den, omega_max)
                u[b, 0, i] = (0.5 * v_max) * (1.0 + s_gate)
                u[b, 1, i] = -gain * s_gamma
                continue
            th = X[b, 2 * n + i]
            z1, alpha = _leader_relative(x_L, y_L, X[b, i], X[b, n + i])
            v_hat, omega_hat = math.hypot(X[b, 6 * n + i], X[b, 7 * n + i]), X[b, 8 * n + i]
            if m == FOLLOWING:
                s_eps, s_C = sigma[b, i, 0], sigma[b, i, 1]
                eps_f = _wrap(th_L - th)
                if literal:
                    rho0 = abs(omega_hat) ** (spread / (1.0 - d_min)) + eta_bar
                else:
                    rho0 = abs(omega_hat) * (spread / (1.0 + d_min)) + eta_bar
                gain = K_f * abs(eps_f) + rho_f + rho0
                ramp = _minimum(_maximum((z1 - delta[b, i]) / (delta_tilde[b, i] - delta[b, i]), 0.0), 1.0)
                speed = (eta_bar + d_max * v_hat) / den
                u[b, 1, i] = (omega_hat + gain * s_eps) / den
                u[b, 0, i] = ramp * s_C * speed + v_hat if abs(s_eps) < 1.0 else 0.0
                continue
            s_gate, s_eps = sigma[b, i, 0], sigma[b, i, 1]
            eps = _wrap(th - alpha)
            rel = alpha - th_L
            C, S = math.cos(rel), math.sin(rel)
            lead = C * v_hat
            if codes[b, 2] == _ETA_BOUND:
                lead = lead + abs(C) * eta_bar
            v_open = math.cos(eps) * (lead + rho_rdv) / den
            head = S * v_hat + abs(S) * eta_bar
            sin_gain = math.sin(eps) * (1.0 + d_max)
            v = (0.5 * (1.0 + s_gate)) * v_open
            comp = -(head + sin_gain * v) / z1
            reading = codes[b, 1]
            if reading == _EQ14:
                w = comp - rho_rdv * s_eps - (K_rdv + spread * abs(v) / z1) * eps
            elif reading == _CORRECTED:
                abs_S = abs(S)
                robust = (abs_S * eta_bar + abs_S * v_hat * spread / (1.0 + d_min)) / z1 + rho_rdv
                w = -(S * v_hat / z1 + s_eps * robust + (1.0 + d_max) * v * math.sin(eps) / z1
                      + K_rdv * eps) / (1.0 + d_min)
            else:  # eq. 16
                # IEEE division (error_model="numpy"): +-inf where v = 0, NaN at 0/0
                q = z1 * eps / (spread * abs(v))
                if q != q:
                    q = 0.0
                elif q == math.inf:
                    q = _FLOAT_MAX
                elif q == -math.inf:
                    q = -_FLOAT_MAX
                w = _minimum(_maximum(comp - K_rdv * eps - q, -omega_max), omega_max)
            u[b, 0, i], u[b, 1, i] = v, w
    return u


def _meeting_weights(sq, clear, radius, band):
    """Participants and their weights of section 3.4 for one run: the
    followers with ``clear <= radius`` and, per participant, the weight of
    every robot and obstacle (:func:`formation_model.geometry.participation_weights`
    of ``sqrt(sq)``, numpy's NaN rules).

    Parameters
    ----------
    sq : ndarray, shape (n, N + n_o)
        Squared distances of the dense block [m^2].
    clear, radius : ndarray, shape (n,)
        Clearance and participation radius of each follower [m].
    band : float
        ``meeting_band`` [m]; 0 gives 0/1 weights.

    Returns
    -------
    idx : ndarray of int, shape (k,)
        The participants.
    w : ndarray, shape (k, N + n_o)
    """
    n, width = sq.shape
    k = 0
    for i in range(n):
        if clear[i] <= radius[i]:
            k += 1
    idx = np.empty(k, dtype=np.int64)
    w = np.empty((k, width))
    a = 0
    for i in range(n):
        if not clear[i] <= radius[i]:
            continue
        idx[a] = i
        r = radius[i]
        for j in range(width):
            d = math.sqrt(sq[i, j])
            if band > 0:
                w[a, j] = _minimum(_maximum((r - d) / band, 0.0), 1.0)
            else:
                w[a, j] = 1.0 if d <= r else 0.0
        a += 1
    return idx, w


def _meeting_finish(num, M, P0, idx, theta, gamma, d_c):
    """``d_ci`` and ``gamma_i`` of the participants from the weighted sums of
    their meeting points (``c = num / M``), in place: the arithmetic of
    :func:`formation_model.model.avoidance_geometry`.

    Parameters
    ----------
    num : ndarray, shape (k, 2)
        Weighted sums of the positions [m].
    M : ndarray, shape (k,)
        Sums of the weights.
    P0 : ndarray, shape (N, 2)
        Positions, leader first [m].
    idx : ndarray of int, shape (k,)
    theta : ndarray, shape (n,)
        Headings [rad].
    gamma, d_c : ndarray, shape (n,)
        Written at ``idx`` [rad, m].
    """
    for a in range(idx.shape[0]):
        i = idx[a]
        rx = num[a, 0] / M[a] - P0[i + 1, 0]
        ry = num[a, 1] / M[a] - P0[i + 1, 1]
        d_c[i] = math.hypot(rx, ry)
        gamma[i] = _wrap(theta[i] - (math.atan2(ry, rx) + math.pi))


def _positions(X, pose, n):
    """Robot positions of every run, leader first: ``(B, n + 1, 2)`` [m]
    (:meth:`formation_model.model.FormationModel.positions`, copies only).

    Parameters
    ----------
    X : ndarray, shape (B, 9 n)
    pose : ndarray, shape (B, 3)
        Leader pose of each run.
    n : int
    """
    B = X.shape[0]
    P = np.empty((B, n + 1, 2))
    for b in range(B):
        P[b, 0, 0], P[b, 0, 1] = pose[b, 0], pose[b, 1]
        for i in range(n):
            P[b, i + 1, 0], P[b, i + 1, 1] = X[b, i], X[b, n + i]
    return P


def _bearing(X, pose, n):
    """``z_1i`` (eq. 2) and the bearing ``alpha_i`` of the leader, each
    ``(B, n)``: :func:`formation_model.geometry.leader_relative`
    (``hypot`` and ``atan2`` of ``leader - follower``) [m, rad]."""
    B = X.shape[0]
    z1 = np.empty((B, n))
    alpha = np.empty((B, n))
    for b in range(B):
        for i in range(n):
            z1[b, i], alpha[b, i] = _leader_relative(pose[b, 0], pose[b, 1], X[b, i], X[b, n + i])
    return z1, alpha


def _surfaces(X, pose, modes, gamma, gates, n):
    """The discontinuity surfaces of every follower's current location,
    ``(B, n, 2)``: following ``(sin(eps_f), C_alpha)``, rendezvous
    ``(cos(eps_rdv) - cos(kappa pi/2), sin(eps_rdv))``, avoidance
    ``(sin(gamma), cos(gamma) - cos(k pi))``; the arithmetic of the model's
    surface functions (``FormationModel.s_eps_f`` ... ``s_gate_ca``) on the
    unwrapped angles, with the bearing of :func:`_bearing`.

    Parameters
    ----------
    X : ndarray, shape (B, 9 n)
    pose : ndarray, shape (B, 3)
    modes : ndarray of int, shape (B, n)
    gamma : ndarray, shape (B, n)
        ``gamma_i`` (read for followers in avoidance) [rad].
    gates : ndarray, shape (B, 2)
        ``cos(kappa pi/2)`` and ``cos(k pi)`` of each run.
    n : int
    """
    B = X.shape[0]
    out = np.empty((B, n, 2))
    for b in range(B):
        x_L, y_L, th_L = pose[b, 0], pose[b, 1], pose[b, 2]
        for i in range(n):
            m = modes[b, i]
            if m == AVOIDANCE:
                out[b, i, 0] = math.sin(gamma[b, i])
                out[b, i, 1] = math.cos(gamma[b, i]) - gates[b, 1]
                continue
            th = X[b, 2 * n + i]
            alpha = math.atan2(y_L - X[b, n + i], x_L - X[b, i])
            if m == FOLLOWING:
                out[b, i, 0] = math.sin(th_L - th)
                out[b, i, 1] = math.cos(alpha - th_L)
            else:
                out[b, i, 0] = math.cos(th - alpha) - gates[b, 0]
                out[b, i, 1] = math.sin(th - alpha)
    return out


def _distances(P, obstacles):
    """Squared distances and clearance of every follower, within each run.

    The arithmetic of :meth:`formation_model.geometry.Neighbours.sq_distances`
    (``dx*dx + dy*dy`` with ``dx`` the follower's coordinate minus the
    other's) and of the dense :meth:`~formation_model.geometry.Neighbours.clearance`
    (the smallest over the other robots and the obstacles, NaN
    propagating as in ``np.minimum``, then its square root).

    Parameters
    ----------
    P : ndarray, shape (B, N, 2)
        Robot positions, row 0 the leader [m].
    obstacles : ndarray, shape (1, n_o, 2) or (B, n_o, 2)
        [m]

    Returns
    -------
    sq : ndarray, shape (B, N - 1, N + n_o)
        [m^2]
    clear : ndarray, shape (B, N - 1)
        [m]
    """
    B, N = P.shape[0], P.shape[1]
    n_o = obstacles.shape[1]
    shared = obstacles.shape[0] == 1
    sq = np.empty((B, N - 1, N + n_o))
    clear = np.empty((B, N - 1))
    for b in range(B):
        ob = 0 if shared else b
        for i in range(N - 1):
            xi, yi = P[b, i + 1, 0], P[b, i + 1, 1]
            best = np.inf
            for j in range(N + n_o):
                if j < N:
                    dx, dy = xi - P[b, j, 0], yi - P[b, j, 1]
                else:
                    dx, dy = xi - obstacles[ob, j - N, 0], yi - obstacles[ob, j - N, 1]
                v = dx * dx + dy * dy
                sq[b, i, j] = v
                if j != i + 1 and best == best and (v < best or v != v):
                    best = v
            clear[b, i] = math.sqrt(best)
    return sq, clear


def _compiled(fn, **options):
    """``fn`` compiled on first use and cached on disk by numba (later
    processes load it), or None without numba (the model's numpy path)."""
    return None if njit is None else njit(cache=True, nogil=True, **options)(fn)


if njit is not None:
    # the scalar helpers, compiled into the kernels that call them
    _maximum, _minimum, _wrap, _leader_relative = (njit(f) for f in (_maximum, _minimum, _wrap, _leader_relative))
#: The compiled kernels, or None (numpy path). ``error_model="numpy"``: IEEE
#: division (inf, NaN) where numpy's laws divide by zero.
plant_kernel = _compiled(_plant)
# the name _rk4 calls: the compiled plant when compiling, the Python one otherwise
_plant_compiled = plant_kernel if plant_kernel is not None else _plant
rk4_kernel = _compiled(_rk4)
laws_kernel = _compiled(_laws, error_model="numpy")
meeting_weights_kernel = _compiled(_meeting_weights, error_model="numpy")
meeting_finish_kernel = _compiled(_meeting_finish, error_model="numpy")
distance_kernel = _compiled(_distances)
positions_kernel = _compiled(_positions)
bearing_kernel = _compiled(_bearing)
surfaces_kernel = _compiled(_surfaces)
#: Whether the model uses the kernel.
ENABLED = plant_kernel is not None
