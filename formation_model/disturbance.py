"""Input disturbances of the followers (eq. 1 and section 4).

Section 4 of the paper uses ``d_i = chi*sin(t) + 0.1*rand`` with ``rand``
uniform on ``(0, 1)`` and ``|chi| <= 0.5``, for both channels ``d_{1,i}``
(linear velocity) and ``d_{2,i}`` (angular velocity). The paper does not say
how often ``rand`` is redrawn; here it is held constant over intervals
``[m*rand_hold, (m+1)*rand_hold)``, one independent draw per interval,
channel and follower, from ``numpy.random.default_rng(seed)``. The draws are
tabulated once, so a run is reproducible bit for bit and the disturbance is a
deterministic, piecewise-smooth function of time in both semantics.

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

__all__ = ["Disturbance", "disturbance_range"]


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


class Disturbance:
    """Seeded disturbances ``d_{k,i}(t) = chi*sin(t) + rand_amp*U_{k,i,m}``.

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
        Seed of ``numpy.random.default_rng``.

    Attributes
    ----------
    table : ndarray, shape (n_holds, 2, n_followers)
        The draws ``U`` in ``[0, 1)``; axis 1 is the channel (``d_1``, ``d_2``).
    """

    def __init__(self, n_followers, chi, rand_amp, rand_hold, duration, seed):
        self.chi = float(chi)
        self.rand_amp = float(rand_amp)
        self.rand_hold = float(rand_hold)
        n_holds = int(math.floor(duration / self.rand_hold)) + 1
        self.table = np.random.default_rng(seed).random((n_holds, 2, n_followers))
        # Pre-scaled copy: the plant evaluates the disturbance at every stage.
        self._scaled = self.rand_amp * self.table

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
        m = min(max(int(t // self.rand_hold), 0), len(self._scaled) - 1)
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
        m = np.clip(np.floor_divide(t, self.rand_hold).astype(int), 0, len(self._scaled) - 1)
        return self._scaled[m] + self.chi * np.sin(t)[:, None, None]
