"""The resumable result store of a campaign: one file per finished chunk.

Layout inside the output folder::

    DIR/store/spec.json                 {"key": sha256 of the spec, "spec": ...}
    DIR/store/chunk-START-STOP.json     {"start", "stop", "sha256", "rows"}: runs START .. STOP-1

Every file is written atomically (:mod:`hybrid.atomic`): a chunk file is
either complete or absent, so after ``kill -9`` only the chunks in flight are
recomputed. Rows depend only on the spec and the run index
(:mod:`campaigns.jobs`), so a resumed campaign equals an uninterrupted one.
Dask keeps no results across sessions; this store is the persistence.

The store verifies itself (issue 17): atomic writes exclude a torn file but
not a file edited, truncated or swapped afterwards. A chunk records its range
and the SHA-256 of the canonical JSON of its rows (:func:`rows_digest`); a
chunk that does not verify (unreadable, wrong shape, wrong range, row count
or run indices not its range, checksum mismatch, or an older layout without
checksum) is named in one warning line on stderr and recomputed, never taken
as it is. A ``spec.json`` that cannot be read, or whose spec is not the one
its key names, is refused like another campaign's store (``--force``
discards it).

Nothing is written until the first chunk result arrives (:meth:`Store.open`):
a campaign refused or failing before any run (an unreachable scheduler)
leaves no folder behind, and a campaign replacing another spec's (``force``)
removes that campaign's outputs and store only then, outputs first and
``spec.json`` last, so that whatever a ``kill -9`` leaves is either the old
campaign, recognised as such, or the new one.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
from pathlib import Path

from hybrid import jsonio
from hybrid.atomic import OutputError, atomic_write_text, check_campaign_dir

__all__ = ["Store", "StoreError", "KeyedSpec", "CAMPAIGN_ENTRIES", "rows_digest", "chunk_problem"]

#: What a campaign writes at the top of its folder (ensemble, sweep; falsify's
#: DIR.partial holds the store alone): anything else there is someone's file,
#: and the folder is refused even with --force (issue 17).
CAMPAIGN_ENTRIES = ("store", "campaign.json", "runs.csv", "grid.csv", "summary.json", "report.html",
                    "report.md", "figures")

#: Name of the store folder inside the campaign folder, and of its spec file.
STORE_DIR = "store"
SPEC_FILE = "spec.json"
#: Keys of a chunk document, all required.
CHUNK_KEYS = ("start", "stop", "sha256", "rows")
#: Characters of a store key shown in messages (enough to tell two apart).
KEY_SHOWN = 12


class StoreError(OutputError):
    """An unusable output folder (field, value, rule; exit status 2)."""

    def __init__(self, field, value, rule):
        self.field, self.value, self.rule = field, value, rule
        super().__init__(f"{field} = {value!r}: {rule}")


class KeyedSpec:
    """The key of a spec that names its store: every campaign kind's spec derives from it.

    A subclass gives ``to_dict()`` (JSON-able, everything that decides its
    results); the key is the SHA-256 of its canonical JSON.
    """

    def key(self):
        """SHA-256 of the canonical JSON of :meth:`to_dict`: the name of the spec's store."""
        return jsonio.canonical_key(self.to_dict())


