"""Running the jobs of a campaign: in-process, on a LocalCluster, or on a scheduler.

:class:`JobRunner` is the one runner of every job of the campaigns: the
chunks of ensembles and sweeps (:func:`execute`), the chunks of given points
(:class:`campaigns.points.PointRunner`) and falsification trials
(:func:`campaigns.falsify.run_falsification`). ``workers=1`` (without
``scheduler``) runs every job in this process, without Dask. Otherwise the
jobs are Dask tasks: on a
``dask.distributed.LocalCluster`` of ``workers`` single-threaded worker
processes (default: one per core), or on the cluster of an existing
scheduler (``scheduler="tcp://HOST:PORT"``). Every finished chunk is written
to the store as it arrives, so an interrupted campaign resumes where it
stopped. A worker that dies mid-task is replaced by the scheduler and its
chunks rerun (Dask's ``allowed-failures``); a chunk is stored once, from the
client, so nothing is duplicated.

**Bounded.** The chunks of a campaign are a lazy sequence (:class:`Chunks`)
and at most a few per worker are submitted at a time, so memory does not
grow with the number of runs; :func:`check_campaign_size` refuses, before
any work, more than :data:`MAX_CAMPAIGN_RUNS` runs without ``--yes``, with
an estimate of their time and memory.

**Failures are one line** (:class:`SchedulerError`, exit status 2, finished
chunks kept): a scheduler that does not answer within
:data:`CONNECT_TIMEOUT_S` (silent, or speaking another protocol), one lost
mid-campaign (silent for :data:`HEARTBEAT_TIMEOUT_S`, or its connection
closed), and a cluster left without workers for :data:`NO_WORKERS_TIMEOUT_S`.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import os
import time
from collections.abc import Sequence

from tqdm import tqdm

from .space import SpaceError

__all__ = ["MAX_SWEEP_POINTS", "MAX_SWEEP_RUNS",
           "Chunks", "chunks_of", "execute", "JobRunner", "run_tasks", "dask_session", "SchedulerError",
           "CONNECT_TIMEOUT_S", "HEARTBEAT_TIMEOUT_S", "NO_WORKERS_TIMEOUT_S",
           "MAX_CAMPAIGN_RUNS", "WORKER_ENVIRON_UNSET", "check_campaign_size", "estimate_campaign"]

#: Seconds to wait for ``--scheduler ADDRESS`` before giving up: a reachable
#: scheduler answers in milliseconds; an unreachable one must fail fast.
CONNECT_TIMEOUT_S = 5
#: Seconds beyond :data:`CONNECT_TIMEOUT_S` given to Dask to report its own
#: connection error before the attempt is abandoned.
CONNECT_GRACE_S = 1
#: Seconds a connection to the scheduler may stay silent mid-campaign
#: (Dask's ``distributed.comm.timeouts.tcp``, 30 s by default): the scheduler
#: answers the client's heartbeats every few seconds; Dask needs at least 11 s (it
#: spreads the kernel's keep-alive over 10 probes).
HEARTBEAT_TIMEOUT_S = 15
#: Seconds a campaign waits with unfinished chunks and no worker at all
#: before it gives up (a worker that restarts comes back within seconds).
NO_WORKERS_TIMEOUT_S = 20
#: Seconds between two looks at the futures (and at the workers): the client
#: notices Ctrl-C, a lost scheduler or an empty cluster within this.
POLL_S = 0.5
#: Seconds given to closing the client and the cluster, so that Ctrl-C is not
#: held up by a scheduler that is gone.
CLOSE_TIMEOUT_S = 5
#: Chunks submitted per worker thread at a time (one running, one queued):
#: the others wait lazily in :class:`Chunks`, not as futures.
IN_FLIGHT_PER_WORKER = 2
#: Fewest chunks in flight whatever the cluster reports.
MIN_IN_FLIGHT = 4
#: Runs of one campaign allowed without ``--yes``: 10**5 sampled ``paper``
#: runs of 60 s take hours on two cores and their rows about a gigabyte.
MAX_CAMPAIGN_RUNS = 100_000
#: Grid points of a sweep allowed without ``--yes``: the margins of 10**6
#: points take about a second, but with one margin column per condition
#: grid.csv reaches ~80 MB at 10**5 points already.
MAX_SWEEP_POINTS = 100_000
#: Simulated runs of a sweep (points x runs) allowed without ``--yes``: about
#: ten minutes of sampled ``paper`` runs on two cores.
MAX_SWEEP_RUNS = 2_000
#: Seconds of one run per (sample x follower), measured on ``paper`` runs on a
#: 2-core machine: sampled runs in batches of 32 (60 s, 3 followers: ~0.1 s),
#: continuous runs one by one (7-56 s, ~20 s typical).
SECONDS_PER_SAMPLE_FOLLOWER = {"sampled": 5e-6, "continuous": 1e-3}
#: What Dask's nanny would set in every worker it spawns and the local
#: cluster leaves unset (``distributed.nanny.pre-spawn-environ``; a value
#: the user exported is kept). ``MALLOC_TRIM_THRESHOLD_`` set at all turns
#: off glibc's dynamic mmap threshold, so every array above 128 KiB (a 60 s
#: ``paper`` signal of 3 followers is 144 KB) is mapped and unmapped afresh:
#: the reduction of 64 sampled ``paper`` runs took 1.55 s of CPU with Dask's
#: 65536 against 0.97 s without (3 alternations, 2-core x86_64, issue 19).
#: A worker's memory stays bounded by its chunk (:func:`campaigns.jobs.chunk_size_for`),
#: as in this process.
WORKER_ENVIRON_UNSET = ("MALLOC_TRIM_THRESHOLD_",)
#: Bytes a finished run holds in the client: its ``runs.csv`` row (about a
#: hundred verdict columns as Python objects) in the list the outputs are built from.
BYTES_PER_RUN = 20_000


class SchedulerError(ConnectionError):
    """No usable Dask scheduler or cluster (exit status 2; stored chunks are kept)."""


class Chunks(Sequence):
    """The ``(start, stop)`` run ranges of a campaign, computed on demand.

    A sequence like the list it replaces (``len``, indexing, iteration), of
    constant size: a campaign of 10**9 runs no longer lists its chunks.

    Parameters
    ----------
    runs : int
    chunk_size : int
    """

    def __init__(self, runs, chunk_size):
        self.runs, self.chunk_size = int(runs), int(chunk_size)

    def __len__(self):
        return -(-self.runs // self.chunk_size)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        n = len(self)
        k = k + n if k < 0 else k
        if not 0 <= k < n:
            raise IndexError(k)
        start = k * self.chunk_size
        return start, min(start + self.chunk_size, self.runs)

    def __iter__(self):
        for start in range(0, self.runs, self.chunk_size):
            yield start, min(start + self.chunk_size, self.runs)

    def __eq__(self, other):
        return list(self) == list(other) if isinstance(other, (list, tuple, Chunks)) else NotImplemented

    def __repr__(self):
        return f"Chunks(runs={self.runs}, chunk_size={self.chunk_size})"


def chunks_of(runs, chunk_size):
    """The ``(start, stop)`` run ranges of a campaign of ``runs`` runs (a lazy :class:`Chunks`)."""
    return Chunks(runs, chunk_size)


def estimate_campaign(runs, base, semantics=None):
    """Time and memory of ``runs`` runs of ``base``, from the scenario alone.

    Returns
    -------
    (float, float)
        Seconds on this machine's cores (:data:`SECONDS_PER_SAMPLE_FOLLOWER`,
        divided among ``os.cpu_count()`` workers) and bytes of the rows the
        client keeps (:data:`BYTES_PER_RUN`).
    """
    semantics = semantics or base.semantics
    samples = base.duration / base.params["t_s"] + 1
    per_run = samples * max(1, base.n_followers) * SECONDS_PER_SAMPLE_FOLLOWER.get(semantics, 1e-3)
    return runs * per_run / (os.cpu_count() or 1), runs * BYTES_PER_RUN


def _duration_text(seconds):
    for unit, size in (("days", 86400), ("h", 3600), ("min", 60)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def check_campaign_size(field, runs, base, semantics=None, yes=False, limit=MAX_CAMPAIGN_RUNS, remedy="--yes"):
    """Refuse, before any work, a campaign of more than ``limit`` runs without ``yes``.

    Parameters
    ----------
    field : str
        The option named in the error (``--runs``, ``--ensemble``, ``--budget x --trials``).
    runs : int
    base : formation_model.Scenario
    semantics : str, optional
    yes : bool
        ``--yes``: the user accepts the estimate.
    limit : int
    remedy : str
        What lifts the limit (``--yes``; ``formation report`` has none and
        names ``formation ensemble --yes``).

    Raises
    ------
    campaigns.space.SpaceError
        With the estimate (runs x seconds per run, memory) and ``--yes``.
    """
    if yes or runs <= limit:
        return
    seconds, nbytes = estimate_campaign(runs, base, semantics)
    per_run = seconds * (os.cpu_count() or 1) / runs
    raise SpaceError(field, runs, f"more than {limit} runs need {remedy}: about {runs:.3g} runs x "
                     f"{per_run:.2g} s = {_duration_text(seconds)} on {os.cpu_count() or 1} cores and "
                     f"{nbytes / 1e9:.3g} GB of results")


def _configure_dask():
    """Connection and heartbeat timeouts of this process's Dask comms (named constants, not defaults)."""
    import dask

    dask.config.set({"distributed.comm.timeouts.connect": f"{CONNECT_TIMEOUT_S}s",
                     "distributed.comm.timeouts.tcp": f"{HEARTBEAT_TIMEOUT_S}s"})


