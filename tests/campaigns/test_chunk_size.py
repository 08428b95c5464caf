"""Runs per chunk (issue 19): sampled chunks sized by an estimate of their memory, continuous ones by work.

The estimate itself is a fit of measured peaks (campaigns.jobs); these tests
hold the rule built on it: a worker's estimated peak stays below
``WORKER_MEMORY_BYTES`` at any duration, shorter runs never get smaller
chunks, and continuous chunk sizes are those of ``CHUNK_SAMPLES``.
"""

import math

import pytest

from campaigns import jobs
from formation_model import scenario

#: Durations [s] from a test's few seconds to an hour of simulated time.
DURATIONS = [2.0, 30.0, 60.0, 120.0, 600.0, 3600.0]


def _paper(duration):
    return scenario.load("paper", overrides={"duration": duration})


def test_sampled_paper_chunk_is_the_batch_size():
    assert jobs.chunk_size_for(_paper(60.0), "sampled") == jobs.SAMPLED_CHUNK_RUNS


@pytest.mark.parametrize("duration", DURATIONS)
def test_a_sampled_chunk_keeps_its_worker_below_the_memory_target(duration):
    sc = _paper(duration)
    runs = jobs.chunk_size_for(sc, "sampled")
    assert 1 <= runs <= jobs.SAMPLED_CHUNK_RUNS
    peak = jobs.WORKER_BASE_BYTES + jobs.chunk_peak_bytes(sc, runs)
    # At most the target, and as many runs as fit (unless capped by the batch size).
    assert peak <= jobs.WORKER_MEMORY_BYTES or runs == 1
    if runs < jobs.SAMPLED_CHUNK_RUNS:
        assert jobs.WORKER_BASE_BYTES + jobs.chunk_peak_bytes(sc, runs + 1) > jobs.WORKER_MEMORY_BYTES


def test_shorter_sampled_runs_never_get_smaller_chunks():
    sizes = [jobs.chunk_size_for(_paper(d), "sampled") for d in DURATIONS]
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] < sizes[0]


def test_the_estimate_is_runs_samples_and_state():
    sc = _paper(60.0)
    samples = 60.0 / sc.params["t_s"] + 1
    state = jobs.STATE_PER_FOLLOWER * sc.n_followers
    assert jobs.chunk_peak_bytes(sc, 10) == pytest.approx(10 * samples * state * jobs.CHUNK_BYTES_PER_STATE_SAMPLE)


@pytest.mark.parametrize("duration", DURATIONS)
def test_continuous_chunks_hold_about_chunk_samples(duration):
    sc = _paper(duration)
    samples = duration / sc.params["t_s"] * sc.n_followers / 3
    want = min(jobs.MAX_CHUNK_RUNS, max(1, math.ceil(jobs.CHUNK_SAMPLES / samples)))
    assert jobs.chunk_size_for(sc, "continuous") == want
