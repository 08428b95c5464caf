"""Parameters of a batch of runs, and chunks of runs.

In batched sampled-data simulation (`simulate_batch`, docs/design.md §5) the
callbacks of a ``System(..., batched=True)`` receive the parameters of all
runs still active as one `BatchParams`: a read-only mapping whose values are
the runs' values stacked along a leading axis.
"""

from collections.abc import Mapping

import numpy as np

__all__ = ["BatchParams", "chunks"]


class BatchParams(Mapping):
    """The parameter dicts of ``m`` runs, read key by key as stacked arrays.

    Parameters
    ----------
    runs : sequence of dict
        One parameter dict per run, in batch order.
    index : array_like of int, optional
        Position of each run in the original batch (default ``0..m-1``).

    Notes
    -----
    ``p[key]`` is ``np.asarray([run[key] for run in runs])`` (shape
    ``(m, ...)``) when the values stack into a numeric array; otherwise (text,
    dicts, values of different shapes) it is the tuple of the per-run values.
    Stacked arrays are computed once per key and are read-only, since
    callbacks never modify ``p`` (rule 5 of `hybrid.automaton`). The keys are
    those of the first run; every run must have the same keys.
    """

    def __init__(self, runs, index=None):
        self._runs = tuple(runs)
        if not self._runs:
            raise ValueError("BatchParams runs: at least one run is needed")
        keys = list(self._runs[0])
        for b, run in enumerate(self._runs):
            if set(run) != set(keys):
                missing = sorted(set(keys) ^ set(run))
                raise ValueError(f"BatchParams runs[{b}]: keys differ from runs[0] ({missing}); "
                                 "every run of a batch needs the same parameter names")
        self._keys = keys
        self.index = np.arange(len(self._runs)) if index is None else np.asarray(index, dtype=np.int64)
        self._stacked = {}

    @property
    def runs(self):
        """The per-run parameter dicts (tuple of length `n_runs`)."""
        return self._runs

    @property
    def n_runs(self):
        """Number of runs ``m`` (the leading axis of every stacked value)."""
        return len(self._runs)

    def __getitem__(self, key):
        try:
            return self._stacked[key]
        except KeyError:
            pass
        values = [run[key] for run in self._runs]
        stacked = tuple(values)
        if not any(isinstance(v, (str, bytes, dict)) for v in values):
            try:
                arr = np.asarray(values)
            except ValueError:          # ragged: values of different shapes
                arr = None
            if arr is not None and arr.dtype.kind in "biuf":
                arr.flags.writeable = False
                stacked = arr
        self._stacked[key] = stacked
        return stacked

    def __iter__(self):
        return iter(self._keys)

    def __len__(self):
        return len(self._keys)

    def take(self, rows):
        """The sub-batch of the runs at positions ``rows`` of this batch."""
        rows = np.asarray(rows, dtype=np.int64)
        return BatchParams([self._runs[r] for r in rows], self.index[rows])

    def __repr__(self):
        return f"BatchParams(n_runs={self.n_runs}, keys={self._keys})"


def chunks(n_runs, size):
    """Index ranges that split ``n_runs`` runs into chunks of at most ``size``.

    Simulating chunk by chunk and reducing each chunk's traces before the
    next keeps memory at about ``size`` traces.

    Yields
    ------
    range
    """
    if int(size) != size or size < 1:
        raise ValueError(f"chunks size: {size!r} must be an integer >= 1")
    if int(n_runs) != n_runs or n_runs < 0:
        raise ValueError(f"chunks n_runs: {n_runs!r} must be an integer >= 0")
    for start in range(0, int(n_runs), int(size)):
        yield range(start, min(start + int(size), int(n_runs)))
