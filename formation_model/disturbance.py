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

__all__ = ["Disturbance", "disturbance_range", "points_range"]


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
        m = min(max(int(t // self.hold), 0), len(self._scaled) - 1)
        return self._scaled[m] + self.chi * math.sin(t)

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
        m = np.clip(np.floor_divide(t, self.hold).astype(int), 0, len(self._scaled) - 1)
        return self._scaled[m] + self.chi * np.sin(t)[:, None, None]