def _canonical(obj):
    """The one JSON text of ``obj`` a digest is taken of (sorted keys, no spaces, exact floats)."""
    return json.dumps(jsonio.to_jsonable(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def rows_digest(rows):
    """SHA-256 (hex) of the canonical JSON of a chunk's rows.

    The rows are first converted by :func:`hybrid.jsonio.to_jsonable`, the
    conversion the chunk file is written with, so the digest of the rows
    written equals that of the rows read back.
    """
    return hashlib.sha256(_canonical(rows).encode()).hexdigest()


def _reject_constant(name):
    # json.loads takes NaN/Infinity tokens by default; the store never writes them.
    raise ValueError(f"non-JSON constant {name}")


def _load(path):
    """The JSON document of a file, or ``(None, reason)`` when it cannot be read."""
    try:
        return json.loads(path.read_bytes().decode("utf-8"), parse_constant=_reject_constant), None
    except FileNotFoundError:
        return None, "missing"
    except OSError as exc:
        return None, f"unreadable: {exc.strerror or exc}"
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError, a NaN token
        return None, f"unreadable: not JSON ({exc})"


def chunk_problem(doc, start, stop, index_key="run"):
    """Why a chunk document does not verify as runs ``start .. stop-1``, or ``None``.

    Parameters
    ----------
    doc : object
        The parsed chunk file.
    start, stop : int
        The range its file name says.
    index_key : str
        The key of a row that holds its run index (``"trial"`` for falsification).

    Returns
    -------
    str or None
    """
    if isinstance(doc, list):
        return "no checksum: a chunk of an older store layout"
    if not isinstance(doc, dict) or any(k not in doc for k in CHUNK_KEYS):
        return f"wrong shape: not an object with {', '.join(CHUNK_KEYS)}"
    rows = doc["rows"]
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        return "wrong shape: rows is not a list of objects"
    if (doc["start"], doc["stop"]) != (start, stop):
        return f"wrong range: it records runs {doc['start']!r} .. {doc['stop']!r}, its name {start} .. {stop}"
    if len(rows) != stop - start:
        return f"{len(rows)} rows for runs {start} .. {stop - 1}"
    if [r.get(index_key) for r in rows] != list(range(start, stop)):
        return f"its {index_key} indices are not {start} .. {stop - 1}"
    try:
        digest = rows_digest(rows)
    except (TypeError, ValueError) as exc:
        return f"wrong shape: {exc}"
    if digest != doc["sha256"]:
        return "checksum mismatch: its rows were changed after they were stored"
    return None


class Store:
    """Chunk files of one campaign spec in ``out_dir/store``.

    Parameters
    ----------
    out_dir : path-like
        The campaign's output folder.
    spec : campaigns.jobs.CampaignSpec or campaigns.falsify.FalsifySpec
        Its ``kind`` names the command in warnings; its ``STORE_INDEX``
        (default ``"run"``) is the row key holding the run index.
    force : bool
        Discard a store of another spec, or one that cannot be read, with the
        campaign outputs beside it (else :class:`StoreError`); only when the
        first chunk is written (:meth:`open`).
    warn : callable, optional
        Called with each warning line; default: printed on stderr.

    Raises
    ------
    StoreError
        The folder holds another campaign's store or one whose ``spec.json``
        cannot be read, or is a non-empty folder that is not a campaign, and
        ``force`` is not set.
    """

    def __init__(self, out_dir, spec, force=False, warn=None):
        self.out_dir = Path(out_dir)
        self.dir = self.out_dir / STORE_DIR
        self.key = spec.key()
        self._spec_doc = {"key": self.key, "spec": spec.to_dict()}
        self._command = f"formation {getattr(spec, 'kind', 'campaign')}"
        self._index_key = getattr(spec, "STORE_INDEX", "run")
        self._warn = warn or (lambda line: print(line, file=sys.stderr, flush=True))
        self._warned = set()
        check_campaign_dir(self.out_dir, CAMPAIGN_ENTRIES)
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise StoreError("--out", str(out_dir), "exists and is not a folder")
        meta = self.dir / SPEC_FILE
        #: Whether the store on disk is this spec's (else created by :meth:`open`).
        self._opened = False
        #: Whether :meth:`open` must first remove another campaign's outputs and store.
        self._replace = False
        if self.dir.exists() or meta.exists():
            problem = self._spec_problem(meta)
            if problem is None:
                self._opened = True
            elif not force:
                raise StoreError("--out", str(out_dir), f"{meta} {problem}; use another folder, or --force "
                                 "discards that store and the outputs beside it")
            else:
                self._replace = True
        elif self.out_dir.exists() and any(self.out_dir.iterdir()):
            if not force:
                raise StoreError("--out", str(out_dir), "is a non-empty folder without a campaign store; "
                                 "use an empty or new folder, or --force")
            # Only campaign entries are there (check_campaign_dir): outputs that lost their store.
            self._replace = True

    def _spec_problem(self, meta):
        """Why ``spec.json`` is not this spec's (a phrase after its path), or ``None``."""
        doc, reason = _load(meta)
        if reason is not None:
            return f"cannot be read ({reason.removeprefix('unreadable: ')})"
        if not isinstance(doc, dict) or not isinstance(doc.get("key"), str) or "spec" not in doc:
            return "cannot be read (not an object with a key and a spec)"
        if doc["key"] != self.key:
            return (f"holds the results of another campaign spec (store key {doc['key'][:KEY_SHOWN]}, "
                    f"this one {self.key[:KEY_SHOWN]})")
        try:
            recorded = hashlib.sha256(_canonical(doc["spec"]).encode()).hexdigest()
        except (TypeError, ValueError):
            recorded = None
        if recorded != self.key:
            return "does not match: the spec recorded in it is not the one its key names (edited)"
        return None

    def open(self):
        """Make the store this spec's on disk (idempotent): called before the first chunk is written.

        When replacing another campaign (``force``), its outputs are removed
        first, then its chunks, and its ``spec.json`` last: a ``kill -9`` in
        between leaves a folder still recognised as the old campaign (refused
        again without ``force``), never old outputs beside new results.
        """
        if self._opened:
            return
        if self._replace:
            for name in CAMPAIGN_ENTRIES:
                if name != STORE_DIR:
                    _remove(self.out_dir / name)
            if self.dir.is_dir():
                for entry in self.dir.iterdir():
                    if entry.name != SPEC_FILE:
                        _remove(entry)
            _remove(self.dir / SPEC_FILE)
            _remove(self.dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.dir / SPEC_FILE, jsonio.dumps(self._spec_doc) + "\n")
        self._opened, self._replace = True, False

    def _path(self, start, stop):
        return self.dir / f"chunk-{start:08d}-{stop:08d}.json"

    def _verified(self, start, stop):
        """``(rows, None)`` of a chunk that verifies, else ``(None, reason)``."""
        if not self._opened:
            return None, "missing"  # no store of this spec yet: nothing of it is stored
        doc, reason = _load(self._path(start, stop))
        if reason is None:
            reason = chunk_problem(doc, start, stop, self._index_key)
        return (doc["rows"], None) if reason is None else (None, reason)

    def done(self, start, stop):
        """Whether the chunk of runs ``start .. stop-1`` is stored and verifies.

        A chunk file that does not verify is named in one warning line (once
        per store object) and reported not done, so that it is recomputed and
        overwritten.
        """
        rows, reason = self._verified(start, stop)
        if reason is not None and reason != "missing" and (start, stop) not in self._warned:
            self._warned.add((start, stop))
            self._warn(f"{self._command}: warning: store chunk {self._path(start, stop)} does not verify "
                       f"({reason}); recomputing")
        return rows is not None

    def write(self, start, stop, rows):
        """Store the rows of a finished chunk (atomically), with its range and checksum.

        Raises
        ------
        ValueError
            The rows are not those of runs ``start .. stop-1`` (a bug of the
            chunk function: stored, they would be recomputed forever).
        """
        rows = jsonio.to_jsonable(rows)
        doc = {"start": start, "stop": stop, "sha256": rows_digest(rows), "rows": rows}
        problem = chunk_problem(doc, start, stop, self._index_key)
        if problem is not None:
            raise ValueError(f"chunk {start} .. {stop}: {problem}")
        self.open()
        atomic_write_text(self._path(start, stop), jsonio.dumps(doc, indent=None) + "\n")

    def read(self, chunks):
        """The rows of the given chunks, in run order.

        Parameters
        ----------
        chunks : sequence of (int, int)

        Returns
        -------
        list of dict

        Raises
        ------
        StoreError
            A chunk that does not verify (changed since :meth:`done` said it
            did): never fewer or other rows than the runs asked for.
        """
        rows = []
        for start, stop in chunks:
            got, reason = self._verified(start, stop)
            if reason is not None:
                raise StoreError("store chunk", str(self._path(start, stop)),
                                 f"does not verify ({reason}); run the same command again to recompute it")
            rows += got
        return rows


def _remove(path):
    """Remove a file or a folder tree if it is there."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)
