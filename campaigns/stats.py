"""Statistics of an ensemble, the way statistical model checkers state them.

Every verdict is a Bernoulli variable over the runs where it applies; its
fraction ``holds / applicable`` is given with the exact (Clopper-Pearson)
two-sided interval at a stated confidence, as in UPPAAL SMC and PRISM. A
bound of :mod:`reports.registry` applies in a run when the registry decided
it there at least once (its ``holds`` is not ``None``: the follower entered
the bound's mode, ``Upsilon_i`` was defined, a deadline was reached...); the
fraction then estimates the probability that the bound holds in a run, given
that it applied. A verdict that applied in no run is *not evaluable*:
fraction and interval ``None``, never counted as holding. The run-wide and
mode verdicts (``zeno_none``, ``final_following``, ``finished``,
``no_contact``) apply to every run. Runs whose solution check failed
(``solution_ok`` false) are left out of every verdict and listed apart
(:func:`solution_failed`). :func:`hoeffding_runs` gives the run count the
Chernoff-Hoeffding bound needs for the same half-width, for comparison.

Sequential stopping (``--half-width H``): the ensemble is evaluated only at
the sizes of :func:`look_schedule` (doubling), at most ``L`` looks fixed in
advance by ``--runs`` (not by the chunks the runs are computed in); at each
look every interval is computed at confidence ``1 - alpha / L`` (Bonferroni
over the looks), and the campaign stops at the first look where every
interval is narrower than ``2 H`` (:func:`narrow_enough`). Not-evaluable
verdicts have no interval to narrow and do not hold the campaign back (they
are reported as not evaluable); a verdict that applied in a few runs only
has a wide interval and keeps the campaign going up to ``--runs``. By the
union bound the reported intervals then cover their fractions with
probability at least ``1 - alpha`` jointly over the looks (per verdict,
conditionally on the runs where it applied; across verdicts they are not
corrected).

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

__all__ = ["clopper_pearson", "hoeffding_runs", "look_schedule", "Verdict", "verdicts_of", "narrow_enough",
           "solution_failed", "QUANTILES", "FIRST_LOOK"]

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


def look_schedule(max_runs):
    """Ensemble sizes at which a sequential campaign looks at its intervals.

    Doubling from :data:`FIRST_LOOK`, ending at ``max_runs``: fixed by
    ``max_runs`` alone, before any run, whatever the chunk size. A look at
    ``n`` runs reads runs ``0 .. n-1`` once the chunks holding them are
    stored (campaigns.ensemble), so a chunk may run past a look: its further
    runs are counted from the next look on, never at this one.
    """
    sizes = []
    n = FIRST_LOOK
    while n < max_runs:
        sizes.append(n)
        n *= 2
    sizes.append(max_runs)
    return sizes


@dataclass(frozen=True)
class Verdict:
    """The frequency of one verdict over the runs of an ensemble where it applied.

    Attributes
    ----------
    id : str
        Bound id (:data:`reports.registry.BOUNDS`), ``zeno_none``,
        ``final_following``, ``finished`` or ``no_contact``.
    robot : str or None
        Follower label; ``None`` for run-wide verdicts.
    holds : int
        Runs where it applied and held.
    runs : int
        Runs counted (those with ``solution_ok`` false left out).
    applicable : int
        Runs where it applied at least once (a bound: the registry's
        ``holds`` not ``None``); ``runs`` for the verdicts that apply to
        every run.
    fraction : float or None
        ``holds / applicable``; ``None`` when not evaluable.
    ci : (float, float) or None
        Clopper-Pearson interval of ``holds`` in ``applicable`` trials at the
        ensemble's confidence; ``None`` when not evaluable.
    worst_margin, worst_run, quantiles
        Smallest margin over the counted runs, the run it came from, and the
        margin quantiles :data:`QUANTILES` (``None`` without margins).
    """

    id: str
    robot: str | None
    holds: int
    runs: int
    applicable: int
    fraction: float | None
    ci: tuple | None
    worst_margin: float | None = None
    worst_run: int | None = None
    quantiles: dict | None = None

    @property
    def evaluable(self):
        """Whether it applied in at least one run (else: no fraction, no interval)."""
        return self.applicable > 0

    def to_dict(self):
        """The ``summary.json`` verdict (``evaluable`` added)."""
        return {"id": self.id, "robot": self.robot, "holds": self.holds, "applicable": self.applicable,
                "runs": self.runs, "fraction": self.fraction, "ci": None if self.ci is None else list(self.ci),
                "evaluable": self.evaluable, "worst_margin": self.worst_margin, "worst_run": self.worst_run,
                "quantiles": self.quantiles}


def _verdict(vid, robot, holds, applied, runs_idx, margins, confidence):
    """``holds``, ``applied``: one bool per counted run (a run that holds has applied)."""
    holds = np.asarray(holds, bool)
    applied = np.asarray(applied, bool)
    n, a = len(holds), int(applied.sum())
    k = int((holds & applied).sum())
    worst = run = quant = None
    if margins is not None:
        m = np.array([np.nan if v is None else float(v) for v in margins])
        ok = np.isfinite(m)
        if ok.any():
            j = int(np.nanargmin(np.where(ok, m, np.nan)))
            worst, run = float(m[j]), int(runs_idx[j])
            quant = {str(q): float(v) for q, v in zip(QUANTILES, np.quantile(m[ok], QUANTILES))}
    if a == 0:
        return Verdict(vid, robot, 0, n, 0, None, None, worst, run, quant)
    return Verdict(vid, robot, k, n, a, k / a, clopper_pearson(k, a, confidence), worst, run, quant)


def _applied(row, schema, bound, i):
    """Whether bound ``bound`` applied to follower ``i`` in ``row``.

    Rows written before the ``BOUND_i_applied`` column existed derive it as
    ``holds is not None`` (what the column records); a row where the two
    disagree is refused.
    """
    holds, applied = schema.holds(bound, i), schema.applied(bound, i)
    h = row.get(holds)
    a = row.get(applied)
    if a is None:
        return h is not None
    if bool(a) != (h is not None):
        raise ValueError(f"run {row.get('run')}: {applied} = {a!r} but {holds} = {h!r} "
                         "(a bound applied exactly when its holds is true or false)")
    return bool(a)


def solution_failed(rows):
    """Run indices whose solution check failed (``solution_ok`` false), in row order."""
    return [r["run"] for r in rows if r.get("solution_ok") is False]


def narrow_enough(verdicts, half_width):
    """Whether every evaluable verdict's interval is narrower than ``2 half_width``.

    The stopping test of the sequential rule (module docstring):
    not-evaluable verdicts (no interval) are skipped, so that a bound that
    never applies cannot hold a campaign back.
    """
    return all(v.ci[1] - v.ci[0] <= 2 * half_width for v in verdicts if v.ci is not None)


def verdicts_of(rows, schema, confidence):
    """Every verdict of an ensemble with its frequency over the runs where it applied.

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`campaigns.jobs.run_chunk`. Rows with ``solution_ok``
        false are left out of every verdict (:func:`solution_failed` lists
        them); rows without ``BOUND_i_applied`` (older stores) derive it
        from ``BOUND_i_holds``.
    schema : campaigns.rows.RowSchema
        The columns read: its followers and bounds.
    confidence : float

    Returns
    -------
    list of Verdict
        Per follower: each bound (applicable where it applied),
        ``zeno_none`` (Zeno verdict ``none``), ``final_following`` (final
        mode ``following``); then ``finished`` (status ``finished``) and
        ``no_contact`` (minimum separation > 0 m, robots being points in the
        model); these four apply to every counted run.

    Raises
    ------
    ValueError
        A row whose ``BOUND_i_applied`` contradicts its ``BOUND_i_holds``.
    """
    rows = [r for r in rows if r.get("solution_ok") is not False]
    runs_idx = [r["run"] for r in rows]
    every = [True] * len(rows)
    out = []
    for i in range(schema.n_followers):
        robot = schema.robot(i)
        for b in schema.bound_ids:
            applied = [_applied(r, schema, b, i) for r in rows]
            out.append(_verdict(b, robot, [r.get(schema.holds(b, i)) is True for r in rows], applied,
                                runs_idx, [r.get(schema.margin(b, i)) for r in rows], confidence))
        out.append(_verdict("zeno_none", robot, [r[schema.zeno(i)] == "none" for r in rows], every,
                            runs_idx, None, confidence))
        out.append(_verdict("final_following", robot, [r[schema.final_mode(i)] == "following" for r in rows],
                            every, runs_idx, None, confidence))
    out.append(_verdict("finished", None, [r["status"] == "finished" for r in rows], every, runs_idx,
                        None, confidence))
    sep = [r.get("min_separation") for r in rows]
    out.append(_verdict("no_contact", None, [v is not None and v > 0 for v in sep], every, runs_idx,
                        sep, confidence))
    return out
