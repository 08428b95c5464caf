"""Relative geometry of the formation: outputs, angles, neighbours.

Everything the supervisor and the controllers read from the positions:

- ``z_1i`` (eq. 2), the bearing ``alpha_i = atan2(y_L - y_i, x_L - x_i)``,
  ``C_alpha = cos(alpha_i - theta_L)``, ``S_alpha = sin(alpha_i - theta_L)``
  (sections 3.2 and 3.3), the orientation errors ``eps_f = theta_L - theta_i``
  (eq. 9) and ``eps_rdv = theta_i - alpha_i`` (section 3.3), wrapped to
  ``[-pi, pi)`` as the paper's ``eps_0 in [-pi, pi]`` assumes;
- the clearance ``min_j ||p_j - p_i||`` over the other robots (leader
  included) and the obstacles, which decides membership of ``X_lambda_i`` and
  ``X_Lambda_i`` (section 3): ``i in X_r`` iff clearance ``<= r``;
- the meeting point ``(x_c, y_c)`` of section 3.4: the mean position of
  robot ``i`` and of every robot and obstacle within a radius of it
  (obstacles count as robots at rest, Remark 4).

Below :data:`DENSE_LIMIT` robots a dense distance matrix is cheapest; above
it ``scipy.spatial.cKDTree`` keeps the cost close to linear in the number of
robots.

Each formula is written once: :func:`wrap` and :func:`leader_relative` for
floats and arrays alike (their ``_scalar`` twins are the same definitions
compiled for the kernels), :func:`participation_weight` and
:func:`meeting_bearing` for one follower, and the dense distance block
:func:`dense_block` as one loop, all compiled with numba when it is there
(:mod:`formation_model.scalar`); so are the loops over followers that call
them (:func:`fading_meetings`, and :func:`participants` and
:func:`meetings` around numpy's weighted sums, the dense path of
:func:`formation_model.model.avoidance_geometry`).

References
----------
Guerra et al. 2015, eq. (2), (3), (9), sections 3.2-3.4, Remark 4.
"""

import math

import numpy as np

from .scalar import compiled, maximum, minimum

__all__ = ["wrap", "leader_relative", "Neighbours", "participation_weight", "participation_weights",
           "meeting_bearing", "fading_meetings", "participants", "meetings", "pairwise_sum", "dense_block",
           "DENSE_LIMIT", "EXACT_BELOW"]

def _kdtree(points):
    """``scipy.spatial.cKDTree(points)``, scipy.spatial loaded on first use
    (most of the command line's start-up otherwise)."""
    from scipy.spatial import cKDTree

    return cKDTree(points)


#: Total weight of the other participants of a meeting point below which
#: ``gamma_i`` and ``d_ci`` are taken from ``sum_j w_j (p_j - p_i)``
#: (:func:`fading_meeting`) rather than from ``c - p_i``: as the last
#: participant fades out the point collapses onto the robot and ``c - p_i``
#: keeps only the rounding of ``c`` (its bearing is off by about
#: ``1e-16 |c| / (W d)`` rad, ~1e-9 at this weight for the paper's
#: distances), so the two forms agree to that level where they meet.
EXACT_BELOW = 1e-6
#: Number of robots up to which neighbour queries use a dense distance matrix:
#: below it the O(N^2) numpy block beats building a cKDTree at every call.
DENSE_LIMIT = 64