def _unusable(scheduler, exc):
    return SchedulerError(f"--scheduler = {scheduler!r}: no Dask scheduler answered within {CONNECT_TIMEOUT_S} s "
                          f"({type(exc).__name__}: {' '.join(str(exc).split())[:120]}); start one with "
                          "'dask scheduler' and 'dask worker ADDRESS'")


def _connect(Client, scheduler):
    """``Client(scheduler)`` within :data:`CONNECT_TIMEOUT_S`, whatever answers at the address.

    Dask's own timeout does not cover a peer that accepts the connection and
    never answers the handshake (the client waited as long as the peer kept
    the socket open), so the connection is made in a thread that is given up
    at the deadline.
    """
    import threading

    result = {}

    def connect():
        try:
            result["client"] = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            result["error"] = exc

    thread = threading.Thread(target=connect, name="formation-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_TIMEOUT_S + CONNECT_GRACE_S)
    if "client" in result:
        return result["client"]
    exc = result.get("error", TimeoutError(f"no answer within {CONNECT_TIMEOUT_S} s"))
    if isinstance(exc, (KeyboardInterrupt, SystemExit)):
        raise exc
    # Any failure to connect is the address's: nothing listening (OSError), a silent peer
    # (TimeoutError), another protocol (ValueError, MemoryError of a garbage frame length, ...).
    raise _unusable(scheduler, exc) from None


def _client(workers, scheduler):
    """A Dask client (and the LocalCluster it owns, or None).

    Raises
    ------
    SchedulerError
        No scheduler answering at ``scheduler`` within :data:`CONNECT_TIMEOUT_S`:
        nothing listening, a server that accepts and stays silent, or one that
        speaks another protocol (Dask then reads garbage as a frame length and
        fails to allocate exabytes).
    """
    _configure_dask()
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        return _connect(Client, scheduler), None
    from distributed.deploy.spec import SpecCluster

    n = workers or os.cpu_count() or 1
    before = set(SpecCluster._instances)
    try:
        # The scheduler serves HTTP whatever dashboard_address says (None: the default :8787, and a
        # UserWarning on stderr when another cluster of this machine holds it): a free local port.
        # The nanny reads its pre-spawn environment when it is made: None drops a variable from it.
        unset = {f"distributed.nanny.pre-spawn-environ.{name}": None for name in WORKER_ENVIRON_UNSET}
        with dask.config.set(unset):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
        return Client(cluster), cluster
    except BaseException:
        # Ctrl-C during start-up: the half-built cluster is not ours to name yet, but Dask's
        # atexit hook would close it and print a traceback (a worker still in Status.init).
        for half_built in set(SpecCluster._instances) - before:
            _close(None, half_built)
        raise


@contextlib.contextmanager
def dask_session(workers, scheduler):
    """A Dask client for a campaign (:func:`_client`), closed on the way out
    (:func:`_close`), with the client's reconnect tracebacks kept off stderr
    (a lost scheduler is one line from :func:`run_tasks`)."""
    client, cluster = _client(workers, scheduler)
    # after the client: importing distributed (in _client) configures its loggers
    client_log = logging.getLogger("distributed.client")
    level = client_log.level
    client_log.setLevel(logging.CRITICAL)
    try:
        yield client
    finally:
        _close(client, cluster)
        client_log.setLevel(level)


def _close(client, cluster):
    """Close the client and its cluster within :data:`CLOSE_TIMEOUT_S` each, whatever state they are in."""
    for thing in (client, cluster):
        if thing is None:
            continue
        try:
            thing.close(timeout=CLOSE_TIMEOUT_S)
        except BaseException:  # noqa: BLE001 - a lost scheduler, a second Ctrl-C: the first error says it
            pass
    if cluster is not None:
        from distributed.deploy.spec import SpecCluster

        # Closed or not, it is done with: Dask's atexit hook must not close it again (and print
        # "Exception ignored in atexit callback" with a traceback after our one line).
        SpecCluster._instances.discard(cluster)


def _lost(scheduler, what):
    where = f"--scheduler = {scheduler!r}" if scheduler is not None else "--workers"
    return SchedulerError(f"{where}: {what}; finished chunks are kept in the store, run the same command "
                          "again to resume")


def _in_flight(client):
    try:
        threads = sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values())
    except Exception:  # noqa: BLE001 - the first wait will report a lost scheduler
        threads = 0
    return max(MIN_IN_FLIGHT, IN_FLIGHT_PER_WORKER * threads)


