"""Running the chunks of a campaign: in-process, on a LocalCluster, or on a scheduler.

``workers=1`` (without ``scheduler``) runs every chunk in this process,
without Dask. Otherwise the chunks are Dask tasks: on a
``dask.distributed.LocalCluster`` of ``workers`` single-threaded worker
processes (default: one per core), or on the cluster of an existing
scheduler (``scheduler="tcp://HOST:PORT"``). Every finished chunk is written
to the store as it arrives, so an interrupted campaign resumes where it
stopped. A worker that dies mid-task is replaced by the scheduler and its
chunks rerun (Dask's ``allowed-failures``); a chunk is stored once, from the
client, so nothing is duplicated.
"""

from __future__ import annotations

import logging
import os

from tqdm import tqdm

from .jobs import run_chunk

__all__ = ["chunks_of", "execute", "SchedulerError", "CONNECT_TIMEOUT_S"]

#: Seconds to wait for ``--scheduler ADDRESS`` before giving up: a reachable
#: scheduler answers in milliseconds; an unreachable one must fail fast.
CONNECT_TIMEOUT_S = 5


class SchedulerError(ConnectionError):
    """No Dask scheduler at the given address (exit status 2)."""


def chunks_of(runs, chunk_size):
    """The ``(start, stop)`` run ranges of a campaign of ``runs`` runs."""
    return [(s, min(s + chunk_size, runs)) for s in range(0, runs, chunk_size)]


def _client(workers, scheduler):
    """A Dask client (and the LocalCluster it owns, or None)."""
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, timeout=CONNECT_TIMEOUT_S), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerError(f"--scheduler = {scheduler!r}: no Dask scheduler reachable within "
                                 f"{CONNECT_TIMEOUT_S} s ({type(exc).__name__}: {exc}); start one with "
                                 "'dask scheduler' and 'dask worker ADDRESS'") from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def execute(spec, chunks, store, *, workers=None, scheduler=None, progress=True):
    """Run the chunks that are not stored yet and store their rows.

    Parameters
    ----------
    spec : campaigns.jobs.CampaignSpec
    chunks : list of (int, int)
        All chunks of the campaign; stored ones are skipped.
    store : campaigns.store.Store
    workers : int or None
        ``1``: in-process; ``None``: one Dask worker process per core.
    scheduler : str or None
        Address of an existing Dask scheduler (overrides ``workers``).
    progress : bool
        tqdm bar (runs, with rate and ETA) on stderr.

    Returns
    -------
    int
        Number of chunks computed in this call.

    Raises
    ------
    SchedulerError
        Unreachable scheduler.
    KeyboardInterrupt
        Propagated after closing the cluster; stored chunks stay valid.
    """
    todo = [c for c in chunks if not store.done(*c)]
    if not todo:
        return 0
    spec_dict = spec.to_dict()
    total = sum(b - a for a, b in chunks)
    in_process = workers == 1 and scheduler is None
    # Connect before the bar appears: an unreachable scheduler is one error line.
    client, cluster = (None, None) if in_process else _client(workers, scheduler)
    bar = tqdm(total=total, initial=total - sum(b - a for a, b in todo), unit="run", desc=spec.kind,
               disable=not progress, dynamic_ncols=True)
    try:
        if in_process:
            for start, stop in todo:
                store.write(start, stop, run_chunk(spec_dict, start, stop))
                bar.update(stop - start)
            return len(todo)
        from dask.distributed import as_completed

        # The spec (a few kB) travels inside every task rather than as scattered data: a
        # scattered copy dies with the worker holding it, and cannot be recomputed.
        futures = {client.submit(run_chunk, spec_dict, start, stop, pure=False,
                                 key=f"chunk-{store.key[:12]}-{start}-{stop}"): (start, stop)
                   for start, stop in todo}
        for fut in as_completed(futures):
            start, stop = futures[fut]
            store.write(start, stop, fut.result())
            bar.update(stop - start)
        return len(todo)
    finally:
        bar.close()
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
