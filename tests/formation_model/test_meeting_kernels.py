"""The compiled loops of the dense avoidance geometry and of U3's kinks, compiled and as plain Python.

``geometry.participants``, ``geometry.meetings`` and
``geometry.pairwise_sum`` (the dense path of ``model.avoidance_geometry``,
around numpy's matmul) and
``avoidance.kinks`` (``FormationModel.k_avoidance``): each run compiled and
as the plain function (``.py_func``; the function itself without numba or
with FORMATION_NUMBA=0), the two giving the same bits, and both held to
numpy references written here from the formulas: the weights of
``participation_weights``, the meeting points of ``Neighbours.meeting_points``
(the path without the dense block, extended or not) and the kinks as
arrays.
"""

import numpy as np
import pytest

from formation_model import avoidance, geometry, scenario
from formation_model.model import FormationModel, avoidance_geometry


def plain(fn):
    """The uncompiled function (itself when numba is absent or off)."""
    return getattr(fn, "py_func", fn)


def both(fn, *args):
    """``fn(*args)`` compiled and plain; asserts the same bits and returns the result."""
    got, ref = fn(*args), plain(fn)(*args)
    for g, r in zip(got if isinstance(got, tuple) else (got,), ref if isinstance(ref, tuple) else (ref,)):
        assert np.asarray(g).dtype == np.asarray(r).dtype
        assert np.asarray(g).tobytes() == np.asarray(r).tobytes()
    return got


def _case(rng, B, n, n_o, shared):
    """Positions, headings, radii, bands of ``B`` runs and their neighbours."""
    obst = rng.normal(size=(n_o, 2)) if shared else rng.normal(size=(B, n_o, 2))
    nb = geometry.Neighbours(obst, n + 1)
    P = rng.normal(scale=rng.choice([1.0, 5.0]), size=(B, n + 1, 2))
    theta = rng.uniform(-4, 4, (B, n))
    radius = rng.uniform(0.3, 1.2, (B, n))
    band = rng.choice([0.0, 0.05, 0.3], size=(B, 1))
    return nb, P, theta, radius, band


@pytest.mark.parametrize("B, n_o, shared", [(1, 2, True), (4, 2, True), (3, 3, False), (2, 0, True)])
def test_participants_and_meetings_compiled_plain_and_numpy(B, n_o, shared):
    rng = np.random.default_rng(10 * B + n_o)
    n = 4
    seen = 0
    for _ in range(60):
        nb, P, theta, radius, band = _case(rng, B, n, n_o, shared)
        sq, clear = nb.dense_block(P)
        bands = band[:, 0].copy()
        b_idx, i_idx, w = both(geometry.participants, sq, clear, radius, bands)
        want_b, want_i = np.nonzero(clear <= radius)
        assert np.array_equal(b_idx, want_b) and np.array_equal(i_idx, want_i)
        want_w = geometry.participation_weights(np.sqrt(sq[want_b, want_i]), radius[want_b, want_i][:, None],
                                                bands[want_b][:, None])
        assert w.tobytes() == want_w.tobytes()
        seen += len(b_idx)
        for extend in (False, True):
            # the dense path (these loops) against Neighbours.meeting_points (sq not given)
            got = avoidance_geometry(nb, P, theta, radius, band, clear, sq, extend=extend)
            ref = avoidance_geometry(nb, P, theta, radius, band, clear, None, extend=extend)
            for g, r in zip(got, ref):
                assert g.tobytes() == r.tobytes()
            k = len(b_idx)
            sums = rng.normal(size=(k, 2)), rng.normal(size=(k, 2))
            both(geometry.meetings, P, nb.obstacle_sets, b_idx, i_idx, w, *sums, theta, radius, bands, extend)
    assert seen > 40                      # many participants were compared


def test_meetings_fade_and_placeholders():
    """A follower whose other participants weigh nothing gets the fading
    limit (``geometry.fading_meeting``), one outside its radius the
    placeholders ``0, inf`` (or the same limit with ``extend``)."""
    nb = geometry.Neighbours(np.zeros((0, 2)), 3)
    P = np.array([[[10.0, 0.0], [0.0, 0.0], [0.0, 1.0]]])
    theta = np.array([[0.3, -0.2]])
    band = np.array([0.1])
    radius = np.array([[1.0, 0.5]])       # follower 0: its neighbour at the radius (weight 0); 1: outside
    sq, clear = nb.dense_block(P)
    b_idx, i_idx, w = both(geometry.participants, sq, clear, radius, band)
    assert list(i_idx) == [0]
    num_r = np.matmul(w[:, None, :3], P[0])[:, 0]
    zeros = np.zeros((1, 2))
    fade = [geometry.fading_meeting(P[0], nb.obstacles, i, theta[0, i], radius[0, i], band[0]) for i in range(2)]
    g, d = both(geometry.meetings, P, nb.obstacle_sets, b_idx, i_idx, w, num_r, zeros, theta, radius, band, False)
    assert (g[0, 0], d[0, 0]) == fade[0] and (g[0, 1], d[0, 1]) == (0.0, np.inf)
    g, d = both(geometry.meetings, P, nb.obstacle_sets, b_idx, i_idx, w, num_r, zeros, theta, radius, band, True)
    assert (g[0, 0], d[0, 0]) == fade[0] and (g[0, 1], d[0, 1]) == fade[1]


