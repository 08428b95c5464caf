"""Runs at given perturbation points: the campaigns whose points an algorithm chooses.

Subset simulation (:mod:`campaigns.rare`) asks for the robustness of points
it draws level after level, and Saltelli's design (:mod:`campaigns.sensitivity`)
fixes its points in advance. Both go through :class:`PointRunner`: each batch
of points gets the next run indices, is cut into the campaign's chunks and
simulated by :func:`campaigns.jobs.run_chunk` (with ``points``) through
:class:`campaigns.execute.JobRunner` (the campaigns' one job runner: in this
process or on Dask), and every finished chunk is written to the campaign's
:class:`campaigns.store.Store`.

**Resumable.** The points of a campaign are a deterministic function of its
spec (the seed fixes the algorithm's random stream, and the rows it is fed
are reproducible), so an interrupted campaign asks again for the same points
in the same order: a stored chunk whose points are exactly those asked for
is read instead of simulated; one that holds other points is refused
(the store of another algorithm or library version), never mixed in.

References
----------
docs/rare-events.md (the contract); docs/design.md §11 (chunks, store).
"""

from __future__ import annotations

import numpy as np

from .execute import JobRunner
from .jobs import run_chunk
from .store import StoreError

__all__ = ["PointRunner"]


class PointRunner:
    """Evaluate batches of perturbation points as runs of a campaign.

    Parameters
    ----------
    spec : campaigns.jobs.CampaignSpec
        Of a kind of :data:`campaigns.jobs.EXPLICIT_POINT_KINDS`; its
        ``chunk_size`` cuts every batch.
    store : campaigns.store.Store
    workers, scheduler
        See :class:`campaigns.execute.JobRunner`.
    extra : callable, optional
        Passed to :func:`campaigns.jobs.run_chunk` (further columns).
    progress : callable, optional
        ``progress(runs)`` after each chunk, stored or computed.

    Notes
    -----
    Use as a context manager: a Dask session is opened at the first chunk
    that must be computed and closed on exit (:class:`campaigns.execute.JobRunner`).
    """

    def __init__(self, spec, store, *, workers=None, scheduler=None, extra=None, progress=None):
        self.spec, self.store = spec, store
        #: The point columns of a row (the space's coordinate names).
        self.names = list(spec.schema.space)
        self.extra = extra
        self.progress = progress or (lambda runs: None)
        #: Run index of the next point.
        self.next_run = 0
        #: Runs simulated in this process (not read from the store).
        self.computed = 0
        self._runner = JobRunner(workers, scheduler)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self._runner.__exit__(*exc)

    def _stored(self, start, stop, points):
        """The stored rows of runs ``start .. stop-1`` if they are of ``points``, ``None`` if not stored."""
        if not self.store.done(start, stop):
            return None
        rows = self.store.read([(start, stop)])
        got = np.array([[r[n] for n in self.names] for r in rows], float).reshape(len(rows), -1)
        if not np.array_equal(got, points):
            raise StoreError("--out", str(self.store.out_dir),
                             f"its store holds other points for runs {start} .. {stop - 1} than this campaign "
                             "asks for (written by another version of the sampling library?); use another "
                             "folder, or --force")
        return rows

    def evaluate(self, points):
        """Simulate the runs of ``points`` (or read them from the store).

        Parameters
        ----------
        points : array_like, shape (n, dimension)
            In the space's units (:attr:`campaigns.space.Space.names` order).

        Returns
        -------
        list of dict
            One :func:`campaigns.jobs.run_chunk` row per point, in order; run
            indices ``next_run .. next_run + n - 1``.
        """
        points = np.asarray(points, float).reshape(len(points), len(self.names))
        first = self.next_run
        self.next_run += len(points)
        size = self.spec.chunk_size
        chunks = [(first + a, first + min(a + size, len(points))) for a in range(0, len(points), size)]
        results = {}
        todo = []
        for a, b in chunks:
            rows = self._stored(a, b, points[a - first:b - first])
            if rows is None:
                todo.append((a, b))
            else:
                results[a] = rows
                self.progress(b - a)

        def finished(chunk, rows):
            self.store.write(*chunk, rows)
            results[chunk[0]] = rows
            self.computed += chunk[1] - chunk[0]
            self.progress(chunk[1] - chunk[0])
        jobs = ((f"{self.spec.kind}-{self.store.key[:12]}-{a}-{b}", run_chunk,
                 (self.spec, a, b, points[a - first:b - first], self.extra), (a, b)) for a, b in todo)
        self._runner.run(jobs, finished)
        return [row for a, _ in chunks for row in results[a]]
