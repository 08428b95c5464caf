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

References
----------
Guerra et al. 2015, eq. (2), (3), (9), sections 3.2-3.4, Remark 4.
"""

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["wrap", "leader_relative", "Neighbours", "DENSE_LIMIT"]

#: Number of robots up to which neighbour queries use a dense distance matrix:
#: below it the O(N^2) numpy block beats building a cKDTree at every call.
DENSE_LIMIT = 64


def wrap(a):
    """Wrap angles to ``[-pi, pi)`` [rad]."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def leader_relative(xi, yi, x_L, y_L):
    """Follower-to-leader geometry.

    Parameters
    ----------
    xi, yi : ndarray, shape (n,)
        Follower positions [m].
    x_L, y_L : float
        Leader position [m].

    Returns
    -------
    z1 : ndarray, shape (n,)
        Distance to the leader, eq. (2) [m].
    alpha : ndarray, shape (n,)
        Bearing of the leader seen from the follower [rad].
    """
    dx = x_L - xi
    dy = y_L - yi
    return np.hypot(dx, dy), np.arctan2(dy, dx)


class Neighbours:
    """Neighbour queries among robots and static obstacles.

    Parameters
    ----------
    obstacles : array_like, shape (n_o, 2)
        Obstacle positions [m]; may be empty.
    n_robots : int
        Robots including the leader (row 0 of the position arrays).
    """

    def __init__(self, obstacles, n_robots):
        self.obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 2)
        self.dense = n_robots <= DENSE_LIMIT
        # Obstacles never move: their tree is built once.
        self._otree = cKDTree(self.obstacles) if len(self.obstacles) and not self.dense else None
        # Entries (i, i + 1) of the dense block: follower i and itself.
        own = np.arange(n_robots - 1)
        self._own = (own, own + 1)

    def sq_distances(self, P, rows=None):
        """Squared distances from followers to every robot and obstacle.

        The dense block shared by :meth:`clearance` and
        :meth:`meeting_points`, so that a caller needing both at one
        instant computes it once.

        Parameters
        ----------
        P : ndarray, shape (N, 2)
            Robot positions, row 0 the leader [m].
        rows : ndarray of int, optional
            Follower indices (0-based among followers); all by default.

        Returns
        -------
        ndarray, shape (len(rows), N + n_o)
            [m^2]; columns are the robots (leader first) and then the
            obstacles. The follower's own column (``i + 1``) is 0.
        """
        Q = np.concatenate((P, self.obstacles)) if len(self.obstacles) else P
        F = P[1:] if rows is None else P[rows + 1]
        diff = F[:, None, :] - Q[None, :, :]
        return np.einsum("ijk,ijk->ij", diff, diff)

    def clearance(self, P, sq=None):
        """Distance from every follower to its nearest other robot or obstacle.

        Parameters
        ----------
        P : ndarray, shape (N, 2)
            Robot positions, row 0 the leader [m].
        sq : ndarray, optional
            ``sq_distances(P)`` when the caller has it (dense case only).

        Returns
        -------
        ndarray, shape (N - 1,)
            [m].
        """
        F = P[1:]
        if self.dense:
            d2 = self.sq_distances(P) if sq is None else sq.copy()
            # The follower's own column (j = i + 1) must not count.
            d2[self._own] = np.inf
            return np.sqrt(np.minimum.reduce(d2, axis=1))
        d, _ = cKDTree(P).query(F, k=2)
        # Column 0 is the robot itself (distance 0) unless two robots coincide,
        # in which case both columns are 0 and 0 is the right answer.
        best = d[:, 1]
        if self._otree is not None:
            best = np.minimum(best, self._otree.query(F, k=1)[0])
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
        P : ndarray, shape (N, 2)
            Robot positions, row 0 the leader [m].
        idx : ndarray of int, shape (m,)
            Follower indices (0-based among followers).
        radius : ndarray, shape (m,)
            Radius within which robots and obstacles take part [m].
        band : float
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
        if self.dense or len(idx) * 8 < len(P):
            # Few participants: a dense block (m x N) is cheaper than a tree.
            sq_i = self.sq_distances(P, idx) if sq is None else sq[idx]
            w = _weights(np.sqrt(sq_i), radius[:, None], band)
            n_r = len(P)
            # Robots, then obstacles, each summed on its own (the order of
            # the sums is part of the result).
            blocks = [(P, w[:, :n_r]), (self.obstacles, w[:, n_r:])] if len(self.obstacles) else [(P, w)]
            num = np.zeros((len(idx), 2))
            M = np.zeros(len(idx))
            for Q, wq in blocks:
                num += wq @ Q
                M += wq.sum(axis=1)
            return num / M[:, None], M
        Fi = P[idx + 1]
        tree = cKDTree(P)
        sources = [(tree, P)] + ([(self._otree, self.obstacles)] if self._otree is not None else [])
        num = np.zeros((len(idx), 2))
        M = np.zeros(len(idx))
        for tr, Q in sources:
            for row, g in enumerate(tr.query_ball_point(Fi, radius, return_sorted=False)):
                if g:
                    Qg = Q[g]
                    w = _weights(np.hypot(*(Qg - Fi[row]).T), radius[row], band)
                    num[row] += w @ Qg
                    M[row] += w.sum()
        return num / M[:, None], M


def _weights(d, radius, band):
    """Participation weights of section 3.4 (see `Neighbours.meeting_points`)."""
    if band > 0:
        # maximum/minimum rather than np.clip: cheaper on small arrays, same
        # values (the argument is never -0.0: radius > 0 and d >= 0)
        return np.minimum(np.maximum((radius - d) / band, 0.0), 1.0)
    return (d <= radius).astype(float)