def wrap(a):
    """Wrap angles to ``[-pi, pi)`` [rad]: floats or arrays (numpy's ``%`` is Python's)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def leader_relative(xi, yi, x_L, y_L):
    """Follower-to-leader geometry, of floats or arrays alike.

    Parameters
    ----------
    xi, yi : float or ndarray, shape (n,)
        Follower positions [m].
    x_L, y_L : float or ndarray
        Leader position [m].

    Returns
    -------
    z1 : float or ndarray, shape (n,)
        Distance to the leader, eq. (2) [m].
    alpha : float or ndarray, shape (n,)
        Bearing of the leader seen from the follower [rad].
    """
    dx = x_L - xi
    dy = y_L - yi
    return np.hypot(dx, dy), np.arctan2(dy, dx)


#: :func:`wrap` and :func:`leader_relative` compiled for the kernels (the same definitions).
wrap_scalar, leader_relative_scalar = compiled(wrap), compiled(leader_relative)


@compiled
def participation_weight(d, radius, band):
    """Weight in the meeting point of section 3.4 of a robot or obstacle at
    distance ``d`` [m] (see :meth:`Neighbours.meeting_points`): ``clip((radius
    - d)/band, 0, 1)``, or ``d <= radius`` as 0/1 when ``band = 0``."""
    if band > 0:
        return minimum(maximum((radius - d) / band, 0.0), 1.0)
    return 1.0 if d <= radius else 0.0


@compiled
def meeting_bearing(cx, cy, xi, yi, theta):
    """``gamma_i`` [rad] and ``d_ci`` [m] of follower ``i`` at ``(xi, yi)``,
    heading ``theta``, for the meeting point ``(cx, cy)`` (section 3.4):
    ``gamma_i = theta_i - (atan2(y_c - y_i, x_c - x_i) + pi)`` wrapped."""
    rx, ry = cx - xi, cy - yi
    return wrap_scalar(theta - (np.arctan2(ry, rx) + math.pi)), np.hypot(rx, ry)


@compiled
def fading_meeting(P, O, i, theta, radius, band):
    """``gamma_i`` [rad] and ``d_ci`` [m] of follower ``i`` from the weighted
    offsets of the others, without cancellation, and their limit where no
    weight remains.

    ``r = sum_j w_j (p_j - p_i)`` over the other robots and obstacles of the
    run (:func:`participation_weight` of their distance), ``W = sum_j w_j``;
    then ``c - p_i = r / (1 + W)``, so ``gamma_i`` is :func:`meeting_bearing`'s
    for the direction of ``r`` and ``d_ci = |r| / (1 + W)``. Where ``W = 0``
    (the robot at or beyond the participation radius) the values are the
    limit of the meeting point as its last participant -- the nearest robot
    or obstacle -- fades out: the bearing of the nearest, and ``d_ci =
    w_0 / (1 + w_0) |p_nearest - p_i|`` with ``w_0`` the weight at the
    radius itself (0 for a positive ``band``: the point collapses onto the
    robot; 1 for ``band = 0``: the midpoint). That limit is the continuous
    extension of U3 beyond the exit guard that a continuous-time solver
    evaluates (docs/design.md §2, rule 7).

    Parameters
    ----------
    P : ndarray, shape (N, 2)
        Robot positions of the run, leader first [m].
    O : ndarray, shape (n_o, 2)
        Obstacle positions [m].
    i : int
        Follower (0-based among followers).
    theta : float
        Heading of follower ``i`` [rad].
    radius, band : float
        Participation radius and fading band [m].

    Returns
    -------
    gamma, d_c : float
    """
    N = P.shape[0]
    xi, yi = P[i + 1, 0], P[i + 1, 1]
    rx, ry, W = 0.0, 0.0, 0.0
    best, bx, by = math.inf, 0.0, 0.0
    for j in range(N + O.shape[0]):
        if j == i + 1:
            continue
        if j < N:
            dx, dy = P[j, 0] - xi, P[j, 1] - yi
        else:
            dx, dy = O[j - N, 0] - xi, O[j - N, 1] - yi
        d = math.hypot(dx, dy)
        w = participation_weight(d, radius, band)
        rx += w * dx
        ry += w * dy
        W += w
        if d < best:
            best, bx, by = d, dx, dy
    if W == 0.0:
        w0 = participation_weight(radius, radius, band)
        return wrap_scalar(theta - (math.atan2(by, bx) + math.pi)), w0 / (1.0 + w0) * best
    return wrap_scalar(theta - (math.atan2(ry, rx) + math.pi)), math.hypot(rx, ry) / (1.0 + W)


@compiled
def fading_meetings(P, O, b_idx, i_idx, theta, radius, band, gamma, d_c):
    """:func:`fading_meeting` for followers ``(b_idx[k], i_idx[k])`` of a
    batch, written into ``gamma`` and ``d_c`` in place.

    Parameters
    ----------
    P : ndarray, shape (B, N, 2)
        [m]
    O : ndarray, shape (1, n_o, 2) or (B, n_o, 2)
        Obstacles, shared or per run [m].
    b_idx, i_idx : ndarray of int, shape (k,)
    theta, radius : ndarray, shape (B, n)
        [rad], [m]
    band : ndarray, shape (B,)
        [m]
    gamma, d_c : ndarray, shape (B, n)
    """
    for k in range(b_idx.shape[0]):
        b, i = b_idx[k], i_idx[k]
        ob = 0 if O.shape[0] == 1 else b
        gamma[b, i], d_c[b, i] = fading_meeting(P[b], O[ob], i, theta[b, i], radius[b, i], band[b])


@compiled
def participants(sq, clear, radius, band):
    """The followers that take part in a meeting point (``clear <= radius``),
    in row-major order as ``np.nonzero``, and the :func:`participation_weight`
    of every robot and obstacle of their run (their own column included: the
    follower's own weight, at distance 0).

    Parameters
    ----------
    sq : ndarray, shape (B, n, N + n_o)
        :func:`dense_block`'s squared distances [m^2].
    clear, radius : ndarray, shape (B, n)
        Clearance and participation radius [m].
    band : ndarray, shape (B,)
        ``meeting_band`` of each run [m].

    Returns
    -------
    b_idx, i_idx : ndarray of int, shape (k,)
    w : ndarray, shape (k, N + n_o)
    """
    B, n = clear.shape
    k = 0
    for b in range(B):
        for i in range(n):
            if clear[b, i] <= radius[b, i]:
                k += 1
    b_idx = np.empty(k, dtype=np.int64)
    i_idx = np.empty(k, dtype=np.int64)
    w = np.empty((k, sq.shape[2]))
    a = 0
    for b in range(B):
        for i in range(n):
            if clear[b, i] <= radius[b, i]:
                b_idx[a], i_idx[a] = b, i
                for j in range(sq.shape[2]):
                    w[a, j] = participation_weight(math.sqrt(sq[b, i, j]), radius[b, i], band[b])
                a += 1
    return b_idx, i_idx, w


@compiled
def _pairwise_block(a, lo, n):
    """numpy's pairwise sum of ``a[lo:lo + n]`` for ``n <= 128`` (see :func:`pairwise_sum`)."""
    if n < 8:
        res = -0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@compiled
def pairwise_sum(a, lo, n):
    """The pairwise summation of ``a[lo:lo + n]`` (1-d floats) that numpy's ``sum`` does.

    ``0.0 + pairwise_sum(a, lo, n)`` is ``a[lo:lo + n].sum()`` bit for bit
    (numpy starts the output at 0 and adds the pairwise sum of the row). The
    pairwise sum: below 8 terms one after the other from ``-0.0``; up to
    128 in 8 interleaved partial sums combined as ``((r0 + r1) + (r2 + r3))
    + ((r4 + r5) + (r6 + r7))``, then the rest one by one; above, the sum of
    the first half (a multiple of 8 terms) plus that of the rest, each
    summed so. tests/formation_model/test_meeting_kernels.py holds it to
    numpy's ``sum(axis=1)`` for lengths 0 to 5000.
    """
    if n <= 128:
        return _pairwise_block(a, lo, n)
    # numpy's halving, on an explicit stack of halves (numba's disk cache
    # does not keep a recursive function): state 0 a half to sum, 1 its
    # first half summed (held in ``lefts``), 2 both halves summed
    los = np.empty(64, dtype=np.int64)
    ns = np.empty(64, dtype=np.int64)
    state = np.zeros(64, dtype=np.int64)
    lefts = np.empty(64)
    top = 0
    los[0], ns[0] = lo, n
    value = 0.0
    while top >= 0:
        m = ns[top]
        if state[top] == 0 and m <= 128:
            value = _pairwise_block(a, los[top], m)
            top -= 1
        elif state[top] == 2:
            value = lefts[top] + value
            top -= 1
        else:
            half = m // 2
            half -= half % 8
            if state[top] == 1:
                lefts[top] = value
            state[top] += 1
            first = state[top] == 1
            top += 1
            los[top] = los[top - 1] if first else los[top - 1] + half
            ns[top] = half if first else m - half
            state[top] = 0
    return value


@compiled
def meetings(P, O, b_idx, i_idx, w, num_r, num_o, theta, radius, band, extend):
    """``gamma_i`` and ``d_ci`` of every follower from its participants' weights.

    ``c = ((0 + num_r) + num_o) / ((0 + M_r) + M_o)`` with ``num_r``,
    ``num_o`` the weighted sums of the robots' and of the obstacles'
    positions (each on its own, by the caller: numpy's matmul, whose order
    of operations is part of the result) and ``M_r``, ``M_o`` the sums of
    their weights (:func:`pairwise_sum`, numpy's ``sum``), then
    :func:`meeting_bearing` for the participants ``(b_idx, i_idx)``;
    :func:`fading_meeting` for those whose other participants weigh less
    than :data:`EXACT_BELOW`, and (with ``extend``) for the followers that
    do not take part; ``gamma = 0``, ``d_c = inf`` for those otherwise.

    Parameters
    ----------
    P : ndarray, shape (B, N, 2)
        [m]
    O : ndarray, shape (1, n_o, 2) or (B, n_o, 2)
        Obstacles, shared or per run [m].
    b_idx, i_idx : ndarray of int, shape (k,)
        The participants (:func:`participants`).
    w : ndarray, shape (k, N + n_o)
        Their weights (:func:`participants`), the robots' then the obstacles'.
    num_r, num_o : ndarray, shape (k, 2)
        ``sum_j w_j p_j`` over the robots and over the obstacles [m].
    theta, radius : ndarray, shape (B, n)
        [rad], [m]
    band : ndarray, shape (B,)
        [m]
    extend : bool
        The continuous extension beyond ``radius`` (see
        :func:`formation_model.model.avoidance_geometry`).

    Returns
    -------
    gamma, d_c : ndarray, shape (B, n)
        [rad], [m]
    """
    B, n = theta.shape
    N, n_o = P.shape[1], O.shape[1]
    gamma = np.zeros((B, n))
    d_c = np.full((B, n), np.inf)
    shared = O.shape[0] == 1
    if extend:
        taking_part = np.zeros((B, n), dtype=np.bool_)
        for a in range(b_idx.shape[0]):
            taking_part[b_idx[a], i_idx[a]] = True
        for b in range(B):
            for i in range(n):
                if not taking_part[b, i]:
                    gamma[b, i], d_c[b, i] = fading_meeting(P[b], O[0 if shared else b], i, theta[b, i],
                                                            radius[b, i], band[b])
    for a in range(b_idx.shape[0]):
        b, i = b_idx[a], i_idx[a]
        # M = 1 + W, the follower's own weight among the robots': as numpy,
        # zeros plus the robots' sum, plus the obstacles' sum
        M = 0.0 + (0.0 + pairwise_sum(w[a], 0, N))
        if n_o:
            M = M + (0.0 + pairwise_sum(w[a], N, n_o))
        if M - 1.0 < EXACT_BELOW:
            gamma[b, i], d_c[b, i] = fading_meeting(P[b], O[0 if shared else b], i, theta[b, i], radius[b, i],
                                                    band[b])
        else:
            cx = ((0.0 + num_r[a, 0]) + num_o[a, 0]) / M
            cy = ((0.0 + num_r[a, 1]) + num_o[a, 1]) / M
            gamma[b, i], d_c[b, i] = meeting_bearing(cx, cy, P[b, i + 1, 0], P[b, i + 1, 1], theta[b, i])
    return gamma, d_c


@compiled
def _weights(d, radius, band, out):
    for k in range(d.shape[0]):
        out[k] = participation_weight(d[k], radius[k], band[k])


@compiled
def dense_block(P, obstacles):
    """Squared distances and clearance of every follower, within each run.

    ``dx*dx + dy*dy`` with ``dx`` the follower's coordinate minus the
    other's, for every robot (leader first) and then every obstacle; the
    clearance is the smallest over the others (the follower's own column
    excluded), NaN propagating as in ``np.minimum``, then its square root.

    Parameters
    ----------
    P : ndarray, shape (B, N, 2)
        Robot positions, row 0 the leader [m].
    obstacles : ndarray, shape (1, n_o, 2) or (B, n_o, 2)
        [m]

    Returns
    -------
    sq : ndarray, shape (B, N - 1, N + n_o)
        [m^2]; the follower's own column (``i + 1``) is 0.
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


class Neighbours:
    """Neighbour queries among robots and static obstacles, for one run or a batch.

    A batch is ``B`` independent runs of the same shape (robots and obstacle
    counts); distances are only ever taken within a run. Position arrays are
    ``(N, 2)`` for one run or ``(B, N, 2)`` for a batch; a single run is
    computed as a batch of one, so a run gives the same bits alone and in a
    batch.

    Parameters
    ----------
    obstacles : array_like, shape (n_o, 2) or (B, n_o, 2)
        Obstacle positions [m]; may be empty. One set for every run, or one
        per run.
    n_robots : int
        Robots including the leader (row 0 of the position arrays).
    """

    def __init__(self, obstacles, n_robots):
        obstacles = np.asarray(obstacles, dtype=float)
        self._obst = obstacles if obstacles.ndim == 3 else obstacles.reshape(1, -1, 2)
        self.obstacles = self._obst[0] if obstacles.ndim < 3 else self._obst
        #: ``(1, n_o, 2)`` (one set for every run) or ``(B, n_o, 2)``.
        self.obstacle_sets = self._obst
        self.n_obstacles = self._obst.shape[1]
        self.dense = n_robots <= DENSE_LIMIT
        # Obstacles never move: their trees (one per run) are built once.
        self._otrees = ([_kdtree(o) for o in self._obst] if self.n_obstacles and not self.dense
                        else [None] * len(self._obst))

    def _obstacles_of(self, b):
        """Obstacles of run ``b`` (the shared set when there is one)."""
        return self._obst[b if len(self._obst) > 1 else 0]

    def sq_distances(self, P, rows=None, run=None):
        """Squared distances from followers to every robot and obstacle of their run.

        The dense block shared by :meth:`clearance` and
        :meth:`meeting_points`, so that a caller needing both at one
        instant computes it once.

        Parameters
        ----------
        P : ndarray, shape (N, 2) or (B, N, 2)
            Robot positions, row 0 the leader [m].
        rows : ndarray of int, optional
            Follower indices (0-based among followers); all by default.
        run : int, optional
            With ``P`` of one run, the run it belongs to (whose obstacles
            are used) when every run has its own.

        Returns
        -------
        ndarray, shape (len(rows), N + n_o) or (B, len(rows), N + n_o)
            [m^2]; columns are the robots (leader first) and then the
            obstacles. The follower's own column (``i + 1``) is 0.
        """
        single = P.ndim == 2
        Pb = P[None] if single else P
        own = self._obst if run is None else self._obst[[run if len(self._obst) > 1 else 0]]
        sq = dense_block(np.ascontiguousarray(Pb, dtype=float), own)[0]
        sq = sq if rows is None else sq[:, rows]
        return sq[0] if single else sq

    def dense_block(self, P):
        """``sq_distances(P)`` and ``clearance(P)`` of the dense case at once (:func:`dense_block`).

        Parameters
        ----------
        P : ndarray, shape (B, N, 2)
            Robot positions, row 0 the leader [m].

        Returns
        -------
        sq : ndarray, shape (B, N - 1, N + n_o)
        clear : ndarray, shape (B, N - 1)
        """
        return dense_block(P, self._obst)

    def clearance(self, P):
        """Distance from every follower to its nearest other robot or obstacle.

        Parameters
        ----------
        P : ndarray, shape (N, 2) or (B, N, 2)
            Robot positions, row 0 the leader [m].

        Returns
        -------
        ndarray, shape (N - 1,) or (B, N - 1)
            [m].
        """
        if self.dense:
            clear = dense_block(np.ascontiguousarray(P[None] if P.ndim == 2 else P, dtype=float), self._obst)[1]
            return clear[0] if P.ndim == 2 else clear
        if P.ndim == 3:
            return np.stack([self._tree_clearance(Pb, b) for b, Pb in enumerate(P)])
        return self._tree_clearance(P, 0)

    def _tree_clearance(self, P, b):
        F = P[1:]
        d, _ = _kdtree(P).query(F, k=2)
        # Column 0 is the robot itself (distance 0) unless two robots coincide,
        # in which case both columns are 0 and 0 is the right answer.
        best = d[:, 1]
        otree = self._otrees[b if len(self._otrees) > 1 else 0]
        if otree is not None:
            best = np.minimum(best, otree.query(F, k=1)[0])
        return best

    def meeting_points(self, P, idx, radius, band, sq=None):
        """Meeting points ``(x_c, y_c)`` of section 3.4 for some followers.

        Follower ``i`` has weight 1; every other robot and obstacle at
        distance ``d`` has weight ``w(d) = clip((radius - d)/band, 0, 1)``
        (``band = 0``: 1 within ``radius``, 0 outside, the paper's plain
        mean over the ``M`` participants). A positive ``band`` makes the
        point a continuous function of the positions, which the
        continuous-time semantics needs: the plain mean jumps whenever a
        robot crosses the radius, and a jump in a surface function is not a
        zero crossing that event location can handle.

        Parameters
        ----------
        P : ndarray, shape (N, 2) or (B, N, 2)
            Robot positions, row 0 the leader [m].
        idx : ndarray of int, shape (m,), or tuple of two such arrays
            Follower indices (0-based among followers); for a batch the pair
            ``(run, follower)``.
        radius : ndarray, shape (m,)
            Radius within which robots and obstacles take part [m].
        band : float or ndarray, shape (m,)
            Width of the fading band inside ``radius`` [m], ``>= 0``.
        sq : ndarray, optional
            ``sq_distances(P)`` (all followers) when the caller has it;
            used in the dense case.

        Returns
        -------
        c : ndarray, shape (m, 2)
            ``(p_i + sum_j w_j p_j) / (1 + sum_j w_j)``.
        M : ndarray, shape (m,)
            ``1 + sum_j w_j`` (the number of participants when ``band = 0``).
        """
        if P.ndim == 2:
            b_idx, i_idx = np.zeros(len(idx), dtype=np.intp), np.asarray(idx)
            P = P[None]
            sq = None if sq is None else sq[None]
        else:
            b_idx, i_idx = idx
        band = band if np.ndim(band) == 0 else np.asarray(band)[:, None]
        n_r = P.shape[1]
        if self.dense or len(i_idx) * 8 < n_r:
            # Few participants: a dense block (m x N) is cheaper than a tree.
            if sq is None:
                sq_i = np.empty((len(i_idx), n_r + self.n_obstacles))
                for b in np.unique(b_idx):
                    rows = b_idx == b
                    sq_i[rows] = self.sq_distances(P[b], i_idx[rows], run=b)
            else:
                sq_i = sq[b_idx, i_idx]
            w = participation_weights(np.sqrt(sq_i), radius[:, None], band)
            # Robots, then obstacles, each summed on its own (the order of
            # the sums is part of the result); one (1 x N) @ (N x 2) product
            # per participant gives the bits of the (m x N) @ (N x 2) product
            # of a run alone.
            blocks = [(P[b_idx], w[:, :n_r])]
            if self.n_obstacles:
                O = self._obst[b_idx] if len(self._obst) > 1 else np.broadcast_to(
                    self._obst[0], (len(b_idx),) + self._obst.shape[1:])
                blocks.append((O, w[:, n_r:]))
            num = np.zeros((len(i_idx), 2))
            M = np.zeros(len(i_idx))
            for Q, wq in blocks:
                num += np.matmul(wq[:, None, :], Q)[:, 0]
                M += wq.sum(axis=1)
            return num / M[:, None], M
        num = np.zeros((len(i_idx), 2))
        M = np.zeros(len(i_idx))
        for b in np.unique(b_idx):
            rows = np.flatnonzero(b_idx == b)
            Pb = P[b]
            Fi = Pb[i_idx[rows] + 1]
            otree = self._otrees[b if len(self._otrees) > 1 else 0]
            sources = [(_kdtree(Pb), Pb)] + ([(otree, self._obstacles_of(b))] if otree is not None else [])
            for tr, Q in sources:
                groups = tr.query_ball_point(Fi, radius[rows], return_sorted=False)
                for k, (row, g) in enumerate(zip(rows, groups)):
                    if g:
                        Qg = Q[g]
                        bw = band if np.ndim(band) == 0 else band[row, 0]
                        w = participation_weights(np.hypot(*(Qg - Fi[k]).T), radius[row], bw)
                        num[row] += w @ Qg
                        M[row] += w.sum()
        return num / M[:, None], M


def participation_weights(d, radius, band):
    """:func:`participation_weight` over arrays broadcast together (``band``
    a float, or one per run of a batch)."""
    d, radius, band = np.broadcast_arrays(np.asarray(d, dtype=float), np.asarray(radius, dtype=float),
                                          np.asarray(band, dtype=float))
    out = np.empty(d.shape)
    _weights(d.ravel(), radius.ravel(), band.ravel(), out.reshape(-1))
    return out
