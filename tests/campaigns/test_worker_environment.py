"""The local cluster's workers allocate like this process: no ``MALLOC_TRIM_THRESHOLD_`` from Dask.

Dask's nanny sets ``MALLOC_TRIM_THRESHOLD_=65536`` in every worker it spawns
(``distributed.nanny.pre-spawn-environ``). Setting it at all turns off
glibc's dynamic mmap threshold, so every array above 128 KiB (a 60 s
``paper`` signal of 3 followers is 144 KB) is mapped and unmapped afresh:
the reduction of a chunk took 1.55 s of CPU against 0.97 s without it (64
sampled ``paper`` runs, 3 alternations, issue 19), and a worker's chunks
ran slower than the same chunks in this process. The campaigns' local
cluster (:func:`campaigns.execute._client`) leaves it unset; one worker
process on 127.0.0.1, closed within the test.
"""

from __future__ import annotations

import os

from campaigns.execute import dask_session


def _environment():
    return os.environ.get("MALLOC_TRIM_THRESHOLD_"), os.environ.get("OMP_NUM_THREADS")


def test_local_workers_have_no_malloc_trim_threshold():
    with dask_session(1, None) as client:
        (trim, omp), = client.run(_environment).values()
    assert trim is None
    # the rest of Dask's pre-spawn environment is kept (one thread per BLAS)
    assert omp == "1"
