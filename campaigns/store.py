"""The resumable result store of a campaign: one file per finished chunk.

Layout inside the output folder::

    DIR/store/spec.json                 {"key": sha256 of the spec, "spec": ...}
    DIR/store/chunk-START-STOP.json     the rows of runs START .. STOP-1

Every file is written atomically (:mod:`hybrid.atomic`): a chunk file is
either complete or absent, so after ``kill -9`` only the chunks in flight are
recomputed. Rows depend only on the spec and the run index
(:mod:`campaigns.jobs`), so a resumed campaign equals an uninterrupted one.
Dask keeps no results across sessions; this store is the persistence.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from hybrid import jsonio
from hybrid.atomic import OutputError, atomic_write_text

__all__ = ["Store", "StoreError"]


class StoreError(OutputError):
    """An unusable output folder (field, value, rule; exit status 2)."""

    def __init__(self, field, value, rule):
        self.field, self.value, self.rule = field, value, rule
        super().__init__(f"{field} = {value!r}: {rule}")


class Store:
    """Chunk files of one campaign spec in ``out_dir/store``.

    Parameters
    ----------
    out_dir : path-like
        The campaign's output folder.
    spec : campaigns.jobs.CampaignSpec
    force : bool
        Discard a store of another spec (else :class:`StoreError`).

    Raises
    ------
    StoreError
        The folder holds another campaign's store, or is a non-empty folder
        that is not a campaign, and ``force`` is not set.
    """

    def __init__(self, out_dir, spec, force=False):
        self.out_dir = Path(out_dir)
        self.dir = self.out_dir / "store"
        self.key = spec.key()
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise StoreError("--out", str(out_dir), "exists and is not a folder")
        meta = self.dir / "spec.json"
        if meta.exists():
            found = json.loads(meta.read_text()).get("key")
            if found != self.key:
                if not force:
                    raise StoreError("--out", str(out_dir), "holds the results of another campaign spec "
                                     f"(store key {found[:12]}, this one {self.key[:12]}); "
                                     "use another folder or --force to discard them")
                shutil.rmtree(self.dir)
        elif self.out_dir.exists() and any(self.out_dir.iterdir()) and not force:
            raise StoreError("--out", str(out_dir), "is a non-empty folder without a campaign store; "
                             "use an empty or new folder, or --force")
        self.dir.mkdir(parents=True, exist_ok=True)
        if not meta.exists():
            atomic_write_text(meta, jsonio.dumps({"key": self.key, "spec": spec.to_dict()}) + "\n")

    def _path(self, start, stop):
        return self.dir / f"chunk-{start:08d}-{stop:08d}.json"

    def done(self, start, stop):
        """Whether the chunk of runs ``start .. stop-1`` is stored."""
        return self._path(start, stop).exists()

    def write(self, start, stop, rows):
        """Store the rows of a finished chunk (atomically)."""
        atomic_write_text(self._path(start, stop), jsonio.dumps(rows, indent=None) + "\n")

    def read(self, chunks):
        """The rows of the given chunks, in run order.

        Parameters
        ----------
        chunks : sequence of (int, int)

        Returns
        -------
        list of dict
        """
        rows = []
        for start, stop in chunks:
            rows += json.loads(self._path(start, stop).read_text())
        return rows