def _n_workers(client):
    return len(client.scheduler_info().get("workers", {}))


class JobRunner:
    """Where the jobs of a campaign run: the one runner of chunks, given points and falsification trials.

    ``workers=1`` without ``scheduler`` runs every job in this process,
    without Dask; otherwise each job is a Dask task (:func:`run_tasks`) on a
    LocalCluster of ``workers`` processes or on ``scheduler``'s cluster, the
    session opened at the first job (or by :meth:`connect`) and closed on
    exit. A job is ``(key, fn, args, tag)``: ``fn(*args)`` runs in this
    process or under the task key ``key`` on a worker, so ``fn`` and ``args``
    are picklable; ``finished(tag, result)`` gets each result, in this
    process, in completion order.

    Parameters
    ----------
    workers : int or None
        ``1``: in-process; ``None``: one Dask worker process per core.
    scheduler : str or None
        Address of an existing Dask scheduler (overrides ``workers``).

    Notes
    -----
    Use as a context manager (:func:`dask_session` is entered on it).
    """

    def __init__(self, workers=None, scheduler=None):
        self.workers, self.scheduler = workers, scheduler
        self._stack = contextlib.ExitStack()
        self._client = None

    @property
    def in_process(self):
        """Whether jobs run in this process (no Dask)."""
        return self.workers == 1 and self.scheduler is None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._stack.close()
        return False

    def connect(self):
        """Open the Dask session now (nothing in-process).

        Raises
        ------
        SchedulerError
            No scheduler answering (:func:`_client`).
        """
        if not self.in_process and self._client is None:
            self._client = self._stack.enter_context(dask_session(self.workers, self.scheduler))

    def run(self, jobs, finished):
        """Run jobs and hand each result to ``finished``.

        Parameters
        ----------
        jobs : iterable of (key, fn, args, tag)
        finished : callable
            ``finished(tag, result)``.

        Returns
        -------
        int
            Number of jobs run.

        Raises
        ------
        SchedulerError
            See :func:`run_tasks`; what ``finished`` stored is kept.
        """
        jobs = iter(jobs)
        if self.in_process:
            done = 0
            for _, fn, args, tag in jobs:
                finished(tag, fn(*args))
                done += 1
            return done
        first = next(jobs, None)
        if first is None:
            return 0
        self.connect()
        return run_tasks(self._client, self.scheduler, itertools.chain([first], jobs), finished)


