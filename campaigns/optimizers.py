"""Optimizers that search the unit cube for a point of negative robustness.

Every optimizer minimises a *batch objective* ``f(U) -> r``: ``U`` an array
``(m, d)`` of points of ``[0, 1]^d``, ``r`` their robustness ``(m,)``
(negative = the requirement is violated). The budget is counted in
evaluations of single points (simulations), the search stops at the first
point of negative robustness, and the count is exact: when a batch holds a
negative point, the points after it in that batch are dropped from the
history, so the number of simulations a search reports does not depend on
how the points were batched.

=========  ===============================================================
name       what
=========  ===============================================================
``random`` uniform random sampling: the baseline every comparison needs
``de``     :func:`scipy.optimize.differential_evolution` in its vectorized
           mode (whole populations per call, ``updating='deferred'``)
``cma``    CMA-ES of the ``cma`` package (optional), bounded to the cube
=========  ===============================================================

A search restarts (a fresh population from the same generator) when the
optimizer stops on its own before the budget is spent. Everything is drawn
from the ``numpy.random.Generator`` passed in, so a search is reproducible
from its seed. ``cma`` draws from numpy's global generator, which it seeds
from an integer taken from that generator: two CMA-ES searches must not run
in threads of one process at once (Dask workers are processes here).

References
----------
R. Storn, K. Price, "Differential evolution", J. Global Optim. 11 (1997);
N. Hansen, "The CMA evolution strategy: a tutorial", arXiv:1604.00772;
Y. Annpureddy et al., "S-TaLiRo", TACAS 2011 (falsification by robustness
minimisation).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SearchResult", "OPTIMIZERS", "search", "random_search", "differential_evolution_search",
           "cma_search", "OptimizerUnavailable"]

#: Points drawn per batch by uniform random search: enough to keep a batched
#: simulation busy, few enough to stop soon after the first falsifying point
#: (the count is exact either way, see the module docstring).
RANDOM_BATCH = 10
#: Population of differential evolution: scipy's ``popsize * d`` would spend
#: 15 d simulations on the first generation alone; a fixed small population
#: leaves most of a budget of a few hundred simulations to the evolution.
DE_POPULATION = 10
#: Initial step of CMA-ES in the unit cube: a third of the box, the usual
#: advice of Hansen's tutorial (the optimum within ``x0 +- 3 sigma0``).
CMA_SIGMA0 = 0.3
#: What an optimizer is told for a robustness of ``+inf`` (a bound that never
#: applied): a finite ceiling above any robustness of this model, so that the
#: optimizers' statistics (population spread, ranking) stay finite.
ROBUSTNESS_CEILING = 1e6


class OptimizerUnavailable(RuntimeError):
    """The optimizer's package is not installed (``cma``)."""


@dataclass
class SearchResult:
    """The record of one search.

    Attributes
    ----------
    falsified : bool
        A point of negative robustness was found.
    evaluations : int
        Points evaluated, up to and including the first falsifying one.
    best_robustness : float
        Lowest robustness seen (``inf`` when nothing was evaluated).
    best_point : ndarray, shape (d,) or None
        Where (unit cube).
    points : ndarray, shape (evaluations, d)
        Every evaluated point, in order (unit cube).
    robustness : ndarray, shape (evaluations,)
    extras : list
        What the objective returned besides the robustness for each point
        (see :func:`search`), in order.
    """

    falsified: bool = False
    evaluations: int = 0
    best_robustness: float = float("inf")
    best_point: np.ndarray | None = None
    points: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    robustness: np.ndarray = field(default_factory=lambda: np.empty(0))
    extras: list = field(default_factory=list)


class _Stop(Exception):
    """Raised through the optimizer when the search is over (falsified or budget spent)."""