def test_pairwise_sum_is_numpys_row_sum():
    """``0.0 + geometry.pairwise_sum`` is numpy's ``sum(axis=1)`` of the rows
    of a weight block (as ``meetings`` reads them: a column range of a
    C-ordered array) bit for bit, for every length through the three
    branches of numpy's pairwise summation (below 8, up to 128, above) and
    several levels of its halving."""
    rng = np.random.default_rng(7)
    for n in list(range(0, 40)) + [63, 64, 65, 127, 128, 129, 130, 200, 257, 300, 1000, 1031, 5000]:
        for _ in range(20):
            W = rng.random((3, n + 5)) * rng.choice([1.0, 1e3, 1e-3])
            W[rng.random(W.shape) < 0.2] = 0.0
            want = W[:, 2:2 + n].sum(axis=1)
            for r in range(3):
                got = both(geometry.pairwise_sum, W[r], 2, n)
                assert np.float64(0.0 + got).tobytes() == want[r].tobytes()


def _numpy_kinks(sq, r_exit, band, d_c, v_max, rho_2, d_min, d_max, omega_max, literal):
    # the kinks as arrays: r - d and r - band - d over the others, then the saturation margin
    B, n, cols = sq.shape
    others = np.ones((n, cols), dtype=bool)
    others[np.arange(n), np.arange(n) + 1] = False
    d = np.sqrt(sq[:, others].reshape(B, n, -1))
    r = r_exit[:, :, None]
    margin = np.vectorize(avoidance.saturation_margin, otypes=[float])
    sat = margin(d_c, v_max[:, None], rho_2[:, None], d_min[:, None], d_max[:, None], omega_max[:, None],
                 literal[:, None])
    return np.concatenate((r - d, r - band[:, None, None] - d, sat[:, :, None]), axis=2)


@pytest.mark.parametrize("B", [1, 3])
def test_kinks_compiled_plain_and_numpy(B):
    rng = np.random.default_rng(B)
    n, n_o = 3, 2
    nb, P, _, radius, band = _case(rng, B, n, n_o, True)
    sq, _ = nb.dense_block(P)
    d_c = rng.uniform(0.0, 2.0, (B, n))
    d_c[0, 0] = np.inf
    prm = [rng.uniform(0.05, 1.0, B) for _ in range(5)]
    literal = rng.integers(0, 2, B).astype(bool)
    got = both(avoidance.kinks, sq, radius, band[:, 0].copy(), d_c, *prm, literal)
    assert got.shape == (B, n, 2 * (n + n_o) + 1)
    assert got.tobytes() == _numpy_kinks(sq, radius, band[:, 0], d_c, *prm, literal).tobytes()


def test_k_avoidance_of_the_model_by_hand():
    """The model's kinks at a state: the weight clips of every other robot
    and obstacle, then the gain's margin, for one run and a batch."""
    recs = [scenario.load("paper", overrides={"seed": k}).record() for k in range(2)]
    rng = np.random.default_rng(4)
    for model in (FormationModel(recs[0]), FormationModel(recs)):
        x = model.initial_state() + rng.normal(scale=0.3, size=model.initial_state().shape)
        k = model.k_avoidance(3.0, x, model.p)
        _, P, sq = model._clear(3.0, x)
        d_c = model._avoid(3.0, x)[1]
        kp = model._kink_prm
        want = _numpy_kinks(sq, model._r_exit, model._bands, d_c, *kp)
        assert np.asarray(k).tobytes() == (want if model.batched else want[0]).tobytes()
        # by hand: follower 0 against the leader
        d = np.hypot(*(P[0, 0] - P[0, 1]))
        row = k[0, 0] if model.batched else k[0]
        assert row[0] == pytest.approx(model._r_exit[0, 0] - d, rel=1e-12)