def execute(spec, chunks, store, *, workers=None, scheduler=None, progress=True):
    """Run the chunks that are not stored yet and store their rows.

    Parameters
    ----------
    spec : campaigns.jobs.CampaignSpec
    chunks : Chunks or list of (int, int)
        All chunks of the campaign; stored ones are skipped (read lazily).
    store : campaigns.store.Store
    workers, scheduler
        See :class:`JobRunner`.
    progress : bool
        tqdm bar (runs, with rate and ETA) on stderr.

    Returns
    -------
    int
        Number of chunks computed in this call.

    Raises
    ------
    SchedulerError
        Unreachable scheduler, lost scheduler, no workers left (finished
        chunks stay in the store).
    KeyboardInterrupt
        Propagated after closing the cluster; stored chunks stay valid.
    """
    bar = None
    skipped = 0

    def stored_skipped():
        # One lazy pass: stored chunks are counted (and shown on the bar) as they are met.
        nonlocal skipped
        for start, stop in chunks:
            if not store.done(start, stop):
                yield start, stop
            elif bar is None:
                skipped += stop - start
            else:
                bar.update(stop - start)

    todo = stored_skipped()
    first = next(todo, None)
    if first is None:
        return 0
    total = chunks.runs if isinstance(chunks, Chunks) else sum(b - a for a, b in chunks)

    def jobs():
        for start, stop in itertools.chain([first], todo):
            # The spec (a few kB, its parsed space with it) travels inside every task rather than as
            # scattered data: a scattered copy dies with the worker holding it, and cannot be recomputed.
            yield f"chunk-{store.key[:12]}-{start}-{stop}", run_chunk, (spec, start, stop), (start, stop)

    def finished(chunk, rows):
        store.write(*chunk, rows)
        bar.update(chunk[1] - chunk[0])

    with JobRunner(workers, scheduler) as runner:
        # Connect before the bar appears: an unreachable scheduler is one error line.
        runner.connect()
        bar = tqdm(total=total, initial=skipped, unit="run", desc=spec.kind, disable=not progress,
                   dynamic_ncols=True)
        try:
            return runner.run(jobs(), finished)
        finally:
            bar.close()


