"""Input disturbances of the followers (eq. 1 and section 4).

Section 4 of the paper uses ``d_i = chi*sin(t) + 0.1*rand`` with ``rand``
uniform on ``(0, 1)`` and ``|chi| <= 0.5``, for both channels ``d_{1,i}``
(linear velocity) and ``d_{2,i}`` (angular velocity). The paper does not say
how often ``rand`` is redrawn; here it is held constant over intervals
``[m*rand_hold, (m+1)*rand_hold)``, one independent draw per interval,
channel and follower, from ``numpy.random.default_rng(seed)``. The draws are
tabulated once, so a run is reproducible bit for bit and the disturbance is a
deterministic, piecewise-smooth function of time in both semantics.

Control points (issue 10: falsification steers the disturbance). Instead of
the seeded draws, the random part may be given as ``K`` held values per
follower and channel, ``points[i, k, m]`` (shape ``(n_followers, 2, K)``),
spread evenly over the run: value ``m`` holds on ``[m T/K, (m+1) T/K)``
with ``T`` the duration, so ``d_{k,i}(t) = chi sin(t) + points[i, k, m]``.
Each point is the held value itself (in units of ``d``, not a multiple of
``rand_amp``) and must lie in :func:`points_range`, the interval that keeps
``d`` in ``[d_min, d_max]`` for every ``t``. Without points the seeded model
is used unchanged.

Held values and sampled data. Hold boundaries ``m * hold`` are snapped:
a time within ``HOLD_SNAP`` (relative) below a boundary belongs to the
interval that starts there, so that a sample ``t_k = k t_s`` that is a
boundary in exact arithmetic (``0.3 = 30 * 0.01`` with ``rand_hold = 0.1``,
although ``0.3 // 0.1 == 2.0`` in floating point) starts the new interval.
The plant never reads the held part at its own stage times: the model's
control hands it over with the control (:meth:`Disturbance.held_at` at the
sample ``t_k``), so in sampled time every RK4 stage of ``[t_k, t_{k+1})``
integrates the value held on that interval, and in continuous time (control
and plant at one instant) the value at ``t``. Sampled data are exact when
every hold boundary is a sample (``hold`` a multiple of ``t_s``, as
section 4's ``0.1 = 10 t_s``); otherwise the plant sees the held part
sampled at ``t_k``.

Nothing is clipped: eq. 1 requires ``-1 < d_min <= d_{k,i} <= d_max``, and a
disturbance model whose range ``[-|chi|, |chi| + rand_amp]`` leaves
``[d_min, d_max]`` is refused (:func:`disturbance_range`, used by the scenario
validation).

References
----------
Guerra et al. 2015, eq. (1) (bounds on ``d_{k,i}``) and section 4
(disturbance model).
"""

import math

import numpy as np

__all__ = ["Disturbance", "disturbance_range", "points_range", "hold_index", "HOLD_SNAP"]

#: Relative distance below a hold boundary within which a time counts as on
#: it (module docstring): far above the rounding of ``k t_s / hold`` (a few
#: ulps), far below any sampling time of interest.
HOLD_SNAP = 1e-9


def hold_index(t, hold, count):
    """Index of the hold interval ``[m hold, (m+1) hold)`` that contains ``t``.

    A time within `HOLD_SNAP` (relative) below a boundary is on it.

    Parameters
    ----------
    t : float or ndarray
        Time(s) [s].
    hold : float
        Length of a hold interval [s], ``> 0``.
    count : int
        Number of intervals in the table: indices are clipped to
        ``[0, count - 1]`` (later times reuse the last value).

    Returns
    -------
    int or ndarray of int
    """
    if np.ndim(t) == 0:
        # one instant (every control evaluation): the same rule without arrays
        q = float(t) / hold
        up = math.ceil(q)
        m = up if up - q <= HOLD_SNAP * max(1.0, up) else math.floor(q)
        return min(max(int(m), 0), count - 1)
    q = np.asarray(t, dtype=float) / hold
    up = np.ceil(q)
    m = np.where(up - q <= HOLD_SNAP * np.maximum(1.0, up), up, np.floor(q))
    return np.clip(m, 0, count - 1).astype(int)


def disturbance_range(chi, rand_amp):
    """Range of ``chi*sin(t) + rand_amp*U`` over all ``t`` and ``U in [0, 1)``.

    Parameters
    ----------
    chi : float
        Amplitude of the sinusoidal part [-].
    rand_amp : float
        Amplitude of the uniform random part, ``>= 0`` [-].

    Returns
    -------
    tuple of 2 floats
        ``(lower, upper)``: ``(-|chi|, |chi| + rand_amp)``.
    """
    return -abs(chi), abs(chi) + rand_amp


