"""Statistics of an ensemble, the way statistical model checkers state them.

Every verdict is a Bernoulli variable over the runs; its fraction is given
with the exact (Clopper-Pearson) two-sided interval at a stated confidence,
as in UPPAAL SMC and PRISM. :func:`hoeffding_runs` gives the run count the
Chernoff-Hoeffding bound needs for the same half-width, for comparison.

Sequential stopping (``--half-width H``): the ensemble is evaluated only at
the sizes of :func:`look_schedule` (doubling), at most ``L`` looks fixed in
advance by ``--runs``; at each look every interval is computed at confidence
``1 - alpha / L`` (Bonferroni over the looks), and the campaign stops at the
first look where every interval is narrower than ``2 H``. By the union bound
the reported intervals then cover their fractions with probability at least
``1 - alpha`` jointly over the looks (per verdict; across verdicts they are
not corrected).

References
----------
C. J. Clopper, E. S. Pearson, Biometrika 26 (1934); W. Hoeffding, JASA 58
(1963); A. Legay, B. Delahaye, S. Bensalem, "Statistical model checking: an
overview", RV 2010.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import binomtest

__all__ = ["clopper_pearson", "hoeffding_runs", "look_schedule", "Verdict", "verdicts_of",
           "QUANTILES", "FIRST_LOOK"]

#: Margin quantiles reported per bound.
QUANTILES = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)
#: Size of the first look of a sequential ensemble: below ~30 runs even a
#: fraction of 0 or 1 has a Clopper-Pearson half-width above 0.05 at 95 %.
FIRST_LOOK = 32


def clopper_pearson(k, n, confidence):
    """Exact two-sided binomial interval of ``k`` successes in ``n`` trials.

    Parameters
    ----------
    k, n : int
        ``0 <= k <= n``, ``n >= 1``.
    confidence : float
        In ``(0, 1)``.

    Returns
    -------
    (float, float)
        ``scipy.stats.binomtest(k, n).proportion_ci(confidence, 'exact')``:
        each tail has probability ``(1 - confidence) / 2``, so ``k = 0``
        gives ``(0, 1 - ((1 - confidence) / 2) ** (1 / n))``.
    """
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="exact")
    return float(ci.low), float(ci.high)


def hoeffding_runs(half_width, confidence):
    """Runs for ``P(|p_hat - p| >= H) <= alpha`` by the Chernoff-Hoeffding bound.

    ``n >= ln(2 / alpha) / (2 H^2)``; 738 for ``H = 0.05`` at 95 %.
    """
    alpha = 1.0 - confidence
    return math.ceil(math.log(2.0 / alpha) / (2.0 * half_width ** 2))


def look_schedule(max_runs, chunk_size):
    """Ensemble sizes at which a sequential campaign looks at its intervals.

    Doubling from :data:`FIRST_LOOK` (rounded up to whole chunks), ending at
    ``max_runs``.
    """
    sizes = []
    n = FIRST_LOOK
    while n < max_runs:
        sizes.append(min(max_runs, math.ceil(n / chunk_size) * chunk_size))
        n *= 2
    sizes.append(max_runs)
    return sorted(set(sizes))


@dataclass(frozen=True)
class Verdict:
    """The frequency of one verdict over an ensemble.

    Attributes
    ----------
    id : str
        Bound id (:data:`reports.registry.BOUNDS`), ``zeno_none``,
        ``final_following``, ``finished`` or ``no_contact``.
    robot : str or None
        Follower label; ``None`` for run-wide verdicts.
    holds : int
        Runs where it holds (a bound that never applied in a run holds there:
        it was not violated).
    runs : int
    applied : int
        Runs where it was actually evaluated.
    fraction : float
    ci : (float, float)
        Clopper-Pearson interval at the ensemble's confidence.
    worst_margin, worst_run, quantiles
        Smallest margin over the runs, the run it came from, and the margin
        quantiles :data:`QUANTILES` (``None`` without margins).
    """

    id: str
    robot: str | None
    holds: int
    runs: int
    applied: int
    fraction: float
    ci: tuple
    worst_margin: float | None = None
    worst_run: int | None = None
    quantiles: dict | None = None

    def to_dict(self):
        return {"id": self.id, "robot": self.robot, "holds": self.holds, "runs": self.runs,
                "fraction": self.fraction, "ci": list(self.ci), "applied": self.applied,
                "worst_margin": self.worst_margin, "worst_run": self.worst_run, "quantiles": self.quantiles}


def _verdict(vid, robot, holds, applied, runs_idx, margins, confidence):
    holds = np.asarray(holds, bool)
    n = len(holds)
    k = int(holds.sum())
    worst = run = quant = None
    if margins is not None:
        m = np.array([np.nan if v is None else float(v) for v in margins])
        ok = np.isfinite(m)
        if ok.any():
            j = int(np.nanargmin(np.where(ok, m, np.nan)))
            worst, run = float(m[j]), int(runs_idx[j])
            quant = {str(q): float(v) for q, v in zip(QUANTILES, np.quantile(m[ok], QUANTILES))}
    return Verdict(vid, robot, k, n, int(applied), k / n, clopper_pearson(k, n, confidence), worst, run, quant)


def verdicts_of(rows, n_followers, bound_ids, confidence):
    """Every verdict of an ensemble with its frequency and interval.

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`campaigns.jobs.run_chunk` (at least one).
    n_followers : int
    bound_ids : sequence of str
    confidence : float

    Returns
    -------
    list of Verdict
        Per follower: each bound, ``zeno_none`` (Zeno verdict ``none``),
        ``final_following`` (final mode ``following``); then ``finished``
        (status ``finished``) and ``no_contact`` (minimum separation > 0 m,
        robots being points in the model).
    """
    runs_idx = [r["run"] for r in rows]
    out = []
    for i in range(n_followers):
        robot = f"follower[{i}]"
        for b in bound_ids:
            h = [r.get(f"{b}_{i}_holds") for r in rows]
            out.append(_verdict(b, robot, [v is not False for v in h], sum(v is not None for v in h),
                                runs_idx, [r.get(f"{b}_{i}_margin") for r in rows], confidence))
        out.append(_verdict("zeno_none", robot, [r[f"zeno_{i}"] == "none" for r in rows], len(rows),
                            runs_idx, None, confidence))
        out.append(_verdict("final_following", robot, [r[f"final_mode_{i}"] == "following" for r in rows],
                            len(rows), runs_idx, None, confidence))
    out.append(_verdict("finished", None, [r["status"] == "finished" for r in rows], len(rows), runs_idx,
                        None, confidence))
    sep = [r.get("min_separation") for r in rows]
    out.append(_verdict("no_contact", None, [v is not None and v > 0 for v in sep], len(rows), runs_idx,
                        sep, confidence))
    return out