class _Counter:
    """Wraps the batch objective: budget, history, stop at the first negative."""

    def __init__(self, f, d, budget, progress=None):
        self.f, self.d, self.budget, self.progress = f, d, int(budget), progress
        self.points, self.rob, self.extras = [], [], []
        self.falsified = False

    @property
    def left(self):
        return self.budget - len(self.rob)

    def __call__(self, U):
        U = np.atleast_2d(np.asarray(U, float))
        if self.falsified or self.left <= 0:
            raise _Stop
        take = U[:self.left]
        r, extra = self.f(take)
        r = np.asarray(r, float)
        neg = np.flatnonzero(r < 0)
        keep = len(take) if not neg.size else int(neg[0]) + 1
        self.points += list(take[:keep])
        self.rob += list(r[:keep])
        self.extras += list(extra[:keep])
        if self.progress is not None:
            self.progress(keep)
        if neg.size:
            self.falsified = True
            raise _Stop
        if len(take) < len(U):
            raise _Stop
        return np.minimum(r, ROBUSTNESS_CEILING)

    def result(self):
        rob = np.asarray(self.rob, float)
        pts = np.asarray(self.points, float).reshape(-1, self.d)
        res = SearchResult(self.falsified, len(rob), points=pts, robustness=rob, extras=self.extras)
        if len(rob):
            k = int(np.argmin(rob))
            res.best_robustness, res.best_point = float(rob[k]), pts[k].copy()
        return res


def random_search(f, d, rng):
    """Uniform random sampling of the cube, :data:`RANDOM_BATCH` points at a time.

    Parameters
    ----------
    f : _Counter-wrapped batch objective (raises ``_Stop`` when done)
    d : int
    rng : numpy.random.Generator
    """
    while True:
        f(rng.random((RANDOM_BATCH, d)))


def differential_evolution_search(f, d, rng):
    """scipy's differential evolution, vectorized, restarted until the budget is spent.

    The initial population (:data:`DE_POPULATION` points) is a Latin
    hypercube drawn from ``rng``; ``polish=False`` (a gradient polish would
    spend simulations on a non-smooth objective) and ``tol=0`` (no early
    convergence stop: the budget decides).
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    def vectorized(x):  # scipy passes (d, S)
        return f(np.asarray(x).T)

    while True:
        init = qmc.LatinHypercube(d=d, seed=rng).random(DE_POPULATION)
        differential_evolution(vectorized, [(0.0, 1.0)] * d, init=init, vectorized=True,
                               updating="deferred", polish=False, tol=0.0, atol=0.0,
                               maxiter=10 ** 6, seed=rng)


def cma_search(f, d, rng):
    """CMA-ES (``cma`` package) in the unit cube, from a random start, restarted on its own stops."""
    try:
        import cma
    except ImportError:  # pragma: no cover - depends on the installation
        raise OptimizerUnavailable("--optimizer cma needs the 'cma' package (pip install cma)") from None
    while True:
        x0 = rng.random(d)
        opts = {"bounds": [0.0, 1.0], "seed": int(rng.integers(1, 2 ** 31 - 1)), "verbose": -9,
                "maxfevals": f.left}
        es = cma.CMAEvolutionStrategy(x0, CMA_SIGMA0, opts)
        while not es.stop():
            X = es.ask()
            es.tell(X, list(f(np.asarray(X))))


#: Name -> search function ``(f, d, rng)``.
OPTIMIZERS = {"random": random_search, "de": differential_evolution_search, "cma": cma_search}


def search(name, f, d, budget, rng, progress=None):
    """Search ``[0, 1]^d`` for a point of negative robustness.

    Parameters
    ----------
    name : {'random', 'de', 'cma'}
    f : callable
        ``f(U) -> (r, extras)``: ``U`` (m, d) points of the unit cube, ``r``
        (m,) their robustness, ``extras`` a sequence of length m of anything
        to keep with each point (simulation status, ...).
    d : int
        Dimension (>= 1).
    budget : int
        Most points to evaluate (>= 1).
    rng : numpy.random.Generator
    progress : callable, optional
        ``progress(k)`` after each batch, ``k`` the points kept from it.

    Returns
    -------
    SearchResult

    Raises
    ------
    ValueError
        Unknown optimizer, ``d < 1`` or ``budget < 1``.
    OptimizerUnavailable
        ``cma`` not installed.
    """
    if name not in OPTIMIZERS:
        raise ValueError(f"optimizer {name!r}: must be one of {', '.join(OPTIMIZERS)}")
    if d < 1:
        raise ValueError(f"dimension {d}: the search space needs at least one coordinate")
    if budget < 1:
        raise ValueError(f"budget {budget}: must be >= 1 simulation")
    counter = _Counter(f, d, budget, progress)
    try:
        OPTIMIZERS[name](counter, d, rng)
    except _Stop:
        pass
    return counter.result()