def run_chunk(*args, **kwargs):
    """:func:`campaigns.jobs.run_chunk`, imported when a chunk runs.

    campaigns.jobs brings the model, the registry and sympy (through
    proofs): the command line imports this module for its limits and must
    not pay for them (issue 19). A Dask task names this function, and the
    worker imports jobs at its first chunk.
    """
    from .jobs import run_chunk as run

    return run(*args, **kwargs)


def run_tasks(client, scheduler, tasks, finished):
    """Run tasks on Dask a few at a time, watching the scheduler and the workers.

    The one Dask loop of campaigns (:class:`JobRunner`'s, for chunks, given
    points and falsification trials): at most :func:`_in_flight` tasks are submitted at once (a
    campaign of 10**9 runs lists no more than that), results are handed to
    ``finished`` as they complete, and every :data:`POLL_S` without a result
    the client's connection and the worker count are looked at.

    Parameters
    ----------
    client : distributed.Client
    scheduler : str or None
        The address, for the messages.
    tasks : iterator of (key, fn, args, tag)
        ``fn(*args)`` is submitted under ``key``.
    finished : callable
        ``finished(tag, result)``, in completion order.

    Returns
    -------
    int
        Number of tasks run.

    Raises
    ------
    SchedulerError
        The scheduler lost, or no worker for :data:`NO_WORKERS_TIMEOUT_S`:
        one line; what ``finished`` stored is kept.
    """
    from concurrent.futures import CancelledError

    from dask.distributed import wait

    limit = _in_flight(client)
    futures = {}
    done = 0
    no_workers_since = None

    def submit():
        for key, fn, args, tag in tasks:
            futures[client.submit(fn, *args, pure=False, key=key)] = tag
            if len(futures) >= limit:
                return

    submit()
    try:
        while futures:
            try:
                ready, _ = wait(list(futures), timeout=POLL_S, return_when="FIRST_COMPLETED")
            except TimeoutError:  # nothing finished within POLL_S: look at the scheduler and workers
                ready = ()
            for fut in ready:
                finished(futures.pop(fut), fut.result())
                done += 1
            if ready:
                no_workers_since = None
                submit()
                continue
            if client.status not in ("running", "connecting"):
                raise _lost(scheduler, f"the connection to the scheduler was lost ({client.status})")
            if _n_workers(client) == 0:
                no_workers_since = no_workers_since or time.monotonic()
                if time.monotonic() - no_workers_since > NO_WORKERS_TIMEOUT_S:
                    raise _lost(scheduler, f"no worker left for {NO_WORKERS_TIMEOUT_S} s")
            else:
                no_workers_since = None
    except (CancelledError, OSError, TimeoutError) as exc:
        if isinstance(exc, SchedulerError):
            raise
        raise _lost(scheduler, f"the scheduler was lost ({type(exc).__name__})") from None
    return done
