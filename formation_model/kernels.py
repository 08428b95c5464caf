"""Optional compiled kernels (numba) of the plant and of the distance block, measured to pay.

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

The dense distance block of the neighbour queries (section 3, sets
``X_lambda``) is the other per-sample cost that pays to compile: for a batch
of 1000 runs its numpy form builds a ``(B, n, N + n_o, 2)`` temporary at every
sample. :data:`distance_kernel` does the same subtractions, products and sums
(exact, whatever the compiler) and the minimum.

References
----------
Guerra et al. 2015, eq. (1) and section 3.1.
"""

import math
import os

import numpy as np

__all__ = ["plant_kernel", "distance_kernel", "ENABLED"]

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


#: The compiled kernels, or None (numpy path). Compiled on first use and cached
#: on disk by numba, so later processes load it.
plant_kernel = njit(cache=True, nogil=True)(_plant) if njit is not None else None
distance_kernel = njit(cache=True, nogil=True)(_distances) if njit is not None else None
#: Whether the model uses the kernel.
ENABLED = plant_kernel is not None
