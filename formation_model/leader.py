"""The leader: a disturbance-free unicycle on a predefined path (section 3.1).

The leader of the paper obeys

    x_L' = cos(theta_L) v_L,   y_L' = sin(theta_L) v_L,   theta_L' = omega_L,

with ``0 <= v_L <= v_L_max`` (section 2) and no input disturbance. Its path is
"predefined" (section 4) but not given, so the toolkit describes it by
piecewise-constant inputs ``(v_L, omega_L)``: every segment is a straight line
(``omega_L = 0``) or a circular arc, and the state is a closed-form function of
time. A closed form matters twice: the leader needs no slot in the simulated
state (so its path is exact in both semantics), and the differentiator tests
compare estimates with velocities known exactly.

Waypoint paths are compiled to the same segments: straight legs at a given
speed, joined by turns on the spot at a given rate (``v_L = 0`` while turning,
which the paper allows since it only asks ``v_L >= 0``).

References
----------
Guerra, Efimov, Zheng, Perruquetti, IFAC MICNON 2015, section 2 (assumption
``0 <= v_L <= v_L,max``) and section 3.1 (leader dynamics).
"""

import bisect
import math
import threading
from collections import OrderedDict

import numpy as np

__all__ = ["LeaderPath"]

#: Tables of :meth:`LeaderPath.state_each` remembered, most recent last:
#: ``(path definition, distinct instants) -> (k, 5)``. A few suffice: the
#: traces of a campaign chunk share one leader path and one time grid.
_EACH_TABLES = 4
_each = OrderedDict()
# a Dask worker may run several chunks in threads of one process
_each_lock = threading.Lock()