def points_range(chi, d_min, d_max):
    """Interval of held control-point values that keeps ``d`` in ``[d_min, d_max]``.

    ``chi sin(t) + P`` ranges over ``[P - |chi|, P + |chi|]``, so eq. 1's box
    holds for every ``t`` exactly when ``d_min + |chi| <= P <= d_max - |chi|``.

    Parameters
    ----------
    chi : float
        Amplitude of the sinusoidal part [-].
    d_min, d_max : float
        Bounds of eq. 1 [-].

    Returns
    -------
    tuple of 2 floats
        ``(lower, upper)``; empty (``lower > upper``) when ``2|chi| > d_max - d_min``.
    """
    return d_min + abs(chi), d_max - abs(chi)


class Disturbance:
    """Disturbances ``d_{k,i}(t) = chi*sin(t) + rand_amp*U_{k,i,m}`` (seeded) or
    ``chi*sin(t) + points[i, k, m]`` (control points).

    Parameters
    ----------
    n_followers : int
        Number of disturbed robots.
    chi : float
        Sinusoid amplitude (section 4: ``|chi| <= 0.5``).
    rand_amp : float
        Amplitude of the random part (section 4: 0.1).
    rand_hold : float
        Interval over which one random draw is held [s].
    duration : float
        Horizon covered by the table [s]; later times reuse the last draw.
    seed : int
        Seed of ``numpy.random.default_rng`` (unused with ``points``).
    points : array_like, shape (n_followers, 2, K), optional
        Held values of the random part (module docstring); they replace the
        seeded draws, ``rand_amp`` and ``rand_hold``. Their range is checked
        by the scenario validation, not here.

    Attributes
    ----------
    table : ndarray, shape (n_holds, 2, n_followers)
        The draws ``U`` in ``[0, 1)``; axis 1 is the channel (``d_1``, ``d_2``).
        With ``points``: the points themselves, shape ``(K, 2, n_followers)``.
    hold : float
        Interval over which one value is held [s]: ``rand_hold``, or
        ``duration / K`` with ``points``.
    """

    def __init__(self, n_followers, chi, rand_amp, rand_hold, duration, seed, points=None):
        self.chi = float(chi)
        self.rand_amp = float(rand_amp)
        self.rand_hold = float(rand_hold)
        if points is None:
            self.hold = self.rand_hold
            n_holds = int(math.floor(duration / self.rand_hold)) + 1
            self.table = np.random.default_rng(seed).random((n_holds, 2, n_followers))
            # Pre-scaled copy: the plant evaluates the disturbance at every stage.
            self._scaled = self.rand_amp * self.table
        else:
            points = np.asarray(points, dtype=float)
            if points.ndim != 3 or points.shape[:2] != (n_followers, 2) or points.shape[2] < 1:
                raise ValueError(f"points must have shape ({n_followers}, 2, K >= 1), got {points.shape}")
            self.hold = float(duration) / points.shape[2]
            # Same layout as the seeded table (hold, channel, follower), already in units of d.
            self.table = np.ascontiguousarray(points.transpose(2, 1, 0))
            self._scaled = self.table

    @property
    def held(self):
        """Held part of ``d`` per interval [-], shape ``(n_holds, 2, n_followers)``:
        ``rand_amp * table`` (seeded) or the control points; ``d(t) = held[m] +
        chi sin(t)`` with ``m = floor(t / hold)`` clipped to the table."""
        return self._scaled

    @classmethod
    def from_record(cls, p):
        """The disturbance of a run record (:meth:`formation_model.scenario.Scenario.record`).

        Parameters
        ----------
        p : dict
            Needs ``n_followers``, ``chi``, ``rand_amp``, ``rand_hold``,
            ``duration``, ``seed``; ``disturbance.points`` is used when
            present and not ``None`` (records written before control
            points existed have no ``disturbance`` entry).

        Returns
        -------
        Disturbance
        """
        points = (p.get("disturbance") or {}).get("points")
        return cls(int(p["n_followers"]), p["chi"], p["rand_amp"], p["rand_hold"], p["duration"],
                   p["seed"], points=points)

    def __call__(self, t):
        """Disturbances at time ``t``.

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        ndarray, shape (2, n_followers)
            Row 0 ``d_{1,i}(t)``, row 1 ``d_{2,i}(t)``.
        """
        return self.held_at(t) + self.chi * math.sin(t)

    def held_at(self, t):
        """Held part of the disturbances on the hold interval that contains ``t``.

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        ndarray, shape (2, n_followers)
            ``d(t) - chi sin(t)`` (a view of :attr:`held`).
        """
        return self._scaled[hold_index(t, self.hold, len(self._scaled))]

    def at(self, t):
        """Disturbances at many instants.

        Parameters
        ----------
        t : array_like, shape (n,)
            Times [s].

        Returns
        -------
        ndarray, shape (n, 2, n_followers)
        """
        t = np.asarray(t, dtype=float)
        m = hold_index(t, self.hold, len(self._scaled))
        return self._scaled[m] + self.chi * np.sin(t)[:, None, None]
