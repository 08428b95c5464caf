"""The row schema of a campaign: every column of a run's row, named in one place.

A row (one run, ``runs.csv`` one line, a store chunk one entry) is laid out
as ``run, seed``, the grid names (sweeps), the perturbation space's
coordinate names, ``status`` and the solution-check columns, then per
follower ``i`` its switching verdict (``final_mode_i``, ``switches_i``,
``zeno_i``) and for each bound of :data:`reports.registry.BOUNDS`
``BOUND_i_applied``, ``BOUND_i_holds``, ``BOUND_i_margin``, then
``min_separation`` and ``wall_time_s``, and last the campaign's extra
columns (``robustness`` of a rare-event campaign). :class:`RowSchema` is
built once from a campaign's spec (:attr:`campaigns.jobs.CampaignSpec.schema`)
and every module that writes or reads a row (the reduction, the statistics,
``runs.csv``, the reports) asks it for the names: a column spelled
differently in two modules is no longer possible.

The layout is part of the store (docs/design.md §11): changing it changes
:data:`campaigns.jobs.SPEC_VERSION`.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RowSchema", "SOLUTION_COLUMNS"]

#: The solution-check columns (``None`` in a run that was not checked; campaigns.jobs.check_row).
SOLUTION_COLUMNS = ("solution_ok", "solution_residual", "solution_violations")


@dataclass(frozen=True)
class RowSchema:
    """The columns of a campaign's rows.

    Attributes
    ----------
    n_followers : int
    bound_ids : tuple of str
        The registry's bound ids (:data:`reports.registry.BOUNDS` order).
    grid : tuple of str
        Sweep grid names (empty for other campaigns).
    space : tuple of str
        The perturbation space's coordinate names (:attr:`campaigns.space.Space.names`).
    extra : tuple of str
        Further columns after ``wall_time_s`` (``robustness`` of a rare-event campaign).
    """

    n_followers: int
    bound_ids: tuple
    grid: tuple = ()
    space: tuple = ()
    extra: tuple = ()

    @classmethod
    def of(cls, n_followers, grid=(), space=(), extra=()):
        """The schema of rows of ``n_followers`` followers checked against every bound of the registry."""
        from reports import registry

        return cls(int(n_followers), tuple(b.id for b in registry.BOUNDS), tuple(grid), tuple(space), tuple(extra))

    def with_extra(self, *names):
        """This schema with further columns after ``wall_time_s``."""
        return RowSchema(self.n_followers, self.bound_ids, self.grid, self.space, self.extra + tuple(names))

    @staticmethod
    def robot(i):
        """Label of follower ``i`` in verdicts (``trace.agents`` of the formation model)."""
        return f"follower[{i}]"

    @staticmethod
    def final_mode(i):
        """Column of follower ``i``'s mode at the end of the run."""
        return f"final_mode_{i}"

    @staticmethod
    def switches(i):
        """Column of follower ``i``'s number of supervisor switches."""
        return f"switches_{i}"

    @staticmethod
    def zeno(i):
        """Column of follower ``i``'s Zeno verdict (:func:`hybrid.analyze_switching`)."""
        return f"zeno_{i}"

    @staticmethod
    def applied(bound, i):
        """Column: whether ``bound`` was decided for follower ``i`` at least once."""
        return f"{bound}_{i}_applied"

    @staticmethod
    def holds(bound, i):
        """Column: whether ``bound`` held for follower ``i`` (``None`` where it never applied)."""
        return f"{bound}_{i}_holds"

    @staticmethod
    def margin(bound, i):
        """Column of ``bound``'s margin for follower ``i``."""
        return f"{bound}_{i}_margin"

    def follower_columns(self, i):
        """The columns of follower ``i``, in row order."""
        cols = [self.final_mode(i), self.switches(i), self.zeno(i)]
        for b in self.bound_ids:
            cols += [self.applied(b, i), self.holds(b, i), self.margin(b, i)]
        return cols

    @property
    def columns(self):
        """Every column, in row order (the ``runs.csv`` header)."""
        followers = [c for i in range(self.n_followers) for c in self.follower_columns(i)]
        return ["run", "seed", *self.grid, *self.space, "status", *SOLUTION_COLUMNS, *followers,
                "min_separation", "wall_time_s", *self.extra]
