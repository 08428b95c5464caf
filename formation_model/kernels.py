"""Optional compiled kernel of the plant (numba), measured to pay.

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

References
----------
Guerra et al. 2015, eq. (1) and section 3.1.
"""

import math
import os

import numpy as np

__all__ = ["plant_kernel", "ENABLED"]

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


#: The compiled kernel, or None (numpy path). Compiled on first use and cached
#: on disk by numba, so later processes load it.
plant_kernel = njit(cache=True, nogil=True)(_plant) if njit is not None else None
#: Whether the model uses the kernel.
ENABLED = plant_kernel is not None