class LeaderPath:
    """Closed-form unicycle path with piecewise-constant inputs.

    Parameters
    ----------
    start : sequence of 3 floats
        Initial state ``(x_L, y_L, theta_L)`` at ``t = 0`` [m, m, rad].
    segments : array_like, shape (m, 3)
        Rows ``(duration [s], v_L [m/s], omega_L [rad/s])``, applied one after
        the other from ``t = 0``. After the last one the leader stops
        (``v_L = omega_L = 0``).

    Notes
    -----
    ``theta_L`` is returned unwrapped (it is the integral of ``omega_L``), as
    the differentiator of section 3.1 needs a continuous signal.
    """

    def __init__(self, start, segments):
        self.start = tuple(float(s) for s in start)
        seg = np.asarray(segments, dtype=float).reshape(-1, 3)
        self.segments = seg
        n = len(seg)
        # Segment start times and the state at each of them, chained in closed
        # form so that evaluation at any t costs one bisection and one step.
        self._t0 = np.concatenate(([0.0], np.cumsum(seg[:, 0])))
        self._q0 = np.empty((n + 1, 3))
        self._q0[0] = self.start
        for m in range(n):
            self._q0[m + 1] = self._advance(self._q0[m], seg[m, 1], seg[m, 2], seg[m, 0])
        self._t0_list = self._t0.tolist()
        self._q0_list = self._q0.tolist()
        self._seg_list = seg.tolist()
        self._key = (self.start, seg.tobytes())

    @staticmethod
    def _advance(q, v, omega, tau):
        """Exact unicycle step from state ``q`` with constant inputs for ``tau`` s."""
        x, y, th = q
        dth = omega * tau
        if dth == 0.0:
            return (x + v * tau * math.cos(th), y + v * tau * math.sin(th), th)
        r = v / omega
        return (x + r * (math.sin(th + dth) - math.sin(th)),
                y - r * (math.cos(th + dth) - math.cos(th)),
                th + dth)

    @classmethod
    def from_waypoints(cls, waypoints, speed, turn_rate, theta0=None):
        """Straight legs between waypoints joined by turns on the spot.

        Parameters
        ----------
        waypoints : array_like, shape (m, 2)
            Points ``(x, y)`` [m], visited in order; at least two, consecutive
            ones distinct.
        speed : float
            ``v_L`` on the legs [m/s].
        turn_rate : float
            ``|omega_L|`` while turning at a waypoint [rad/s].
        theta0 : float, optional
            Initial heading [rad]; by default the direction of the first leg.

        Returns
        -------
        LeaderPath
        """
        pts = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        legs = np.diff(pts, axis=0)
        headings = np.arctan2(legs[:, 1], legs[:, 0])
        th0 = th = headings[0] if theta0 is None else float(theta0)
        segs = []
        for leg, target in zip(legs, headings):
            # Shortest turn towards the next leg; theta stays unwrapped.
            dth = (target - th + math.pi) % (2.0 * math.pi) - math.pi
            if dth != 0.0:
                segs.append((abs(dth) / turn_rate, 0.0, math.copysign(turn_rate, dth)))
            th = th + dth
            segs.append((float(np.hypot(*leg)) / speed, speed, 0.0))
        return cls((pts[0, 0], pts[0, 1], th0), segs)

    @property
    def duration(self):
        """Time at which the last segment ends [s]."""
        return float(self._t0[-1])

    @property
    def v_max(self):
        """Largest ``v_L`` over the segments [m/s]."""
        return float(self.segments[:, 1].max(initial=0.0))

    @property
    def v_min(self):
        """Smallest ``v_L`` over the segments [m/s]."""
        return float(self.segments[:, 1].min(initial=0.0))

    @property
    def omega_max(self):
        """Largest ``|omega_L|`` over the segments [rad/s]."""
        return float(np.abs(self.segments[:, 2]).max(initial=0.0))

    def state(self, t):
        """Leader state and inputs at one instant.

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        tuple of 5 floats
            ``(x_L, y_L, theta_L, v_L, omega_L)`` [m, m, rad, m/s, rad/s].
        """
        m = bisect.bisect_right(self._t0_list, t) - 1
        if m < 0:
            m = 0
        if m >= len(self._seg_list):
            x, y, th = self._q0_list[-1]
            return x, y, th, 0.0, 0.0
        _, v, omega = self._seg_list[m]
        x, y, th = self._advance(self._q0_list[m], v, omega, t - self._t0_list[m])
        return x, y, th, v, omega

    def state_each(self, t):
        """:meth:`state` at many instants, bit for bit.

        Each distinct instant is evaluated once, and the table of the
        distinct instants is remembered for any path of the same definition
        (:data:`_EACH_TABLES` tables): the traces of a sampled batch repeat
        the instants of their jumps and share one time grid, so a chunk of
        runs evaluates the leader once per sample instead of once per
        sample and run. The values are those the model computed at each
        sample (it calls :meth:`state`), unlike :meth:`states`, whose
        vectorized closed form differs in the last bits.

        Parameters
        ----------
        t : array_like, shape (n,)
            Times [s].

        Returns
        -------
        ndarray, shape (n, 5)
            Rows ``state(t[k])``: ``x_L, y_L, theta_L, v_L, omega_L``
            [m, m, rad, m/s, rad/s]; a new array (the table stays unwritten).
        """
        instants, inverse = np.unique(np.asarray(t, dtype=float), return_inverse=True)
        key = (self._key, instants.tobytes())
        with _each_lock:
            table = _each.get(key)
            if table is not None:
                _each.move_to_end(key)
        if table is None:
            table = np.array([self.state(ti) for ti in instants.tolist()]).reshape(-1, 5)
            with _each_lock:
                _each[key] = table
                while len(_each) > _EACH_TABLES:
                    _each.popitem(last=False)
        return table[inverse.reshape(-1)]

    def states(self, t):
        """Leader states and inputs at many instants (vectorized).

        Parameters
        ----------
        t : array_like, shape (n,)
            Times [s].

        Returns
        -------
        ndarray, shape (n, 5)
            Columns ``x_L, y_L, theta_L, v_L, omega_L``.
        """
        t = np.asarray(t, dtype=float)
        n_seg = len(self.segments)
        m = np.clip(np.searchsorted(self._t0, t, side="right") - 1, 0, n_seg)
        tau = t - self._t0[m]
        seg = np.vstack((self.segments, [[0.0, 0.0, 0.0]]))
        v, omega = seg[m, 1], seg[m, 2]
        x0, y0, th0 = self._q0[m].T
        dth = omega * tau
        straight = dth == 0.0
        # Chord form v*tau*(sin(th0+dth)-sin(th0))/dth avoids dividing by omega = 0.
        safe = np.where(straight, 1.0, dth)
        ax = np.where(straight, np.cos(th0), (np.sin(th0 + dth) - np.sin(th0)) / safe)
        ay = np.where(straight, np.sin(th0), -(np.cos(th0 + dth) - np.cos(th0)) / safe)
        return np.column_stack((x0 + v * tau * ax, y0 + v * tau * ay, th0 + dth, v, omega))

    def to_dict(self):
        """JSON-able description (recorded in traces)."""
        return {"start": list(self.start), "segments": self.segments.tolist()}

    @classmethod
    def from_dict(cls, d):
        """Inverse of :meth:`to_dict`."""
        return cls(d["start"], d["segments"])
